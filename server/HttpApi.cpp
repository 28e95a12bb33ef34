#include "server/HttpApi.h"

#include <algorithm>
#include <regex>

#include "server/ApiError.h"
#include "server/ApiHandlers.h"
#include "server/Dashboard.h"
#include "server/HttpMessage.h"
#include "server/JobJson.h"
#include "server/Log.h"
#include "solver/errors/Errors.h"

// The only API file that sees the library (see HttpMessage.h).
#include <httplib.h>

namespace nbflip::server {

namespace {

// ---------------------------------------------------------------------------------------------
// Operations

void handleHealth(const ApiContext&, const HttpRequest&, HttpResponse& res) {
  res.sendJson(200, {{"status", "ok"}});
}

void handleMetrics(const ApiContext& ctx, const HttpRequest&, HttpResponse& res) {
  res.status = 200;
  res.contentType = "text/plain; version=0.0.4";
  res.body = ctx.metrics.render(ctx.store.countByStatus());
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
    {"get", "/", R"(/)", handleDashboardIndex},
    {"get", "/ui/{path}", R"(/ui/(.+))", handleDashboardFile},
};

// ---------------------------------------------------------------------------------------------
// Our response -> the library's

class DataSinkAdapter : public BodySink {
 public:
  explicit DataSinkAdapter(httplib::DataSink& sink) : sink_(sink) {}
  bool write(const char* data, std::size_t size) override { return sink_.write(data, size); }
  void done() override { sink_.done(); }

 private:
  httplib::DataSink& sink_;
};

void toLibrary(HttpResponse&& from, httplib::Response& to) {
  to.status = from.status;
  for (const auto& [name, value] : from.headers)
    to.set_header(name, value);
  if (!from.stream) {
    if (!from.body.empty() || !from.contentType.empty())
      to.set_content(from.body, from.contentType);
    return;
  }
  auto next = std::move(from.stream->next);
  auto finished = std::move(from.stream->finished);
  httplib::ContentProviderResourceReleaser release = nullptr;
  if (finished) release = [finished](bool /*success*/) { finished(); };
  if (from.stream->length) {
    to.set_content_provider(
        *from.stream->length, from.contentType,
        [next](std::size_t offset, std::size_t want, httplib::DataSink& sink) {
          DataSinkAdapter adapter(sink);
          return next(offset, want, adapter);
        },
        release);
  } else {
    to.set_chunked_content_provider(
        from.contentType,
        [next](std::size_t offset, httplib::DataSink& sink) {
          DataSinkAdapter adapter(sink);
          return next(offset, 0, adapter);
        },
        release);
  }
}

// ---------------------------------------------------------------------------------------------
// Dispatch: the one place exceptions become problem responses.

void sendLibraryProblem(httplib::Response& res, const ApiError& e) {
  HttpResponse problem;
  problem.sendProblem(e);
  toLibrary(std::move(problem), res);
}

void dispatch(const ApiContext& ctx, const Route& route, const httplib::Request& libReq,
              httplib::Response& libRes) {
  const HttpRequest req(libReq);
  HttpResponse res;
  try {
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
  toLibrary(std::move(res), libRes);
}

bool tokenMatches(const std::string& header, const std::string& token) {
  const std::string expected = "Bearer " + token;
  // Constant time in the token's length, so timing does not leak how much of it matched.
  unsigned char diff = header.size() == expected.size() ? 0 : 1;
  for (std::size_t i = 0; i < expected.size(); ++i)
    diff |= static_cast<unsigned char>(expected[i] ^ (i < header.size() ? header[i] : 0));
  return diff == 0;
}

/// Runs before cpp-httplib reads the body, so refusals here cost the server nothing.
httplib::Server::HandlerResponse screen(const ApiContext& ctx, const httplib::Request& req,
                                        httplib::Response& res) {
  // cpp-httplib 0.11.4 slices every routed response body by the request's parsed Range header
  // (without clamping, and rewriting the Content-Type for several ranges); ranges are answered
  // by handleDownload alone. 0.11.4 has no hook that passes the request as mutable and no option
  // to turn its range handling off, so the parsed ranges are cleared here, once, before any
  // handler runs: the Request is the library's own non-const local, so this is well defined.
  auto& mutableReq = const_cast<httplib::Request&>(req);
  mutableReq.ranges.clear();
  // A request with neither Content-Length nor Transfer-Encoding has no body (RFC 9112 6.3), but
  // 0.11.4 reads a POST or DELETE body until the client closes, which a keep-alive client never
  // does: `curl -X POST .../cancel` waited for the read timeout and got 400. Saying so here, in
  // the same place, makes the library read the empty body.
  if (!req.has_header("Content-Length") && !req.has_header("Transfer-Encoding"))
    mutableReq.set_header("Content-Length", "0");
  const HttpRequest request(req);
  std::optional<ApiError> refusal;
  std::string te = request.header("Transfer-Encoding");
  std::transform(te.begin(), te.end(), te.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (te.find("chunked") != std::string::npos) {
    // 0.11.4 does not apply the payload limit to chunked bodies; a length is required instead.
    refusal = ApiError(411, "length-required",
                       "send the body with a Content-Length (chunked uploads are not accepted)");
  } else if (!ctx.config.token.empty() && request.path() != "/healthz" &&
             !isDashboardPath(request.path()) &&
             !tokenMatches(request.header("Authorization"), ctx.config.token)) {
    refusal = ApiError(401, "unauthorized", "this server needs 'Authorization: Bearer <token>'");
    refusal->withHeader("WWW-Authenticate", "Bearer");
  }
  if (!refusal) return httplib::Server::HandlerResponse::Unhandled;
  refusal->withHeader("Connection", "close");
  sendLibraryProblem(res, *refusal);
  ctx.metrics.countRequest("screened", req.method, res.status);
  return httplib::Server::HandlerResponse::Handled;
}

/// Errors raised by the library itself (no route, body too large, bad request line, malformed
/// Range) get a problem body like every other error.
void describeLibraryError(const ApiContext& ctx, const httplib::Request& req,
                          httplib::Response& res) {
  std::string detail = statusTitle(res.status);
  std::vector<std::pair<std::string, std::string>> headers;
  if (res.status == 404) {
    std::string allowed;
    for (const Route& route : kRoutes) {
      if (std::regex_match(req.path, std::regex(route.pattern)))
        allowed += (allowed.empty() ? "" : ", ") + std::string(route.method);
    }
    if (!allowed.empty()) {
      std::transform(allowed.begin(), allowed.end(), allowed.begin(),
                     [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
      res.status = 405;
      res.set_header("Allow", allowed);
      detail = req.method + " is not allowed here; use " + allowed;
    } else {
      detail = "no route for " + req.method + " " + req.path.substr(0, 200);
    }
  } else if (res.status == 413) {
    detail = "the body is larger than this server's limit of " +
             std::to_string(ctx.config.maxBodyBytes) + " bytes";
  } else if (res.status == 416) {
    detail = "the Range header is malformed";
  }
  res.set_content(dumpJson(problemBody(res.status, defaultSlug(res.status), detail)),
                  kProblemMediaType);
  // The error handler answers Unhandled (below), and then the library adds no length itself.
  res.set_header("Content-Length", std::to_string(res.body.size()));
  ctx.metrics.countRequest("unmatched", req.method, res.status);
}

}  // namespace

std::vector<RouteSpec> apiRoutes() {
  std::vector<RouteSpec> routes;
  for (const Route& r : kRoutes)
    routes.push_back({r.method, r.path});
  return routes;
}

void installApi(httplib::Server& server, const ApiContext& context) {
  const ApiContext* ctx = &context;
  for (const Route& route : kRoutes) {
    const Route* r = &route;
    auto handler = [ctx, r](const httplib::Request& req, httplib::Response& res) {
      dispatch(*ctx, *r, req, res);
    };
    const std::string m = route.method;
    if (m == "get") server.Get(route.pattern, handler);
    if (m == "post") server.Post(route.pattern, handler);
    if (m == "delete") server.Delete(route.pattern, handler);
  }

  server.set_pre_routing_handler([ctx](const httplib::Request& req, httplib::Response& res) {
    return screen(*ctx, req, res);
  });
  // Called for every status >= 400. Answering Unhandled keeps the library from applying the
  // request's ranges to the body of its own errors (a malformed Range can leave some parsed, and
  // the screen has not run for those); dispatch's own problems pass through unchanged.
  server.set_error_handler(httplib::Server::HandlerWithResponse(
      [ctx](const httplib::Request& req, httplib::Response& res) {
        if (res.get_header_value("Content-Type") != kProblemMediaType)
          describeLibraryError(*ctx, req, res);
        return httplib::Server::HandlerResponse::Unhandled;
      }));
  server.set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
        res.status = 500;
        res.set_content(dumpJson(problemBody(500, "internal-error", "unexpected failure")),
                        kProblemMediaType);
      });
  server.set_logger([](const httplib::Request& req, const httplib::Response& res) {
    logLine("info", "http",
            {{"method", req.method},
             {"path", req.path.substr(0, 200)},
             {"status", res.status},
             {"remote", req.remote_addr}});
  });
}

}  // namespace nbflip::server
