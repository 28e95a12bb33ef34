// The stats schema: what the frame loop writes is what the resume, nbflipd and compare read.
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "solver/sim/FrameStats.h"
#include "tests/support/TempDir.h"

namespace nbflip {
namespace {

FrameStats sample(int frame) {
  FrameStats s;
  s.frame = frame;
  s.time = frame / 30.0;
  s.particles = 1234;
  s.liquidVolume = 0.0625;
  s.kineticEnergy = 1.5;
  s.substeps = 3;
  s.pcgIterations = 41;
  s.pcgResidual = 2.5e-7;
  s.wallSeconds = 0.75;
  s.phaseSeconds = {{"pressure", 0.5}, {kOutputPhase, 0.25}};
  s.bytesWritten = 4096;
  s.files = {"frames/surface_0001.vdb"};
  return s;
}

TEST(FrameStats, WritesTheContractKeys) {
  const nlohmann::json j = sample(1);
  // docs/ARCHITECTURE.md section 4: a stats line has at least these.
  for (const char* key :
       {"frame", "time", "particles", "liquid_volume", "kinetic_energy", "substeps",
        "pcg_iterations", "pcg_residual", "wall_seconds", "phase_seconds"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["liquid_volume"], 0.0625);
  EXPECT_EQ(j["phase_seconds"]["pressure"], 0.5);
}

TEST(FrameStats, RoundTripsThroughJson) {
  const FrameStats a = sample(2);
  const nlohmann::json j = a;
  const FrameStats b = j.get<FrameStats>();
  EXPECT_EQ(nlohmann::json(b), j);
  EXPECT_EQ(b.files, a.files);
  EXPECT_DOUBLE_EQ(b.solverSeconds(), 0.5);  // wall 0.75 less output 0.25
}

TEST(FrameStats, AMissingKeyIsNamed) {
  nlohmann::json j = sample(1);
  j.erase("kinetic_energy");
  try {
    (void)j.get<FrameStats>();
    FAIL() << "expected an error";
  } catch (const nlohmann::json::exception& e) {
    EXPECT_NE(std::string(e.what()).find("kinetic_energy"), std::string::npos) << e.what();
  }
}

TEST(StatsLog, LastLineOfAFrameWinsAndATornLineIsReported) {
  testing::TempDir dir;
  const auto file = dir / "stats.jsonl";
  for (int f : {0, 1, 2})
    appendStats(file, sample(f));
  FrameStats again = sample(1);  // frame 1 recomputed after a hard kill
  again.particles = 999;
  appendStats(file, again);
  std::ofstream(file, std::ios::app) << R"({"frame": 3, "ti)";  // killed mid-append

  const StatsLog log = readStatsLog(file);
  ASSERT_EQ(log.frames.size(), 3u);
  for (int f = 0; f < 3; ++f)
    EXPECT_EQ(log.frames[f].frame, f);
  EXPECT_EQ(log.frames[1].particles, 999u);
  ASSERT_EQ(log.unreadLines.size(), 1u);
  EXPECT_EQ(log.unreadLines[0].rfind("line 5: ", 0), 0u) << log.unreadLines[0];

  truncateStatsLog(file, 1);
  const StatsLog kept = readStatsLog(file);
  ASSERT_EQ(kept.frames.size(), 2u);
  EXPECT_EQ(kept.frames[1].particles, 999u);
  EXPECT_TRUE(kept.unreadLines.empty());
}

TEST(StatsLog, AMissingFileIsEmpty) {
  testing::TempDir dir;
  const StatsLog log = readStatsLog(dir / "none.jsonl");
  EXPECT_TRUE(log.frames.empty());
  EXPECT_TRUE(log.unreadLines.empty());
}

}  // namespace
}  // namespace nbflip
