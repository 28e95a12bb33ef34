// nbflip-store-bench: claim latency and throughput of a job store, the solver left out. Queues
// N jobs, then each of K nodes (one store instance per node, as K daemons would have) claims
// and finishes jobs on one thread until the queue is empty. Prints one JSON report.
//
//   nbflip-store-bench postgresql:///nbflip?host=/tmp/pg [--nodes 3] [--jobs 1000]
//   nbflip-store-bench sqlite --data-dir /tmp/x --nodes 1
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/JobStore.h"

using namespace nbflip::server;
using Clock = std::chrono::steady_clock;

namespace {

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p / 100.0 * (v.size() - 1) + 0.5))];
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s STORE_URL [--nodes K] [--jobs N] [--data-dir DIR]\n", argv[0]);
    return 2;
  }
  std::string url = argv[1];
  int nodes = 3;
  int jobs = 1000;
  std::filesystem::path dataDir = std::filesystem::temp_directory_path() / "nbflip-store-bench";
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--nodes") nodes = std::max(1, std::atoi(argv[i + 1]));
    if (flag == "--jobs") jobs = std::max(1, std::atoi(argv[i + 1]));
    if (flag == "--data-dir") dataDir = argv[i + 1];
  }
  std::filesystem::create_directories(dataDir);
  std::vector<std::unique_ptr<JobStore>> stores;
  for (int n = 0; n < nodes; ++n) {
    StoreOptions o;
    o.url = url;
    o.dataDir = dataDir;
    o.node = "bench" + std::to_string(n);
    stores.push_back(openJobStore(o));
  }
  const std::string run =
      std::to_string(std::chrono::system_clock::now().time_since_epoch().count());
  const auto submitStart = Clock::now();
  for (int i = 0; i < jobs; ++i) {
    NewJob j;
    j.id = "bench-" + run + "-" + std::to_string(i);
    j.name = "bench";
    j.sceneJson = "{}";
    j.frames = 1;
    j.duration = 0.1;
    stores[i % nodes]->create(j, jobs + 1000000);
  }
  const double submitSeconds = std::chrono::duration<double>(Clock::now() - submitStart).count();

  std::mutex mutex;
  std::vector<double> claimMs;
  std::map<std::string, int> perNode;
  std::multiset<std::string> claimed;
  const auto start = Clock::now();
  std::vector<std::thread> threads;
  for (int n = 0; n < nodes; ++n) {
    threads.emplace_back([&, n] {
      JobStore& store = *stores[n];
      for (;;) {
        const auto t0 = Clock::now();
        const auto job = store.claimNext();
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        if (!job) return;
        store.finish(job->id, JobStatus::Succeeded, "");
        const std::lock_guard lock(mutex);
        claimMs.push_back(ms);
        ++perNode["bench" + std::to_string(n)];
        claimed.insert(job->id);
      }
    });
  }
  for (auto& t : threads)
    t.join();
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  const std::set<std::string> distinct(claimed.begin(), claimed.end());
  const nlohmann::json report = {
      {"store", stores[0]->kind()},
      {"nodes", nodes},
      {"jobs", jobs},
      {"submit_ms_per_job", 1000.0 * submitSeconds / jobs},
      {"claims", claimed.size()},
      {"claimed_twice", claimed.size() - distinct.size()},
      {"seconds", seconds},
      {"claims_per_second", claimed.size() / seconds},
      {"claim_ms",
       {{"p50", percentile(claimMs, 50)},
        {"p99", percentile(claimMs, 99)},
        {"max", claimMs.empty() ? 0.0 : *std::max_element(claimMs.begin(), claimMs.end())}}},
      {"claims_per_node", perNode},
  };
  std::printf("%s\n", report.dump(1).c_str());
  return claimed.size() == static_cast<std::size_t>(jobs) && distinct.size() == claimed.size() ? 0
                                                                                               : 1;
}
