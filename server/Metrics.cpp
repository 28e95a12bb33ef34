#include "server/Metrics.h"

#include <sstream>

namespace nbflip::server {

namespace {

/// A label value in the exposition format: backslash, quote and newline escaped.
std::string labelValue(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    if (c == '\\' || c == '"') out += '\\';
    out += c;
  }
  return out;
}

}  // namespace

void Metrics::countRequest(const std::string& route, const std::string& method, int status) {
  const std::lock_guard lock(mutex_);
  ++requests_[{route, method, status}];
}

void Metrics::countFrame(double solverSeconds) {
  const std::lock_guard lock(mutex_);
  ++frames_;
  solverSeconds_ += solverSeconds;
}

std::string Metrics::render(const std::map<JobStatus, int>& jobs,
                            const std::map<std::string, int>& runningByNode,
                            const LeaseCounters& leases) const {
  std::ostringstream out;
  out.precision(17);
  out << "# HELP nbflip_jobs Jobs in the store by status.\n# TYPE nbflip_jobs gauge\n";
  for (const auto& [status, n] : jobs)
    out << "nbflip_jobs{status=\"" << toString(status) << "\"} " << n << "\n";
  const auto queued = jobs.find(JobStatus::Queued);
  out << "# HELP nbflip_queue_depth Jobs waiting for a worker.\n"
         "# TYPE nbflip_queue_depth gauge\n"
      << "nbflip_queue_depth " << (queued == jobs.end() ? 0 : queued->second) << "\n";
  out << "# HELP nbflip_event_streams Open /events streams.\n# TYPE nbflip_event_streams gauge\n"
      << "nbflip_event_streams " << openEventStreams.load() << "\n";
  out << "# HELP nbflip_node_running_jobs Running jobs per node of the job store.\n"
         "# TYPE nbflip_node_running_jobs gauge\n";
  for (const auto& [node, n] : runningByNode)
    out << "nbflip_node_running_jobs{node=\"" << labelValue(node) << "\"} " << n << "\n";
  out << "# HELP nbflip_lease_renewals_total Job leases this node renewed.\n"
         "# TYPE nbflip_lease_renewals_total counter\n"
      << "nbflip_lease_renewals_total " << leases.renewals << "\n";
  out << "# HELP nbflip_takeovers_total Jobs this node took over after their node's lease "
         "expired.\n# TYPE nbflip_takeovers_total counter\n"
      << "nbflip_takeovers_total " << leases.takeovers << "\n";
  out << "# HELP nbflip_leases_lost_total Leases this node held and lost.\n"
         "# TYPE nbflip_leases_lost_total counter\n"
      << "nbflip_leases_lost_total " << leases.lost << "\n";
  const std::lock_guard lock(mutex_);
  out << "# HELP nbflip_frames_total Frames written since the daemon started.\n"
         "# TYPE nbflip_frames_total counter\n"
      << "nbflip_frames_total " << frames_ << "\n";
  out << "# HELP nbflip_solver_seconds_total Wall seconds spent computing frames.\n"
         "# TYPE nbflip_solver_seconds_total counter\n"
      << "nbflip_solver_seconds_total " << solverSeconds_ << "\n";
  out << "# HELP nbflip_http_requests_total HTTP requests by route, method and status.\n"
         "# TYPE nbflip_http_requests_total counter\n";
  for (const auto& [key, n] : requests_) {
    const auto& [route, method, status] = key;
    out << "nbflip_http_requests_total{route=\"" << route << "\",method=\"" << method
        << "\",status=\"" << status << "\"} " << n << "\n";
  }
  return out.str();
}

}  // namespace nbflip::server
