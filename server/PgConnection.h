#pragma once
// libpq, wrapped for the PostgreSQL job store: a result that frees itself, a connection that
// runs parameterised statements and says when it broke, and a small pool that reconnects
// lazily, so a node survives the database going away and coming back.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "server/JobStore.h"

struct pg_conn;
struct pg_result;

namespace nbflip::server {

/// A failed statement; `sqlstate` is PostgreSQL's five-character error code ("23505").
class PgError : public std::runtime_error {
 public:
  PgError(const std::string& what, std::string sqlstate)
      : std::runtime_error(what), sqlstate_(std::move(sqlstate)) {}
  const std::string& sqlstate() const { return sqlstate_; }

 private:
  std::string sqlstate_;
};

class PgResult {
 public:
  explicit PgResult(pg_result* r) : r_(r) {}
  ~PgResult();
  PgResult(PgResult&& o) noexcept : r_(o.r_) { o.r_ = nullptr; }
  PgResult(const PgResult&) = delete;
  PgResult& operator=(const PgResult&) = delete;
  PgResult& operator=(PgResult&&) = delete;

  int rows() const;
  bool null(int row, int col) const;
  std::string text(int row, int col) const;  ///< "" for NULL
  std::int64_t integer(int row, int col) const;
  double real(int row, int col) const;
  std::optional<double> optionalReal(int row, int col) const;
  bool boolean(int row, int col) const;
  /// Rows changed by an INSERT, UPDATE or DELETE.
  std::int64_t affected() const;

 private:
  pg_result* r_;
};

/// Statement parameters, sent as text (NULL where absent).
class PgParams {
 public:
  PgParams& add(const std::string& v);
  PgParams& add(const char* v) { return add(std::string(v)); }
  PgParams& add(std::int64_t v);
  PgParams& add(int v) { return add(static_cast<std::int64_t>(v)); }
  PgParams& add(double v);
  PgParams& add(const std::optional<double>& v);
  PgParams& add(bool v);
  /// NULL when empty.
  PgParams& addOptionalText(const std::string& v);

  const std::vector<std::optional<std::string>>& values() const { return values_; }

 private:
  std::vector<std::optional<std::string>> values_;
};

/// How a wait for the database ended.
struct PostgresWait {
  double seconds = 0.0;  ///< how long it took
  bool gaveUp = false;   ///< the patience ran out before the server answered
};
/// Waits until the PostgreSQL server `url` names accepts connections (libpq's PQping), for at
/// most `patience` seconds (at most a day), polling `stopRequested` between attempts: a daemon
/// started beside its database (a container, a boot, a database restart) finds it still
/// starting. Returns at once when the server answers or when the URL itself is unusable (the
/// connection that follows reports why). Throws std::runtime_error when stopRequested() turns
/// true. Logs the wait once, and how it ended.
PostgresWait waitForPostgres(const std::string& url, double patience,
                             const std::function<bool()>& stopRequested);

class PgConnection {
 public:
  /// Connects; throws StoreUnavailable with libpq's reason.
  explicit PgConnection(const std::string& url);
  ~PgConnection();
  PgConnection(const PgConnection&) = delete;
  PgConnection& operator=(const PgConnection&) = delete;

  bool broken() const;
  /// Runs one statement (several when there are no parameters). Throws PgError when it fails,
  /// StoreUnavailable when the connection broke.
  PgResult exec(const std::string& sql, const PgParams& params = PgParams());
  pg_conn* raw() { return conn_; }

 private:
  pg_conn* conn_ = nullptr;
};

class PgPool {
 public:
  /// Opens the first connection at once (a wrong URL fails the daemon's start, not its first
  /// request); the others as they are needed.
  PgPool(std::string url, int size);

  /// f(connection) on a pooled connection, reconnecting first if it broke. Throws
  /// StoreUnavailable when the database cannot be reached.
  template <typename F>
  auto with(F&& f) {
    Lease lease(*this);
    return f(*lease.connection);
  }
  /// f(connection) for statements that only read: retried once on a fresh connection when the
  /// first one turns out broken (the database restarted since it was last used).
  template <typename F>
  auto read(F&& f) {
    try {
      return with(f);
    } catch (const StoreUnavailable&) {
      return with(f);
    }
  }
  /// f(connection) inside BEGIN ... COMMIT, rolled back when f throws. Retried when BEGIN finds
  /// the connection broken (nothing was done yet) and on a deadlock or serialization failure
  /// (f must not have effects outside the database).
  template <typename F>
  auto transaction(F&& f) {
    for (int attempt = 1;; ++attempt) {
      bool begun = false;
      try {
        return with([&](PgConnection& c) {
          c.exec("BEGIN");
          begun = true;
          try {
            if constexpr (std::is_void_v<decltype(f(c))>) {
              f(c);
              c.exec("COMMIT");
            } else {
              auto result = f(c);
              c.exec("COMMIT");
              return result;
            }
          } catch (...) {
            if (!c.broken()) rollback(c);
            throw;
          }
        });
      } catch (const StoreUnavailable&) {
        if (begun || attempt >= 2) throw;
      } catch (const PgError& e) {
        if (attempt >= 5 || !retryable(e)) throw;
      }
    }
  }
  const std::string& url() const { return url_; }

 private:
  /// One connection taken from the pool for a scope.
  struct Lease {
    explicit Lease(PgPool& pool);
    ~Lease();
    PgPool& pool;
    std::unique_ptr<PgConnection> connection;
  };
  static void rollback(PgConnection& c);
  static bool retryable(const PgError& e);

  std::string url_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::unique_ptr<PgConnection>> idle_;  ///< under mutex_
  int free_ = 0;                                     ///< connections not lent out, under mutex_
};

}  // namespace nbflip::server
