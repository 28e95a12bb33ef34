#pragma once
// The shared job store: PostgreSQL, for any number of daemons ("nodes") on one database and one
// data dir. A node claims the next job with FOR UPDATE SKIP LOCKED and holds a lease on it
// (lease_expires_at, on the database's clock) that a background thread renews; a job whose
// lease expired (its node died) is taken over by the next claim on any node and resumes from its
// checkpoint. The writes of a running job are fenced by (node, attempt), so a node that lost its
// lease cannot commit a frame. Events reach the other nodes' event streams by LISTEN/NOTIFY;
// cancels and deletes reach the running node the same way (and by polling, should a
// notification be missed). See docs/ARCHITECTURE.md section 10.
#include <atomic>
#include <condition_variable>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "server/EventWaiters.h"
#include "server/JobStore.h"
#include "server/PgConnection.h"

namespace nbflip::server {

class PgJobStore : public JobStore {
 public:
  /// Connects and migrates the schema; throws std::runtime_error when the database cannot be
  /// reached or is newer than this build.
  explicit PgJobStore(const StoreOptions& options);
  ~PgJobStore() override;
  PgJobStore(const PgJobStore&) = delete;
  PgJobStore& operator=(const PgJobStore&) = delete;

  const char* kind() const override { return "postgresql"; }
  RecoveryReport recover() override;
  CreateResult create(const NewJob& job, int maxQueued) override;
  std::optional<JobRecord> get(const std::string& id) override;
  std::vector<JobRecord> list(std::optional<JobStatus> status, int limit) override;
  std::optional<JobRecord> claimNext() override;
  std::int64_t recordProgress(const std::string& id, const JobProgress& p,
                              const std::string& eventJson) override;
  void recordFrame(const std::string& id, const FrameRecord& f) override;
  void finish(const std::string& id, JobStatus status, const std::string& error) override;
  void requeueFront(const std::string& id) override;
  bool retryAfterCrash(const std::string& id, const std::string& reason) override;
  std::optional<JobStatus> requestCancel(const std::string& id) override;
  bool cancelIfQueued(const std::string& id) override;
  std::optional<JobStatus> markDeleted(const std::string& id) override;
  bool runsElsewhere(const std::string& id) override;
  void purge(const std::string& id) override;
  std::vector<StoredEvent> eventsAfter(const std::string& id, std::int64_t seq, int limit) override;
  std::vector<StoredEvent> frameEvents(const std::string& id) override;
  bool frameFinished(const std::string& id, int frame) override;
  std::map<JobStatus, int> countByStatus() override;
  std::map<std::string, int> runningByNode() override;
  StoreHealth health() override;
  LeaseCounters leaseCounters() const override;
  void setLeaseListener(LeaseListener listener) override;
  bool waitForEvent(const std::string& id, std::int64_t after,
                    std::chrono::milliseconds timeout) override;
  void wakeAll() override;
  std::uint64_t missedEventsGeneration() override { return waiters_.generation(); }

 private:
  using Published = std::vector<std::pair<std::string, std::int64_t>>;

  void migrate();
  /// f(connection, published) in one transaction; the events it appended wake this node's
  /// streams after the commit (the other nodes' through NOTIFY).
  template <typename F>
  auto write(F&& f);
  /// A write of a running job, refused (LeaseLost) unless this node holds its lease; `update`
  /// gets the attempt to match and must report whether the fenced UPDATE changed the row.
  template <typename F>
  auto fenced(const std::string& id, F&& update);
  std::int64_t appendEvent(PgConnection& c, Published& published, const std::string& id,
                           const std::string& type, const std::string& data,
                           std::optional<int> frame = std::nullopt);
  /// Requeues at the front, or fails a job interrupted too often; true when requeued.
  bool requeueInterrupted(PgConnection& c, Published& published, const std::string& id,
                          std::int64_t interruptions);
  void release(const std::string& id);
  /// Releases the job's lease when the scope ends, however it ends.
  struct Releaser {
    PgJobStore& store;
    const std::string& id;
    ~Releaser() { store.release(id); }
  };
  void tell(const std::string& id, LeaseEvent event);

  void listenLoop();
  void leaseLoop();
  void renewLeases();
  void pollCancels();

  StoreOptions options_;
  PgPool pool_;
  EventWaiters waiters_;

  mutable std::mutex heldMutex_;
  std::map<std::string, int> held_;  ///< job id -> the attempt this node claimed, under heldMutex_
  std::chrono::steady_clock::time_point lastRenewal_;  ///< under heldMutex_

  std::mutex listenerMutex_;
  LeaseListener listener_;  ///< under listenerMutex_

  std::atomic<std::uint64_t> renewals_{0};
  std::atomic<std::uint64_t> takeovers_{0};
  std::atomic<std::uint64_t> lost_{0};

  std::mutex stopMutex_;
  std::condition_variable stopCv_;
  bool stop_ = false;       ///< under stopMutex_
  bool listening_ = false;  ///< the first LISTEN is done, under stopMutex_
  std::atomic<bool> stopping_{false};
  std::thread listenThread_;
  std::thread leaseThread_;
};

}  // namespace nbflip::server
