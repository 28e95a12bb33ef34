// nbflip-bench: seconds per frame and per phase for each method on a scene, as one table.
//   nbflip-bench [--scene FILE] [--resolution N] [--frames N] [--warmup N] [--threads N]
//                [--methods flip,nbflip,...]
// Frames are simulated without writing outputs; the first --warmup frames are not timed.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <tbb/task_arena.h>
#include <CLI/CLI.hpp>

#include "benchmarks/BenchScenes.h"
#include "solver/LiquidSolver.h"

using namespace nbflip;

int main(int argc, char** argv) {
  CLI::App app{"nbflip-bench: time per frame and per phase, per method"};
  std::string scenePath = bench::examplePath("basin_dam");
  int resolution = 64, frames = 5, warmup = 1, threads = 0;
  std::string methods = "flip,nbflip";
  app.add_option("--scene", scenePath, "scene JSON file");
  app.add_option("--resolution", resolution, "cells along the longest side");
  app.add_option("--frames", frames, "timed frames");
  app.add_option("--warmup", warmup, "untimed frames first");
  app.add_option("--threads", threads, "threads (0 = all cores)");
  app.add_option("--methods", methods, "comma-separated: pic,flip,apic,nbflip");
  CLI11_PARSE(app, argc, argv);

  Scene base;
  try {
    base = bench::loadScene(scenePath);
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 2;
  }

  std::printf("scene %s, resolution %d, %d timed frames after %d warm-up, %s threads\n",
              base.name.c_str(), resolution, frames, warmup,
              threads > 0 ? std::to_string(threads).c_str() : "all");
  std::printf("%-7s %10s %9s %10s %9s %8s  phases (s/frame)\n", "method", "particles", "substeps",
              "s/frame", "s/substep", "pcg_it");
  std::stringstream methodList(methods);
  std::string name;
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  while (std::getline(methodList, name, ',')) {
    const auto method = parseMethod(name);
    if (!method) {
      std::cerr << "unknown method " << name << "\n";
      return 2;
    }
    Scene scene = base;
    scene.solver.method = *method;
    scene.domain.resolution = resolution;
    arena.execute([&] {
      LiquidSolver solver(scene, bench::builtinShapes());
      solver.initialize();
      const double dtFrame = 1.0 / scene.time.fps;
      int frame = 0;
      for (; frame < warmup; ++frame)
        solver.advanceTo((frame + 1) * dtFrame);
      solver.timer().reset();
      int substeps = 0, pcg = 0;
      const auto t0 = std::chrono::steady_clock::now();
      for (int f = 0; f < frames; ++f, ++frame) {
        const FrameAdvance adv = solver.advanceTo((frame + 1) * dtFrame);
        substeps += adv.substeps;
        pcg = std::max(pcg, adv.maxPcgIterations);
      }
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::printf("%-7s %10zu %9.1f %10.3f %9.3f %8d ", name.c_str(), solver.particles().size(),
                  static_cast<double>(substeps) / frames, seconds / frames,
                  seconds / std::max(substeps, 1), pcg);
      for (const auto& [phase, s] : solver.timer().seconds())
        std::printf(" %s=%.3f", phase.c_str(), s / frames);
      std::printf("\n");
    });
  }
  return 0;
}
