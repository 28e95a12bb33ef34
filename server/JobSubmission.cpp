// POST /v1/jobs: the scene as JSON or as multipart with its meshes, checked against the server's
// limits, its mesh parts stored, and the job created once per Idempotency-Key.
#include <algorithm>
#include <filesystem>
#include <map>

#include "server/ApiError.h"
#include "server/ApiHandlers.h"
#include "server/Digest.h"
#include "server/JobId.h"
#include "server/JobJson.h"
#include "server/Log.h"
#include "server/MeshUpload.h"
#include "solver/errors/Errors.h"
#include "solver/io/AtomicFile.h"
#include "solver/io/RunLayout.h"
#include "solver/scene/SceneJson.h"
#include "solver/shapes/Shape.h"

namespace nbflip::server {

namespace {

using json = nlohmann::json;

struct Submission {
  std::string sceneText;
  /// Mesh parts by name: {file name for the extension, content}.
  std::map<std::string, std::pair<std::string, std::string>> parts;
};

Submission readSubmission(const HttpRequest& req) {
  Submission s;
  const std::string type = req.mediaType();
  if (type == "multipart/form-data") {
    const std::vector<FormPart> parts = req.parts();
    if (std::none_of(parts.begin(), parts.end(),
                     [](const FormPart& p) { return p.name == "scene"; }))
      throw ApiError(400, "missing-scene-part",
                     "a multipart submission needs a part named 'scene' holding the scene JSON");
    bool scene = false;
    for (const FormPart& part : parts) {
      if (part.name == "scene") {
        if (scene)
          throw ApiError(400, "duplicate-part", "the part 'scene' was sent more than once");
        scene = true;
        s.sceneText = part.content;
        continue;
      }
      if (s.parts.count(part.name))
        throw ApiError(400, "duplicate-part",
                       "the part '" + part.name + "' was sent more than once");
      s.parts[part.name] = {part.filename.empty() ? part.name : part.filename, part.content};
    }
  } else if (type == "application/json" || (type.size() > 5 && type.ends_with("+json"))) {
    s.sceneText = req.body();
  } else {
    throw ApiError(415, "unsupported-media-type",
                   "send the scene as application/json, or as multipart/form-data with a "
                   "'scene' part and one part per uploaded mesh; got '" +
                       (type.empty() ? std::string("no Content-Type") : type) + "'");
  }
  if (s.sceneText.empty()) throw ApiError(400, "empty-body", "the scene document is empty");
  return s;
}

std::string idempotencyKey(const HttpRequest& req) {
  const std::string key = req.header("Idempotency-Key");
  if (key.size() > 255 ||
      !std::all_of(key.begin(), key.end(), [](unsigned char c) { return c >= 0x21 && c <= 0x7e; }))
    throw ApiError(400, "invalid-idempotency-key",
                   "Idempotency-Key must be 1..255 visible ASCII characters");
  return key;
}

/// The server's own limits, whatever the scene parser enforces.
void checkServerLimits(const ApiContext& ctx, const Scene& scene, std::vector<FieldError>& errors) {
  const double cells = static_cast<double>(scene.domain.geometry().cellCount());
  if (cells > ctx.config.maxCells)
    errors.push_back({"/domain/resolution", "the grid has " + std::to_string(cells) +
                                                " cells, more than this server's limit of " +
                                                std::to_string(ctx.config.maxCells)});
  if (scene.time.frameCount() > ctx.config.maxFrames)
    errors.push_back({"/time/duration", "the scene has " + std::to_string(scene.time.frameCount()) +
                                            " frames, more than this server's limit of " +
                                            std::to_string(ctx.config.maxFrames)});
}

/// Matches the scene's mesh references to the uploaded parts; returns the file each stored part
/// gets under the job's meshes/ folder, by the name the scene uses.
std::map<std::string, std::string> checkMeshes(const ApiContext& ctx, const Scene& scene,
                                               const Submission& sub,
                                               std::vector<FieldError>& errors) {
  std::map<std::string, std::string> storedNames;
  std::map<std::string, bool> used;
  for (const MeshReference& ref : meshReferences(scene)) {
    const std::string& name = ref.name;
    if (isBuiltinMeshName(name)) {
      // An unknown name is the client's to fix; a missing data file (a Failure) is ours: 500.
      try {
        builtinMeshPath(name);
      } catch (const BadInput& e) {
        errors.push_back({ref.pointer, e.what()});
      }
      continue;
    }
    const auto part = sub.parts.find(name);
    if (part == sub.parts.end()) {
      errors.push_back({ref.pointer, "no uploaded part named '" + name +
                                         "': send the mesh as a multipart part of that name"});
      continue;
    }
    used[name] = true;
    if (storedNames.count(name)) continue;
    const MeshUploadCheck check =
        checkMeshUpload(part->second.first, part->second.second, ctx.config.maxMeshTriangles);
    if (!check.error.empty()) {
      errors.push_back({ref.pointer, "part '" + name + "': " + check.error});
    } else {
      storedNames[name] = "mesh" + std::to_string(storedNames.size()) + "." + check.extension;
    }
  }
  for (const auto& [name, part] : sub.parts) {
    if (!used.count(name))
      errors.push_back({"", "part '" + name + "' is not referenced by any mesh of the scene"});
  }
  return storedNames;
}

}  // namespace

void handleCreateJob(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  if (ctx.stopping)
    throw ApiError(503, "shutting-down", "the daemon is shutting down; retry on its restart")
        .withHeader("Retry-After", "5");
  const std::string key = idempotencyKey(req);

  Submission sub = readSubmission(req);
  // Read as `nbflip validate` and the workers read it: repeated keys and out-of-range numbers
  // are scene problems (422) with their pointers; text that is not JSON is a 400.
  const SceneDocument doc = readSceneDocument(sub.sceneText);
  if (doc.malformed)
    throw ApiError(400, "malformed-json",
                   "the scene is not valid JSON: " + doc.errors.front().reason);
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
    checkServerLimits(ctx, *parsed.scene, errors);
    storedNames = checkMeshes(ctx, *parsed.scene, sub, errors);
  }
  if (!errors.empty()) {
    throw ApiError(422, "invalid-scene",
                   std::to_string(errors.size()) + " problem(s) in the submitted scene")
        .withErrors(std::move(errors));
  }
  const Scene& scene = *parsed.scene;

  // The body hash covers the document and the mesh bytes but not the multipart framing, whose
  // boundary differs between two otherwise identical requests.
  std::string canonical = doc.json->dump();
  for (const auto& [name, part] : sub.parts)
    canonical += '\0' + name + '\0' + sha256Hex(part.second);
  NewJob job;
  job.id = newJobId();
  job.name = scene.name;
  job.sceneJson = dumpJson(toJson(scene));
  job.frames = scene.time.frameCount();
  job.duration = scene.time.duration;
  job.idempotencyKey = key;
  job.bodyHash = sha256Hex(canonical);
  json meshes = json::object();
  for (const auto& [name, file] : storedNames)
    meshes[name] = file;
  job.meshesJson = dumpJson(meshes);

  // Files first, row second: a job the store knows about always has its inputs on disk.
  const RunLayout run(ctx.jobsDir / job.id);
  CreateResult created;
  try {
    std::filesystem::create_directories(run.meshesDir());
    for (const auto& [name, file] : storedNames)
      writeFileAtomically(run.meshesDir() / file, sub.parts[name].second);
    created = ctx.store.create(job, ctx.config.maxQueued);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove_all(run.dir(), ec);
    // A mesh that did not fit is the same full disk as a row that did not (a 507, not a 500).
    std::uintmax_t need = 1u << 20;
    for (const auto& [name, file] : storedNames)
      need += sub.parts[name].second.size();
    const auto space = std::filesystem::space(ctx.jobsDir, ec);
    if (!ec && space.available < need) throw StoreFullError("the disk holding the jobs is full");
    throw;
  }
  if (created.outcome != CreateResult::Outcome::Created) {
    std::error_code ec;
    std::filesystem::remove_all(run.dir(), ec);
  }
  switch (created.outcome) {
    case CreateResult::Outcome::Created:
      ctx.workers.wake();
      logLine("info", "job queued", {{"job", job.id}, {"name", job.name}, {"frames", job.frames}});
      res.setHeader("Location", jobUrl(job.id));
      res.sendJson(201, jobToJson(*created.job));
      return;
    case CreateResult::Outcome::Existing:
      res.setHeader("Location", jobUrl(created.job->id));
      res.sendJson(200, jobToJson(*created.job));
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

}  // namespace nbflip::server
