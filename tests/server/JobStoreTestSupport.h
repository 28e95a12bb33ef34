#pragma once
// The job-store tests' common ground: both stores opened alike (the embedded SQLite file, or a
// fresh schema of the per-process PostgreSQL cluster of tests/support/PgCluster.h), and jobs.
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <thread>

#include "server/JobStore.h"
#include "tests/support/PgCluster.h"
#include "tests/support/TempDir.h"

namespace nbflip::server::test {

inline NewJob newJob(const std::string& id, const std::string& key = "",
                     const std::string& hash = "h") {
  NewJob j;
  j.id = id;
  j.name = "job " + id;
  j.sceneJson = "{}";
  j.frames = 3;
  j.duration = 0.3;
  j.idempotencyKey = key;
  j.bodyHash = hash;
  return j;
}

inline FrameRecord frameRecord(int frame) {
  FrameRecord f;
  f.frame = frame;
  f.frameEventJson = R"({"frame":)" + std::to_string(frame) + "}";
  f.progressEventJson = f.frameEventJson;
  f.progress.frame = frame;
  return f;
}

/// One PostgreSQL cluster per test process, started by the first test that needs it and
/// stopped when its suite ends (TearDownTestSuite).
class SharedPgCluster {
 public:
  /// The cluster, or nullptr with `why` set when the server binaries are absent.
  static nbflip::testing::PgCluster* get(std::string& why) {
    why = nbflip::testing::PgCluster::whyUnavailable();
    if (!why.empty()) return nullptr;
    if (!cluster()) cluster() = std::make_unique<nbflip::testing::PgCluster>();
    return cluster().get();
  }
  static void stop() { cluster().reset(); }

 private:
  static std::unique_ptr<nbflip::testing::PgCluster>& cluster() {
    static std::unique_ptr<nbflip::testing::PgCluster> c;
    return c;
  }
};

/// Leases short enough for tests: a "dead" node's jobs move after a second. (Not shorter: on a
/// loaded machine a renewal every third of the lease can come late.)
inline constexpr double kTestLeaseSeconds = 1.0;

inline StoreOptions storeOptions(const std::string& url, const std::filesystem::path& dataDir,
                                 const std::string& node, double leaseSeconds = kTestLeaseSeconds,
                                 double renewSeconds = kTestLeaseSeconds / 3) {
  StoreOptions o;
  o.url = url;
  o.dataDir = dataDir;
  o.node = node;
  o.leaseSeconds = leaseSeconds;
  o.renewSeconds = renewSeconds;
  return o;
}

/// Waits out a lease, so a store closed without releasing it looks like a dead node.
inline void waitOutLease() {
  std::this_thread::sleep_for(std::chrono::duration<double>(kTestLeaseSeconds * 1.5));
}

}  // namespace nbflip::server::test
