// The nbflip command as a user runs it: exit codes, messages, output files, resume, crash safety.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/support/TempDir.h"

namespace fs = std::filesystem;

namespace {

const std::string kNbflip = std::string(NBFLIP_BINARY_DIR) + "/cli/nbflip";

struct Result {
  int exitCode;
  std::string output;  // stdout + stderr
};

Result run(const std::string& args) {
  const std::string cmd = kNbflip + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t n = fread(buf.data(), 1, buf.size(), pipe))
    out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

class CliTest : public ::testing::Test {
 protected:
  fs::path writeScene(const std::string& name, const std::string& json) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << json;
    return p;
  }
  /// A 16-cell dam break (16 x 16 x 4 cells), fast enough for a unit test.
  fs::path smallDamBreak(const std::string& extraOutput = "") {
    return writeScene("dam.json", R"({
      "name": "small_dam",
      "domain": {"min": [0, 0, 0], "max": [1, 1, 0.25], "resolution": 16},
      "time": {"duration": 0.2, "fps": 30},
      "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.25, 0.5, 0.25]}],
      "output": {"checkpoint_every": 3)" +
                                      extraOutput + R"(}
    })");
  }
  /// `nbflip run SCENE --quiet --frames N --out DIR` plus `extra`; the exit code.
  static int runQuietly(const fs::path& scene, int frames, const fs::path& out,
                        const std::string& extra = "") {
    return run("run " + scene.string() + " --quiet --frames " + std::to_string(frames) + " --out " +
               out.string() + extra)
        .exitCode;
  }
  static std::vector<nlohmann::json> stats(const fs::path& dir) {
    std::vector<nlohmann::json> lines;
    std::ifstream in(dir / "stats.jsonl");
    std::string line;
    while (std::getline(in, line))
      lines.push_back(nlohmann::json::parse(line));
    return lines;
  }

  nbflip::testing::TempDir tmp_;
  const fs::path& dir_ = tmp_.path();
};

TEST_F(CliTest, ValidateAcceptsTheExampleScenes) {
  for (const char* name : {"dam_break", "drop", "basin_dam"}) {
    const Result r = run("validate " + std::string(NBFLIP_SOURCE_DIR) + "/client_examples/scenes/" +
                         name + ".json");
    EXPECT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("ok"), std::string::npos) << r.output;
  }
}

TEST_F(CliTest, ValidatePrintsEveryProblemWithItsPointerAndExits2) {
  const fs::path p = writeScene("bad.json", R"({
    "domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 2, "resolutoin": 3},
    "time": {"duration": 1, "fps": -5},
    "fluids": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": -1}]
  })");
  const Result r = run("validate " + p.string());
  EXPECT_EQ(r.exitCode, 2);
  for (const char* pointer :
       {"/domain/resolution", "/domain/resolutoin", "/time/fps", "/fluids/0/radius"})
    EXPECT_NE(r.output.find(pointer), std::string::npos) << pointer << " missing in\n" << r.output;
}

TEST_F(CliTest, BadArgumentsAndMissingFilesExit2) {
  EXPECT_EQ(run("validate " + (dir_ / "missing.json").string()).exitCode, 2);
  EXPECT_EQ(run("run " + smallDamBreak().string()).exitCode, 2);  // no --out
  EXPECT_EQ(run("run " + smallDamBreak().string() + " --out " + dir_.string() + "/o --method foo")
                .exitCode,
            2);
  EXPECT_EQ(run("frobnicate").exitCode, 2);
  const Result sdf = run("sdf " + (dir_ / "nope.obj").string() + " --cell-size 0.1 --out " +
                         (dir_ / "x.vdb").string());
  EXPECT_EQ(sdf.exitCode, 2);
  EXPECT_NE(sdf.output.find("nope.obj"), std::string::npos) << sdf.output;
}

TEST_F(CliTest, ExitCodesFollowTheErrorType) {
  // A unit cube: 8 corners, 12 outward triangles.
  const fs::path cube = writeScene("cube.obj", R"(v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 2 3 7
f 2 7 6
f 3 4 8
f 3 8 7
f 4 1 5
f 4 5 8
)");
  const std::string sdf = "sdf " + cube.string() + " --cell-size 0.1 --out ";
  ASSERT_EQ(run(sdf + (dir_ / "cube.vdb").string()).exitCode, 0);
  EXPECT_TRUE(fs::is_regular_file(dir_ / "cube.vdb"));
  // The input is fine, the output cannot be written: a failure (1), not bad input (2).
  const Result noFolder = run(sdf + (dir_ / "cube.obj" / "x.vdb").string());
  EXPECT_EQ(noFolder.exitCode, 1) << noFolder.output;
  EXPECT_NE(noFolder.output.find("output folder"), std::string::npos) << noFolder.output;
  fs::create_directories(dir_ / "taken.vdb");  // a folder where the file should go
  const Result taken = run(sdf + (dir_ / "taken.vdb").string());
  EXPECT_EQ(taken.exitCode, 1) << taken.output;
  EXPECT_NE(taken.output.find("cannot write"), std::string::npos) << taken.output;
  // Inputs the user can fix: 2.
  EXPECT_EQ(run("sdf builtin:teapot --cell-size 0.1 --out " + (dir_ / "t.vdb").string()).exitCode,
            2);
  const fs::path missingMesh = writeScene("mesh.json", R"({
      "domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 8},
      "time": {"duration": 0.1, "fps": 10},
      "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 0.5]}],
      "obstacles": [{"shape": "mesh", "mesh": "no_such_mesh.obj"}]
    })");
  const Result run2 =
      run("run " + missingMesh.string() + " --quiet --out " + (dir_ / "m").string());
  EXPECT_EQ(run2.exitCode, 2) << run2.output;
  EXPECT_NE(run2.output.find("no_such_mesh.obj"), std::string::npos) << run2.output;
}

TEST_F(CliTest, RunWritesTheContractOutputs) {
  const fs::path out = dir_ / "out";
  const Result r =
      run("run " + smallDamBreak().string() + " --out " + out.string() + " --frames 4 --threads 2");
  ASSERT_EQ(r.exitCode, 0) << r.output;
  EXPECT_NE(r.output.find("frame 4/4"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ETA"), std::string::npos);

  const auto scene = nlohmann::json::parse(std::ifstream(out / "scene.json"));
  EXPECT_EQ(scene["solver"]["method"], "nbflip");  // defaults filled in
  EXPECT_EQ(scene["solver"]["particles_per_cell"], 8);

  const auto lines = stats(out);
  ASSERT_EQ(lines.size(), 5u);  // frames 0..4
  for (std::size_t f = 0; f < lines.size(); ++f) {
    const auto& l = lines[f];
    EXPECT_EQ(l["frame"], static_cast<int>(f));
    for (const char* key :
         {"time", "particles", "liquid_volume", "kinetic_energy", "substeps", "pcg_iterations",
          "pcg_residual", "wall_seconds", "phase_seconds", "bytes_written"})
      EXPECT_TRUE(l.contains(key)) << key;
    char name[64];
    std::snprintf(name, sizeof name, "frames/surface_%04zu.vdb", f);
    EXPECT_TRUE(fs::exists(out / name)) << name;
  }
  EXPECT_NEAR(lines[4]["time"].get<double>(), 4.0 / 30.0, 1e-12);
  EXPECT_TRUE(lines[4]["phase_seconds"].contains("pressure"));
  EXPECT_GT(lines[4]["pcg_iterations"].get<int>(), 0);
  EXPECT_LT(lines[4]["pcg_residual"].get<double>(), 1e-6);
  EXPECT_TRUE(fs::exists(out / "checkpoint.h5"));

  const Result quiet =
      run("run " + smallDamBreak().string() + " --out " + out.string() + " --frames 1 --quiet");
  EXPECT_EQ(quiet.exitCode, 0);
  EXPECT_EQ(quiet.output, "");
}

TEST_F(CliTest, ResumedRunMatchesAnUninterruptedOne) {
  const fs::path scene = smallDamBreak();
  const fs::path whole = dir_ / "whole", split = dir_ / "split";
  ASSERT_EQ(runQuietly(scene, 6, whole), 0);
  ASSERT_EQ(runQuietly(scene, 3, split), 0);
  const Result resumed =
      run("run " + scene.string() + " --frames 6 --resume --out " + split.string());
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("resuming at frame 4"), std::string::npos) << resumed.output;

  const auto a = stats(whole), b = stats(split);
  ASSERT_EQ(a.size(), 7u);
  ASSERT_EQ(b.size(), 7u);
  for (int f = 4; f <= 6; ++f) {
    EXPECT_EQ(a[f]["particles"], b[f]["particles"]) << "frame " << f;
    EXPECT_EQ(a[f]["substeps"], b[f]["substeps"]) << "frame " << f;
    EXPECT_NEAR(a[f]["liquid_volume"].get<double>(), b[f]["liquid_volume"].get<double>(), 1e-9);
    EXPECT_NEAR(a[f]["kinetic_energy"].get<double>(), b[f]["kinetic_energy"].get<double>(),
                1e-6 * a[f]["kinetic_energy"].get<double>());
  }
}

TEST_F(CliTest, FramesFinishedAfterTheCheckpointStayAsTheyWereOnResume) {
  // Checkpoints are written in the background, so a hard kill can leave the newest checkpoint
  // behind frames whose files and stats lines are already out. Those frames are recomputed on
  // resume but must not be rewritten: a VDB file differs on every write (its header has a UUID).
  const fs::path scene = smallDamBreak();
  const fs::path whole = dir_ / "whole", split = dir_ / "split";
  ASSERT_EQ(runQuietly(scene, 6, whole), 0);
  ASSERT_EQ(runQuietly(scene, 3, split), 0);
  const fs::path saved = dir_ / "checkpoint_frame3.h5";
  fs::copy_file(split / "checkpoint.h5", saved);
  ASSERT_EQ(runQuietly(scene, 5, split, " --resume"), 0);
  const auto bytes = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  std::map<std::string, std::string> kept;
  for (const auto& e : fs::directory_iterator(split / "frames")) {
    const std::string name = e.path().filename().string();
    if (name.find("_0004.") != std::string::npos || name.find("_0005.") != std::string::npos)
      kept[name] = bytes(e.path());
  }
  ASSERT_GE(kept.size(), 4u);  // at least surface VDB and preview of frames 4 and 5
  const auto linesBefore = stats(split);
  ASSERT_EQ(linesBefore.size(), 6u);

  // As if killed while the checkpoint of frame 5 was still being written.
  fs::copy_file(saved, split / "checkpoint.h5", fs::copy_options::overwrite_existing);
  const Result resumed =
      run("run " + scene.string() + " --frames 6 --resume --out " + split.string());
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("resuming at frame 4"), std::string::npos) << resumed.output;

  for (const auto& [name, content] : kept)
    EXPECT_TRUE(bytes(split / "frames" / name) == content) << name << " was rewritten";
  const auto a = stats(whole), b = stats(split);
  ASSERT_EQ(b.size(), 7u);
  for (int f = 4; f <= 5; ++f)
    EXPECT_EQ(b[f], linesBefore[f]) << "stats line of frame " << f << " changed";
  // The state after the recomputed frames is exact: frame 6 is what the uninterrupted run has.
  EXPECT_EQ(a[6]["particles"], b[6]["particles"]);
  EXPECT_EQ(a[6]["substeps"], b[6]["substeps"]);
  EXPECT_EQ(a[6]["liquid_volume"], b[6]["liquid_volume"]);
  EXPECT_EQ(a[6]["kinetic_energy"], b[6]["kinetic_energy"]);
}

TEST_F(CliTest, AKilledRunLeavesOnlyCompleteFilesUnderFinalNames) {
  const fs::path out = dir_ / "killed";
  const fs::path scene = writeScene("long.json", R"({
    "domain": {"min": [0, 0, 0], "max": [1, 1, 0.25], "resolution": 32},
    "time": {"duration": 5, "fps": 30},
    "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.25, 0.5, 0.25]}],
    "output": {"fields_h5": true, "particles_h5": true, "velocity_vdb": true, "checkpoint_every": 1}
  })");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(kNbflip.c_str(), kNbflip.c_str(), "run", scene.c_str(), "--out", out.c_str(), "--quiet",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run finished before it could be killed";

  // Every line of stats.jsonl is a whole JSON object, and every file it lists is complete.
  std::ifstream in(out / "stats.jsonl");
  std::string line;
  int frames = 0;
  while (std::getline(in, line)) {
    const auto j = nlohmann::json::parse(line);  // throws on a torn line
    ++frames;
    for (const auto& f : j["files"])
      ASSERT_TRUE(fs::exists(out / f.get<std::string>()));
  }
  EXPECT_GE(frames, 2);
  for (const auto& entry : fs::directory_iterator(out / "frames")) {
    const std::string name = entry.path().filename().string();
    if (name.front() == '.') continue;  // a temporary, never a final name
    std::ifstream f(entry.path(), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(f)), {});
    ASSERT_GT(bytes.size(), 0u) << name;
    const fs::path ext = entry.path().extension();
    if (ext == ".png") {
      EXPECT_EQ(bytes.substr(bytes.size() - 8, 4), "IEND") << name;
    } else if (ext == ".obj") {
      EXPECT_EQ(bytes.back(), '\n') << name;
    } else {
      EXPECT_GT(bytes.size(), 64u) << name;
    }
  }
  // The checkpoint of the last complete frame resumes.
  const Result resumed = run("run " + scene.string() + " --frames " + std::to_string(frames + 1) +
                             " --resume --quiet --out " + out.string());
  EXPECT_EQ(resumed.exitCode, 0) << resumed.output;
}

}  // namespace
