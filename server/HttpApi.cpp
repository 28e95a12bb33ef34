#include "server/HttpApi.h"

#include <algorithm>
#include <regex>

#include "server/ApiError.h"
#include "server/ApiHandlers.h"
#include "server/Dashboard.h"
#include "server/HttpMessage.h"
#include "server/JobJson.h"
#include "server/Log.h"
#include "server/MultipartForm.h"
#include "solver/errors/Errors.h"

namespace nbflip::server {

namespace {

// ---------------------------------------------------------------------------------------------
// Operations

/// Up, and whether the job store answers: a node whose database is away says so (503), so a
/// load balancer or readiness probe sends its clients to a node that can serve them.
void handleHealth(const ApiContext& ctx, const HttpRequest&, HttpResponse& res) {
  const StoreHealth health = ctx.store.health();
  nlohmann::json store = {{"kind", ctx.store.kind()}, {"reachable", health.reachable}};
  if (!health.reachable) store["detail"] = health.detail;
  res.sendJson(health.reachable ? 200 : 503,
               {{"status", health.reachable ? "ok" : "store-unreachable"}, {"store", store}});
}

void handleMetrics(const ApiContext& ctx, const HttpRequest&, HttpResponse& res) {
  res.status = 200;
  res.contentType = "text/plain; version=0.0.4";
  res.body = ctx.metrics.render(ctx.store.countByStatus(), ctx.store.runningByNode(),
                                ctx.store.leaseCounters());
}

// ---------------------------------------------------------------------------------------------
// The route table: registration, the OpenAPI check and the metrics labels all read it.

using Handler = void (*)(const ApiContext&, const HttpRequest&, HttpResponse&);

struct Route {
  const char* method;
  const char* path;  ///< OpenAPI template
  const char* pattern;
  Handler handler;
};

const Route kRoutes[] = {
    {"get", "/healthz", R"(/healthz)", handleHealth},
    {"get", "/metrics", R"(/metrics)", handleMetrics},
    {"post", "/v1/jobs", R"(/v1/jobs/?)", handleCreateJob},
    {"get", "/v1/jobs", R"(/v1/jobs/?)", handleListJobs},
    {"get", "/v1/jobs/{id}", R"(/v1/jobs/([^/]+))", handleGetJob},
    {"delete", "/v1/jobs/{id}", R"(/v1/jobs/([^/]+))", handleDeleteJob},
    {"post", "/v1/jobs/{id}/cancel", R"(/v1/jobs/([^/]+)/cancel)", handleCancelJob},
    {"get", "/v1/jobs/{id}/events", R"(/v1/jobs/([^/]+)/events)", handleEvents},
    {"get", "/v1/jobs/{id}/stats", R"(/v1/jobs/([^/]+)/stats)", handleStats},
    {"get", "/v1/jobs/{id}/frames", R"(/v1/jobs/([^/]+)/frames)", handleFrames},
    {"get", "/v1/jobs/{id}/frames/{n}/{file}", R"(/v1/jobs/([^/]+)/frames/([^/]+)/([^/]+))",
     handleDownload},
    {"get", "/v1/jobs/{id}/scene", R"(/v1/jobs/([^/]+)/scene)", handleScene},
    // (.+): a scene may name its upload "parts/tank.obj"; the name is a key, never a path.
    {"get", "/v1/jobs/{id}/inputs/{name}", R"(/v1/jobs/([^/]+)/inputs/(.+))", handleJobInput},
    {"get", "/", R"(/)", handleDashboardIndex},
    {"get", "/ui/{path}", R"(/ui/(.+))", handleDashboardFile},
};

// ---------------------------------------------------------------------------------------------
// Routing and dispatch: the one place exceptions become problem responses.

/// The route patterns, compiled once.
const std::vector<std::regex>& routePatterns() {
  static const std::vector<std::regex> patterns = [] {
    std::vector<std::regex> all;
    for (const Route& route : kRoutes)
      all.emplace_back(route.pattern);
    return all;
  }();
  return patterns;
}

std::string upper(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return s;
}

/// A multipart/form-data body becomes the request's parts before the handler sees it.
void readParts(HttpRequest& req) {
  if (req.mediaType() != "multipart/form-data") return;
  const std::string boundary = multipartBoundary(req.header("Content-Type"));
  if (boundary.empty())
    throw ApiError(400, "malformed-multipart",
                   "the multipart/form-data Content-Type has no valid boundary parameter");
  req.setParts(parseMultipart(req.body(), boundary));
}

HttpResponse dispatch(const ApiContext& ctx, const Route& route, HttpRequest& req) {
  HttpResponse res;
  try {
    readParts(req);
    route.handler(ctx, req, res);
  } catch (const ApiError& e) {
    res = HttpResponse();
    res.sendProblem(e);
  } catch (const BadInput& e) {
    // Input the client can fix that a handler did not name a field for.
    res = HttpResponse();
    res.sendProblem(ApiError(422, "invalid-input", e.what()));
  } catch (const StoreFullError& e) {
    // Nothing was stored; the same request works once the operator frees space.
    logLine("error", "request refused: the job store's disk is full",
            {{"method", req.method()}, {"path", req.path()}});
    res = HttpResponse();
    res.sendProblem(
        ApiError(507, "insufficient-storage",
                 "the server's disk is full, so nothing was stored; retry once space is freed")
            .withHeader("Retry-After", "60"));
  } catch (const std::exception& e) {
    logLine("error", "request failed",
            {{"method", req.method()}, {"path", req.path()}, {"error", e.what()}});
    res = HttpResponse();
    res.sendProblem(ApiError(500, "internal-error", e.what()));
  }
  ctx.metrics.countRequest(route.path, req.method(), res.status);
  return res;
}

/// The route for the request's method and path, or the 404 / 405 (with Allow) problem. HEAD is
/// GET without the body (the transport leaves it out).
HttpResponse route(const ApiContext& ctx, HttpRequest& req) {
  const std::string method = req.method() == "HEAD" ? "GET" : req.method();
  std::string allowed;
  const auto& patterns = routePatterns();
  for (std::size_t i = 0; i < std::size(kRoutes); ++i) {
    std::smatch match;
    if (!std::regex_match(req.path(), match, patterns[i])) continue;
    if (upper(kRoutes[i].method) != method) {
      allowed += (allowed.empty() ? "" : ", ") + upper(kRoutes[i].method);
      continue;
    }
    std::vector<std::string> params;
    for (std::size_t n = 1; n < match.size(); ++n)
      params.push_back(match.str(n));
    req.setPathParams(std::move(params));
    return dispatch(ctx, kRoutes[i], req);
  }
  HttpResponse res;
  if (!allowed.empty()) {
    res.sendProblem(ApiError(405, "method-not-allowed",
                             req.method().substr(0, 32) + " is not allowed here; use " + allowed)
                        .withHeader("Allow", allowed));
  } else {
    res.sendProblem(
        ApiError(404, "not-found",
                 "no route for " + req.method().substr(0, 32) + " " + req.path().substr(0, 200)));
  }
  ctx.metrics.countRequest("unmatched", req.method(), res.status);
  return res;
}

bool tokenMatches(const std::string& header, const std::string& token) {
  const std::string expected = "Bearer " + token;
  // Constant time in the token's length, so timing does not leak how much of it matched.
  unsigned char diff = header.size() == expected.size() ? 0 : 1;
  for (std::size_t i = 0; i < expected.size(); ++i)
    diff |= static_cast<unsigned char>(expected[i] ^ (i < header.size() ? header[i] : 0));
  return diff == 0;
}

/// Runs on the head, before any body byte is read, so refusals here cost the server nothing.
std::optional<HttpResponse> screen(const ApiContext& ctx, const HttpRequest& request) {
  std::optional<ApiError> refusal;
  std::string te = request.header("Transfer-Encoding");
  std::transform(te.begin(), te.end(), te.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (te.find("chunked") != std::string::npos) {
    // A length up front lets the body limit refuse a body before it is read.
    refusal = ApiError(411, "length-required",
                       "send the body with a Content-Length (chunked uploads are not accepted)");
  } else if (!ctx.config.token.empty() && request.path() != "/healthz" &&
             !isDashboardPath(request.path()) &&
             !tokenMatches(request.header("Authorization"), ctx.config.token)) {
    refusal = ApiError(401, "unauthorized", "this server needs 'Authorization: Bearer <token>'");
    refusal->withHeader("WWW-Authenticate", "Bearer");
  }
  if (!refusal) return std::nullopt;
  refusal->withHeader("Connection", "close");
  HttpResponse res;
  res.sendProblem(*refusal);
  ctx.metrics.countRequest("screened", request.method(), res.status);
  return res;
}

}  // namespace

std::vector<RouteSpec> apiRoutes() {
  std::vector<RouteSpec> routes;
  for (const Route& r : kRoutes)
    routes.push_back({r.method, r.path});
  return routes;
}

HttpService apiService(const ApiContext& context) {
  const ApiContext* ctx = &context;
  HttpService service;
  service.screen = [ctx](const HttpRequest& head) { return screen(*ctx, head); };
  service.handle = [ctx](HttpRequest& req) { return route(*ctx, req); };
  service.refused = [ctx](const std::string& method, int status) {
    ctx->metrics.countRequest("refused", method.substr(0, 32), status);
  };
  service.answered = [](const std::string& method, const std::string& path,
                        const std::string& remote, int status) {
    logLine("info", "http",
            {{"method", method.substr(0, 32)},
             {"path", path.substr(0, 200)},
             {"status", status},
             {"remote", remote}});
  };
  return service;
}

}  // namespace nbflip::server
