// The job resource and its lists: GET/DELETE /v1/jobs/{id}, GET /v1/jobs, cancel, stats, frames,
// scene.
#include <filesystem>

#include "server/ApiError.h"
#include "server/ApiHandlers.h"
#include "server/JobId.h"
#include "server/JobJson.h"
#include "solver/io/RunLayout.h"
#include "solver/sim/FrameStats.h"

namespace nbflip::server {

using json = nlohmann::json;

std::string requireJobId(const HttpRequest& req) {
  const std::string id = req.pathParam(1);
  if (!isValidJobId(id))
    throw ApiError(404, "job-not-found", "'" + id.substr(0, 64) + "' is not a job id");
  return id;
}

JobRecord requireJob(const ApiContext& ctx, const std::string& id) {
  auto job = ctx.store.get(id);
  if (!job) throw ApiError(404, "job-not-found", "no job with id " + id);
  return *job;
}

void handleListJobs(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  std::optional<JobStatus> status;
  if (const auto text = req.query("status")) {
    status = parseJobStatus(*text);
    if (!status)
      throw ApiError(400, "invalid-parameter",
                     "status must be one of queued, running, succeeded, failed, cancelled");
  }
  int limit = 100;
  if (const auto text = req.query("limit")) {
    const auto n = parseInteger<int>(*text);
    if (!n || *n < 1 || *n > 1000)
      throw ApiError(400, "invalid-parameter", "limit must be an integer in 1..1000");
    limit = *n;
  }
  json jobs = json::array();
  for (const JobRecord& j : ctx.store.list(status, limit))
    jobs.push_back(jobToJson(j));
  res.sendJson(200, {{"jobs", jobs}, {"count", jobs.size()}});
}

void handleGetJob(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  res.sendJson(200, jobToJson(requireJob(ctx, requireJobId(req))));
}

void handleCancelJob(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  const std::string id = requireJobId(req);
  // Persist first (survives a crash), then stop it wherever it is: queue or worker.
  const auto status = ctx.store.requestCancel(id);
  if (!status) throw ApiError(404, "job-not-found", "no job with id " + id);
  if (isTerminal(*status))
    throw ApiError(409, "job-finished", std::string("the job is already ") + toString(*status));
  if (!ctx.store.cancelIfQueued(id)) ctx.workers.cancelRunning(id, false);
  res.sendJson(202, jobToJson(requireJob(ctx, id)));
}

void handleDeleteJob(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  const std::string id = requireJobId(req);
  const auto status = ctx.store.markDeleted(id);
  if (!status) throw ApiError(404, "job-not-found", "no job with id " + id);
  if (*status == JobStatus::Running &&
      (ctx.workers.cancelRunning(id, true) || ctx.store.runsElsewhere(id))) {
    // The worker removes the rows and files once the solver has stopped (within a substep);
    // on another node of a shared store, once the store tells it of the delete.
    res.sendJson(202, {{"id", id}, {"deleted", true}, {"pending", true}});
    return;
  }
  ctx.store.purge(id);
  std::error_code ec;
  std::filesystem::remove_all(ctx.jobsDir / id, ec);
  res.status = 204;
}

void handleStats(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  const std::string id = requireJobId(req);
  requireJob(ctx, id);
  // A torn last line (killed mid-append) is not a frame: it is left out.
  json out = json::array();
  for (const FrameStats& s : readStatsLog(RunLayout(ctx.jobsDir / id).statsFile()).frames)
    out.push_back(s);
  res.sendJson(200, out);
}

void handleFrames(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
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
  res.sendJson(200, {{"frames", frames}, {"count", frames.size()}});
}

void handleScene(const ApiContext& ctx, const HttpRequest& req, HttpResponse& res) {
  // The normalised scene the job runs (every default filled in), as the store keeps it.
  const JobRecord job = requireJob(ctx, requireJobId(req));
  res.sendJson(200, json::parse(job.sceneJson, nullptr, false));
}

}  // namespace nbflip::server
