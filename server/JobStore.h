#pragma once
// The embedded job store: one SQLite database (WAL journal) in the data dir holding the jobs and
// the event log that /events replays. Every state change is one transaction, committed before the
// HTTP answer or the worker moves on, so a hard kill loses nothing that was acknowledged.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

struct sqlite3;

namespace nbflip::server {

/// A write the store cannot make because the disk holding it is full (SQLite's SQLITE_FULL, or
/// an I/O error with errno ENOSPC). Nothing was changed, and the same write works again once
/// space is freed: callers answer 507 or wait instead of failing for good.
class StoreFullError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class JobStatus { Queued, Running, Succeeded, Failed, Cancelled };
const char* toString(JobStatus s);
std::optional<JobStatus> parseJobStatus(std::string_view s);
inline bool isTerminal(JobStatus s) {
  return s == JobStatus::Succeeded || s == JobStatus::Failed || s == JobStatus::Cancelled;
}

struct JobProgress {
  int frame = -1;  ///< last frame on disk; -1 before frame 0
  int frames = 0;  ///< frames of the scene (frame 0 is the initial state, so frames+1 files)
  double simTime = 0.0;
  double duration = 0.0;
  std::optional<double> etaSeconds;
};

struct JobRecord {
  std::string id;
  std::string name;
  JobStatus status = JobStatus::Queued;
  std::string sceneJson;   ///< the normalised scene
  std::string meshesJson;  ///< {"name as in the scene": "stored file name"}
  double createdAt = 0.0;
  std::optional<double> startedAt;
  std::optional<double> finishedAt;
  JobProgress progress;
  std::string error;
  bool cancelRequested = false;
  int attempts = 0;  ///< times a worker picked it up (more than 1 after a restart)
};

struct StoredEvent {
  std::int64_t seq = 0;
  std::string type;  ///< "status", "progress" or "frame"
  std::string data;  ///< JSON text
};

struct NewJob {
  std::string id;
  std::string name;
  std::string sceneJson;
  std::string meshesJson = "{}";
  int frames = 0;
  double duration = 0.0;
  std::string idempotencyKey;  ///< "" = none
  std::string bodyHash;
};

struct CreateResult {
  enum class Outcome { Created, Existing, KeyConflict, QueueFull };
  Outcome outcome = Outcome::Created;
  std::optional<JobRecord> job;  ///< the new or the existing job
};

/// Unclean stops (crash, SIGKILL) a running job survives before it is failed instead of resumed.
inline constexpr int kMaxInterruptions = 3;

struct RecoveryReport {
  int requeued = 0;                    ///< running at the last stop, now first in the queue
  int failed = 0;                      ///< interrupted kMaxInterruptions times: given up
  int cancelled = 0;                   ///< a cancel was asked for before the stop
  std::vector<std::string> purgedIds;  ///< deleted jobs whose directories must be removed
};

/// One frame finished: the row's progress, the frame event and a progress event, atomically.
struct FrameRecord {
  int frame = 0;
  std::string frameEventJson;
  std::string progressEventJson;
  JobProgress progress;
  double solverSeconds = 0.0;
};

class JobStore {
 public:
  /// Opens (creating if needed) the database file. Throws std::runtime_error naming the file.
  explicit JobStore(const std::filesystem::path& dbFile);
  ~JobStore();
  JobStore(const JobStore&) = delete;
  JobStore& operator=(const JobStore&) = delete;

  /// After a stop or crash: running jobs go back to the front of the queue (their order kept)
  /// unless interrupted kMaxInterruptions times; pending cancels and deletes are completed.
  RecoveryReport recover();

  /// Inserts a queued job and its first status event, honouring the idempotency key and the
  /// queue limit in the same transaction (so concurrent duplicates cannot both be created).
  CreateResult create(const NewJob& job, int maxQueued);
  std::optional<JobRecord> get(const std::string& id);
  /// Newest first.
  std::vector<JobRecord> list(std::optional<JobStatus> status, int limit);

  /// The oldest queued job becomes running (FIFO by queue position), or nullopt.
  std::optional<JobRecord> claimNext();
  std::int64_t recordProgress(const std::string& id, const JobProgress& p,
                              const std::string& eventJson);
  void recordFrame(const std::string& id, const FrameRecord& f);
  /// running -> terminal status with its event.
  void finish(const std::string& id, JobStatus status, const std::string& error);
  /// running -> queued at the front (daemon shutdown: it resumes first on the next start).
  void requeueFront(const std::string& id);
  /// After the job's process crashed: running -> queued at the front with `reason` kept as its
  /// error, counted as an interruption; or running -> failed with `reason` when its previous
  /// attempt crashed the same way or it was interrupted kMaxInterruptions times. True when
  /// requeued.
  bool retryAfterCrash(const std::string& id, const std::string& reason);

  /// Records that a cancel was asked for; returns the job's status, or nullopt if unknown.
  std::optional<JobStatus> requestCancel(const std::string& id);
  /// queued -> cancelled; false when the job was not queued any more.
  bool cancelIfQueued(const std::string& id);
  /// Hides the job from every query; returns its status at that moment, nullopt if unknown.
  std::optional<JobStatus> markDeleted(const std::string& id);
  /// Removes the rows of a job (deleted or not) and its events.
  void purge(const std::string& id);

  std::vector<StoredEvent> eventsAfter(const std::string& id, std::int64_t seq, int limit);
  std::vector<StoredEvent> frameEvents(const std::string& id);
  /// True once frame `frame` of job `id` is on disk (its frame event is recorded).
  bool frameFinished(const std::string& id, int frame);
  std::map<JobStatus, int> countByStatus();

  /// Blocks until job `id` has an event after `after`, the job is purged, wakeAll() was called,
  /// or the timeout passes; true unless it timed out. Event streams wait here instead of
  /// polling the database, and only the streams of the job that changed wake up.
  bool waitForEvent(const std::string& id, std::int64_t after, std::chrono::milliseconds timeout);
  /// Wakes every waiter for good (shutdown).
  void wakeAll();

 private:
  struct Reader;
  sqlite3* open(bool writer);
  void exec(sqlite3* db, const char* sql);
  std::int64_t appendEventLocked(const std::string& id, std::string_view type,
                                 const std::string& data, std::optional<int> frame);
  void requeueFrontLocked(const std::string& id);
  /// After a commit: makes the transaction's events visible to waiters.
  void publish();
  /// f(db) on one of the reader connections.
  template <typename F>
  auto read(F&& f);
  /// f() in one write transaction on db_ (BEGIN IMMEDIATE), committed and its events published
  /// when f returns; rolled back when it throws.
  template <typename F>
  auto write(F&& f);

  std::filesystem::path file_;
  sqlite3* db_ = nullptr;  ///< the one writer connection, under mutex_
  std::mutex mutex_;
  /// Reads go to their own connections: in WAL mode they never wait for the writer's commit
  /// (an fsync), so GET requests stay fast while workers record progress.
  std::vector<std::unique_ptr<Reader>> readers_;
  std::atomic<unsigned> nextReader_{0};
  std::vector<std::pair<std::string, std::int64_t>> pending_;  ///< under mutex_

  std::mutex changeMutex_;
  std::condition_variable changeCv_;
  std::map<std::string, std::int64_t> lastSeq_;  ///< under changeMutex_
  bool woken_ = false;
};

}  // namespace nbflip::server
