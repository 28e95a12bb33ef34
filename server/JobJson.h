#pragma once
// The JSON views of a job shared by the HTTP answers and the event stream.
#include <string>

#include <nlohmann/json.hpp>

#include "server/JobStore.h"

namespace nbflip::server {

/// progress{frame, frames, fraction, sim_time, eta_seconds}. The fraction follows simulated time,
/// which moves every substep, not only at frame ends.
nlohmann::json progressToJson(const JobProgress& p, JobStatus status);
/// The resource of GET /v1/jobs/{id}.
nlohmann::json jobToJson(const JobRecord& job);
std::string jobUrl(const std::string& id);
/// Dumps without throwing on invalid UTF-8 (solver messages, user names).
std::string dumpJson(const nlohmann::json& j);

}  // namespace nbflip::server
