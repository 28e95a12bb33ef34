// The nbflip command as a user runs it: exit codes, messages, output files, resume, crash safety.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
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

/// `sh -c command`, its stdout + stderr and exit code (-1 when a signal ended it).
Result runShell(const std::string& cmd) {
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t n = fread(buf.data(), 1, buf.size(), pipe))
    out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

Result run(const std::string& args) {
  // A command that would hang (a blocking read) fails its test instead, with code 124.
  return runShell("timeout 60 " + kNbflip + " " + args + " 2>&1");
}

/// run() on a disk that is full after `kilobytes` per file: RLIMIT_FSIZE (ulimit -f) with
/// SIGXFSZ ignored, so a write past it fails with EFBIG as on a full disk, without root.
Result runOnAFullDisk(int kilobytes, const std::string& args) {
  return runShell("bash -c \"trap '' XFSZ; ulimit -f " + std::to_string(kilobytes) +
                  "; exec timeout 60 " + kNbflip + " " + args + "\" 2>&1");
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

// issue 13, problem 1: a fluid at 4e38 m/s (beyond float) passed validate and crashed the run
// with SIGSEGV; it is bad input now, refused by validate and run alike with the field named.
TEST_F(CliTest, ASceneBeyondTheBoundsIsRefusedByValidateAndRun) {
  for (const char* speed : {"4e38", "1e100"}) {
    SCOPED_TRACE(speed);
    const fs::path p = writeScene("fast.json", std::string(R"({
      "domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 8},
      "time": {"duration": 0.1, "fps": 10},
      "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 0.5],
                  "velocity": [)") + speed + R"(, 0, 0]}]})");
    const Result v = run("validate " + p.string());
    EXPECT_EQ(v.exitCode, 2) << v.output;
    EXPECT_NE(v.output.find("/fluids/0/velocity/0: must be a number between -1000 and 1000"),
              std::string::npos)
        << v.output;
    const Result r = run("run " + p.string() + " --quiet --out " + (dir_ / "fast").string());
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_NE(r.output.find("/fluids/0/velocity/0"), std::string::npos) << r.output;
  }
  const fs::path far = writeScene("far.json", R"({
      "domain": {"min": [0, 0, 0], "max": [1e308, 1, 1]}, "gravity": [0, -1e308, 0],
      "time": {"duration": 0.1, "fps": 10},
      "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 0.5]}]})");
  const Result v = run("validate " + far.string());
  EXPECT_EQ(v.exitCode, 2) << v.output;
  EXPECT_NE(v.output.find("/domain/max/0"), std::string::npos) << v.output;
  EXPECT_NE(v.output.find("/gravity/1"), std::string::npos) << v.output;
}

// Every bound at once, at its edge: the run completes its frames (it may be a wild flow, but
// it never crashes, and it stays finite).
TEST_F(CliTest, ASceneAtTheBoundsRunsWithoutCrashing) {
  const fs::path p = writeScene("edge.json", R"({
    "domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 8},
    "gravity": [1000, -1000, 1000],
    "time": {"duration": 0.02, "fps": 100},
    "solver": {"density": 100000, "cfl": 20, "max_substeps": 1},
    "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 0.5],
                "velocity": [1000, -1000, 1000]}],
    "emitters": [{"shape": "sphere", "center": [0.5, 0.8, 0.5], "radius": 0.1,
                  "velocity": [-1000, -1000, -1000], "end": 100000}],
    "obstacles": [{"shape": "box", "min": [-0.1, -0.1, -0.1], "max": [0.1, 0.1, 0.1],
                   "transform": {"translate": [0.7, 0.3, 0.7], "rotate_deg": [36000, -36000, 0],
                                 "scale": [1, 1, 1]},
                   "motion": {"type": "linear", "velocity": [-1000, 1000, -1000],
                              "angular_velocity_deg": [36000, 36000, -36000]}}],
    "output": {"preview_png": false, "surface_mesh": "none", "checkpoint_every": 0}
  })");
  ASSERT_EQ(run("validate " + p.string()).exitCode, 0);
  const fs::path out = dir_ / "edge";
  const Result r = run("run " + p.string() + " --quiet --out " + out.string());
  ASSERT_EQ(r.exitCode, 0) << r.output;
  const auto lines = stats(out);
  ASSERT_EQ(lines.size(), 3u);
  for (const auto& l : lines)
    EXPECT_TRUE(std::isfinite(l["kinetic_energy"].get<double>())) << l.dump();
}

// issue 13, problem 7: validate says what run would say, with the same exit code, for every
// mesh the scene names (looked up relative to the scene file, as run does).
TEST_F(CliTest, ValidateChecksMeshesAsRunDoes) {
  fs::create_directories(dir_ / "meshes");
  std::ofstream(dir_ / "meshes" / "tri.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                                                "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";
  // A binary PLY whose header claims 300 million vertices in a few bytes.
  std::ofstream(dir_ / "meshes" / "lie.ply", std::ios::binary)
      << "ply\nformat binary_little_endian 1.0\nelement vertex 300000000\nproperty float x\n"
         "property float y\nproperty float z\nelement face 1\nproperty list uchar int v\n"
         "end_header\n"
      << std::string(40, '\0');
  const auto scene = [&](const std::string& mesh) {
    return writeScene("mesh.json", R"({
      "domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 8},
      "time": {"duration": 0.1, "fps": 10},
      "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 0.5]}],
      "obstacles": [{"shape": "mesh", "mesh": ")" +
                                       mesh + R"(", "transform": {"translate": [0.7, 0.5, 0.5],
                     "scale": 0.2}}]})");
  };
  struct Case {
    std::string mesh;
    int exit;
    std::string says;
  };
  const Case cases[] = {
      {"meshes/tri.obj", 0, "ok"},
      {"builtin:bunny", 0, "ok"},
      {"meshes/missing.obj", 2, "mesh file \"meshes/missing.obj\" not found"},
      {"builtin:teapot", 2, "unknown builtin mesh 'builtin:teapot'"},
      {"meshes/lie.ply", 2, "300000000 'vertex' entries"},
      {"meshes", 2, "not found"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.mesh);
    const fs::path p = scene(c.mesh);
    const Result v = run("validate " + p.string());
    EXPECT_EQ(v.exitCode, c.exit) << v.output;
    EXPECT_NE(v.output.find(c.says), std::string::npos) << v.output;
    if (c.exit != 0) {
      EXPECT_NE(v.output.find("/obstacles/0/mesh: "), std::string::npos) << v.output;
      // Run from another directory: the mesh is still looked up beside the scene.
      const Result r =
          run("run " + p.string() + " --quiet --frames 1 --out " + (dir_ / "out").string());
      EXPECT_EQ(r.exitCode, c.exit) << r.output;
      EXPECT_NE(r.output.find(c.says), std::string::npos) << r.output;
    }
  }
}

TEST_F(CliTest, AScenePathThatIsNotARegularFileIsRefusedUnread) {
  // /dev/zero never ends and a FIFO without a writer blocks a read forever: both are refused
  // from their type before a byte is read (`timeout` fails the test instead of hanging it).
  const fs::path fifo = dir_ / "scene.fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& path : {std::string("/dev/zero"), fifo.string(), dir_.string()}) {
    SCOPED_TRACE(path);
    const auto start = std::chrono::steady_clock::now();
    const Result v = run("validate " + path);
    EXPECT_EQ(v.exitCode, 2) << v.output;
    EXPECT_NE(v.output.find("is not a regular file"), std::string::npos) << v.output;
    const Result r = run("run " + path + " --quiet --out " + (dir_ / "o").string());
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 5.0);
  }
  const fs::path big = dir_ / "big.json";
  std::ofstream(big) << std::string(17u << 20, ' ');
  const Result v = run("validate " + big.string());
  EXPECT_EQ(v.exitCode, 2) << v.output;
  EXPECT_NE(v.output.find("more than the 16777216"), std::string::npos) << v.output;
}

TEST_F(CliTest, EmptyOutAndZeroOverridesAreErrors) {
  const fs::path scene = smallDamBreak();
  const Result noOut = run("run " + scene.string() + " --quiet --out ''");
  EXPECT_EQ(noOut.exitCode, 2) << noOut.output;
  EXPECT_NE(noOut.output.find("--out must name a directory"), std::string::npos) << noOut.output;
  EXPECT_FALSE(fs::exists("scene.json"));  // nothing written into the current directory
  const Result compare = run("compare " + scene.string() + " --out ''");
  EXPECT_EQ(compare.exitCode, 2) << compare.output;
  // --frames 0 is no frames, not "the scene's own": an error, as every other bad count.
  const Result zero =
      run("run " + scene.string() + " --quiet --frames 0 --out " + (dir_ / "zero").string());
  EXPECT_EQ(zero.exitCode, 2) << zero.output;
  EXPECT_NE(zero.output.find("--frames must be an integer between 1 and 100000 (got 0)"),
            std::string::npos)
      << zero.output;
  EXPECT_FALSE(fs::exists(dir_ / "zero"));
  const Result res =
      run("run " + scene.string() + " --quiet --resolution 0 --out " + (dir_ / "zero").string());
  EXPECT_EQ(res.exitCode, 2) << res.output;
  EXPECT_NE(res.output.find("--resolution must be an integer between 4 and 1024 (got 0)"),
            std::string::npos)
      << res.output;
}

// Every file of a run is written through our own checked writes: on a full disk the run stops
// with exit 1 and the file and reason named, and leaves no temporary behind. Before: HDF5 wrote
// its files itself, and a failed write left a file open that crashed the process at exit (the
// error, then HDF5's error stacks, then exit 139, at 24 and 48 kB); and OpenVDB's writer never
// checked its stream, so at 64 kB every surface_NNNN.vdb (80 kB) was cut at 64 kB, renamed
// into place, and the run exited 0.
TEST_F(CliTest, ARunOnAFullDiskStopsWithExit1AndTheReason) {
  const fs::path scene = smallDamBreak(
      R"(, "fields_h5": true, "particles_h5": true, "surface_vdb": true, "velocity_vdb": true)");
  for (const int kb : {8, 24, 48, 64}) {
    const fs::path out = dir_ / ("full" + std::to_string(kb));
    const Result r =
        runOnAFullDisk(kb, "run " + scene.string() + " --quiet --frames 6 --out " + out.string());
    EXPECT_EQ(r.exitCode, 1) << kb << " kB: " << r.output;
    EXPECT_NE(r.output.find("File too large"), std::string::npos) << kb << " kB: " << r.output;
    EXPECT_EQ(r.output.find("H5"), std::string::npos) << kb << " kB: " << r.output;
    for (const auto& e : fs::recursive_directory_iterator(out))
      EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  }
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
  // Killed once two frames are listed (not after a fixed time, which a slow machine or a
  // sanitizer build may not reach two frames in): the kill lands while later frames are written.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  for (;;) {
    std::ifstream stats(out / "stats.jsonl");
    const auto lines = std::count(std::istreambuf_iterator<char>(stats), {}, '\n');
    if (lines >= 2 || std::chrono::steady_clock::now() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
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
