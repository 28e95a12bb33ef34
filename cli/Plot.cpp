#include "cli/Plot.h"

#include <plplot/plplot.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace nbflip {

namespace {

// Colour map 0: background, axes, grid, then one colour per series (the first two tell the two
// methods apart for readers with red-green colour blindness too: blue and orange).
constexpr PLINT kBackground = 0, kInk = 1, kGrid = 2, kFirstSeriesColour = 3;
constexpr PLINT kRed[] = {255, 0, 215, 31, 255, 44, 148, 140};
constexpr PLINT kGreen[] = {255, 0, 215, 119, 127, 160, 103, 86};
constexpr PLINT kBlue[] = {255, 0, 215, 180, 14, 44, 189, 75};
constexpr int kColourCount = sizeof kRed / sizeof kRed[0];
constexpr int kSeriesColours = kColourCount - kFirstSeriesColour;

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return !(lo <= hi); }
};

/// Axis value as drawn: log axes are drawn linearly in log10 space.
double axisValue(double v, bool log) {
  return log ? std::log10(v) : v;
}

/// Pads the range by 5% each side (a flat range by a unit or 5% of its value) so that lines on
/// the border stay visible.
Range padded(Range r) {
  double span = r.hi - r.lo;
  if (span <= 0.0) span = r.lo != 0.0 ? std::abs(r.lo) * 0.1 : 1.0;
  r.lo -= 0.05 * span;
  r.hi += 0.05 * span;
  return r;
}

/// Tick spacing in log10 space: powers of two (log10 2) for spans under three decades, decades
/// beyond; 0 lets PLplot choose when the span is too short for even one power of two.
double logTick(const Range& r) {
  const double span = r.hi - r.lo;
  if (span > 3.0) return 1.0;
  if (span >= std::log10(2.0)) return std::log10(2.0);
  return 0.0;
}

/// Labels of a log axis as plain numbers (10^value), so 64 reads "64", not "10^1.806".
void logAxisLabel(PLINT /*axis*/, PLFLT value, PLCHAR_NC_VECTOR label, PLINT length,
                  PLPointer /*data*/) {
  std::snprintf(label, static_cast<std::size_t>(length), "%.4g", std::pow(10.0, value));
}

/// Draws one panel into the current subpage of panelWidth x panelHeight pixels.
void drawPanel(const PlotPanel& p, const std::filesystem::path& file, double panelWidth,
               double panelHeight) {
  Range xr, yr;
  std::vector<std::vector<PLFLT>> xs(p.series.size()), ys(p.series.size());
  for (std::size_t s = 0; s < p.series.size(); ++s) {
    const PlotSeries& ser = p.series[s];
    if (ser.x.size() != ser.y.size())
      throw std::runtime_error(file.string() + ": series \"" + ser.label + "\" has " +
                               std::to_string(ser.x.size()) + " x values but " +
                               std::to_string(ser.y.size()) + " y values");
    for (std::size_t i = 0; i < ser.x.size(); ++i) {
      const double x = ser.x[i], y = ser.y[i];
      if (!std::isfinite(x) || !std::isfinite(y)) continue;
      if ((p.logX && x <= 0.0) || (p.logY && y <= 0.0))
        throw std::runtime_error(file.string() + ": series \"" + ser.label +
                                 "\" has a value <= 0 on a logarithmic axis of \"" + p.title +
                                 "\"");
      xs[s].push_back(axisValue(x, p.logX));
      ys[s].push_back(axisValue(y, p.logY));
      xr.add(xs[s].back());
      yr.add(ys[s].back());
    }
  }
  if (xr.empty())
    throw std::runtime_error(file.string() + ": plot \"" + p.title + "\" has no finite points");
  // Frame numbers start at a border; only y needs room above and below the lines.
  const Range xw = xr.lo < xr.hi && !p.logX ? xr : padded(xr);
  if (p.yFromZero && !p.logY) yr.add(0.0);
  const Range yw = padded(yr);

  // Margins in pixels: tick labels and axis labels on the left and below, the title above and
  // the legend on the right, outside the axes so that it never hides a line.
  plvpor(95.0 / panelWidth, 1.0 - 175.0 / panelWidth, 75.0 / panelHeight, 1.0 - 50.0 / panelHeight);
  plwind(xw.lo, xw.hi, yw.lo, yw.hi);
  const double xtick = p.logX ? logTick(xw) : 0.0, ytick = p.logY ? logTick(yw) : 0.0;
  const PLINT xsub = p.logX ? 1 : 0, ysub = p.logY ? 1 : 0;
  plslabelfunc(logAxisLabel, nullptr);
  plcol0(kGrid);
  plwidth(1.0);
  plbox("g", xtick, xsub, "g", ytick, ysub);
  plcol0(kInk);
  plbox(p.logX ? "bcnsto" : "bcnst", xtick, xsub, p.logY ? "bcnsto" : "bcnst", ytick, ysub);
  plslabelfunc(nullptr, nullptr);
  pllab(p.xLabel.c_str(), p.yLabel.c_str(), p.title.c_str());

  const int n = static_cast<int>(p.series.size());
  std::vector<PLINT> opts(n), textColours(n, kInk), colours(n), styles(n), symbolColours(n),
      symbolNumbers(n, 1);
  std::vector<PLFLT> widths(n, 2.0), symbolScales(n, 1.0);
  std::vector<const char*> labels(n), symbols(n, "#(728)");
  for (int s = 0; s < n; ++s) {
    colours[s] = symbolColours[s] = kFirstSeriesColour + s % kSeriesColours;
    styles[s] = p.series[s].dashed ? 2 : 1;
    labels[s] = p.series[s].label.c_str();
    opts[s] = PL_LEGEND_LINE | (p.markers ? PL_LEGEND_SYMBOL : 0);
    plcol0(colours[s]);
    pllsty(styles[s]);
    plwidth(widths[s]);
    if (xs[s].size() > 1) plline(static_cast<PLINT>(xs[s].size()), xs[s].data(), ys[s].data());
    // A lone point has no line to show it; it always gets a marker.
    if (p.markers || xs[s].size() == 1)
      plstring(static_cast<PLINT>(xs[s].size()), xs[s].data(), ys[s].data(), symbols[s]);
  }
  pllsty(1);
  plwidth(1.0);
  PLFLT legendWidth = 0, legendHeight = 0;
  pllegend(&legendWidth, &legendHeight, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_RIGHT | PL_POSITION_OUTSIDE | PL_POSITION_VIEWPORT, 0.02, 0.0, 0.08,
           kBackground, kInk, 1, n, 1, n, opts.data(), 0.8, 0.8, 1.6, 0.0, textColours.data(),
           labels.data(), nullptr, nullptr, nullptr, nullptr, colours.data(), styles.data(),
           widths.data(), symbolColours.data(), symbolScales.data(), symbolNumbers.data(),
           symbols.data());
}

/// PLplot loads its devices at run time; without plplot-driver-cairo, plinit would ask on stdin
/// for another device instead of failing.
bool pngCairoAvailable() {
  // The caller provides the arrays; count goes in as their size and comes back as the number.
  std::vector<const char*> menu(256), names(256);
  const char** menuData = menu.data();
  const char** nameData = names.data();
  int count = static_cast<int>(names.size());
  plgDevs(&menuData, &nameData, &count);
  for (int i = 0; i < count; ++i)
    if (names[i] != nullptr && std::strcmp(names[i], "pngcairo") == 0) return true;
  return false;
}

}  // namespace

void writePlotPng(const std::filesystem::path& file, const std::vector<PlotPanel>& panels,
                  int width, int height) {
  if (panels.empty()) throw std::runtime_error(file.string() + ": no panels to plot");
  if (width < 100 || height < 100)
    throw std::runtime_error(file.string() + ": plot size " + std::to_string(width) + "x" +
                             std::to_string(height) + " is below 100x100 pixels");
  if (!pngCairoAvailable())
    throw std::runtime_error(file.string() +
                             ": PLplot has no pngcairo device (install plplot-driver-cairo)");
  std::error_code ec;
  std::filesystem::remove(file, ec);  // so a stale plot cannot pass for a new one

  plsdev("pngcairo");
  plsfnam(file.c_str());
  plspage(0.0, 0.0, width, height, 0, 0);
  plscmap0(kRed, kGreen, kBlue, kColourCount);
  plssub(static_cast<PLINT>(panels.size()), 1);
  plinit();
  // PLplot's default character height is tuned for print pages; a little smaller suits screens.
  plschr(0.0, panels.size() > 1 ? 0.75 : 0.9);
  try {
    for (std::size_t i = 0; i < panels.size(); ++i) {
      pladv(static_cast<PLINT>(i + 1));
      drawPanel(panels[i], file, static_cast<double>(width) / static_cast<double>(panels.size()),
                height);
    }
  } catch (...) {
    plend();
    std::filesystem::remove(file, ec);
    throw;
  }
  plend();
  if (!std::filesystem::is_regular_file(file) || std::filesystem::file_size(file, ec) == 0)
    throw std::runtime_error(file.string() + ": PLplot's pngcairo device wrote no image");
}

}  // namespace nbflip
