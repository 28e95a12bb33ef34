#include "server/JobJson.h"

#include <algorithm>

#include "server/Log.h"

namespace nbflip::server {

std::string dumpJson(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string jobUrl(const std::string& id) {
  return "/v1/jobs/" + id;
}

nlohmann::json progressToJson(const JobProgress& p, JobStatus status) {
  double fraction = p.duration > 0.0 ? std::clamp(p.simTime / p.duration, 0.0, 1.0) : 0.0;
  if (status == JobStatus::Succeeded) fraction = 1.0;
  nlohmann::json j = {{"frame", p.frame < 0 ? nlohmann::json(nullptr) : nlohmann::json(p.frame)},
                      {"frames", p.frames},
                      {"fraction", fraction},
                      {"sim_time", p.simTime},
                      {"eta_seconds", nullptr}};
  if (p.etaSeconds && status == JobStatus::Running) j["eta_seconds"] = *p.etaSeconds;
  return j;
}

nlohmann::json jobToJson(const JobRecord& job) {
  auto time = [](const std::optional<double>& t) {
    return t ? nlohmann::json(formatTimestamp(*t)) : nlohmann::json(nullptr);
  };
  const std::string self = jobUrl(job.id);
  return {{"id", job.id},
          {"name", job.name},
          {"status", toString(job.status)},
          {"progress", progressToJson(job.progress, job.status)},
          {"created_at", formatTimestamp(job.createdAt)},
          {"started_at", time(job.startedAt)},
          {"finished_at", time(job.finishedAt)},
          {"error", job.error.empty() ? nlohmann::json(nullptr) : nlohmann::json(job.error)},
          {"cancel_requested", job.cancelRequested},
          {"node", job.node.empty() ? nlohmann::json(nullptr) : nlohmann::json(job.node)},
          {"attempts", job.attempts},
          {"links",
           {{"self", self},
            {"events", self + "/events"},
            {"stats", self + "/stats"},
            {"frames", self + "/frames"},
            {"cancel", self + "/cancel"}}}};
}

}  // namespace nbflip::server
