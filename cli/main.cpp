// nbflip: run, compare, validate and mesh-to-SDF from the command line (docs/ARCHITECTURE.md
// section 2). Exit codes: 0 ok, 2 bad input, 1 failure.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "cli/Compare.h"
#include "solver/errors/Errors.h"
#include "solver/LiquidSolver.h"
#include "solver/shapes/MeshSdf.h"
#include "solver/shapes/MeshSdfFile.h"
#include "solver/shapes/Shape.h"
#include "solver/scene/SceneJson.h"
#include "solver/sim/Simulation.h"

namespace fs = std::filesystem;
using namespace nbflip;

namespace {

/// A scene is a few kilobytes; nbflipd takes bodies of a few megabytes. Past this the file is
/// not a scene, and reading it whole would only cost memory.
constexpr std::size_t kMaxSceneFileBytes = 16u << 20;

/// The text of a scene file, or the reason it cannot be one. Opened without blocking and
/// checked before a byte is read: a FIFO would block the read forever and /dev/zero never ends.
std::optional<std::string> readSceneFile(const fs::path& path, std::string& error) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    error = "cannot read scene file " + path.string() + ": " + std::strerror(errno);
    return std::nullopt;
  }
  struct stat st {};
  std::optional<std::string> text;
  if (::fstat(fd, &st) != 0) {
    error = "cannot stat scene file " + path.string() + ": " + std::strerror(errno);
  } else if (!S_ISREG(st.st_mode)) {
    error = "scene file " + path.string() +
            " is not a regular file (a directory, device, FIFO or socket); give a JSON file";
  } else if (static_cast<std::uintmax_t>(st.st_size) > kMaxSceneFileBytes) {
    error = "scene file " + path.string() + " is " + std::to_string(st.st_size) +
            " bytes, more than the " + std::to_string(kMaxSceneFileBytes) + " a scene may have";
  } else {
    // Bounded even if the file grows while it is read.
    std::string buffer(kMaxSceneFileBytes + 1, '\0');
    std::size_t size = 0;
    for (;;) {
      const ssize_t n = ::read(fd, buffer.data() + size, buffer.size() - size);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        error = "cannot read scene file " + path.string() + ": " + std::strerror(errno);
        break;
      }
      size += static_cast<std::size_t>(n);
      if (n == 0 || size == buffer.size()) break;
    }
    if (error.empty() && size > kMaxSceneFileBytes) {
      error = "scene file " + path.string() + " grew past " + std::to_string(kMaxSceneFileBytes) +
              " bytes while it was read";
    } else if (error.empty()) {
      buffer.resize(size);
      text = std::move(buffer);
    }
  }
  ::close(fd);
  return text;
}

void printProblems(const fs::path& path, const std::vector<SceneError>& errors) {
  std::cerr << path.string() << ": " << errors.size() << " problem"
            << (errors.size() == 1 ? "" : "s") << "\n";
  for (const SceneError& e : errors)
    std::cerr << "  " << (e.pointer.empty() ? "(document)" : e.pointer) << ": " << e.reason << "\n";
}

/// Reads and validates a scene file, printing every problem; nullopt on any error.
std::optional<Scene> loadScene(const fs::path& path, const SceneOverrides& overrides = {}) {
  std::string error;
  const std::optional<std::string> text = readSceneFile(path, error);
  if (!text) {
    std::cerr << "error: " << error << "\n";
    return std::nullopt;
  }
  SceneParseResult r = parseSceneText(*text);
  if (r.ok()) {
    std::vector<SceneError> more = applyOverrides(*r.scene, overrides);
    r.errors.insert(r.errors.end(), more.begin(), more.end());
  }
  if (!r.ok()) {
    printProblems(path, r.errors);
    return std::nullopt;
  }
  return r.scene;
}

/// Mesh names in a CLI scene (builtin names aside): a path relative to the scene file.
MeshLocator sceneRelativeLocator(const fs::path& scenePath) {
  const fs::path base = fs::absolute(scenePath).parent_path();
  return [base](const std::string& name) -> fs::path {
    const fs::path p = fs::path(name).is_absolute() ? fs::path(name) : base / name;
    if (!fs::is_regular_file(p))
      throw BadInput("mesh file \"" + name + "\" not found (looked for " + p.string() + ")");
    return p;
  };
}

std::string formatSeconds(double s) {
  if (!std::isfinite(s) || s < 0) return "--:--";
  const long t = std::lround(s);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%02ld:%02ld", t / 60, t % 60);
  return buf;
}

/// Progress on stderr: one updating line on a terminal, one line per frame otherwise.
class StderrProgress : public SimulationObserver {
 public:
  explicit StderrProgress(bool quiet) : quiet_(quiet), tty_(isatty(STDERR_FILENO)) {}

  void onStart(int firstFrame, int frameCount) override {
    first_ = firstFrame;
    start_ = std::chrono::steady_clock::now();
    if (!quiet_ && firstFrame > 1)
      std::cerr << "resuming at frame " << firstFrame << "/" << frameCount << "\n";
  }
  void onFrame(const FrameStats& st, int frameCount) override {
    if (quiet_ || st.frame == 0) return;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const int done = st.frame - first_ + 1;
    const double eta = done > 0 ? elapsed / done * (frameCount - st.frame) : -1.0;
    char line[256];
    std::snprintf(line, sizeof line,
                  "frame %d/%d  t=%.3fs  particles=%zu  substeps=%d  pcg=%d  %.2fs/frame  ETA %s",
                  st.frame, frameCount, st.time, st.particles, st.substeps, st.pcgIterations,
                  st.wallSeconds, formatSeconds(eta).c_str());
    if (tty_)
      std::cerr << "\r\033[K" << line << (st.frame == frameCount ? "\n" : "") << std::flush;
    else
      std::cerr << line << "\n";
  }

 private:
  bool quiet_, tty_;
  int first_ = 1;
  std::chrono::steady_clock::time_point start_;
};

/// The shapes of every mesh the scene names, checked as a run builds them (file found, parsed,
/// within the limits, SDF grid within range) but without building the grids: each problem with
/// the pointer of its "mesh" key. Builtin names are checked like any other.
std::vector<SceneError> meshProblems(const Scene& scene, const fs::path& scenePath) {
  const ShapeBuildOptions opt =
      LiquidSolver::shapeOptions(scene, ShapeBuildOptions{sceneRelativeLocator(scenePath)});
  std::vector<SceneError> problems;
  const auto check = [&](const ShapeSettings& shape, const std::string& pointer) {
    if (shape.kind != ShapeKind::Mesh) return;
    try {
      checkMeshShape(shape, opt);
    } catch (const BadInput& e) {
      problems.push_back({pointer, e.what()});
    }
  };
  const auto each = [&](const auto& list, const char* key) {
    for (std::size_t i = 0; i < list.size(); ++i)
      check(list[i].shape, std::string("/") + key + "/" + std::to_string(i) + "/mesh");
  };
  each(scene.fluids, "fluids");
  each(scene.emitters, "emitters");
  each(scene.obstacles, "obstacles");
  return problems;
}

int validateCommand(const fs::path& scenePath) {
  const std::optional<Scene> scene = loadScene(scenePath);
  if (!scene) return kExitBadInput;
  if (const auto problems = meshProblems(*scene, scenePath); !problems.empty()) {
    printProblems(scenePath, problems);
    return kExitBadInput;
  }
  const GridGeometry g = scene->domain.geometry();
  std::cout << scenePath.string() << ": ok (" << g.cells.x() << "x" << g.cells.y() << "x"
            << g.cells.z() << " cells, " << scene->time.frameCount() << " frames, "
            << toString(scene->solver.method) << ")\n";
  return kExitOk;
}

int runCommand(const fs::path& scenePath, const fs::path& outDir, const SceneOverrides& o,
               int threads, bool resume, bool quiet) {
  if (outDir.empty()) {
    std::cerr << "error: --out must name a directory (got an empty path)\n";
    return kExitBadInput;
  }
  const std::optional<Scene> scene = loadScene(scenePath, o);
  if (!scene) return kExitBadInput;
  RunOptions opt;
  opt.outDir = outDir;
  opt.resume = resume;
  opt.threads = threads;
  opt.meshLocator = sceneRelativeLocator(scenePath);
  StderrProgress progress(quiet);
  const RunSummary s = runSimulation(*scene, opt, &progress);
  if (!quiet)
    std::cerr << "done: " << s.framesDone << " frames in " << formatSeconds(s.wallSeconds) << " -> "
              << outDir.string() << "\n";
  return kExitOk;
}

/// Validates everything before any child starts: the scene as compared, the --scaling list and
/// the scene at every scaling resolution.
int compareCommand(CompareSettings s, const SceneOverrides& o, std::vector<int> scaling) {
  const std::optional<Scene> scene = loadScene(s.scenePath, o);
  if (!scene) return kExitBadInput;
  s.scene = *scene;
  if (!scaling.empty()) {
    if (const std::string error = checkScalingList(scaling); !error.empty()) {
      std::cerr << "error: " << error << "\n";
      return kExitBadInput;
    }
    for (const int r : scaling) {
      SceneOverrides at;
      at.frames = s.scalingFrames;
      at.resolution = r;
      const std::optional<Scene> sc = loadScene(s.scenePath, at);
      if (!sc) return kExitBadInput;
      s.scalingScenes.push_back(*sc);
    }
  }
  return runCompare(s);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"nbflip: Narrow Band FLIP liquid simulation"};
  app.require_subcommand(1);

  fs::path scenePath, outDir;
  int frames = 0, resolution = 0, threads = 0;
  std::string method;
  bool resume = false, quiet = false;
  auto* run = app.add_subcommand("run", "simulate a scene into an output directory");
  run->add_option("scene", scenePath, "scene JSON file")->required();
  run->add_option("--out", outDir, "output directory")->required();
  run->add_option("--frames", frames, "number of frames (overrides time.duration)");
  run->add_option("--method", method, "pic | flip | apic | nbflip (overrides solver.method)");
  run->add_option("--resolution", resolution, "cells along the longest side");
  run->add_option("--threads", threads, "solver threads (default: all cores)")
      ->check(CLI::Range(1, 1024));
  run->add_flag("--resume", resume, "continue from DIR/checkpoint.h5");
  run->add_flag("--quiet", quiet, "no progress on stderr");

  CompareSettings cmp;
  std::vector<int> scaling;
  auto* compare = app.add_subcommand(
      "compare", "run FLIP and NB-FLIP on one scene and write a comparison report");
  compare->add_option("scene", cmp.scenePath, "scene JSON file")->required();
  compare->add_option("--out", cmp.outDir, "report directory")->required();
  compare->add_option("--frames", frames, "number of frames (overrides time.duration)");
  compare->add_option("--resolution", resolution, "cells along the longest side");
  compare->add_option("--threads", cmp.threads, "solver threads of each run (default: all cores)")
      ->check(CLI::Range(1, 1024));
  compare
      ->add_option("--scaling", scaling,
                   "also run both methods at these resolutions (e.g. 32,48,64,96,128; each "
                   "8..512, at least two) and fit seconds and memory ~ N^k")
      ->delimiter(',')
      ->check(CLI::Validator(
          [](std::string& item) -> std::string {
            int v = 0;
            if (!CLI::detail::lexical_cast(item, v))
              return "item \"" + item + "\" is not an integer";
            if (v < kScalingMin || v > kScalingMax)
              return "item \"" + item + "\" is outside " + std::to_string(kScalingMin) + ".." +
                     std::to_string(kScalingMax);
            return "";
          },
          "RESOLUTION"));
  compare->add_option("--scaling-frames", cmp.scalingFrames, "frames of each scaling run")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  compare->footer(
      "Runs `nbflip run SCENE --method flip` and `--method nbflip` as child processes (same "
      "scene, seed and settings) into DIR/flip and DIR/nbflip, then writes DIR/report.json "
      "(per-frame arrays, totals, NB-FLIP/FLIP ratios, the paper's numbers), DIR/report.md "
      "(headline, tables, plots) and DIR/{particles,seconds,kinetic_energy,volume}.png. A "
      "frame's solver seconds are wall_seconds - phase_seconds.output; frame 0 (the initial "
      "state) is left out of time means. With --scaling: DIR/scaling/<method>_<N>/ and "
      "DIR/scaling.png. Exit 0 ok, 2 bad input (nothing run), 1 a run failed.");

  fs::path validatePath;
  auto* validate = app.add_subcommand("validate", "check a scene file; print every problem");
  validate->add_option("scene", validatePath, "scene JSON file")->required();

  fs::path meshPath, sdfOut;
  double cellSize = 0.0;
  auto* sdf = app.add_subcommand("sdf", "triangle mesh -> signed distance field (OpenVDB)");
  sdf->add_option("mesh", meshPath, "OBJ, STL or PLY file, or builtin:bunny")->required();
  sdf->add_option("--cell-size", cellSize, "voxel size in mesh units")->required();
  sdf->add_option("--out", sdfOut, "output .vdb file")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitBadInput;
  }

  try {
    if (*validate) return validateCommand(validatePath);
    if (*sdf) {
      if (!(cellSize > 0.0) || !std::isfinite(cellSize)) {
        std::cerr << "error: --cell-size must be a positive number\n";
        return kExitBadInput;
      }
      writeMeshSdfVdb(locateMesh(meshPath.string(), nullptr), cellSize, sdfOut);
      return kExitOk;
    }
    // Given is given: --frames 0 is refused by applyOverrides, not taken for "not given".
    const CLI::App* command = *compare ? compare : run;
    SceneOverrides o;
    if (command->count("--frames") > 0) o.frames = frames;
    if (command->count("--resolution") > 0) o.resolution = resolution;
    if (*compare) {
      if (cmp.outDir.empty()) {
        std::cerr << "error: --out must name a directory (got an empty path)\n";
        return kExitBadInput;
      }
      cmp.frames = frames;
      cmp.resolution = resolution;
      return compareCommand(cmp, o, scaling);
    }
    if (!method.empty()) {
      o.method = parseMethod(method);
      if (!o.method) {
        std::cerr << "error: --method must be one of pic, flip, apic, nbflip (got \"" << method
                  << "\")\n";
        return kExitBadInput;
      }
    }
    return runCommand(scenePath, outDir, o, threads, resume, quiet);
  } catch (const std::exception& e) {
    // The type says whose the problem is (solver/errors/Errors.h): 2 bad input, 1 failure.
    std::cerr << "\nerror: " << e.what() << "\n";
    return exitCodeFor(e);
  }
}
