// What every job store shares: status names, the texts of status events, and openJobStore,
// which picks the implementation --store names.
#include <nlohmann/json.hpp>

#include "server/JobStore.h"
#include "server/PgJobStore.h"
#include "server/SqliteJobStore.h"

namespace nbflip::server {

const char* toString(JobStatus s) {
  switch (s) {
    case JobStatus::Queued:
      return "queued";
    case JobStatus::Running:
      return "running";
    case JobStatus::Succeeded:
      return "succeeded";
    case JobStatus::Failed:
      return "failed";
    case JobStatus::Cancelled:
      return "cancelled";
  }
  return "unknown";
}

std::optional<JobStatus> parseJobStatus(std::string_view s) {
  for (JobStatus v : {JobStatus::Queued, JobStatus::Running, JobStatus::Succeeded,
                      JobStatus::Failed, JobStatus::Cancelled}) {
    if (s == toString(v)) return v;
  }
  return std::nullopt;
}

std::string statusEventJson(JobStatus status, const std::string& error) {
  nlohmann::json data = {{"status", toString(status)}};
  if (!error.empty()) data["error"] = error;
  return data.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string interruptedTooOftenError(std::int64_t interruptions) {
  return "the daemon stopped unexpectedly " + std::to_string(interruptions) +
         " times while this job ran; it is not retried again";
}

std::string crashedTooOftenError(const std::string& reason, bool again,
                                 std::int64_t interruptions) {
  return reason +
         (again ? " (twice in a row; not retried again)"
                : " (interrupted " + std::to_string(interruptions) + " times; not retried again)");
}

namespace {

bool isPostgresUrl(const std::string& url) {
  return url.rfind("postgresql://", 0) == 0 || url.rfind("postgres://", 0) == 0;
}

}  // namespace

bool isStoreUrl(const std::string& url) {
  return url == "sqlite" || isPostgresUrl(url);
}

std::unique_ptr<JobStore> openJobStore(const StoreOptions& options) {
  if (isPostgresUrl(options.url)) {
    const PostgresWait wait =
        waitForPostgres(options.url, options.waitSeconds, options.stopRequested);
    try {
      return std::make_unique<PgJobStore>(options);
    } catch (const StoreUnavailable& e) {
      if (!wait.gaveUp) throw;
      std::ostringstream waited;  // 1.5, 30, 600: as the option was given
      waited << options.waitSeconds;
      throw StoreUnavailable(std::string(e.what()) + " (after waiting " + waited.str() +
                             " s for it; --store-wait-seconds sets how long)");
    }
  }
  if (options.url != "sqlite")
    throw std::runtime_error("--store: '" + options.url.substr(0, 40) +
                             "' is neither 'sqlite' nor a postgresql:// URL");
  return std::make_unique<SqliteJobStore>(options.dataDir / "nbflipd.sqlite", options.node);
}

}  // namespace nbflip::server
