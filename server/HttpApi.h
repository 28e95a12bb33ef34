#pragma once
// The REST API of docs/ARCHITECTURE.md section 5 on cpp-httplib: the route table, and dispatch, the one place
// where exceptions become RFC 9457 problem responses. The handlers live in the files
// ApiHandlers.h lists, and see the project's HttpRequest/HttpResponse, not the library.
#include <atomic>
#include <filesystem>
#include <string>
#include <vector>

#include "server/DaemonConfig.h"
#include "server/JobStore.h"
#include "server/Metrics.h"
#include "server/WorkerPool.h"

namespace httplib {
class Server;
}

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

/// Registers the routes, the error handler and the request logger on `server`.
void installApi(httplib::Server& server, const ApiContext& context);

}  // namespace nbflip::server
