#pragma once
// The job store as the HTTP layer and the workers see it: jobs, their event log (what /events
// replays) and, where several daemons share one store, which node holds each running job.
// Two implementations: SqliteJobStore (embedded, one daemon, the default) and PgJobStore
// (PostgreSQL, any number of daemons on one database and one data dir). openJobStore picks one
// from --store. Every state change is one transaction, committed before the HTTP answer or the
// worker moves on, so a hard kill loses nothing that was acknowledged.
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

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
  int attempts = 0;  ///< times a worker picked it up (more than 1 after a restart or takeover)
  std::string node;  ///< the node that runs or ran it; "" while queued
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

/// Unclean stops (crash, SIGKILL, a node that died) a running job survives before it is failed
/// instead of resumed. Counted in the store, so the cap holds across restarts and nodes.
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

/// Whether the store answers, for /healthz.
struct StoreHealth {
  bool reachable = true;
  std::string detail;  ///< why not, when unreachable
};

/// Lease bookkeeping since the store opened, for /metrics.
struct LeaseCounters {
  std::uint64_t renewals = 0;   ///< leases extended by this node
  std::uint64_t takeovers = 0;  ///< jobs this node claimed after another holder's lease expired
  std::uint64_t lost = 0;       ///< leases this node held and lost
};

/// What the store tells the node about a job it runs, from another node or from the database.
enum class LeaseEvent {
  CancelRequested,  ///< stop it (POST .../cancel on any node)
  Deleted,          ///< stop it and remove its rows and files (DELETE on any node)
  Lost,             ///< the lease expired or another node holds it now: stop without writing
};
using LeaseListener = std::function<void(const std::string& jobId, LeaseEvent)>;

/// A write for a job whose lease this node no longer holds (fencing): refused, nothing changed.
class LeaseLost : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The store cannot be reached (the database is down or the connection broke).
class StoreUnavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class JobStore {
 public:
  virtual ~JobStore() = default;

  /// "sqlite" or "postgresql".
  virtual const char* kind() const = 0;

  /// After a stop or crash: this node's running jobs go back to the front of the queue (their
  /// order kept) unless interrupted kMaxInterruptions times; pending cancels and deletes are
  /// completed. A shared store requeues only jobs whose lease has expired.
  virtual RecoveryReport recover() = 0;

  /// Inserts a queued job and its first status event, honouring the idempotency key and the
  /// queue limit in the same transaction (so concurrent duplicates cannot both be created, on
  /// any node).
  virtual CreateResult create(const NewJob& job, int maxQueued) = 0;
  virtual std::optional<JobRecord> get(const std::string& id) = 0;
  /// Newest first.
  virtual std::vector<JobRecord> list(std::optional<JobStatus> status, int limit) = 0;

  /// The oldest queued job becomes running on this node (FIFO by queue position), or nullopt.
  /// A shared store first takes over jobs whose holder's lease expired (they resume from their
  /// checkpoint); each such takeover counts as an interruption.
  virtual std::optional<JobRecord> claimNext() = 0;
  /// The writes of a running job. A shared store refuses them with LeaseLost once this node no
  /// longer holds the job's lease, so a stale writer cannot commit anything.
  virtual std::int64_t recordProgress(const std::string& id, const JobProgress& p,
                                      const std::string& eventJson) = 0;
  virtual void recordFrame(const std::string& id, const FrameRecord& f) = 0;
  /// running -> terminal status with its event.
  virtual void finish(const std::string& id, JobStatus status, const std::string& error) = 0;
  /// running -> queued at the front (daemon shutdown: it resumes first on the next start).
  virtual void requeueFront(const std::string& id) = 0;
  /// After the job's process crashed: running -> queued at the front with `reason` kept as its
  /// error, counted as an interruption; or running -> failed with `reason` when its previous
  /// attempt crashed the same way or it was interrupted kMaxInterruptions times. True when
  /// requeued.
  virtual bool retryAfterCrash(const std::string& id, const std::string& reason) = 0;

  /// Records that a cancel was asked for; returns the job's status, or nullopt if unknown.
  virtual std::optional<JobStatus> requestCancel(const std::string& id) = 0;
  /// queued -> cancelled; false when the job was not queued any more.
  virtual bool cancelIfQueued(const std::string& id) = 0;
  /// Hides the job from every query; returns its status at that moment, nullopt if unknown.
  virtual std::optional<JobStatus> markDeleted(const std::string& id) = 0;
  /// True while another node holds a live lease on the job (it removes a deleted job itself).
  virtual bool runsElsewhere(const std::string& id) = 0;
  /// Removes the rows of a job (deleted or not) and its events.
  virtual void purge(const std::string& id) = 0;

  virtual std::vector<StoredEvent> eventsAfter(const std::string& id, std::int64_t seq,
                                               int limit) = 0;
  virtual std::vector<StoredEvent> frameEvents(const std::string& id) = 0;
  /// True once frame `frame` of job `id` is on disk (its frame event is recorded).
  virtual bool frameFinished(const std::string& id, int frame) = 0;
  virtual std::map<JobStatus, int> countByStatus() = 0;
  /// Running jobs per node, over every node sharing the store.
  virtual std::map<std::string, int> runningByNode() = 0;

  virtual StoreHealth health() = 0;
  virtual LeaseCounters leaseCounters() const { return {}; }
  /// Where cancels, deletes and lost leases of this node's running jobs are reported (from the
  /// store's own threads). The embedded store has no other node and never calls it.
  virtual void setLeaseListener(LeaseListener /*listener*/) {}

  /// Blocks until job `id` has an event after `after`, the job is purged, wakeAll() was called,
  /// or the timeout passes; true unless it timed out. Event streams wait here instead of
  /// polling the database, and only the streams of the job that changed wake up (on every node).
  virtual bool waitForEvent(const std::string& id, std::int64_t after,
                            std::chrono::milliseconds timeout) = 0;
  /// Wakes every waiter for good (shutdown).
  virtual void wakeAll() = 0;
  /// Grows each time the store may have missed events of other nodes (a shared store's
  /// notifications while its listening connection was down). Event streams that poll with a zero
  /// timeout compare it with the value at their last read and then read their log again.
  virtual std::uint64_t missedEventsGeneration() { return 0; }
};

struct StoreOptions {
  std::string url = "sqlite";     ///< "sqlite" or a postgresql:// libpq URI
  std::filesystem::path dataDir;  ///< the SQLite file lives here
  std::string node;               ///< this daemon's node name
  double leaseSeconds = 10.0;     ///< shared store: a dead node's jobs are taken over after this
  double renewSeconds = 3.0;      ///< shared store: how often a node extends its leases
  /// Shared store: how long openJobStore waits for the database to accept connections before
  /// it gives up (waitForPostgres), and what it asks, between attempts, whether to stop waiting.
  double waitSeconds = 0.0;
  std::function<bool()> stopRequested;
};

/// Whether `url` names a store openJobStore knows ("sqlite" or postgresql://, postgres://).
bool isStoreUrl(const std::string& url);
/// Opens (creating and migrating the schema if needed) the store `options.url` names.
/// Throws std::runtime_error naming the store.
std::unique_ptr<JobStore> openJobStore(const StoreOptions& options);

/// The data of a status event ({"status": ..., "error": ...}), the same from every store.
std::string statusEventJson(JobStatus status, const std::string& error = "");
/// Why a job interrupted `interruptions` times is failed instead of resumed.
std::string interruptedTooOftenError(std::int64_t interruptions);
/// Why a job whose process crashed (`reason`) is failed instead of retried: it crashed the same
/// way twice in a row (`again`), or was interrupted `interruptions` times.
std::string crashedTooOftenError(const std::string& reason, bool again, std::int64_t interruptions);

}  // namespace nbflip::server
