// `nbflip compare`: FLIP and NB-FLIP on the same scene, each as a child `nbflip run` process, then
// a report (report.json, report.md, PNG plots) of particles, solver time, energy, volume, memory
// and, on request, a resolution scaling study.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "solver/scene/Scene.h"

namespace nbflip {

struct CompareSettings {
  std::filesystem::path scenePath;  ///< as given; the children read it again
  std::filesystem::path outDir;
  int frames = 0;      ///< 0: the scene's own duration
  int resolution = 0;  ///< 0: the scene's own resolution
  int threads = 0;     ///< 0: all cores (the children's default)
  /// The validated scene of the main comparison (overrides applied); its name, grid and frame
  /// count head the report.
  Scene scene;
  /// The scaling study: one validated scene per resolution (frames = scalingFrames), ascending.
  /// Empty: no study.
  std::vector<Scene> scalingScenes;
  int scalingFrames = 6;
};

/// Runs the comparison and writes the report into settings.outDir. Returns the process exit code:
/// 0, or 1 when a child run fails (the message names the method and the child's exit status;
/// what was written so far stays on disk).
int runCompare(const CompareSettings& settings);

/// The resolutions a --scaling list may hold.
inline constexpr int kScalingMin = 8, kScalingMax = 512;
/// The list as a whole (CLI11 has split it at the commas and checked each item's range): no
/// repeats and at least two, to fit an exponent. Sorts it ascending; returns the error or "".
std::string checkScalingList(std::vector<int>& resolutions);

/// Least-squares slope k of log y = k log x + c: the growth exponent of y ~ x^k. Needs at least
/// two distinct x and every x, y > 0 (else NaN).
double fitPowerLawExponent(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace nbflip
