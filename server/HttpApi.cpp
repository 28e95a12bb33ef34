#include "server/HttpApi.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <openssl/rand.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <fstream>
#include <map>
#include <regex>

#include "server/ApiError.h"
#include "server/ByteRange.h"
#include "server/JobJson.h"
#include "server/Log.h"
#include "server/MeshUpload.h"
#include "solver/io/AtomicFile.h"
#include "solver/io/RunLayout.h"
#include "solver/obstacles/Shape.h"
#include "solver/scene/SceneJson.h"
#include "solver/sim/FrameStats.h"

// After the solver headers: httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen.
#include <httplib.h>

namespace nbflip::server {

namespace {

using Request = httplib::Request;
using Response = httplib::Response;
using json = nlohmann::json;

constexpr const char* kProblemType = "application/problem+json";
constexpr const char* kJsonType = "application/json";

// ---------------------------------------------------------------------------------------------
// Helpers shared by the handlers.

void sendJson(Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(dumpJson(body), kJsonType);
}

void sendProblem(Response& res, const ApiError& e) {
  res.status = e.status;
  for (const auto& [name, value] : e.headers)
    res.set_header(name, value);
  res.set_content(dumpJson(problemBody(e.status, e.slug, e.detail, e.errors)), kProblemType);
}

std::string hex(const unsigned char* data, std::size_t n) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  out.reserve(2 * n);
  for (std::size_t i = 0; i < n; ++i) {
    out += digits[data[i] >> 4];
    out += digits[data[i] & 15];
  }
  return out;
}

std::string sha256(std::string_view data) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(data.data(), data.size(), digest, &n, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("SHA-256 failed");
  return hex(digest, n);
}

std::string requireJobId(const Request& req) {
  const std::string id = req.matches.size() > 1 ? req.matches.str(1) : "";
  if (!isValidJobId(id))
    throw ApiError(404, "job-not-found", "'" + id.substr(0, 64) + "' is not a job id");
  return id;
}

JobRecord requireJob(const ApiContext& ctx, const std::string& id) {
  auto job = ctx.store.get(id);
  if (!job) throw ApiError(404, "job-not-found", "no job with id " + id);
  return *job;
}

std::string mediaType(const Request& req) {
  std::string type = req.get_header_value("Content-Type");
  type = type.substr(0, type.find(';'));
  type.erase(
      std::remove_if(type.begin(), type.end(), [](unsigned char c) { return std::isspace(c); }),
      type.end());
  std::transform(type.begin(), type.end(), type.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return type;
}

template <typename T>
std::optional<T> parseInteger(const std::string& s) {
  T v{};
  if (s.empty() || s.size() > 18) return std::nullopt;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

// ---------------------------------------------------------------------------------------------
// POST /v1/jobs

struct Submission {
  std::string sceneText;
  /// Mesh parts by name: {file name for the extension, content}.
  std::map<std::string, std::pair<std::string, std::string>> parts;
};

Submission readSubmission(const Request& req) {
  Submission s;
  const std::string type = mediaType(req);
  if (type == "multipart/form-data") {
    if (!req.has_file("scene"))
      throw ApiError(400, "missing-scene-part",
                     "a multipart submission needs a part named 'scene' holding the scene JSON");
    for (const auto& [name, part] : req.files) {
      if (name == "scene") {
        if (req.files.count("scene") > 1)
          throw ApiError(400, "duplicate-part", "the part 'scene' was sent more than once");
        s.sceneText = part.content;
        continue;
      }
      if (s.parts.count(name))
        throw ApiError(400, "duplicate-part", "the part '" + name + "' was sent more than once");
      s.parts[name] = {part.filename.empty() ? name : part.filename, part.content};
    }
  } else if (type == "application/json" || (type.size() > 5 && type.ends_with("+json"))) {
    s.sceneText = req.body;
  } else {
    throw ApiError(415, "unsupported-media-type",
                   "send the scene as application/json, or as multipart/form-data with a "
                   "'scene' part and one part per uploaded mesh; got '" +
                       (type.empty() ? std::string("no Content-Type") : type) + "'");
  }
  if (s.sceneText.empty()) throw ApiError(400, "empty-body", "the scene document is empty");
  return s;
}

json parseDocument(const std::string& text) {
  // A scene is a few levels deep; a body of a million '[' would otherwise be accepted here and
  // overflow the stack in the recursive dump() below.
  constexpr int kMaxDepth = 32;
  const json::parser_callback_t depthGuard = [](int depth, json::parse_event_t, json&) {
    if (depth > kMaxDepth)
      throw ApiError(400, "malformed-json",
                     "the scene nests deeper than " + std::to_string(kMaxDepth) + " levels");
    return true;
  };
  try {
    return json::parse(text, depthGuard);
  } catch (const json::parse_error& e) {
    throw ApiError(
        400, "malformed-json",
        "the scene is not valid JSON (near byte " + std::to_string(e.byte) + "): " + e.what());
  }
}

/// Every mesh reference of the scene with its JSON pointer in the submitted document.
std::vector<std::pair<std::string, std::string>> meshReferences(const Scene& scene) {
  std::vector<std::pair<std::string, std::string>> refs;
  auto add = [&](const ShapeSettings& shape, const std::string& pointer) {
    if (shape.kind == ShapeKind::Mesh) refs.emplace_back(pointer + "/mesh", shape.mesh);
  };
  for (std::size_t i = 0; i < scene.fluids.size(); ++i)
    add(scene.fluids[i].shape, "/fluids/" + std::to_string(i));
  for (std::size_t i = 0; i < scene.emitters.size(); ++i)
    add(scene.emitters[i].shape, "/emitters/" + std::to_string(i));
  for (std::size_t i = 0; i < scene.obstacles.size(); ++i)
    add(scene.obstacles[i].shape, "/obstacles/" + std::to_string(i));
  return refs;
}

void handleCreateJob(const ApiContext& ctx, const Request& req, Response& res) {
  if (ctx.stopping)
    throw ApiError(503, "shutting-down", "the daemon is shutting down; retry on its restart")
        .withHeader("Retry-After", "5");
  const std::string key = req.get_header_value("Idempotency-Key");
  if (key.size() > 255 ||
      !std::all_of(key.begin(), key.end(), [](unsigned char c) { return c >= 0x21 && c <= 0x7e; }))
    throw ApiError(400, "invalid-idempotency-key",
                   "Idempotency-Key must be 1..255 visible ASCII characters");

  Submission sub = readSubmission(req);
  const json doc = parseDocument(sub.sceneText);
  SceneLimits limits;
  limits.maxResolution = ctx.config.maxResolution;
  limits.maxCells = ctx.config.maxCells;
  limits.maxFrames = ctx.config.maxFrames;
  SceneParseResult parsed = parseScene(doc, limits);

  std::vector<FieldError> errors;
  for (const SceneError& e : parsed.errors)
    errors.push_back({e.pointer, e.reason});
  std::map<std::string, std::string> storedNames;  // scene name -> file under meshes/
  if (parsed.ok()) {
    const Scene& scene = *parsed.scene;
    // The server's own limits, whatever the scene parser enforces.
    const double cells = static_cast<double>(scene.domain.geometry().cellCount());
    if (cells > ctx.config.maxCells)
      errors.push_back({"/domain/resolution", "the grid has " + std::to_string(cells) +
                                                  " cells, more than this server's limit of " +
                                                  std::to_string(ctx.config.maxCells)});
    if (scene.time.frameCount() > ctx.config.maxFrames)
      errors.push_back({"/time/duration", "the scene has " +
                                              std::to_string(scene.time.frameCount()) +
                                              " frames, more than this server's limit of " +
                                              std::to_string(ctx.config.maxFrames)});
    std::map<std::string, bool> used;
    for (const auto& [pointer, name] : meshReferences(scene)) {
      if (name.rfind("builtin:", 0) == 0) {
        try {
          builtinMeshPath(name);
        } catch (const std::exception& e) {
          errors.push_back({pointer, e.what()});
        }
        continue;
      }
      const auto part = sub.parts.find(name);
      if (part == sub.parts.end()) {
        errors.push_back({pointer, "no uploaded part named '" + name +
                                       "': send the mesh as a multipart part of that name"});
        continue;
      }
      used[name] = true;
      if (storedNames.count(name)) continue;
      const MeshUploadCheck check = checkMeshUpload(part->second.first, part->second.second);
      if (!check.error.empty()) {
        errors.push_back({pointer, "part '" + name + "': " + check.error});
      } else if (check.triangles && *check.triangles > ctx.config.maxMeshTriangles) {
        errors.push_back({pointer, "part '" + name + "' has " + std::to_string(*check.triangles) +
                                       " triangles, more than this server's limit of " +
                                       std::to_string(ctx.config.maxMeshTriangles)});
      } else {
        storedNames[name] = "mesh" + std::to_string(storedNames.size()) + "." + check.extension;
      }
    }
    for (const auto& [name, part] : sub.parts) {
      if (!used.count(name))
        errors.push_back({"", "part '" + name + "' is not referenced by any mesh of the scene"});
    }
  }
  if (!errors.empty()) {
    throw ApiError(422, "invalid-scene",
                   std::to_string(errors.size()) + " problem(s) in the submitted scene")
        .withErrors(std::move(errors));
  }
  const Scene& scene = *parsed.scene;

  // The body hash covers the document and the mesh bytes but not the multipart framing, whose
  // boundary differs between two otherwise identical requests.
  std::string canonical = doc.dump();
  for (const auto& [name, part] : sub.parts)
    canonical += '\0' + name + '\0' + sha256(part.second);
  NewJob job;
  job.id = newJobId();
  job.name = scene.name;
  job.sceneJson = dumpJson(toJson(scene));
  job.frames = scene.time.frameCount();
  job.duration = scene.time.duration;
  job.idempotencyKey = key;
  job.bodyHash = sha256(canonical);
  json meshes = json::object();
  for (const auto& [name, file] : storedNames)
    meshes[name] = file;
  job.meshesJson = dumpJson(meshes);

  // Files first, row second: a job the store knows about always has its inputs on disk.
  const RunLayout run(ctx.jobsDir / job.id);
  std::filesystem::create_directories(run.meshesDir());
  for (const auto& [name, file] : storedNames)
    writeFileAtomically(run.meshesDir() / file, sub.parts[name].second);

  const CreateResult created = ctx.store.create(job, ctx.config.maxQueued);
  if (created.outcome != CreateResult::Outcome::Created) {
    std::error_code ec;
    std::filesystem::remove_all(run.dir(), ec);
  }
  switch (created.outcome) {
    case CreateResult::Outcome::Created:
      ctx.workers.wake();
      logLine("info", "job queued", {{"job", job.id}, {"name", job.name}, {"frames", job.frames}});
      res.set_header("Location", jobUrl(job.id));
      sendJson(res, 201, jobToJson(*created.job));
      return;
    case CreateResult::Outcome::Existing:
      res.set_header("Location", jobUrl(created.job->id));
      sendJson(res, 200, jobToJson(*created.job));
      return;
    case CreateResult::Outcome::KeyConflict:
      throw ApiError(422, "idempotency-key-reused",
                     "this Idempotency-Key was used before with a different body");
    case CreateResult::Outcome::QueueFull:
      throw ApiError(429, "queue-full",
                     "the queue holds " + std::to_string(ctx.config.maxQueued) +
                         " jobs, its limit; retry later")
          .withHeader("Retry-After", "30");
  }
}

// ---------------------------------------------------------------------------------------------
// Job resources

void handleListJobs(const ApiContext& ctx, const Request& req, Response& res) {
  std::optional<JobStatus> status;
  if (req.has_param("status")) {
    status = parseJobStatus(req.get_param_value("status"));
    if (!status)
      throw ApiError(400, "invalid-parameter",
                     "status must be one of queued, running, succeeded, failed, cancelled");
  }
  int limit = 100;
  if (req.has_param("limit")) {
    const auto n = parseInteger<int>(req.get_param_value("limit"));
    if (!n || *n < 1 || *n > 1000)
      throw ApiError(400, "invalid-parameter", "limit must be an integer in 1..1000");
    limit = *n;
  }
  json jobs = json::array();
  for (const JobRecord& j : ctx.store.list(status, limit))
    jobs.push_back(jobToJson(j));
  sendJson(res, 200, {{"jobs", jobs}, {"count", jobs.size()}});
}

void handleGetJob(const ApiContext& ctx, const Request& req, Response& res) {
  sendJson(res, 200, jobToJson(requireJob(ctx, requireJobId(req))));
}

void handleCancelJob(const ApiContext& ctx, const Request& req, Response& res) {
  const std::string id = requireJobId(req);
  // Persist first (survives a crash), then stop it wherever it is: queue or worker.
  const auto status = ctx.store.requestCancel(id);
  if (!status) throw ApiError(404, "job-not-found", "no job with id " + id);
  if (isTerminal(*status))
    throw ApiError(409, "job-finished", std::string("the job is already ") + toString(*status));
  if (!ctx.store.cancelIfQueued(id)) ctx.workers.cancelRunning(id, false);
  sendJson(res, 202, jobToJson(requireJob(ctx, id)));
}

void handleDeleteJob(const ApiContext& ctx, const Request& req, Response& res) {
  const std::string id = requireJobId(req);
  const auto status = ctx.store.markDeleted(id);
  if (!status) throw ApiError(404, "job-not-found", "no job with id " + id);
  if (*status == JobStatus::Running && ctx.workers.cancelRunning(id, true)) {
    // The worker removes the rows and files once the solver has stopped (within a substep).
    sendJson(res, 202, {{"id", id}, {"deleted"}, {"pending", true}});
    return;
  }
  ctx.store.purge(id);
  std::error_code ec;
  std::filesystem::remove_all(ctx.jobsDir / id, ec);
  res.status = 204;
}

void handleStats(const ApiContext& ctx, const Request& req, Response& res) {
  const std::string id = requireJobId(req);
  requireJob(ctx, id);
  // A torn last line (killed mid-append) is not a frame: it is left out.
  json out = json::array();
  for (const FrameStats& s : readStatsLog(RunLayout(ctx.jobsDir / id).statsFile()).frames)
    out.push_back(s);
  sendJson(res, 200, out);
}

void handleFrames(const ApiContext& ctx, const Request& req, Response& res) {
  const std::string id = requireJobId(req);
  requireJob(ctx, id);
  json frames = json::array();
  for (const StoredEvent& e : ctx.store.frameEvents(id)) {
    json data = json::parse(e.data, nullptr, false);
    if (data.is_discarded()) continue;
    const int frame = data.value("frame", -1);
    json files = json::object();
    for (const auto& name : data.value("files", json::array())) {
      if (name.is_string())
        files[name.get<std::string>()] =
            jobUrl(id) + "/frames/" + std::to_string(frame) + "/" + name.get<std::string>();
    }
    frames.push_back({{"frame", frame}, {"time", data.value("time", 0.0)}, {"files", files}});
  }
  sendJson(res, 200, {{"frames", frames}, {"count", frames.size()}});
}

// ---------------------------------------------------------------------------------------------
// GET /v1/jobs/{id}/frames/{n}/{file}: streamed from disk, single ranges.

struct OpenFile {
  int fd = -1;
  ~OpenFile() {
    if (fd >= 0) ::close(fd);
  }
};

void handleDownload(const ApiContext& ctx, const Request& req, Response& res) {
  const std::string id = requireJobId(req);
  const std::string frameText = req.matches.str(2);
  const std::string name = req.matches.str(3);
  const auto frame = parseInteger<int>(frameText);
  if (!frame || frameText.size() > 6 || *frame < 0)
    throw ApiError(404, "frame-not-found",
                   "'" + frameText.substr(0, 16) + "' is not a frame number");
  const auto kind = frameFileFromPublicName(name);
  if (!kind)
    throw ApiError(404, "file-not-found",
                   "frames have no file '" + name.substr(0, 64) + "'; the names are " +
                       publicFrameFileNames());
  const std::filesystem::path path = RunLayout(ctx.jobsDir / id).frameFile({*kind, *frame});
  requireJob(ctx, id);
  bool done = false;
  for (const StoredEvent& e : ctx.store.frameEvents(id)) {
    const json data = json::parse(e.data, nullptr, false);
    if (!data.is_discarded() && data.value("frame", -1) == *frame) done = true;
  }
  if (!done) throw ApiError(404, "frame-not-found", "frame " + frameText + " is not finished");

  auto file = std::make_shared<OpenFile>();
  file->fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  struct stat st {};
  if (file->fd < 0 || ::fstat(file->fd, &st) != 0 || !S_ISREG(st.st_mode))
    throw ApiError(404, "file-not-found",
                   "frame " + frameText + " has no " + name + " (not written for this scene)");
  const auto size = static_cast<std::uint64_t>(st.st_size);
  const std::string etag = "\"" + std::to_string(size) + "-" + std::to_string(st.st_mtim.tv_sec) +
                           "." + std::to_string(st.st_mtim.tv_nsec) + "\"";
  res.set_header("ETag", etag);
  res.set_header("Accept-Ranges", "bytes");
  res.set_header("Content-Disposition",
                 "attachment; filename=\"" + path.filename().string() + "\"");
  if (req.get_header_value("If-None-Match") == etag) {
    res.status = 304;
    return;
  }
  ByteRange range = parseByteRange(req.get_header_value("Range"), size);
  // If-Range with a stale validator means "send it all" (RFC 9110 section 13.1.5).
  if (req.has_header("If-Range") && req.get_header_value("If-Range") != etag) range = ByteRange{};
  if (range.kind == ByteRange::Kind::Unsatisfiable)
    throw ApiError(416, "range-not-satisfiable",
                   std::string(range.reason) + " (the file has " + std::to_string(size) + " bytes)")
        .withHeader("Content-Range", "bytes */" + std::to_string(size));
  std::uint64_t first = 0;
  std::uint64_t length = size;
  res.status = 200;
  if (range.kind == ByteRange::Kind::Partial) {
    first = range.first;
    length = range.length();
    res.status = 206;
    res.set_header("Content-Range", "bytes " + std::to_string(range.first) + "-" +
                                        std::to_string(range.last) + "/" + std::to_string(size));
  }
  const std::string contentType(frameFileKind(*kind).mediaType);
  if (length == 0) {
    res.set_content("", contentType);
    return;
  }
  res.set_content_provider(
      length, contentType,
      [file, first](std::size_t offset, std::size_t want, httplib::DataSink& sink) {
        char buffer[64 * 1024];
        const std::size_t n = std::min(want, sizeof buffer);
        const ssize_t got = ::pread(file->fd, buffer, n, static_cast<off_t>(first + offset));
        if (got <= 0) return false;  // the file shrank under us: abort the response
        return sink.write(buffer, static_cast<std::size_t>(got));
      });
}

// ---------------------------------------------------------------------------------------------
// GET /v1/jobs/{id}/events: Server-Sent Events from the stored event log.

/// One turn of an event stream: sends what is new since `last`, or waits for it (sending a
/// keep-alive comment when the wait times out), or ends the stream once the job is terminal and
/// everything was sent. Returns false when the client is gone.
bool writeEvents(const ApiContext& c, const std::string& id, std::int64_t& last,
                 httplib::DataSink& sink) {
  if (c.stopping) {
    sink.done();
    return true;
  }
  const auto events = c.store.eventsAfter(id, last, 256);
  if (!events.empty()) {
    std::string chunk;
    for (const StoredEvent& e : events) {
      chunk += "id: " + std::to_string(e.seq) + "\nevent: " + e.type + "\ndata: " + e.data + "\n\n";
      last = e.seq;
    }
    return sink.write(chunk.data(), chunk.size());
  }
  const auto job = c.store.get(id);
  if (!job || isTerminal(job->status)) {
    sink.done();
    return true;
  }
  // Only this job's events (or its deletion, or shutdown) wake the stream.
  if (!c.store.waitForEvent(id, last, std::chrono::seconds(c.config.keepAliveSeconds))) {
    static const std::string comment = ": keep-alive\n\n";
    return sink.write(comment.data(), comment.size());
  }
  return true;
}

void handleEvents(const ApiContext& ctx, const Request& req, Response& res) {
  const std::string id = requireJobId(req);
  requireJob(ctx, id);
  std::int64_t last = 0;
  const std::string lastText = req.has_header("Last-Event-ID")
                                   ? req.get_header_value("Last-Event-ID")
                                   : req.get_param_value("last_event_id");
  if (!lastText.empty()) {
    const auto n = parseInteger<std::int64_t>(lastText);
    if (!n || *n < 0)
      throw ApiError(400, "invalid-last-event-id", "Last-Event-ID must be a non-negative integer");
    last = *n;
  }
  if (ctx.metrics.openEventStreams.fetch_add(1) >= ctx.config.effectiveMaxEventStreams()) {
    ctx.metrics.openEventStreams.fetch_sub(1);
    throw ApiError(503, "too-many-streams", "too many open event streams; retry later")
        .withHeader("Retry-After", "5");
  }
  struct Stream {
    std::int64_t last = 0;
  };
  auto stream = std::make_shared<Stream>();
  stream->last = last;
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Accel-Buffering", "no");
  const ApiContext* c = &ctx;
  res.set_chunked_content_provider(
      "text/event-stream",
      [c, id, stream](std::size_t /*offset*/, httplib::DataSink& sink) {
        // Called outside the handler's try block: an exception here would end the process.
        try {
          return writeEvents(*c, id, stream->last, sink);
        } catch (const std::exception& e) {
          logLine("error", "event stream failed", {{"job", id}, {"error", e.what()}});
          return false;
        }
      },
      [c](bool /*success*/) { c->metrics.openEventStreams.fetch_sub(1); });
  res.status = 200;
}

// ---------------------------------------------------------------------------------------------
// Operations

void handleHealth(const ApiContext&, const Request&, Response& res) {
  sendJson(res, 200, {{"status", "ok"}});
}

void handleMetrics(const ApiContext& ctx, const Request&, Response& res) {
  res.status = 200;
  res.set_content(ctx.metrics.render(ctx.store.countByStatus()), "text/plain; version=0.0.4");
}

// ---------------------------------------------------------------------------------------------
// The route table: registration, the OpenAPI check and the metrics labels all read it.

using Handler = void (*)(const ApiContext&, const Request&, Response&);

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
};

bool tokenMatches(const std::string& header, const std::string& token) {
  const std::string expected = "Bearer " + token;
  // Constant time in the token's length, so timing does not leak how much of it matched.
  unsigned char diff = header.size() == expected.size() ? 0 : 1;
  for (std::size_t i = 0; i < expected.size(); ++i)
    diff |= static_cast<unsigned char>(expected[i] ^ (i < header.size() ? header[i] : 0));
  return diff == 0;
}

void dispatch(const ApiContext& ctx, const Route& route, const Request& req, Response& res) {
  try {
    route.handler(ctx, req, res);
  } catch (const ApiError& e) {
    res = Response();
    sendProblem(res, e);
  } catch (const std::exception& e) {
    logLine("error", "request failed",
            {{"method", req.method}, {"path", req.path}, {"error", e.what()}});
    res = Response();
    sendProblem(res, ApiError(500, "internal-error", e.what()));
  }
  ctx.metrics.countRequest(route.path, req.method, res.status);
}

/// Runs before cpp-httplib reads the body, so refusals here cost the server nothing.
httplib::Server::HandlerResponse screen(const ApiContext& ctx, const Request& req, Response& res) {
  // cpp-httplib 0.11.4 would slice every response body by the request's Range header (without
  // clamping); ranges are answered by handleDownload alone. The Request object is the library's
  // own non-const local, so clearing its parsed ranges is well defined.
  const_cast<Request&>(req).ranges.clear();
  std::optional<ApiError> refusal;
  std::string te = req.get_header_value("Transfer-Encoding");
  std::transform(te.begin(), te.end(), te.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (te.find("chunked") != std::string::npos) {
    // 0.11.4 does not apply the payload limit to chunked bodies; a length is required instead.
    refusal = ApiError(411, "length-required",
                       "send the body with a Content-Length (chunked uploads are not accepted)");
  } else if (!ctx.config.token.empty() && req.path != "/healthz" &&
             !tokenMatches(req.get_header_value("Authorization"), ctx.config.token)) {
    refusal = ApiError(401, "unauthorized", "this server needs 'Authorization: Bearer <token>'");
    refusal->withHeader("WWW-Authenticate", "Bearer");
  }
  if (!refusal) return httplib::Server::HandlerResponse::Unhandled;
  sendProblem(res, *refusal);
  res.set_header("Connection", "close");
  ctx.metrics.countRequest("screened", req.method, res.status);
  return httplib::Server::HandlerResponse::Handled;
}

}  // namespace

std::vector<RouteSpec> apiRoutes() {
  std::vector<RouteSpec> routes;
  for (const Route& r : kRoutes)
    routes.push_back({r.method, r.path});
  return routes;
}

std::string newJobId() {
  unsigned char bytes[16];
  if (RAND_bytes(bytes, sizeof bytes) != 1) throw std::runtime_error("no randomness for a job id");
  return hex(bytes, sizeof bytes);
}

bool isValidJobId(const std::string& id) {
  static const std::regex pattern("[0-9a-f]{32}");
  return id.size() == 32 && std::regex_match(id, pattern);
}

void installApi(httplib::Server& server, const ApiContext& context) {
  const ApiContext* ctx = &context;
  for (const Route& route : kRoutes) {
    const Route* r = &route;
    auto handler = [ctx, r](const Request& req, Response& res) { dispatch(*ctx, *r, req, res); };
    const std::string m = route.method;
    if (m == "get") server.Get(route.pattern, handler);
    if (m == "post") server.Post(route.pattern, handler);
    if (m == "delete") server.Delete(route.pattern, handler);
  }

  server.set_pre_routing_handler(
      [ctx](const Request& req, Response& res) { return screen(*ctx, req, res); });

  // Errors raised by the library itself (no route, body too large, bad request line, malformed
  // Range) get a problem body like every other error.
  server.set_error_handler(
      httplib::Server::HandlerWithResponse([ctx](const Request& req, Response& res) {
        const_cast<Request&>(req).ranges.clear();
        if (res.get_header_value("Content-Type") == kProblemType)
          return httplib::Server::HandlerResponse::Handled;
        std::string detail = statusTitle(res.status);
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
                   std::to_string(ctx->config.maxBodyBytes) + " bytes";
        } else if (res.status == 416) {
          detail = "the Range header is malformed";
        }
        res.set_content(dumpJson(problemBody(res.status, defaultSlug(res.status), detail)),
                        kProblemType);
        ctx->metrics.countRequest("unmatched", req.method, res.status);
        return httplib::Server::HandlerResponse::Handled;
      }));
  server.set_exception_handler([](const Request&, Response& res, std::exception_ptr) {
    res.status = 500;
    res.set_content(dumpJson(problemBody(500, "internal-error", "unexpected failure")),
                    kProblemType);
  });
  server.set_logger([](const Request& req, const Response& res) {
    logLine("info", "http",
            {{"method", req.method},
             {"path", req.path.substr(0, 200)},
             {"status", res.status},
             {"remote", req.remote_addr}});
  });
}

}  // namespace nbflip::server
