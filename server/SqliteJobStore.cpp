#include "server/SqliteJobStore.h"

#include <cerrno>

#include <sqlite3.h>

#include <limits>
#include <stdexcept>
#include <type_traits>

#include "server/Log.h"
#include "server/StoreMigrations.h"

namespace nbflip::server {

namespace {

class Statement {
 public:
  Statement(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK)
      throw std::runtime_error(std::string("job store: cannot prepare statement: ") +
                               sqlite3_errmsg(db));
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int i, const std::string& v) {
    sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Statement& bind(int i, std::int64_t v) {
    sqlite3_bind_int64(stmt_, i, v);
    return *this;
  }
  Statement& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Statement& bind(int i, double v) {
    sqlite3_bind_double(stmt_, i, v);
    return *this;
  }
  Statement& bind(int i, const std::optional<double>& v) {
    if (v) return bind(i, *v);
    sqlite3_bind_null(stmt_, i);
    return *this;
  }
  Statement& bindOptionalText(int i, const std::string& v) {
    if (!v.empty()) return bind(i, v);
    sqlite3_bind_null(stmt_, i);
    return *this;
  }

  /// True while a row is available.
  bool step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    if (rc == SQLITE_FULL || ((rc & 0xff) == SQLITE_IOERR && sqlite3_system_errno(db_) == ENOSPC))
      throw StoreFullError("job store: the disk holding the job store is full");
    throw std::runtime_error(std::string("job store: ") + sqlite3_errmsg(db_));
  }
  void run() {
    while (step()) {
    }
  }

  std::string text(int c) const {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, c));
    return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(stmt_, c))) : "";
  }
  std::int64_t integer(int c) const { return sqlite3_column_int64(stmt_, c); }
  double real(int c) const { return sqlite3_column_double(stmt_, c); }
  std::optional<double> optionalReal(int c) const {
    if (sqlite3_column_type(stmt_, c) == SQLITE_NULL) return std::nullopt;
    return real(c);
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

/// BEGIN IMMEDIATE takes the write lock up front, so read-then-write sequences cannot interleave
/// with another process opening the same file (a second daemon started by mistake).
class Transaction {
 public:
  explicit Transaction(sqlite3* db) : db_(db) { Statement(db, "BEGIN IMMEDIATE").run(); }
  ~Transaction() {
    if (!done_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  }
  void commit() {
    Statement(db_, "COMMIT").run();
    done_ = true;
  }

 private:
  sqlite3* db_;
  bool done_ = false;
};

JobRecord readJob(const Statement& s) {
  JobRecord j;
  j.id = s.text(0);
  j.name = s.text(1);
  j.status = parseJobStatus(s.text(2)).value_or(JobStatus::Failed);
  j.sceneJson = s.text(3);
  j.meshesJson = s.text(4);
  j.createdAt = s.real(5);
  j.startedAt = s.optionalReal(6);
  j.finishedAt = s.optionalReal(7);
  j.progress.frame = static_cast<int>(s.integer(8));
  j.progress.frames = static_cast<int>(s.integer(9));
  j.progress.simTime = s.real(10);
  j.progress.duration = s.real(11);
  j.progress.etaSeconds = s.optionalReal(12);
  j.error = s.text(13);
  j.cancelRequested = s.integer(14) != 0;
  j.attempts = static_cast<int>(s.integer(15));
  j.node = s.text(16);
  return j;
}

std::vector<std::string> selectIds(sqlite3* db, const char* sql) {
  Statement s(db, sql);
  std::vector<std::string> ids;
  while (s.step())
    ids.push_back(s.text(0));
  return ids;
}

}  // namespace

struct SqliteJobStore::Reader {
  sqlite3* db = nullptr;
  std::mutex mutex;
};

sqlite3* SqliteJobStore::open(bool writer) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(file_.c_str(), &db,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                      nullptr) != SQLITE_OK) {
    const std::string why = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    throw std::runtime_error("job store '" + file_.string() + "': " + why);
  }
  sqlite3_busy_timeout(db, 5000);
  try {
    if (writer) {
      // WAL: readers never block the writer. synchronous=FULL: a commit survives power loss
      // too, not only a killed process (the write volume is a few rows per frame).
      exec(db, "PRAGMA journal_mode=WAL");
      exec(db, "PRAGMA synchronous=FULL");
    }
    exec(db, "PRAGMA foreign_keys=ON");
  } catch (...) {
    sqlite3_close(db);
    throw;
  }
  return db;
}

SqliteJobStore::SqliteJobStore(const std::filesystem::path& dbFile, std::string node)
    : file_(dbFile), node_(std::move(node)) {
  // A constructor that throws runs no destructor: a refused database (a newer schema, a failed
  // migration) must not leave its connections and their file descriptors open.
  try {
    db_ = open(true);
    migrate();
    for (int i = 0; i < 4; ++i) {
      readers_.push_back(std::make_unique<Reader>());
      readers_.back()->db = open(false);
    }
  } catch (...) {
    closeAll();
    throw;
  }
}

SqliteJobStore::~SqliteJobStore() {
  closeAll();
}

void SqliteJobStore::closeAll() {
  for (auto& r : readers_)
    sqlite3_close(r->db);  // a no-op on null
  readers_.clear();
  sqlite3_close(db_);
  db_ = nullptr;
}

void SqliteJobStore::migrate() {
  const std::lock_guard lock(mutex_);
  Transaction t(db_);
  exec(db_, kSchemaVersionTable);
  Statement current(db_, "SELECT COALESCE(MAX(version), 0) FROM schema_version");
  current.step();
  const auto pending = pendingMigrations(sqliteMigrations(), static_cast<int>(current.integer(0)),
                                         "job store '" + file_.string() + "'");
  for (const Migration& m : pending)
    exec(db_, m.sql);
  if (!pending.empty()) {
    exec(db_, "DELETE FROM schema_version");
    Statement(db_, "INSERT INTO schema_version (version) VALUES (?)")
        .bind(1, pending.back().version)
        .run();
  }
  t.commit();
}

template <typename F>
auto SqliteJobStore::read(F&& f) {
  Reader& r = *readers_[nextReader_.fetch_add(1) % readers_.size()];
  const std::lock_guard lock(r.mutex);
  return f(r.db);
}

template <typename F>
auto SqliteJobStore::write(F&& f) {
  const std::lock_guard lock(mutex_);
  Transaction t(db_);
  pending_.clear();
  if constexpr (std::is_void_v<decltype(f())>) {
    f();
    t.commit();
    waiters_.publish(pending_);
    pending_.clear();
  } else {
    auto result = f();
    t.commit();
    waiters_.publish(pending_);
    pending_.clear();
    return result;
  }
}

void SqliteJobStore::exec(sqlite3* db, const char* sql) {
  char* message = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &message) != SQLITE_OK) {
    const std::string why = message ? message : "unknown error";
    sqlite3_free(message);
    throw std::runtime_error("job store '" + file_.string() + "': " + why);
  }
}

bool SqliteJobStore::waitForEvent(const std::string& id, std::int64_t after,
                                  std::chrono::milliseconds timeout) {
  return waiters_.wait(id, after, timeout);
}

void SqliteJobStore::wakeAll() {
  waiters_.wakeAll();
}

std::int64_t SqliteJobStore::appendEventLocked(const std::string& id, std::string_view type,
                                               const std::string& data, std::optional<int> frame) {
  Statement next(db_, "SELECT COALESCE(MAX(seq), 0) + 1 FROM events WHERE job_id = ?");
  next.bind(1, id);
  next.step();
  const std::int64_t seq = next.integer(0);
  Statement insert(db_,
                   "INSERT OR IGNORE INTO events (job_id, seq, type, frame, data) "
                   "VALUES (?, ?, ?, ?, ?)");
  insert.bind(1, id).bind(2, seq).bind(3, std::string(type)).bind(5, data);
  if (frame) insert.bind(4, *frame);
  insert.run();
  if (sqlite3_changes(db_) == 0) return 0;
  pending_.emplace_back(id, seq);
  return seq;
}

namespace {

std::optional<JobRecord> getJob(sqlite3* db, const std::string& id) {
  Statement s(
      db,
      (std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = ? AND deleted = 0").c_str());
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return readJob(s);
}

}  // namespace

RecoveryReport SqliteJobStore::recover() {
  return write([&] {
    RecoveryReport report;
    report.purgedIds = selectIds(db_, "SELECT id FROM jobs WHERE deleted = 1");
    Statement(db_, "DELETE FROM jobs WHERE deleted = 1").run();

    const auto cancelled = selectIds(
        db_, "SELECT id FROM jobs WHERE cancel_requested = 1 AND status IN ('queued', 'running')");
    for (const std::string& id : cancelled) {
      Statement u(db_,
                  "UPDATE jobs SET status = 'cancelled', finished_at = ?, eta = NULL "
                  "WHERE id = ?");
      u.bind(1, nowSeconds()).bind(2, id).run();
      appendEventLocked(id, "status", statusEventJson(JobStatus::Cancelled), std::nullopt);
    }
    report.cancelled = static_cast<int>(cancelled.size());

    // Running jobs go before every queued one, keeping their own relative order.
    const auto running =
        selectIds(db_, "SELECT id FROM jobs WHERE status = 'running' ORDER BY queue_pos DESC");
    for (const std::string& id : running) {
      // A job that was running at every one of several unclean stops may be what kills the
      // process (a solver crash): fail it rather than crash-loop on each restart.
      Statement bump(db_,
                     "UPDATE jobs SET interruptions = interruptions + 1 WHERE id = ? "
                     "RETURNING interruptions");
      bump.bind(1, id);
      const std::int64_t interruptions = bump.step() ? bump.integer(0) : 0;
      bump.run();
      if (interruptions < kMaxInterruptions) {
        requeueFrontLocked(id);
        ++report.requeued;
        continue;
      }
      const std::string error = interruptedTooOftenError(interruptions);
      Statement u(db_,
                  "UPDATE jobs SET status = 'failed', finished_at = ?, eta = NULL, error = ? "
                  "WHERE id = ?");
      u.bind(1, nowSeconds()).bind(2, error).bind(3, id).run();
      appendEventLocked(id, "status", statusEventJson(JobStatus::Failed, error), std::nullopt);
      ++report.failed;
    }
    return report;
  });
}

CreateResult SqliteJobStore::create(const NewJob& job, int maxQueued) {
  return write([&] {
    CreateResult result;
    if (!job.idempotencyKey.empty()) {
      Statement s(db_, "SELECT id, body_hash, deleted FROM jobs WHERE idem_key = ?");
      s.bind(1, job.idempotencyKey);
      if (s.step()) {
        if (s.text(1) != job.bodyHash) {
          result.outcome = CreateResult::Outcome::KeyConflict;
          return result;
        }
        const std::string existing = s.text(0);
        if (s.integer(2) == 0) {
          result.outcome = CreateResult::Outcome::Existing;
          result.job = getJob(db_, existing);
          return result;
        }
        // The earlier job was deleted: the key is free again.
        Statement(db_, "UPDATE jobs SET idem_key = NULL WHERE id = ?").bind(1, existing).run();
      }
    }
    Statement count(db_, "SELECT COUNT(*) FROM jobs WHERE status = 'queued' AND deleted = 0");
    count.step();
    if (count.integer(0) >= maxQueued) {
      result.outcome = CreateResult::Outcome::QueueFull;
      return result;
    }
    Statement insert(db_,
                     "INSERT INTO jobs (id, name, status, scene, meshes, queue_pos, created_at, "
                     "frames, duration, idem_key, body_hash) VALUES (?, ?, 'queued', ?, ?, "
                     "(SELECT COALESCE(MAX(queue_pos), 0) + 1 FROM jobs), ?, ?, ?, ?, ?)");
    insert.bind(1, job.id)
        .bind(2, job.name)
        .bind(3, job.sceneJson)
        .bind(4, job.meshesJson)
        .bind(5, nowSeconds())
        .bind(6, job.frames)
        .bind(7, job.duration)
        .bindOptionalText(8, job.idempotencyKey)
        .bind(9, job.bodyHash);
    insert.run();
    appendEventLocked(job.id, "status", statusEventJson(JobStatus::Queued), std::nullopt);
    result.job = getJob(db_, job.id);
    return result;
  });
}

std::optional<JobRecord> SqliteJobStore::get(const std::string& id) {
  return read([&](sqlite3* db) { return getJob(db, id); });
}

std::vector<JobRecord> SqliteJobStore::list(std::optional<JobStatus> status, int limit) {
  return read([&](sqlite3* db) {
    std::string sql = std::string("SELECT ") + kJobColumns + " FROM jobs WHERE deleted = 0";
    if (status) sql += " AND status = ?2";
    sql += " ORDER BY rowid DESC LIMIT ?1";
    Statement s(db, sql.c_str());
    s.bind(1, limit);
    if (status) s.bind(2, std::string(toString(*status)));
    std::vector<JobRecord> jobs;
    while (s.step())
      jobs.push_back(readJob(s));
    return jobs;
  });
}

std::optional<JobRecord> SqliteJobStore::claimNext() {
  return write([&]() -> std::optional<JobRecord> {
    Statement s(db_,
                "SELECT id FROM jobs WHERE status = 'queued' AND deleted = 0 "
                "ORDER BY queue_pos LIMIT 1");
    if (!s.step()) return std::nullopt;
    const std::string id = s.text(0);
    Statement u(db_,
                "UPDATE jobs SET status = 'running', attempts = attempts + 1, node = ?, "
                "started_at = COALESCE(started_at, ?) WHERE id = ?");
    u.bindOptionalText(1, node_).bind(2, nowSeconds()).bind(3, id).run();
    appendEventLocked(id, "status", statusEventJson(JobStatus::Running), std::nullopt);
    return getJob(db_, id);
  });
}

std::int64_t SqliteJobStore::recordProgress(const std::string& id, const JobProgress& p,
                                            const std::string& eventJson) {
  return write([&] {
    Statement u(db_, "UPDATE jobs SET frame = ?, sim_time = ?, eta = ? WHERE id = ?");
    u.bind(1, p.frame).bind(2, p.simTime).bind(3, p.etaSeconds).bind(4, id).run();
    return appendEventLocked(id, "progress", eventJson, std::nullopt);
  });
}

void SqliteJobStore::recordFrame(const std::string& id, const FrameRecord& f) {
  write([&] {
    Statement u(db_, "UPDATE jobs SET frame = ?, sim_time = ?, eta = ? WHERE id = ?");
    u.bind(1, f.progress.frame)
        .bind(2, f.progress.simTime)
        .bind(3, f.progress.etaSeconds)
        .bind(4, id)
        .run();
    appendEventLocked(id, "frame", f.frameEventJson, f.frame);
    appendEventLocked(id, "progress", f.progressEventJson, std::nullopt);
  });
}

void SqliteJobStore::finish(const std::string& id, JobStatus status, const std::string& error) {
  write([&] {
    Statement u(db_,
                "UPDATE jobs SET status = ?, finished_at = ?, error = ?, eta = NULL "
                "WHERE id = ?");
    u.bind(1, std::string(toString(status)))
        .bind(2, nowSeconds())
        .bindOptionalText(3, error)
        .bind(4, id)
        .run();
    appendEventLocked(id, "status", statusEventJson(status, error), std::nullopt);
  });
}

void SqliteJobStore::requeueFrontLocked(const std::string& id) {
  Statement u(db_,
              "UPDATE jobs SET status = 'queued', eta = NULL, node = NULL, queue_pos = "
              "(SELECT COALESCE(MIN(queue_pos), 0) - 1 FROM jobs) WHERE id = ?");
  u.bind(1, id).run();
  appendEventLocked(id, "status", statusEventJson(JobStatus::Queued), std::nullopt);
}

void SqliteJobStore::requeueFront(const std::string& id) {
  write([&] { requeueFrontLocked(id); });
}

bool SqliteJobStore::retryAfterCrash(const std::string& id, const std::string& reason) {
  return write([&] {
    Statement bump(db_,
                   "UPDATE jobs SET interruptions = interruptions + 1 WHERE id = ? "
                   "RETURNING interruptions, COALESCE(error, '')");
    bump.bind(1, id);
    if (!bump.step()) return false;
    const std::int64_t interruptions = bump.integer(0);
    const bool again = bump.text(1) == reason;
    bump.run();
    if (!again && interruptions < kMaxInterruptions) {
      Statement(db_, "UPDATE jobs SET error = ? WHERE id = ?").bind(1, reason).bind(2, id).run();
      requeueFrontLocked(id);
      return true;
    }
    const std::string error = crashedTooOftenError(reason, again, interruptions);
    Statement u(db_,
                "UPDATE jobs SET status = 'failed', finished_at = ?, eta = NULL, error = ? "
                "WHERE id = ?");
    u.bind(1, nowSeconds()).bind(2, error).bind(3, id).run();
    appendEventLocked(id, "status", statusEventJson(JobStatus::Failed, error), std::nullopt);
    return false;
  });
}

std::optional<JobStatus> SqliteJobStore::requestCancel(const std::string& id) {
  return write([&]() -> std::optional<JobStatus> {
    Statement u(db_,
                "UPDATE jobs SET cancel_requested = 1 WHERE id = ? AND deleted = 0 AND "
                "status IN ('queued', 'running')");
    u.bind(1, id).run();
    const auto job = getJob(db_, id);
    if (!job) return std::nullopt;
    return job->status;
  });
}

bool SqliteJobStore::cancelIfQueued(const std::string& id) {
  return write([&] {
    Statement u(db_,
                "UPDATE jobs SET status = 'cancelled', finished_at = ? "
                "WHERE id = ? AND status = 'queued'");
    u.bind(1, nowSeconds()).bind(2, id).run();
    const bool done = sqlite3_changes(db_) > 0;
    if (done) appendEventLocked(id, "status", statusEventJson(JobStatus::Cancelled), std::nullopt);
    return done;
  });
}

std::optional<JobStatus> SqliteJobStore::markDeleted(const std::string& id) {
  return write([&]() -> std::optional<JobStatus> {
    const auto job = getJob(db_, id);
    if (!job) return std::nullopt;
    Statement u(db_, "UPDATE jobs SET deleted = 1, cancel_requested = 1 WHERE id = ?");
    u.bind(1, id).run();
    // Its event streams wake, find the job gone and end.
    pending_.emplace_back(id, std::numeric_limits<std::int64_t>::max());
    return job->status;
  });
}

void SqliteJobStore::purge(const std::string& id) {
  write([&] {
    Statement(db_, "DELETE FROM jobs WHERE id = ?").bind(1, id).run();
    pending_.emplace_back(id, std::numeric_limits<std::int64_t>::max());
  });
}

std::vector<StoredEvent> SqliteJobStore::eventsAfter(const std::string& id, std::int64_t seq,
                                                     int limit) {
  return read([&](sqlite3* db) {
    Statement s(db,
                "SELECT seq, type, data FROM events WHERE job_id = ? AND seq > ? "
                "ORDER BY seq LIMIT ?");
    s.bind(1, id).bind(2, seq).bind(3, limit);
    std::vector<StoredEvent> events;
    while (s.step())
      events.push_back({s.integer(0), s.text(1), s.text(2)});
    return events;
  });
}

std::vector<StoredEvent> SqliteJobStore::frameEvents(const std::string& id) {
  return read([&](sqlite3* db) {
    Statement s(db,
                "SELECT seq, type, data FROM events WHERE job_id = ? AND type = 'frame' "
                "ORDER BY frame");
    s.bind(1, id);
    std::vector<StoredEvent> events;
    while (s.step())
      events.push_back({s.integer(0), s.text(1), s.text(2)});
    return events;
  });
}

bool SqliteJobStore::frameFinished(const std::string& id, int frame) {
  return read([&](sqlite3* db) {
    // A lookup in the events_frame index.
    Statement s(db, "SELECT 1 FROM events WHERE job_id = ? AND type = 'frame' AND frame = ?");
    s.bind(1, id).bind(2, frame);
    return s.step();
  });
}

std::map<JobStatus, int> SqliteJobStore::countByStatus() {
  return read([&](sqlite3* db) {
    std::map<JobStatus, int> counts;
    for (JobStatus v : {JobStatus::Queued, JobStatus::Running, JobStatus::Succeeded,
                        JobStatus::Failed, JobStatus::Cancelled})
      counts[v] = 0;
    Statement s(db, "SELECT status, COUNT(*) FROM jobs WHERE deleted = 0 GROUP BY status");
    while (s.step()) {
      if (const auto st = parseJobStatus(s.text(0))) counts[*st] = static_cast<int>(s.integer(1));
    }
    return counts;
  });
}

std::map<std::string, int> SqliteJobStore::runningByNode() {
  return read([&](sqlite3* db) {
    std::map<std::string, int> counts;
    Statement s(db,
                "SELECT COALESCE(node, ''), COUNT(*) FROM jobs WHERE status = 'running' AND "
                "deleted = 0 GROUP BY node");
    while (s.step())
      counts[s.text(0)] = static_cast<int>(s.integer(1));
    return counts;
  });
}

StoreHealth SqliteJobStore::health() {
  try {
    return read([&](sqlite3* db) {
      Statement(db, "SELECT 1 FROM jobs LIMIT 1").run();
      return StoreHealth{};
    });
  } catch (const std::exception& e) {
    return StoreHealth{false, e.what()};
  }
}

}  // namespace nbflip::server
