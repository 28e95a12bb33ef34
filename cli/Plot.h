// Line plots to PNG files (PLplot, pngcairo device). A plain interface so the report code never
// sees the plotting library: series of (x, y) points with labels in, a PNG file out.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace nbflip {

/// One line of a plot: points (x[i], y[i]) drawn in order, named in the legend.
struct PlotSeries {
  std::string label;
  std::vector<double> x, y;
  bool dashed = false;
};

/// One set of axes. Labels are plain text; PLplot escapes such as "m#u3#d" (superscript) work.
struct PlotPanel {
  std::string title, xLabel, yLabel;
  std::vector<PlotSeries> series;
  /// Logarithmic axes: every value must then be > 0. Ticks fall on powers of two when the axis
  /// spans less than three decades (resolutions and seconds read well that way), else decades.
  bool logX = false, logY = false;
  bool markers = false;    ///< a symbol on every point (for series with few points)
  bool yFromZero = false;  ///< the y axis starts at 0 (counts and costs compare by their ratio)
};

/// Writes the panels side by side into one width x height PNG with a white background, a legend
/// per panel and grid lines. Non-finite points are skipped. Throws std::runtime_error naming the
/// file and the reason (no points, a non-positive value on a log axis, PLplot wrote nothing).
void writePlotPng(const std::filesystem::path& file, const std::vector<PlotPanel>& panels,
                  int width = 900, int height = 540);

}  // namespace nbflip
