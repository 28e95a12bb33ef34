#pragma once
// Counters for GET /metrics, rendered in the Prometheus text exposition format (version 0.0.4).
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <tuple>

#include "server/JobStore.h"

namespace nbflip::server {

class Metrics {
 public:
  /// `route` is the documented path template ("/v1/jobs/{id}"), never the raw path, so hostile
  /// URLs cannot grow the label set without bound.
  void countRequest(const std::string& route, const std::string& method, int status);
  void countFrame(double solverSeconds);
  std::atomic<int> openEventStreams{0};

  /// From the store: `jobs` by status (queue depth is the queued count), running jobs per node
  /// (every node of a shared store) and this node's lease counters.
  std::string render(const std::map<JobStatus, int>& jobs,
                     const std::map<std::string, int>& runningByNode,
                     const LeaseCounters& leases) const;

 private:
  mutable std::mutex mutex_;
  std::map<std::tuple<std::string, std::string, int>, std::uint64_t> requests_;
  std::uint64_t frames_ = 0;
  double solverSeconds_ = 0.0;
};

}  // namespace nbflip::server
