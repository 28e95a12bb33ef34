#pragma once
// The REST API of docs/ARCHITECTURE.md section 5 on the transport of HttpServer.h: the route
// table, the screen (token, chunked bodies) that runs on the head before the body is read, and
// dispatch, the one place where exceptions become RFC 9457 problem responses. The handlers
// live in the files ApiHandlers.h lists.
#include <atomic>
#include <filesystem>
#include <string>
#include <vector>

#include "server/DaemonConfig.h"
#include "server/HttpServer.h"
#include "server/JobStore.h"
#include "server/Metrics.h"
#include "server/WorkerPool.h"

namespace nbflip::server {

/// What the handlers work on; owned by Daemon.
struct ApiContext {
  const DaemonConfig& config;
  JobStore& store;
  WorkerPool& workers;
  Metrics& metrics;
  std::filesystem::path jobsDir;
  const std::atomic<bool>& stopping;  ///< set at shutdown: no new jobs, event streams end
};

/// A route as documented in api/openapi.yaml: method ("get") and path template ("/v1/jobs/{id}").
struct RouteSpec {
  std::string method;
  std::string path;
};

/// Every route the server registers (the OpenAPI test checks this list against the document).
std::vector<RouteSpec> apiRoutes();

/// The API as the transport's service: screen, routing + dispatch, metrics and the request log.
HttpService apiService(const ApiContext& context);

}  // namespace nbflip::server
