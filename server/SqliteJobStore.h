#pragma once
// The embedded job store: one SQLite database (WAL journal) in the data dir holding the jobs and
// the event log that /events replays, for one daemon (the default; no server needed).
#include <atomic>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "server/EventWaiters.h"
#include "server/JobStore.h"

struct sqlite3;

namespace nbflip::server {

class SqliteJobStore : public JobStore {
 public:
  /// Opens (creating and migrating if needed) the database file. Throws std::runtime_error
  /// naming the file. `node` is recorded as the node of the jobs this daemon runs.
  explicit SqliteJobStore(const std::filesystem::path& dbFile, std::string node = "");
  ~SqliteJobStore() override;
  SqliteJobStore(const SqliteJobStore&) = delete;
  SqliteJobStore& operator=(const SqliteJobStore&) = delete;

  const char* kind() const override { return "sqlite"; }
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
  /// One daemon per file: never.
  bool runsElsewhere(const std::string&) override { return false; }
  void purge(const std::string& id) override;
  std::vector<StoredEvent> eventsAfter(const std::string& id, std::int64_t seq, int limit) override;
  std::vector<StoredEvent> frameEvents(const std::string& id) override;
  bool frameFinished(const std::string& id, int frame) override;
  std::map<JobStatus, int> countByStatus() override;
  std::map<std::string, int> runningByNode() override;
  StoreHealth health() override;
  bool waitForEvent(const std::string& id, std::int64_t after,
                    std::chrono::milliseconds timeout) override;
  void wakeAll() override;

 private:
  struct Reader;
  sqlite3* open(bool writer);
  void closeAll();
  void exec(sqlite3* db, const char* sql);
  void migrate();
  std::int64_t appendEventLocked(const std::string& id, std::string_view type,
                                 const std::string& data, std::optional<int> frame);
  void requeueFrontLocked(const std::string& id);
  /// f(db) on one of the reader connections.
  template <typename F>
  auto read(F&& f);
  /// f() in one write transaction on db_ (BEGIN IMMEDIATE), committed and its events published
  /// when f returns; rolled back when it throws.
  template <typename F>
  auto write(F&& f);

  std::filesystem::path file_;
  std::string node_;
  sqlite3* db_ = nullptr;  ///< the one writer connection, under mutex_
  std::mutex mutex_;
  /// Reads go to their own connections: in WAL mode they never wait for the writer's commit
  /// (an fsync), so GET requests stay fast while workers record progress.
  std::vector<std::unique_ptr<Reader>> readers_;
  std::atomic<unsigned> nextReader_{0};
  std::vector<std::pair<std::string, std::int64_t>> pending_;  ///< under mutex_
  EventWaiters waiters_;
};

}  // namespace nbflip::server
