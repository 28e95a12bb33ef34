#include "server/PgJobStore.h"

#include <libpq-fe.h>
#include <poll.h>

#include <algorithm>
#include <limits>

#include "server/Log.h"
#include "server/StoreMigrations.h"

namespace nbflip::server {

namespace {

using Clock = std::chrono::steady_clock;

/// Seconds since the epoch on the database's clock: every node's lease is judged by one clock.
constexpr const char* kDbNow = "extract(epoch from clock_timestamp())";
/// Events committed: "JOB SEQ". Job changes for the running node: "cancel JOB", "delete JOB".
constexpr const char* kEventsChannel = "nbflip_events";
constexpr const char* kJobsChannel = "nbflip_jobs";
/// pg_advisory_xact_lock keys: creates are serialised across nodes (idempotency keys and the
/// queue limit are decided in one place), and so is migrating the schema.
constexpr std::int64_t kCreateLock = 0x6e62666c6970;  // "nbflip"
constexpr std::int64_t kMigrateLock = 0x6e62666c6971;
constexpr int kPoolSize = 8;
constexpr std::int64_t kDeletedSeq = std::numeric_limits<std::int64_t>::max();

std::string sql(std::initializer_list<std::string_view> parts) {
  std::string s;
  for (std::string_view p : parts)
    s += p;
  return s;
}

JobRecord readJob(const PgResult& r, int row) {
  JobRecord j;
  j.id = r.text(row, 0);
  j.name = r.text(row, 1);
  j.status = parseJobStatus(r.text(row, 2)).value_or(JobStatus::Failed);
  j.sceneJson = r.text(row, 3);
  j.meshesJson = r.text(row, 4);
  j.createdAt = r.real(row, 5);
  j.startedAt = r.optionalReal(row, 6);
  j.finishedAt = r.optionalReal(row, 7);
  j.progress.frame = static_cast<int>(r.integer(row, 8));
  j.progress.frames = static_cast<int>(r.integer(row, 9));
  j.progress.simTime = r.real(row, 10);
  j.progress.duration = r.real(row, 11);
  j.progress.etaSeconds = r.optionalReal(row, 12);
  j.error = r.text(row, 13);
  j.cancelRequested = r.boolean(row, 14);
  j.attempts = static_cast<int>(r.integer(row, 15));
  j.node = r.text(row, 16);
  return j;
}

std::optional<JobRecord> getJob(PgConnection& c, const std::string& id) {
  const PgResult r =
      c.exec(sql({"SELECT ", kJobColumns, " FROM jobs WHERE id = $1 AND NOT deleted"}),
             PgParams().add(id));
  if (r.rows() == 0) return std::nullopt;
  return readJob(r, 0);
}

std::vector<StoredEvent> readEvents(const PgResult& r) {
  std::vector<StoredEvent> events;
  for (int i = 0; i < r.rows(); ++i)
    events.push_back({r.integer(i, 0), r.text(i, 1), r.text(i, 2)});
  return events;
}

/// A PostgreSQL array literal of text: {"a","b"}.
std::string textArray(const std::vector<std::string>& items) {
  std::string out = "{";
  for (const std::string& item : items) {
    if (out.size() > 1) out += ',';
    out += '"';
    for (char ch : item) {
      if (ch == '"' || ch == '\\') out += '\\';
      out += ch;
    }
    out += '"';
  }
  return out + "}";
}

void notifyJobChange(PgConnection& c, const std::string& what, const std::string& id) {
  c.exec("SELECT pg_notify($1, $2)", PgParams().add(kJobsChannel).add(what + " " + id));
}

}  // namespace

PgJobStore::PgJobStore(const StoreOptions& options)
    : options_(options), pool_(options.url, kPoolSize) {
  migrate();
  lastRenewal_ = Clock::now();
  listenThread_ = std::thread([this] { listenLoop(); });
  leaseThread_ = std::thread([this] { leaseLoop(); });
  // Listening before the first stream can wait: nothing committed from now on goes unnoticed.
  std::unique_lock lock(stopMutex_);
  stopCv_.wait_for(lock, std::chrono::seconds(5), [&] { return listening_; });
}

PgJobStore::~PgJobStore() {
  {
    const std::lock_guard lock(stopMutex_);
    stop_ = true;
  }
  stopping_ = true;
  stopCv_.notify_all();
  listenThread_.join();
  leaseThread_.join();
}

void PgJobStore::migrate() {
  pool_.transaction([&](PgConnection& c) {
    c.exec("SELECT pg_advisory_xact_lock($1)", PgParams().add(kMigrateLock));
    c.exec(kSchemaVersionTable);
    const PgResult current = c.exec("SELECT COALESCE(MAX(version), 0) FROM schema_version");
    const auto pending = pendingMigrations(
        postgresMigrations(), static_cast<int>(current.integer(0, 0)), "PostgreSQL job store");
    for (const Migration& m : pending)
      c.exec(m.sql);
    if (!pending.empty()) {
      c.exec("DELETE FROM schema_version");
      c.exec("INSERT INTO schema_version (version) VALUES ($1)",
             PgParams().add(pending.back().version));
    }
  });
}

template <typename F>
auto PgJobStore::write(F&& f) {
  Published published;
  if constexpr (std::is_void_v<decltype(f(std::declval<PgConnection&>(), published))>) {
    pool_.transaction([&](PgConnection& c) {
      published.clear();
      f(c, published);
    });
    waiters_.publish(published);
  } else {
    auto result = pool_.transaction([&](PgConnection& c) {
      published.clear();
      return f(c, published);
    });
    waiters_.publish(published);
    return result;
  }
}

template <typename F>
auto PgJobStore::fenced(const std::string& id, F&& update) {
  int attempt = 0;
  {
    const std::lock_guard lock(heldMutex_);
    const auto it = held_.find(id);
    if (it == held_.end())
      throw LeaseLost("job " + id + ": this node (" + options_.node +
                      ") holds no lease on it; the write is refused");
    attempt = it->second;
  }
  try {
    return write(
        [&](PgConnection& c, Published& published) { return update(c, published, attempt); });
  } catch (const LeaseLost&) {
    release(id);
    ++lost_;
    throw;
  }
}

std::int64_t PgJobStore::appendEvent(PgConnection& c, Published& published, const std::string& id,
                                     const std::string& type, const std::string& data,
                                     std::optional<int> frame) {
  if (frame) {
    // A frame re-run after a takeover (resumed from an older checkpoint) is announced once.
    const PgResult seen =
        c.exec("SELECT 1 FROM events WHERE job_id = $1 AND type = 'frame' AND frame = $2",
               PgParams().add(id).add(*frame));
    if (seen.rows() > 0) return 0;
  }
  PgParams params;
  params.add(id).add(type);
  if (frame)
    params.add(*frame);
  else
    params.add(std::optional<double>());
  params.add(data).add(kEventsChannel);
  // The job row's counter, taken under its row lock: a job's seqs commit in order, so a stream
  // that has read seq N never misses a smaller one committed later.
  const PgResult r = c.exec(R"(
      WITH s AS (UPDATE jobs SET last_seq = last_seq + 1 WHERE id = $1::text RETURNING last_seq),
           ins AS (INSERT INTO events (job_id, seq, type, frame, data)
                   SELECT $1::text, last_seq, $2::text, $3::integer, $4::text FROM s RETURNING seq)
      SELECT seq, pg_notify($5::text, $1::text || ' ' || seq) FROM ins)",
                            params);
  if (r.rows() == 0) return 0;
  const std::int64_t seq = r.integer(0, 0);
  published.emplace_back(id, seq);
  return seq;
}

bool PgJobStore::requeueInterrupted(PgConnection& c, Published& published, const std::string& id,
                                    std::int64_t interruptions) {
  if (interruptions < kMaxInterruptions) {
    c.exec(sql({"UPDATE jobs SET status = 'queued', eta = NULL, node = NULL, lease_expires_at = "
                "NULL, interruptions = $2, queue_pos = (SELECT COALESCE(MIN(queue_pos), 0) - 1 "
                "FROM jobs) WHERE id = $1"}),
           PgParams().add(id).add(interruptions));
    appendEvent(c, published, id, "status", statusEventJson(JobStatus::Queued));
    return true;
  }
  // A job that was running at every one of several unclean stops may be what kills its node
  // (a solver crash): fail it rather than crash-loop across the farm.
  const std::string error = interruptedTooOftenError(interruptions);
  c.exec(
      "UPDATE jobs SET status = 'failed', finished_at = $2, eta = NULL, error = $3, "
      "lease_expires_at = NULL, interruptions = $4 WHERE id = $1",
      PgParams().add(id).add(nowSeconds()).add(error).add(interruptions));
  appendEvent(c, published, id, "status", statusEventJson(JobStatus::Failed, error));
  return false;
}

RecoveryReport PgJobStore::recover() {
  return write([&](PgConnection& c, Published& published) {
    RecoveryReport report;
    // Deleted jobs nobody runs any more (a live lease's node removes its own).
    const PgResult purged =
        c.exec(sql({"DELETE FROM jobs WHERE deleted AND NOT (status = "
                    "'running' AND lease_expires_at > ",
                    kDbNow, ") RETURNING id"}));
    for (int i = 0; i < purged.rows(); ++i)
      report.purgedIds.push_back(purged.text(i, 0));

    const PgResult cancelled =
        c.exec(sql({"UPDATE jobs SET status = 'cancelled', finished_at = $1, eta = NULL, "
                    "lease_expires_at = NULL WHERE cancel_requested AND NOT deleted AND (status = "
                    "'queued' OR (status = 'running' AND lease_expires_at <= ",
                    kDbNow, ")) RETURNING id"}),
               PgParams().add(nowSeconds()));
    for (int i = 0; i < cancelled.rows(); ++i)
      appendEvent(c, published, cancelled.text(i, 0), "status",
                  statusEventJson(JobStatus::Cancelled));
    report.cancelled = cancelled.rows();

    // This node's jobs from before its stop go first, in their order, once their lease has
    // expired: another process with the same node name may still be running them. Other nodes'
    // expired jobs are taken over by claimNext.
    const PgResult running = c.exec(sql({"SELECT id, interruptions FROM jobs WHERE status = "
                                         "'running' AND node = $1 AND lease_expires_at <= ",
                                         kDbNow, " ORDER BY queue_pos DESC FOR UPDATE"}),
                                    PgParams().add(options_.node));
    for (int i = 0; i < running.rows(); ++i) {
      if (requeueInterrupted(c, published, running.text(i, 0), running.integer(i, 1) + 1))
        ++report.requeued;
      else
        ++report.failed;
    }
    return report;
  });
}

CreateResult PgJobStore::create(const NewJob& job, int maxQueued) {
  return write([&](PgConnection& c, Published& published) {
    c.exec("SELECT pg_advisory_xact_lock($1)", PgParams().add(kCreateLock));
    CreateResult result;
    if (!job.idempotencyKey.empty()) {
      const PgResult s = c.exec("SELECT id, body_hash, deleted FROM jobs WHERE idem_key = $1",
                                PgParams().add(job.idempotencyKey));
      if (s.rows() > 0) {
        if (s.text(0, 1) != job.bodyHash) {
          result.outcome = CreateResult::Outcome::KeyConflict;
          return result;
        }
        if (!s.boolean(0, 2)) {
          result.outcome = CreateResult::Outcome::Existing;
          result.job = getJob(c, s.text(0, 0));
          return result;
        }
        // The earlier job was deleted: the key is free again.
        c.exec("UPDATE jobs SET idem_key = NULL WHERE id = $1", PgParams().add(s.text(0, 0)));
      }
    }
    const PgResult count =
        c.exec("SELECT COUNT(*) FROM jobs WHERE status = 'queued' AND NOT deleted");
    if (count.integer(0, 0) >= maxQueued) {
      result.outcome = CreateResult::Outcome::QueueFull;
      return result;
    }
    c.exec(
        "INSERT INTO jobs (id, name, status, scene, meshes, queue_pos, created_at, frames, "
        "duration, idem_key, body_hash) VALUES ($1, $2, 'queued', $3, $4, "
        "nextval('job_queue_pos'), $5, $6, $7, $8, $9)",
        PgParams()
            .add(job.id)
            .add(job.name)
            .add(job.sceneJson)
            .add(job.meshesJson)
            .add(nowSeconds())
            .add(job.frames)
            .add(job.duration)
            .addOptionalText(job.idempotencyKey)
            .add(job.bodyHash));
    appendEvent(c, published, job.id, "status", statusEventJson(JobStatus::Queued));
    result.job = getJob(c, job.id);
    return result;
  });
}

std::optional<JobRecord> PgJobStore::get(const std::string& id) {
  return pool_.read([&](PgConnection& c) { return getJob(c, id); });
}

std::vector<JobRecord> PgJobStore::list(std::optional<JobStatus> status, int limit) {
  return pool_.read([&](PgConnection& c) {
    PgParams params;
    params.add(limit);
    std::string query = sql({"SELECT ", kJobColumns, " FROM jobs WHERE NOT deleted"});
    if (status) {
      query += " AND status = $2";
      params.add(toString(*status));
    }
    query += " ORDER BY ord DESC LIMIT $1";
    const PgResult r = c.exec(query, params);
    std::vector<JobRecord> jobs;
    for (int i = 0; i < r.rows(); ++i)
      jobs.push_back(readJob(r, i));
    return jobs;
  });
}

std::optional<JobRecord> PgJobStore::claimNext() {
  bool takeover = false;
  // The jobs this process runs are never its own takeovers, even when a starved lease thread
  // let their lease lapse: they are still running here.
  std::vector<std::string> mine;
  {
    const std::lock_guard lock(heldMutex_);
    for (const auto& [id, attempt] : held_)
      mine.push_back(id);
  }
  auto job = write([&](PgConnection& c, Published& published) -> std::optional<JobRecord> {
    takeover = false;
    std::string id;
    // First the jobs whose node died (lease expired): they resume before anything new starts,
    // as a restarted daemon's own jobs do. Each pass settles one; the cap bounds the loop.
    for (int pass = 0; pass < 16 && id.empty(); ++pass) {
      const PgResult r = c.exec(
          sql({"SELECT id, interruptions, cancel_requested, deleted FROM jobs WHERE status = "
               "'running' AND lease_expires_at < ",
               kDbNow,
               " AND NOT (node = $1 AND id = ANY($2::text[])) ORDER BY queue_pos LIMIT 1 FOR "
               "UPDATE SKIP LOCKED"}),
          PgParams().add(options_.node).add(textArray(mine)));
      if (r.rows() == 0) break;
      const std::string expired = r.text(0, 0);
      if (r.boolean(0, 2) || r.boolean(0, 3)) {
        // Cancelled or deleted while its node was dying: done, not resumed.
        c.exec(
            "UPDATE jobs SET status = 'cancelled', finished_at = $2, eta = NULL, "
            "lease_expires_at = NULL WHERE id = $1",
            PgParams().add(expired).add(nowSeconds()));
        appendEvent(c, published, expired, "status", statusEventJson(JobStatus::Cancelled));
        continue;
      }
      if (requeueInterrupted(c, published, expired, r.integer(0, 1) + 1)) {
        id = expired;
        takeover = true;
      }
    }
    if (id.empty()) {
      const PgResult r = c.exec(
          "SELECT id FROM jobs WHERE status = 'queued' AND NOT deleted ORDER BY queue_pos "
          "LIMIT 1 FOR UPDATE SKIP LOCKED");
      if (r.rows() == 0) return std::nullopt;
      id = r.text(0, 0);
    }
    c.exec(sql({"UPDATE jobs SET status = 'running', attempts = attempts + 1, node = $2, "
                "started_at = COALESCE(started_at, $3), lease_expires_at = ",
                kDbNow, " + $4 WHERE id = $1"}),
           PgParams().add(id).add(options_.node).add(nowSeconds()).add(options_.leaseSeconds));
    appendEvent(c, published, id, "status", statusEventJson(JobStatus::Running));
    return getJob(c, id);
  });
  if (job) {
    const std::lock_guard lock(heldMutex_);
    held_[job->id] = job->attempts;
    if (takeover) ++takeovers_;
  }
  return job;
}

std::int64_t PgJobStore::recordProgress(const std::string& id, const JobProgress& p,
                                        const std::string& eventJson) {
  return fenced(id, [&](PgConnection& c, Published& published, int attempt) {
    const PgResult u = c.exec(
        "UPDATE jobs SET frame = $2, sim_time = $3, eta = $4 WHERE id = $1 AND status = "
        "'running' AND node = $5 AND attempts = $6",
        PgParams()
            .add(id)
            .add(p.frame)
            .add(p.simTime)
            .add(p.etaSeconds)
            .add(options_.node)
            .add(attempt));
    if (u.affected() == 0) throw LeaseLost("job " + id + ": the lease was lost");
    return appendEvent(c, published, id, "progress", eventJson);
  });
}

void PgJobStore::recordFrame(const std::string& id, const FrameRecord& f) {
  fenced(id, [&](PgConnection& c, Published& published, int attempt) {
    const PgResult u = c.exec(
        "UPDATE jobs SET frame = $2, sim_time = $3, eta = $4 WHERE id = $1 AND status = "
        "'running' AND node = $5 AND attempts = $6",
        PgParams()
            .add(id)
            .add(f.progress.frame)
            .add(f.progress.simTime)
            .add(f.progress.etaSeconds)
            .add(options_.node)
            .add(attempt));
    if (u.affected() == 0)
      throw LeaseLost("job " + id + ": the lease was lost; frame " + std::to_string(f.frame) +
                      " is not recorded");
    appendEvent(c, published, id, "frame", f.frameEventJson, f.frame);
    appendEvent(c, published, id, "progress", f.progressEventJson);
  });
}

void PgJobStore::finish(const std::string& id, JobStatus status, const std::string& error) {
  // The job ends here whether or not the write reaches the database: a node that cannot
  // record the end stops renewing the lease, so the job is taken over (and resumed) once it
  // lapses instead of being held forever.
  const Releaser releaser{*this, id};
  fenced(id, [&](PgConnection& c, Published& published, int attempt) {
    const PgResult u = c.exec(
        "UPDATE jobs SET status = $2, finished_at = $3, error = $4, eta = NULL, "
        "lease_expires_at = NULL WHERE id = $1 AND status = 'running' AND node = $5 AND "
        "attempts = $6",
        PgParams()
            .add(id)
            .add(toString(status))
            .add(nowSeconds())
            .addOptionalText(error)
            .add(options_.node)
            .add(attempt));
    if (u.affected() == 0) throw LeaseLost("job " + id + ": the lease was lost; not finished");
    appendEvent(c, published, id, "status", statusEventJson(status, error));
  });
}

void PgJobStore::requeueFront(const std::string& id) {
  const Releaser releaser{*this, id};  // as in finish()
  fenced(id, [&](PgConnection& c, Published& published, int attempt) {
    const PgResult u = c.exec(
        "UPDATE jobs SET status = 'queued', eta = NULL, node = NULL, lease_expires_at = NULL, "
        "queue_pos = (SELECT COALESCE(MIN(queue_pos), 0) - 1 FROM jobs) WHERE id = $1 AND "
        "status = 'running' AND node = $2 AND attempts = $3",
        PgParams().add(id).add(options_.node).add(attempt));
    if (u.affected() == 0) throw LeaseLost("job " + id + ": the lease was lost; not requeued");
    appendEvent(c, published, id, "status", statusEventJson(JobStatus::Queued));
  });
}

bool PgJobStore::retryAfterCrash(const std::string& id, const std::string& reason) {
  const Releaser releaser{*this, id};  // as in finish()
  const bool requeued = fenced(id, [&](PgConnection& c, Published& published, int attempt) {
    const PgResult bump = c.exec(
        "UPDATE jobs SET interruptions = interruptions + 1 WHERE id = $1 AND status = 'running' "
        "AND node = $2 AND attempts = $3 RETURNING interruptions, COALESCE(error, '')",
        PgParams().add(id).add(options_.node).add(attempt));
    if (bump.rows() == 0) throw LeaseLost("job " + id + ": the lease was lost; not retried here");
    const std::int64_t interruptions = bump.integer(0, 0);
    const bool again = bump.text(0, 1) == reason;
    if (!again && interruptions < kMaxInterruptions) {
      c.exec(
          "UPDATE jobs SET error = $2, status = 'queued', eta = NULL, node = NULL, "
          "lease_expires_at = NULL, queue_pos = (SELECT COALESCE(MIN(queue_pos), 0) - 1 FROM "
          "jobs) WHERE id = $1",
          PgParams().add(id).add(reason));
      appendEvent(c, published, id, "status", statusEventJson(JobStatus::Queued));
      return true;
    }
    const std::string error = crashedTooOftenError(reason, again, interruptions);
    c.exec(
        "UPDATE jobs SET status = 'failed', finished_at = $2, eta = NULL, error = $3, "
        "lease_expires_at = NULL WHERE id = $1",
        PgParams().add(id).add(nowSeconds()).add(error));
    appendEvent(c, published, id, "status", statusEventJson(JobStatus::Failed, error));
    return false;
  });
  return requeued;
}

std::optional<JobStatus> PgJobStore::requestCancel(const std::string& id) {
  return write([&](PgConnection& c, Published&) -> std::optional<JobStatus> {
    const PgResult u = c.exec(
        "UPDATE jobs SET cancel_requested = true WHERE id = $1 AND NOT deleted AND status IN "
        "('queued', 'running')",
        PgParams().add(id));
    if (u.affected() > 0) notifyJobChange(c, "cancel", id);
    const auto job = getJob(c, id);
    if (!job) return std::nullopt;
    return job->status;
  });
}

bool PgJobStore::cancelIfQueued(const std::string& id) {
  return write([&](PgConnection& c, Published& published) {
    const PgResult u = c.exec(
        "UPDATE jobs SET status = 'cancelled', finished_at = $2 WHERE id = $1 AND status = "
        "'queued'",
        PgParams().add(id).add(nowSeconds()));
    const bool done = u.affected() > 0;
    if (done) appendEvent(c, published, id, "status", statusEventJson(JobStatus::Cancelled));
    return done;
  });
}

std::optional<JobStatus> PgJobStore::markDeleted(const std::string& id) {
  return write([&](PgConnection& c, Published& published) -> std::optional<JobStatus> {
    const auto job = getJob(c, id);
    if (!job) return std::nullopt;
    c.exec("UPDATE jobs SET deleted = true, cancel_requested = true WHERE id = $1",
           PgParams().add(id));
    notifyJobChange(c, "delete", id);
    // Its event streams wake, find the job gone and end.
    published.emplace_back(id, kDeletedSeq);
    return job->status;
  });
}

bool PgJobStore::runsElsewhere(const std::string& id) {
  return pool_.read([&](PgConnection& c) {
    return c.exec(sql({"SELECT 1 FROM jobs WHERE id = $1 AND status = 'running' AND node IS "
                       "DISTINCT FROM $2 AND lease_expires_at > ",
                       kDbNow}),
                  PgParams().add(id).add(options_.node))
               .rows() > 0;
  });
}

void PgJobStore::purge(const std::string& id) {
  write([&](PgConnection& c, Published& published) {
    c.exec("DELETE FROM jobs WHERE id = $1", PgParams().add(id));
    notifyJobChange(c, "delete", id);
    published.emplace_back(id, kDeletedSeq);
  });
  release(id);
}

std::vector<StoredEvent> PgJobStore::eventsAfter(const std::string& id, std::int64_t seq,
                                                 int limit) {
  return pool_.read([&](PgConnection& c) {
    return readEvents(c.exec(
        "SELECT seq, type, data FROM events WHERE job_id = $1 AND seq > $2 ORDER BY seq LIMIT $3",
        PgParams().add(id).add(seq).add(limit)));
  });
}

std::vector<StoredEvent> PgJobStore::frameEvents(const std::string& id) {
  return pool_.read([&](PgConnection& c) {
    return readEvents(c.exec(
        "SELECT seq, type, data FROM events WHERE job_id = $1 AND type = 'frame' ORDER BY frame",
        PgParams().add(id)));
  });
}

bool PgJobStore::frameFinished(const std::string& id, int frame) {
  return pool_.read([&](PgConnection& c) {
    return c.exec("SELECT 1 FROM events WHERE job_id = $1 AND type = 'frame' AND frame = $2",
                  PgParams().add(id).add(frame))
               .rows() > 0;
  });
}

std::map<JobStatus, int> PgJobStore::countByStatus() {
  return pool_.read([&](PgConnection& c) {
    std::map<JobStatus, int> counts;
    for (JobStatus v : {JobStatus::Queued, JobStatus::Running, JobStatus::Succeeded,
                        JobStatus::Failed, JobStatus::Cancelled})
      counts[v] = 0;
    const PgResult r =
        c.exec("SELECT status, COUNT(*) FROM jobs WHERE NOT deleted GROUP BY status");
    for (int i = 0; i < r.rows(); ++i) {
      if (const auto st = parseJobStatus(r.text(i, 0)))
        counts[*st] = static_cast<int>(r.integer(i, 1));
    }
    return counts;
  });
}

std::map<std::string, int> PgJobStore::runningByNode() {
  return pool_.read([&](PgConnection& c) {
    std::map<std::string, int> counts;
    const PgResult r = c.exec(
        "SELECT COALESCE(node, ''), COUNT(*) FROM jobs WHERE status = 'running' AND NOT deleted "
        "GROUP BY node");
    for (int i = 0; i < r.rows(); ++i)
      counts[r.text(i, 0)] = static_cast<int>(r.integer(i, 1));
    return counts;
  });
}

StoreHealth PgJobStore::health() {
  try {
    pool_.read([&](PgConnection& c) { c.exec("SELECT 1"); });
    return {};
  } catch (const std::exception& e) {
    return {false, e.what()};
  }
}

LeaseCounters PgJobStore::leaseCounters() const {
  return {renewals_.load(), takeovers_.load(), lost_.load()};
}

void PgJobStore::setLeaseListener(LeaseListener listener) {
  const std::lock_guard lock(listenerMutex_);
  listener_ = std::move(listener);
}

bool PgJobStore::waitForEvent(const std::string& id, std::int64_t after,
                              std::chrono::milliseconds timeout) {
  return waiters_.wait(id, after, timeout);
}

void PgJobStore::wakeAll() {
  waiters_.wakeAll();
}

void PgJobStore::release(const std::string& id) {
  const std::lock_guard lock(heldMutex_);
  held_.erase(id);
}

void PgJobStore::tell(const std::string& id, LeaseEvent event) {
  LeaseListener listener;
  {
    const std::lock_guard lock(listenerMutex_);
    listener = listener_;
  }
  if (listener) listener(id, event);
}

void PgJobStore::listenLoop() {
  std::unique_ptr<PgConnection> conn;
  bool wasDown = false;
  bool everListened = false;
  while (!stopping_) {
    if (!conn || conn->broken()) {
      conn.reset();
      try {
        conn = std::make_unique<PgConnection>(options_.url);
        conn->exec(std::string("LISTEN ") + kEventsChannel + "; LISTEN " + kJobsChannel);
        if (wasDown) logLine("info", "job store reachable again", {{"node", options_.node}});
        wasDown = false;
        // Whatever was committed while nobody listened: every stream reads its log again.
        if (everListened) waiters_.wakeEveryoneOnce();
        everListened = true;
        {
          const std::lock_guard lock(stopMutex_);
          listening_ = true;
        }
        stopCv_.notify_all();
      } catch (const std::exception& e) {
        if (!wasDown)
          logLine("error", "job store unreachable", {{"node", options_.node}, {"error", e.what()}});
        wasDown = true;
        conn.reset();
        std::unique_lock lock(stopMutex_);
        stopCv_.wait_for(lock, std::chrono::milliseconds(500), [&] { return stop_; });
        continue;
      }
    }
    pollfd fd{PQsocket(conn->raw()), POLLIN, 0};
    if (::poll(&fd, 1, 200) < 0) continue;
    if (PQconsumeInput(conn->raw()) == 0) {
      conn.reset();
      continue;
    }
    while (PGnotify* n = PQnotifies(conn->raw())) {
      const std::string channel = n->relname;
      const std::string payload = n->extra;
      PQfreemem(n);
      const auto space = payload.find(' ');
      if (space == std::string::npos) continue;
      if (channel == kEventsChannel) {
        waiters_.publish(
            {{payload.substr(0, space), std::strtoll(payload.c_str() + space + 1, nullptr, 10)}});
        continue;
      }
      const std::string what = payload.substr(0, space);
      const std::string id = payload.substr(space + 1);
      if (what == "delete") waiters_.publish({{id, kDeletedSeq}});
      bool mine = false;
      {
        const std::lock_guard lock(heldMutex_);
        mine = held_.count(id) > 0;
      }
      if (mine) tell(id, what == "delete" ? LeaseEvent::Deleted : LeaseEvent::CancelRequested);
    }
  }
}

void PgJobStore::leaseLoop() {
  const auto renewEvery = std::chrono::duration<double>(options_.renewSeconds);
  // Cancels are polled at least every second (a missed notification costs at most that).
  const auto tick = std::chrono::duration_cast<Clock::duration>(
      std::min(renewEvery, std::chrono::duration<double>(1.0)));
  auto nextRenewal = Clock::now() + std::chrono::duration_cast<Clock::duration>(renewEvery);
  for (;;) {
    {
      std::unique_lock lock(stopMutex_);
      if (stopCv_.wait_for(lock, tick, [&] { return stop_; })) return;
    }
    if (Clock::now() >= nextRenewal) {
      nextRenewal = Clock::now() + std::chrono::duration_cast<Clock::duration>(renewEvery);
      renewLeases();
    } else {
      pollCancels();
    }
  }
}

void PgJobStore::renewLeases() {
  std::vector<std::string> ids;
  std::vector<std::string> attempts;
  {
    const std::lock_guard lock(heldMutex_);
    for (const auto& [id, attempt] : held_) {
      ids.push_back(id);
      attempts.push_back(std::to_string(attempt));
    }
    if (ids.empty()) {
      lastRenewal_ = Clock::now();
      return;
    }
  }
  std::vector<std::string> lostIds;
  std::vector<std::pair<std::string, LeaseEvent>> asked;
  try {
    // Idempotent, so retried on a fresh connection like a read.
    const PgResult r = pool_.read([&](PgConnection& c) {
      return c.exec(sql({"UPDATE jobs j SET lease_expires_at = ", kDbNow,
                         " + $3 FROM unnest($1::text[], $2::int[]) AS h(id, attempt) WHERE j.id "
                         "= h.id AND j.attempts = h.attempt AND j.node = $4 AND j.status = "
                         "'running' RETURNING j.id, j.cancel_requested, j.deleted"}),
                    PgParams()
                        .add(textArray(ids))
                        .add(textArray(attempts))
                        .add(options_.leaseSeconds)
                        .add(options_.node));
    });
    std::map<std::string, bool> renewed;
    for (int i = 0; i < r.rows(); ++i) {
      renewed[r.text(i, 0)] = true;
      if (r.boolean(i, 1))
        asked.emplace_back(r.text(i, 0),
                           r.boolean(i, 2) ? LeaseEvent::Deleted : LeaseEvent::CancelRequested);
    }
    renewals_ += static_cast<std::uint64_t>(r.rows());
    const std::lock_guard lock(heldMutex_);
    lastRenewal_ = Clock::now();
    for (std::size_t i = 0; i < ids.size(); ++i) {
      const auto it = held_.find(ids[i]);
      // Finished or requeued while the renewal ran: not lost.
      if (renewed.count(ids[i]) || it == held_.end() || std::to_string(it->second) != attempts[i])
        continue;
      held_.erase(it);
      lostIds.push_back(ids[i]);
    }
  } catch (const std::exception&) {
    // The database is away. Past the lease the jobs may run elsewhere: stop them here.
    const std::lock_guard lock(heldMutex_);
    if (Clock::now() - lastRenewal_ > std::chrono::duration<double>(options_.leaseSeconds)) {
      for (const auto& [id, attempt] : held_)
        lostIds.push_back(id);
      held_.clear();
    }
  }
  for (const std::string& id : lostIds) {
    ++lost_;
    logLine("warn", "lease lost", {{"job", id}, {"node", options_.node}});
    tell(id, LeaseEvent::Lost);
  }
  for (const auto& [id, event] : asked)
    tell(id, event);
}

void PgJobStore::pollCancels() {
  std::vector<std::string> ids;
  {
    const std::lock_guard lock(heldMutex_);
    for (const auto& [id, attempt] : held_)
      ids.push_back(id);
  }
  if (ids.empty()) return;
  try {
    const PgResult r = pool_.read([&](PgConnection& c) {
      return c.exec(
          "SELECT id, deleted FROM jobs WHERE id = ANY($1::text[]) AND cancel_requested AND "
          "status = 'running'",
          PgParams().add(textArray(ids)));
    });
    for (int i = 0; i < r.rows(); ++i)
      tell(r.text(i, 0), r.boolean(i, 1) ? LeaseEvent::Deleted : LeaseEvent::CancelRequested);
  } catch (const std::exception&) {
    // The renewal reports an unreachable database.
  }
}

}  // namespace nbflip::server
