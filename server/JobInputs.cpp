// GET /v1/jobs/{id}/inputs/{name}: a mesh uploaded with the job, by the name its scene uses (the
// dashboard draws the job's obstacles with it). The name is only ever a key into the job's stored
// map (scene name -> the file handleCreateJob chose under meshes/), never part of a path: a name
// the job did not upload, traversal included, is not found.
#include <nlohmann/json.hpp>

#include "server/ApiHandlers.h"
#include "solver/io/RunLayout.h"
#include "solver/shapes/MeshCounts.h"

namespace nbflip::server {

namespace {

std::string_view meshMediaType(MeshFileFormat format) {
  switch (format) {
    case MeshFileFormat::Obj:
      return "model/obj";
    case MeshFileFormat::Stl:
      return "model/stl";
    case MeshFileFormat::Ply:
      return "application/x-ply";
  }
  return "application/octet-stream";
}

}  // namespace

void handleJobInput(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  const std::string id = requireJobId(req);
  const JobRecord job = requireJob(ctx, id);
  const std::string name = req.pathParam(2);
  const ApiError notFound(404, "input-not-found",
                          "the job has no uploaded input named '" + name.substr(0, 64) + "'");
  const auto meshes = nlohmann::json::parse(job.meshesJson, nullptr, false);
  if (!meshes.is_object()) throw notFound;
  const auto it = meshes.find(name);
  if (it == meshes.end() || !it->is_string()) throw notFound;
  // The stored names are the server's own (meshN.EXT); one that is not a plain file name of a
  // mesh format was not written by this daemon and is not opened.
  const std::filesystem::path file = it->get<std::string>();
  const auto format = meshFormatOf(file.string());
  if (!format || file != file.filename() || file.string().front() == '.') throw notFound;
  sendStoredFile(req, res, RunLayout(ctx.jobsDir / id).meshesDir() / file, meshMediaType(*format),
                 notFound);
}

}  // namespace nbflip::server
