#pragma once
// Small simulated runs whose frame files the output tests read back, as a user's tools would.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "solver/io/SurfaceMesh.h"
#include "solver/scene/Scene.h"
#include "solver/sim/Simulation.h"
#include "tests/io/IoTestUtil.h"
#include "tests/solver/SolverTestScenes.h"

namespace nbflip::testing {

/// A closed tank with an open top, one liquid box, every frame output on.
inline Scene outputScene(const Vec3d& size, int resolution, const Vec3d& lo, const Vec3d& hi,
                         int frames) {
  Scene s;
  s.name = "outputs";
  s.domain.max = size;
  s.domain.resolution = resolution;
  s.time.fps = 30;
  s.time.duration = frames / 30.0;
  s.fluids.push_back({box(lo, hi), Vec3d::Zero()});
  s.output.surfaceVdb = true;
  s.output.velocityInSurface = true;
  s.output.surfaceMesh = MeshFormat::Obj;
  s.output.fieldsH5 = true;
  s.output.particlesH5 = true;
  s.output.previewPng = false;
  s.output.checkpointEvery = 0;
  return s;
}

/// The stats of every frame a run reported.
struct StatsRecorder : SimulationObserver {
  std::vector<FrameStats> frames;
  void onFrame(const FrameStats& stats, int) override { frames.push_back(stats); }
};

/// Scratch directories are the io tests' (removed when the test ends).
using RunDir = TempDir;

inline std::vector<FrameStats> runScene(const Scene& scene, const std::filesystem::path& out,
                                        bool resume = false) {
  RunOptions options;
  options.outDir = out;
  options.resume = resume;
  StatsRecorder recorder;
  runSimulation(scene, options, &recorder);
  return recorder.frames;
}

/// An OBJ as we write it (v, vn, f a//a b//b c//c), read back.
inline SurfaceMesh readObj(const std::filesystem::path& path) {
  SurfaceMesh mesh;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string tag;
    s >> tag;
    if (tag == "v") {
      Vec3f p;
      s >> p.x() >> p.y() >> p.z();
      mesh.points.push_back(p);
    } else if (tag == "f") {
      std::array<std::uint32_t, 3> t{};
      for (auto& v : t) {
        std::string corner;
        s >> corner;
        v = static_cast<std::uint32_t>(std::stoul(corner.substr(0, corner.find('/')))) - 1;
      }
      mesh.triangles.push_back(t);
    }
  }
  return mesh;
}

/// Runs `command` through the shell; its exit code and output.
inline std::pair<int, std::string> shell(const std::string& command) {
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  std::string out;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, pipe))
    out.append(buf, n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

inline bool haveProgram(const std::string& name) {
  return shell("command -v " + name + " >/dev/null").first == 0;
}

}  // namespace nbflip::testing
