#include "server/PgConnection.h"

#include <libpq-fe.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string_view>
#include <thread>

#include "server/Log.h"

namespace nbflip::server {

PgResult::~PgResult() {
  PQclear(r_);
}

int PgResult::rows() const {
  return PQntuples(r_);
}

bool PgResult::null(int row, int col) const {
  return PQgetisnull(r_, row, col) != 0;
}

std::string PgResult::text(int row, int col) const {
  if (null(row, col)) return "";
  return std::string(PQgetvalue(r_, row, col), static_cast<std::size_t>(PQgetlength(r_, row, col)));
}

std::int64_t PgResult::integer(int row, int col) const {
  return null(row, col) ? 0 : std::strtoll(PQgetvalue(r_, row, col), nullptr, 10);
}

double PgResult::real(int row, int col) const {
  return null(row, col) ? 0.0 : std::strtod(PQgetvalue(r_, row, col), nullptr);
}

std::optional<double> PgResult::optionalReal(int row, int col) const {
  if (null(row, col)) return std::nullopt;
  return real(row, col);
}

bool PgResult::boolean(int row, int col) const {
  return !null(row, col) && PQgetvalue(r_, row, col)[0] == 't';
}

std::int64_t PgResult::affected() const {
  return std::strtoll(PQcmdTuples(r_), nullptr, 10);
}

PgParams& PgParams::add(const std::string& v) {
  values_.emplace_back(v);
  return *this;
}

PgParams& PgParams::add(std::int64_t v) {
  values_.emplace_back(std::to_string(v));
  return *this;
}

PgParams& PgParams::add(double v) {
  // 17 significant digits: the double comes back exactly.
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", v);
  values_.emplace_back(text);
  return *this;
}

PgParams& PgParams::add(const std::optional<double>& v) {
  if (v) return add(*v);
  values_.emplace_back(std::nullopt);
  return *this;
}

PgParams& PgParams::add(bool v) {
  values_.emplace_back(v ? "true" : "false");
  return *this;
}

PgParams& PgParams::addOptionalText(const std::string& v) {
  if (!v.empty()) return add(v);
  values_.emplace_back(std::nullopt);
  return *this;
}

namespace {

/// libpq prints NOTICEs ("relation already exists, skipping") on stderr, which is the daemon's
/// JSON log; they say nothing an operator needs.
void ignoreNotice(void*, const char*) {}

std::string trimmed(const char* message) {
  std::string s = message ? message : "";
  while (!s.empty() && (s.back() == '\n' || s.back() == ' '))
    s.pop_back();
  return s.empty() ? "unknown error" : s;
}

// Later keywords win over the URL's own only where the URL is silent: dbname (the URL) is
// expanded last, so a connect_timeout it names replaces ours.
constexpr const char* kConnectKeys[] = {"connect_timeout", "application_name", "dbname", nullptr};
/// The values of kConnectKeys for `url` (which must outlive them): one place for the connection
/// timeout and the name the server sees, shared by the wait's ping and the connection.
std::array<const char*, 4> connectValues(const std::string& url) {
  return {"5", "nbflipd", url.c_str(), nullptr};
}

}  // namespace

PostgresWait waitForPostgres(const std::string& url, double patience,
                             const std::function<bool()>& stopRequested) {
  using Clock = std::chrono::steady_clock;
  using namespace std::chrono_literals;
  const std::array<const char*, 4> values = connectValues(url);
  const auto start = Clock::now();
  // Bounded, so that the deadline stays within the clock's range whatever the caller asks.
  const double bounded = std::clamp(patience, 0.0, 86400.0);
  const auto deadline =
      start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(bounded));
  PostgresWait result;
  bool logged = false;
  for (Clock::duration pause = 250ms;; pause = std::min<Clock::duration>(pause * 2, 2s)) {
    const PGPing ping = PQpingParams(kConnectKeys, values.data(), 1);
    // PQPING_REJECT: the server is there but not accepting yet (starting up, shutting down, out
    // of connection slots); PQPING_NO_RESPONSE: nothing answers (yet). NO_ATTEMPT is a URL that
    // can never work: the connection that follows says what is wrong with it.
    if (ping == PQPING_OK || ping == PQPING_NO_ATTEMPT) break;
    if (Clock::now() >= deadline) {
      result.gaveUp = true;
      break;
    }
    if (!logged) {
      // Never the URL: it may hold a password.
      logLine("warn", "waiting for the PostgreSQL job store to accept connections",
              {{"server",
                ping == PQPING_REJECT ? "rejects connections (starting up?)" : "does not answer"},
               {"patience_seconds", bounded}});
      logged = true;
    }
    // The pause, never past the deadline, in steps short enough to notice a stop request.
    const auto wakeUp = std::min(Clock::now() + pause, deadline);
    for (auto now = Clock::now(); now < wakeUp; now = Clock::now()) {
      if (stopRequested && stopRequested())
        throw std::runtime_error("stopped while waiting for the PostgreSQL job store");
      std::this_thread::sleep_for(std::min<Clock::duration>(100ms, wakeUp - now));
    }
  }
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  if (result.gaveUp)
    logLine("error", "gave up waiting for the PostgreSQL job store", {{"seconds", result.seconds}});
  else if (logged)
    logLine("info", "the PostgreSQL job store answers", {{"waited_seconds", result.seconds}});
  return result;
}

PgConnection::PgConnection(const std::string& url) {
  const std::array<const char*, 4> values = connectValues(url);
  conn_ = PQconnectdbParams(kConnectKeys, values.data(), 1);
  if (conn_ == nullptr) throw StoreUnavailable("PostgreSQL job store: out of memory");
  if (PQstatus(conn_) != CONNECTION_OK) {
    const std::string why = trimmed(PQerrorMessage(conn_));
    PQfinish(conn_);
    conn_ = nullptr;
    throw StoreUnavailable("PostgreSQL job store unreachable: " + why);
  }
  PQsetNoticeProcessor(conn_, ignoreNotice, nullptr);
}

PgConnection::~PgConnection() {
  PQfinish(conn_);
}

bool PgConnection::broken() const {
  return conn_ == nullptr || PQstatus(conn_) != CONNECTION_OK;
}

PgResult PgConnection::exec(const std::string& sql, const PgParams& params) {
  if (broken()) throw StoreUnavailable("PostgreSQL job store: the connection is closed");
  PGresult* raw = nullptr;
  if (params.values().empty()) {
    raw = PQexec(conn_, sql.c_str());
  } else {
    std::vector<const char*> values;
    for (const auto& v : params.values())
      values.push_back(v ? v->c_str() : nullptr);
    raw = PQexecParams(conn_, sql.c_str(), static_cast<int>(values.size()), nullptr, values.data(),
                       nullptr, nullptr, 0);
  }
  PgResult result(raw);
  const ExecStatusType status = raw ? PQresultStatus(raw) : PGRES_FATAL_ERROR;
  if (status == PGRES_COMMAND_OK || status == PGRES_TUPLES_OK) return result;
  if (broken())
    throw StoreUnavailable("PostgreSQL job store: connection lost: " +
                           trimmed(PQerrorMessage(conn_)));
  const char* state = raw ? PQresultErrorField(raw, PG_DIAG_SQLSTATE) : nullptr;
  // disk_full: like SQLite's SQLITE_FULL, nothing was stored and a retry works once space is
  // freed (POST /v1/jobs answers 507).
  if (state && std::string_view(state) == "53100")
    throw StoreFullError("PostgreSQL job store: the database's disk is full");
  throw PgError(
      "PostgreSQL job store: " + trimmed(raw ? PQresultErrorMessage(raw) : PQerrorMessage(conn_)),
      state ? state : "");
}

PgPool::PgPool(std::string url, int size) : url_(std::move(url)), free_(size) {
  idle_.push_back(std::make_unique<PgConnection>(url_));
}

PgPool::Lease::Lease(PgPool& p) : pool(p) {
  {
    std::unique_lock lock(pool.mutex_);
    pool.cv_.wait(lock, [&] { return pool.free_ > 0; });
    --pool.free_;
    if (!pool.idle_.empty()) {
      connection = std::move(pool.idle_.back());
      pool.idle_.pop_back();
    }
  }
  if (connection && !connection->broken()) return;
  try {
    connection = std::make_unique<PgConnection>(pool.url_);
  } catch (...) {
    connection.reset();
    const std::lock_guard lock(pool.mutex_);
    ++pool.free_;
    pool.cv_.notify_one();
    throw;
  }
}

PgPool::Lease::~Lease() {
  const std::lock_guard lock(pool.mutex_);
  // A broken connection is dropped; the next lease connects afresh.
  if (connection && !connection->broken()) pool.idle_.push_back(std::move(connection));
  ++pool.free_;
  pool.cv_.notify_one();
}

void PgPool::rollback(PgConnection& c) {
  try {
    c.exec("ROLLBACK");
  } catch (const std::exception&) {
    // The connection is dropped when it broke; otherwise ROLLBACK cannot fail.
  }
}

bool PgPool::retryable(const PgError& e) {
  return e.sqlstate() == "40001" || e.sqlstate() == "40P01";
}

}  // namespace nbflip::server
