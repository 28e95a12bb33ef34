#include "cli/Compare.h"

#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <nlohmann/json.hpp>

#include "cli/Plot.h"
#include "solver/errors/Errors.h"
#include "solver/io/AtomicFile.h"
#include "solver/io/RunLayout.h"
#include "solver/sim/FrameStats.h"

extern char** environ;

namespace nbflip {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The paper's section 5: particles summed over 500 frames, 51,872,474 NB-FLIP against 376,245,524
// FLIP (Fig. 18); time per frame over the first 250 frames, 0.638 s against 0.998 s (Fig. 22).
constexpr double kPaperParticleReduction = 0.862;
constexpr double kPaperTimeReduction = 0.361;
constexpr double kPaperSecondsPerFrame[2] = {0.998, 0.638};
constexpr std::size_t kMaxTableRows = 60;
constexpr double kMiB = 1024.0 * 1024.0;
constexpr const char* kSecondsFormat = "%.4g";

const char* const kMethods[] = {"flip", "nbflip"};
const char* const kMethodLabels[] = {"FLIP", "NB-FLIP"};

// ---------------------------------------------------------------------------------------------
// Child runs

/// What wait4 says about one finished child.
struct ChildResult {
  int status = 0;  ///< raw wait status
  double cpuSeconds = 0.0;
  double wallSeconds = 0.0;
  std::uint64_t peakRssBytes = 0;
  /// The machine's 1-minute load average as the child started and ended: timings taken while it
  /// exceeds the core count measure the neighbours as much as the solver.
  double loadStart = 0.0, loadEnd = 0.0;

  bool ok() const { return WIFEXITED(status) && WEXITSTATUS(status) == 0; }
  std::string describe() const {
    if (WIFEXITED(status)) return "exit status " + std::to_string(WEXITSTATUS(status));
    if (WIFSIGNALED(status))
      return "killed by signal " + std::to_string(WTERMSIG(status)) + " (" +
             strsignal(WTERMSIG(status)) + ")";
    return "wait status " + std::to_string(status);
  }
};

double loadAverage() {
  double load[1] = {std::numeric_limits<double>::quiet_NaN()};
  return getloadavg(load, 1) == 1 ? load[0] : std::numeric_limits<double>::quiet_NaN();
}

/// This executable, so that the children are the same build as the parent.
std::string selfExecutable() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return "/proc/self/exe";
  return std::string(buf, static_cast<std::size_t>(n));
}

/// Runs `nbflip ARGS` as a child sharing our stdout and stderr (the user sees its progress) and
/// waits for it. wait4 gives that child's own peak RSS and CPU time, untouched by the parent's.
ChildResult spawnChild(const std::vector<std::string>& args) {
  const std::string exe = selfExecutable();
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(exe.c_str()));
  for (const std::string& a : args)
    argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);

  std::cout.flush();
  std::cerr.flush();
  ChildResult r;
  r.loadStart = loadAverage();
  const auto start = std::chrono::steady_clock::now();
  pid_t pid = 0;
  if (const int err = posix_spawn(&pid, exe.c_str(), nullptr, nullptr, argv.data(), environ))
    throw std::runtime_error("cannot start " + exe + ": " + std::strerror(err));
  rusage usage{};
  while (wait4(pid, &r.status, 0, &usage) < 0) {
    if (errno != EINTR) throw std::runtime_error(std::string("wait4: ") + std::strerror(errno));
  }
  r.wallSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const auto seconds = [](const timeval& t) { return t.tv_sec + 1e-6 * t.tv_usec; };
  r.cpuSeconds = seconds(usage.ru_utime) + seconds(usage.ru_stime);
  r.peakRssBytes = static_cast<std::uint64_t>(usage.ru_maxrss) * 1024u;  // Linux: kilobytes
  r.loadEnd = loadAverage();
  return r;
}

// ---------------------------------------------------------------------------------------------
// One method's run: the stats lines and the child's resource use

struct MethodRun {
  fs::path dir;
  std::vector<FrameStats> rows;  ///< frame 0 (the initial state) first
  ChildResult child;
};

/// The stats of a child that exited normally: every line must read.
std::vector<FrameStats> readStats(const fs::path& file) {
  if (!fs::exists(file)) throw std::runtime_error("cannot read " + file.string());
  StatsLog log = readStatsLog(file);
  if (!log.unreadLines.empty())
    throw std::runtime_error(file.string() + " " + log.unreadLines.front());
  if (log.frames.empty() || log.frames.front().frame != 0)
    throw std::runtime_error(file.string() + ": no frame 0 line (the initial state)");
  return std::move(log.frames);
}

/// Frames that took a step: all but frame 0.
std::size_t steppedCount(const MethodRun& m) {
  return m.rows.size() - 1;
}

/// Mean of f(row) over rows[first, end); NaN when that is empty.
template <class F>
double meanFrom(const MethodRun& m, std::size_t first, F f) {
  if (first >= m.rows.size()) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0.0;
  for (std::size_t i = first; i < m.rows.size(); ++i)
    sum += f(m.rows[i]);
  return sum / static_cast<double>(m.rows.size() - first);
}

/// Every phase name either method timed, so both tables have the same rows.
std::vector<std::string> phaseNames(const MethodRun& a, const MethodRun& b) {
  std::set<std::string> names;
  for (const MethodRun* m : {&a, &b})
    for (const FrameStats& r : m->rows)
      for (const auto& [name, s] : r.phaseSeconds)
        names.insert(name);
  return {names.begin(), names.end()};
}

double phaseOf(const FrameStats& r, const std::string& name) {
  const auto it = r.phaseSeconds.find(name);
  return it == r.phaseSeconds.end() ? 0.0 : it->second;
}

// ---------------------------------------------------------------------------------------------
// Totals

/// Sums and means of one run. Time is summed over the stepped frames 1..N only (frame 0 is the
/// initial state and took no step); particles, a state, over all frames 0..N.
struct Totals {
  std::size_t framesStepped = 0;
  std::uint64_t particlesSum = 0;
  double particlesMean = 0.0;
  std::uint64_t particlesFinal = 0;
  double secondsSum = 0.0, secondsPerFrame = 0.0;
  double wallSum = 0.0, wallPerFrame = 0.0;
  std::map<std::string, double> phaseSum;
  long substepsSum = 0;
  long pcgIterationsSum = 0;
  double volumeInitial = 0.0, volumeFinal = 0.0, energyFinal = 0.0;
  double volumeErrorMaxAbs = 0.0;  ///< max over frames of |volume_error|
};

Totals totalsOf(const MethodRun& m, const std::vector<std::string>& phases) {
  Totals t;
  t.framesStepped = steppedCount(m);
  for (const FrameStats& r : m.rows)
    t.particlesSum += r.particles;
  t.particlesMean = static_cast<double>(t.particlesSum) / static_cast<double>(m.rows.size());
  t.particlesFinal = m.rows.back().particles;
  for (const std::string& p : phases)
    t.phaseSum[p] = 0.0;
  for (std::size_t i = 1; i < m.rows.size(); ++i) {
    const FrameStats& r = m.rows[i];
    t.secondsSum += r.solverSeconds();
    t.wallSum += r.wallSeconds;
    t.substepsSum += r.substeps;
    t.pcgIterationsSum += r.pcgIterations;
    for (const std::string& p : phases)
      t.phaseSum[p] += phaseOf(r, p);
  }
  const double n = static_cast<double>(std::max<std::size_t>(t.framesStepped, 1));
  t.secondsPerFrame = t.secondsSum / n;
  t.wallPerFrame = t.wallSum / n;
  t.volumeInitial = m.rows.front().liquidVolume;
  t.volumeFinal = m.rows.back().liquidVolume;
  for (const FrameStats& r : m.rows)
    t.volumeErrorMaxAbs = std::max(t.volumeErrorMaxAbs, std::fabs(r.volumeError));
  t.energyFinal = m.rows.back().kineticEnergy;
  return t;
}

/// a / b, or NaN (null in JSON, "n/a" in the tables) when b is not positive.
double ratio(double a, double b) {
  return b > 0.0 ? a / b : std::numeric_limits<double>::quiet_NaN();
}

/// A missing ratio (NaN) as an explicit JSON null.
json number(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}

json perFrameJson(const MethodRun& m, const std::vector<std::string>& phases) {
  json j = {{"frame", json::array()},         {"time", json::array()},
            {"particles", json::array()},     {"seconds", json::array()},
            {"wall_seconds", json::array()},  {"kinetic_energy", json::array()},
            {"liquid_volume", json::array()}, {"target_volume", json::array()},
            {"volume_error", json::array()},  {"pcg_iterations", json::array()},
            {"substeps", json::array()},      {"phase_seconds", json::object()}};
  for (const std::string& p : phases)
    j["phase_seconds"][p] = json::array();
  for (const FrameStats& r : m.rows) {
    j["frame"].push_back(r.frame);
    j["time"].push_back(r.time);
    j["particles"].push_back(r.particles);
    j["seconds"].push_back(r.solverSeconds());
    j["wall_seconds"].push_back(r.wallSeconds);
    j["kinetic_energy"].push_back(r.kineticEnergy);
    j["liquid_volume"].push_back(r.liquidVolume);
    j["target_volume"].push_back(r.targetVolume);
    j["volume_error"].push_back(r.volumeError);
    j["pcg_iterations"].push_back(r.pcgIterations);
    j["substeps"].push_back(r.substeps);
    for (const std::string& p : phases)
      j["phase_seconds"][p].push_back(phaseOf(r, p));
  }
  return j;
}

json totalsJson(const MethodRun& m, const Totals& t) {
  json phaseSum = json::object(), phaseMean = json::object();
  for (const auto& [p, s] : t.phaseSum) {
    phaseSum[p] = s;
    phaseMean[p] = number(ratio(s, static_cast<double>(t.framesStepped)));
  }
  return {{"frames_stepped", t.framesStepped},
          {"particles_sum", t.particlesSum},
          {"particles_mean", t.particlesMean},
          {"particles_final", t.particlesFinal},
          {"seconds_sum", t.secondsSum},
          {"seconds_per_frame", t.secondsPerFrame},
          {"wall_seconds_sum", t.wallSum},
          {"wall_seconds_per_frame", t.wallPerFrame},
          {"phase_seconds_sum", phaseSum},
          {"phase_seconds_per_frame", phaseMean},
          {"substeps_sum", t.substepsSum},
          {"pcg_iterations_sum", t.pcgIterationsSum},
          {"liquid_volume_initial", t.volumeInitial},
          {"liquid_volume_final", t.volumeFinal},
          {"volume_error_max_abs", t.volumeErrorMaxAbs},
          {"kinetic_energy_final", t.energyFinal},
          {"peak_rss_bytes", m.child.peakRssBytes},
          {"cpu_seconds", m.child.cpuSeconds},
          {"process_wall_seconds", m.child.wallSeconds},
          {"load_average_1min",
           {{"start", number(m.child.loadStart)}, {"end", number(m.child.loadEnd)}}}};
}

/// NB-FLIP over FLIP for the headline quantities and every phase.
struct Ratios {
  double particles, seconds, wall, cpu, memory, substeps;
  std::map<std::string, double> phases;
};

Ratios ratiosOf(const MethodRun runs[2], const Totals& f, const Totals& n) {
  Ratios r{ratio(n.particlesMean, f.particlesMean),
           ratio(n.secondsPerFrame, f.secondsPerFrame),
           ratio(n.wallPerFrame, f.wallPerFrame),
           ratio(runs[1].child.cpuSeconds, runs[0].child.cpuSeconds),
           ratio(static_cast<double>(runs[1].child.peakRssBytes),
                 static_cast<double>(runs[0].child.peakRssBytes)),
           ratio(static_cast<double>(n.substepsSum), static_cast<double>(f.substepsSum)),
           {}};
  for (const auto& [p, s] : f.phaseSum)
    r.phases[p] = ratio(n.phaseSum.at(p), s);
  return r;
}

// ---------------------------------------------------------------------------------------------
// Scaling study

struct ScalingPoint {
  int resolution = 0;
  std::array<int, 3> cells{};
  double secondsPerFrame[2]{};
  std::uint64_t peakRssBytes[2]{};
  double particlesMean[2]{};
  double substepsPerFrame[2]{};  ///< over the timed frames: the CFL limit grows with N
  std::size_t framesTimed = 0;
};

/// The first stepped frame pays one-off costs (first-touch page faults, band set-up); leave it
/// out when enough frames remain to average.
std::size_t firstTimedRow(const MethodRun& m) {
  return steppedCount(m) >= 3 ? 2 : 1;
}

/// Growth exponents per method. Seconds per substep strips the CFL-driven growth of the substep
/// count out of seconds per frame, leaving the cost of one step.
struct Fit {
  double seconds[2], secondsPerSubstep[2], memory[2];
};

Fit fitScaling(const std::vector<ScalingPoint>& points) {
  Fit fit{};
  std::vector<double> n;
  for (const ScalingPoint& p : points)
    n.push_back(p.resolution);
  for (int m = 0; m < 2; ++m) {
    std::vector<double> s, sub, mem;
    for (const ScalingPoint& p : points) {
      s.push_back(p.secondsPerFrame[m]);
      sub.push_back(ratio(p.secondsPerFrame[m], p.substepsPerFrame[m]));
      mem.push_back(static_cast<double>(p.peakRssBytes[m]));
    }
    fit.seconds[m] = fitPowerLawExponent(n, s);
    fit.secondsPerSubstep[m] = fitPowerLawExponent(n, sub);
    fit.memory[m] = fitPowerLawExponent(n, mem);
  }
  return fit;
}

json scalingJson(const std::vector<ScalingPoint>& points, int frames) {
  const Fit fit = fitScaling(points);
  json j = {{"frames", frames},
            {"resolutions", json::array()},
            {"timed_frames", "frames 2..N when N >= 3 frames were stepped, else 1..N"},
            {"fit", "least squares on logs: log y = k log N + c, N = cells along the longest side"},
            {"methods", json::object()},
            {"ratios", json::array()}};
  for (const ScalingPoint& p : points)
    j["resolutions"].push_back(p.resolution);
  for (int m = 0; m < 2; ++m) {
    json pts = json::array();
    for (const ScalingPoint& p : points)
      pts.push_back({{"resolution", p.resolution},
                     {"cells", p.cells},
                     {"seconds_per_frame", p.secondsPerFrame[m]},
                     {"peak_rss_bytes", p.peakRssBytes[m]},
                     {"particles_mean", p.particlesMean[m]},
                     {"substeps_per_frame", p.substepsPerFrame[m]},
                     {"frames_timed", p.framesTimed}});
    j["methods"][kMethods[m]] = {{"points", pts},
                                 {"seconds_exponent", number(fit.seconds[m])},
                                 {"seconds_per_substep_exponent", number(fit.secondsPerSubstep[m])},
                                 {"memory_exponent", number(fit.memory[m])}};
  }
  for (const ScalingPoint& p : points)
    j["ratios"].push_back({{"resolution", p.resolution},
                           {"seconds", number(ratio(p.secondsPerFrame[1], p.secondsPerFrame[0]))},
                           {"memory", number(ratio(static_cast<double>(p.peakRssBytes[1]),
                                                   static_cast<double>(p.peakRssBytes[0])))},
                           {"particles", number(ratio(p.particlesMean[1], p.particlesMean[0]))}});
  return j;
}

// ---------------------------------------------------------------------------------------------
// Plots

/// One series per method of f(row) against the frame number, frames from `firstRow` on.
template <class F>
PlotPanel perFramePanel(const MethodRun runs[2], std::size_t firstRow, const std::string& title,
                        const std::string& yLabel, bool fromZero, F f) {
  PlotPanel panel{title, "frame", yLabel, {}};
  panel.yFromZero = fromZero;
  for (int m = 0; m < 2; ++m) {
    PlotSeries s{kMethodLabels[m], {}, {}, m == 1};
    for (std::size_t i = firstRow; i < runs[m].rows.size(); ++i) {
      s.x.push_back(runs[m].rows[i].frame);
      s.y.push_back(f(runs[m].rows[i]));
    }
    panel.series.push_back(std::move(s));
  }
  panel.markers = runs[0].rows.size() - firstRow <= 12;
  return panel;
}

void writeFramePlots(const fs::path& dir, const MethodRun runs[2], const std::string& scene) {
  const std::string of = " (" + scene + ")";
  writePlotPng(dir / "particles.png",
               {perFramePanel(runs, 0, "Particles per frame" + of, "particles", true,
                              [](const FrameStats& r) { return double(r.particles); })});
  // Frame 0 took no step: the time plot starts at frame 1.
  writePlotPng(dir / "seconds.png",
               {perFramePanel(runs, 1, "Solver time per frame" + of, "solver seconds per frame (s)",
                              true, [](const FrameStats& r) { return r.solverSeconds(); })});
  writePlotPng(dir / "kinetic_energy.png",
               {perFramePanel(runs, 0, "Kinetic energy" + of, "kinetic energy (J)", true,
                              [](const FrameStats& r) { return r.kineticEnergy; })});
  // Each method against its own target (they differ when emitters or open sides are involved),
  // and the relative error beside it.
  PlotPanel volume = perFramePanel(runs, 0, "Liquid volume" + of, "liquid volume (m#u3#d)", false,
                                   [](const FrameStats& r) { return r.liquidVolume; });
  PlotPanel target =
      perFramePanel(runs, 0, "", "", false, [](const FrameStats& r) { return r.targetVolume; });
  for (int m = 0; m < 2; ++m) {
    target.series[m].label = std::string(kMethodLabels[m]) + " target";
    target.series[m].dashed = true;
    volume.series.push_back(std::move(target.series[m]));
  }
  writePlotPng(
      dir / "volume.png",
      {volume, perFramePanel(runs, 0, "Volume error" + of, "liquid / target - 1 (%)", false,
                             [](const FrameStats& r) { return 100.0 * r.volumeError; })},
      1400);
}

void writeScalingPlot(const fs::path& file, const std::vector<ScalingPoint>& points,
                      const std::string& scene) {
  PlotPanel seconds{"Solver time per frame (" + scene + ")",
                    "resolution N (cells across)",
                    "solver seconds per frame (s)",
                    {},
                    true,
                    true,
                    true};
  PlotPanel memory{"Peak memory (" + scene + ")",
                   "resolution N (cells across)",
                   "peak resident memory (MiB)",
                   {},
                   true,
                   true,
                   true};
  for (int m = 0; m < 2; ++m) {
    PlotSeries s{kMethodLabels[m], {}, {}, m == 1}, mem = s;
    for (const ScalingPoint& p : points) {
      s.x.push_back(p.resolution);
      s.y.push_back(p.secondsPerFrame[m]);
      mem.x.push_back(p.resolution);
      mem.y.push_back(static_cast<double>(p.peakRssBytes[m]) / kMiB);
    }
    seconds.series.push_back(std::move(s));
    memory.series.push_back(std::move(mem));
  }
  writePlotPng(file, {seconds, memory}, 1400, 540);
}

// ---------------------------------------------------------------------------------------------
// Markdown

std::string fmt(const char* format, double v) {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

/// "85.1% fewer" for a reduction of 0.851, "12.0% more" for -0.12.
std::string lessOrMore(double reduction, const char* less, const char* more) {
  if (!std::isfinite(reduction)) return "n/a";
  return fmt("%.1f%%", std::abs(reduction) * 100.0) + " " + (reduction >= 0 ? less : more);
}

std::string gridText(const Scene& scene) {
  const auto c = scene.domain.geometry().cells;
  return std::to_string(c.x()) + "x" + std::to_string(c.y()) + "x" + std::to_string(c.z());
}

void tableRow(std::ostringstream& md, const std::vector<std::string>& cells) {
  md << "|";
  for (const std::string& c : cells)
    md << " " << c << " |";
  md << "\n";
}

void tableHeader(std::ostringstream& md, const std::vector<std::string>& cells) {
  tableRow(md, cells);
  tableRow(md, std::vector<std::string>(cells.size(), "---"));
}

/// A row of FLIP value, NB-FLIP value and their ratio, formatted alike.
void ratioRow(std::ostringstream& md, const std::string& name, const char* format, double flip,
              double nb) {
  tableRow(md, {name, fmt(format, flip), fmt(format, nb), fmt("%.3f", ratio(nb, flip))});
}

struct Report {
  const CompareSettings& settings;
  const MethodRun* runs;  // [2]
  Totals totals[2];
  Ratios ratios;
  std::vector<std::string> phases;
  std::vector<ScalingPoint> scaling;
};

void writeScalingMarkdown(std::ostringstream& md, const Report& r) {
  const Fit fit = fitScaling(r.scaling);
  md << "\n## Scaling with resolution\n\n"
     << "Each resolution N (cells along the longest side) ran both methods for "
     << r.settings.scalingFrames
     << " frames (`scaling/<method>_<N>/`). Seconds are mean solver seconds per frame over frames "
        "2..N when at least 3 frames were stepped (the first step pays one-off costs), else "
        "1..N; memory is the child's peak resident set (it includes the process's fixed ~60 MiB of "
        "code and libraries, which flattens its exponent). Exponents k are least-squares fits of "
        "log y = k log N + c. Short runs time the start of the flow only.\n\n";
  tableHeader(md, {"N", "grid", "FLIP s/frame", "NB-FLIP s/frame", "NB/FLIP time", "FLIP peak MiB",
                   "NB-FLIP peak MiB", "NB/FLIP memory", "FLIP particles", "NB-FLIP particles",
                   "substeps/frame FLIP, NB-FLIP"});
  for (const ScalingPoint& p : r.scaling) {
    const std::string grid = std::to_string(p.cells[0]) + "x" + std::to_string(p.cells[1]) + "x" +
                             std::to_string(p.cells[2]);
    tableRow(md, {std::to_string(p.resolution), grid, fmt(kSecondsFormat, p.secondsPerFrame[0]),
                  fmt(kSecondsFormat, p.secondsPerFrame[1]),
                  fmt("%.3f", ratio(p.secondsPerFrame[1], p.secondsPerFrame[0])),
                  fmt("%.1f", p.peakRssBytes[0] / kMiB), fmt("%.1f", p.peakRssBytes[1] / kMiB),
                  fmt("%.3f", ratio(double(p.peakRssBytes[1]), double(p.peakRssBytes[0]))),
                  fmt("%.0f", p.particlesMean[0]), fmt("%.0f", p.particlesMean[1]),
                  fmt("%.2f", p.substepsPerFrame[0]) + ", " + fmt("%.2f", p.substepsPerFrame[1])});
  }
  md << "\n";
  tableHeader(md, {"growth exponent k", "FLIP", "NB-FLIP"});
  tableRow(md,
           {"seconds per frame ~ N^k", fmt("%.2f", fit.seconds[0]), fmt("%.2f", fit.seconds[1])});
  tableRow(md, {"seconds per substep ~ N^k", fmt("%.2f", fit.secondsPerSubstep[0]),
                fmt("%.2f", fit.secondsPerSubstep[1])});
  tableRow(md, {"peak memory ~ N^k", fmt("%.2f", fit.memory[0]), fmt("%.2f", fit.memory[1])});
  md << "\n![Solver seconds per frame and peak memory against resolution](scaling.png)\n";
}

/// The machine's load during the runs, and a warning when it exceeded the cores.
std::string loadNote(const MethodRun runs[2]) {
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  double peak = 0.0;
  std::ostringstream s;
  s << "Machine load (1-minute average, start -> end of each run, " << cores << " cores):";
  for (int m = 0; m < 2; ++m) {
    s << " " << kMethodLabels[m] << " " << fmt("%.1f", runs[m].child.loadStart) << " -> "
      << fmt("%.1f", runs[m].child.loadEnd) << (m == 0 ? "," : ".");
    peak = std::max({peak, runs[m].child.loadStart, runs[m].child.loadEnd});
  }
  if (peak > cores)
    s << " *Other work competed for the cores: seconds are noisy (CPU seconds and the per-phase "
         "ratios of equal work, such as pressure at equal PCG iterations, show how much).*";
  return s.str() + "\n\n";
}

std::string markdown(const Report& r) {
  const Scene& scene = r.settings.scene;
  const MethodRun* runs = r.runs;
  const Totals &f = r.totals[0], &n = r.totals[1];
  std::ostringstream md;
  md << "# FLIP vs NB-FLIP: " << scene.name << "\n\n"
     << "Scene `" << r.settings.scenePath.string() << "`, resolution " << scene.domain.resolution
     << " (" << gridText(scene) << " cells), " << steppedCount(runs[0]) << " frames at "
     << scene.time.fps << " fps, "
     << (r.settings.threads > 0 ? std::to_string(r.settings.threads) : std::string("all"))
     << " solver thread" << (r.settings.threads == 1 ? "" : "s")
     << ". Runs: `flip/`, `nbflip/`.\n\n"
     << "**NB-FLIP used " << lessOrMore(1.0 - r.ratios.particles, "fewer", "more")
     << " particles than FLIP (paper: " << fmt("%.1f%%", kPaperParticleReduction * 100)
     << " fewer, Fig. 18) and " << lessOrMore(1.0 - r.ratios.seconds, "less", "more")
     << " solver time per frame (paper: " << fmt("%.1f%%", kPaperTimeReduction * 100)
     << " less, Fig. 22).** Peak memory: NB-FLIP " << fmt("%.2f", r.ratios.memory)
     << " x FLIP; CPU seconds: NB-FLIP " << fmt("%.2f", r.ratios.cpu) << " x FLIP.\n\n"
     << loadNote(runs)
     << "Definitions: a frame's *solver seconds* are its wall seconds less the output phase "
        "(writing frame files and checkpoints): `wall_seconds - phase_seconds.output`. Frame 0 "
        "is the initial state and took no step, so time sums and means cover frames 1..N; "
        "particle means cover frames 0..N. Ratios are NB-FLIP / FLIP.\n\n"
     << "## Totals\n\n";
  tableHeader(md, {"quantity", "FLIP", "NB-FLIP", "NB/FLIP"});
  ratioRow(md, "particles, mean over frames 0..N", "%.0f", f.particlesMean, n.particlesMean);
  ratioRow(md, "particles, final frame", "%.0f", double(f.particlesFinal),
           double(n.particlesFinal));
  ratioRow(md, "solver seconds per frame", kSecondsFormat, f.secondsPerFrame, n.secondsPerFrame);
  ratioRow(md, "solver seconds, total", kSecondsFormat, f.secondsSum, n.secondsSum);
  ratioRow(md, "wall seconds per frame (with output)", kSecondsFormat, f.wallPerFrame,
           n.wallPerFrame);
  ratioRow(md, "substeps, total", "%.0f", double(f.substepsSum), double(n.substepsSum));
  ratioRow(md, "PCG iterations per frame (max over substeps), mean", "%.1f",
           ratio(double(f.pcgIterationsSum), double(f.framesStepped)),
           ratio(double(n.pcgIterationsSum), double(n.framesStepped)));
  ratioRow(md, "peak resident memory (MiB)", "%.1f", runs[0].child.peakRssBytes / kMiB,
           runs[1].child.peakRssBytes / kMiB);
  ratioRow(md, "CPU seconds of the run", "%.2f", runs[0].child.cpuSeconds,
           runs[1].child.cpuSeconds);
  ratioRow(md, "liquid volume, final / initial", "%.4f", ratio(f.volumeFinal, f.volumeInitial),
           ratio(n.volumeFinal, n.volumeInitial));
  ratioRow(md, "largest |volume error| over frames (%)", "%.3f", 100.0 * f.volumeErrorMaxAbs,
           100.0 * n.volumeErrorMaxAbs);
  ratioRow(md, "kinetic energy, final frame (J)", "%.4g", f.energyFinal, n.energyFinal);

  md << "\n## Time per phase\n\nSeconds per stepped frame, solver phases by FLIP's cost; the "
        "output phase is not solver time.\n\n";
  std::vector<std::string> byCost;
  for (const std::string& p : r.phases)
    if (p != kOutputPhase) byCost.push_back(p);
  std::stable_sort(byCost.begin(), byCost.end(), [&](const std::string& a, const std::string& b) {
    return f.phaseSum.at(a) > f.phaseSum.at(b);
  });
  if (f.phaseSum.count(kOutputPhase)) byCost.push_back(kOutputPhase);
  tableHeader(md, {"phase", "FLIP s/frame", "NB-FLIP s/frame", "NB/FLIP"});
  const double steps[2] = {double(std::max<std::size_t>(f.framesStepped, 1)),
                           double(std::max<std::size_t>(n.framesStepped, 1))};
  for (const std::string& p : byCost) {
    if (p == kOutputPhase)
      ratioRow(md, "solver seconds (all but output)", kSecondsFormat, f.secondsPerFrame,
               n.secondsPerFrame);
    ratioRow(md, p, kSecondsFormat, f.phaseSum.at(p) / steps[0], n.phaseSum.at(p) / steps[1]);
  }

  md << "\n## Plots\n\n"
     << "![Particles per frame](particles.png)\n\n"
     << "![Solver seconds per frame](seconds.png)\n\n"
     << "![Kinetic energy per frame](kinetic_energy.png)\n\n"
     << "![Liquid volume per frame against the target, and the volume error](volume.png)\n\n";

  const std::size_t rows = std::min(runs[0].rows.size(), runs[1].rows.size());
  const std::size_t every = (rows + kMaxTableRows - 1) / kMaxTableRows;
  md << "## Per frame\n\n";
  if (every > 1) md << "Every " << every << "th frame and the last.\n\n";
  tableHeader(md, {"frame", "time (s)", "FLIP particles", "NB-FLIP particles", "FLIP s",
                   "NB-FLIP s", "FLIP KE (J)", "NB-FLIP KE (J)", "FLIP volume (m^3)",
                   "NB-FLIP volume (m^3)", "FLIP PCG", "NB-FLIP PCG"});
  for (std::size_t i = 0; i < rows; ++i) {
    if (i % every != 0 && i + 1 != rows) continue;
    const FrameStats &a = runs[0].rows[i], &b = runs[1].rows[i];
    tableRow(
        md, {std::to_string(a.frame), fmt("%.4f", a.time), std::to_string(a.particles),
             std::to_string(b.particles), fmt(kSecondsFormat, a.solverSeconds()),
             fmt(kSecondsFormat, b.solverSeconds()), fmt("%.4g", a.kineticEnergy),
             fmt("%.4g", b.kineticEnergy), fmt("%.5f", a.liquidVolume), fmt("%.5f", b.liquidVolume),
             std::to_string(a.pcgIterations), std::to_string(b.pcgIterations)});
  }
  if (!r.scaling.empty()) writeScalingMarkdown(md, r);
  return md.str();
}

json reportJson(const Report& r) {
  const Scene& scene = r.settings.scene;
  const auto c = scene.domain.geometry().cells;
  const int threads = r.settings.threads > 0
                          ? r.settings.threads
                          : static_cast<int>(std::thread::hardware_concurrency());
  json j = {{"scene", scene.name},
            {"scene_file", r.settings.scenePath.string()},
            {"resolution", scene.domain.resolution},
            {"cells", {c.x(), c.y(), c.z()}},
            {"frames", steppedCount(r.runs[0])},
            {"fps", scene.time.fps},
            {"threads", threads},
            {"definitions",
             {{"seconds", "solver seconds of a frame: wall_seconds - phase_seconds.output"},
              {"time_totals", "sums and means over frames 1..N (frame 0 is the initial state)"},
              {"particle_totals", "sums and means over frames 0..N"},
              {"ratios", "NB-FLIP / FLIP"},
              {"peak_rss_bytes", "the child run's peak resident set (wait4 ru_maxrss)"},
              {"cpu_seconds", "the child run's user + system CPU time"}}},
            {"methods", json::object()}};
  for (int m = 0; m < 2; ++m)
    j["methods"][kMethods[m]] = {{"dir", r.runs[m].dir.filename().string()},
                                 {"per_frame", perFrameJson(r.runs[m], r.phases)},
                                 {"totals", totalsJson(r.runs[m], r.totals[m])}};
  json phases = json::object();
  for (const auto& [p, v] : r.ratios.phases)
    phases[p] = number(v);
  j["ratios"] = {{"particles", number(r.ratios.particles)},
                 {"seconds", number(r.ratios.seconds)},
                 {"wall_seconds", number(r.ratios.wall)},
                 {"cpu_seconds", number(r.ratios.cpu)},
                 {"memory", number(r.ratios.memory)},
                 {"substeps", number(r.ratios.substeps)},
                 {"phases", phases}};
  j["reductions"] = {{"particles", number(1.0 - r.ratios.particles)},
                     {"seconds_per_frame", number(1.0 - r.ratios.seconds)}};
  j["paper"] = {{"particle_reduction", kPaperParticleReduction},
                {"time_per_frame_reduction", kPaperTimeReduction},
                {"seconds_per_frame",
                 {{"flip", kPaperSecondsPerFrame[0]}, {"nbflip", kPaperSecondsPerFrame[1]}}},
                {"source",
                 "section 5: Fig. 18 (particles, 500 frames) and Fig. 22 (time per "
                 "frame, first 250 frames)"}};
  if (!r.scaling.empty()) j["scaling"] = scalingJson(r.scaling, r.settings.scalingFrames);
  return j;
}

void writeReport(const Report& r) {
  const fs::path& dir = r.settings.outDir;
  writeFramePlots(dir, r.runs, r.settings.scene.name);
  if (!r.scaling.empty()) writeScalingPlot(dir / "scaling.png", r.scaling, r.settings.scene.name);
  writeFileAtomically(dir / "report.json", reportJson(r).dump(2) + "\n");
  writeFileAtomically(dir / "report.md", markdown(r));
}

// ---------------------------------------------------------------------------------------------
// Orchestration

/// Runs one method into `dir`; nullopt (after saying why on stderr) when the child fails.
std::optional<MethodRun> runMethod(const CompareSettings& s, int m, const fs::path& dir, int frames,
                                   int resolution, const std::string& header) {
  std::cerr << "== compare: " << header << " -> " << dir.string() << "\n";
  std::vector<std::string> args = {"run",        s.scenePath.string(), "--out",
                                   dir.string(), "--method",           kMethods[m]};
  if (frames > 0) args.insert(args.end(), {"--frames", std::to_string(frames)});
  if (resolution > 0) args.insert(args.end(), {"--resolution", std::to_string(resolution)});
  if (s.threads > 0) args.insert(args.end(), {"--threads", std::to_string(s.threads)});
  MethodRun run;
  run.dir = dir;
  run.child = spawnChild(args);
  if (!run.child.ok()) {
    std::cerr << "error: the " << kMethodLabels[m] << " run (" << kMethods[m] << ", "
              << dir.string() << ") failed with " << run.child.describe() << "\n";
    return std::nullopt;
  }
  run.rows = readStats(RunLayout(dir).statsFile());
  return run;
}

}  // namespace

double fitPowerLawExponent(const std::vector<double>& x, const std::vector<double>& y) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (x.size() != y.size() || x.size() < 2) return nan;
  double mx = 0.0, my = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!(x[i] > 0.0) || !(y[i] > 0.0)) return nan;
    mx += std::log(x[i]);
    my += std::log(y[i]);
  }
  mx /= static_cast<double>(x.size());
  my /= static_cast<double>(x.size());
  double sxy = 0.0, sxx = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double dx = std::log(x[i]) - mx;
    sxy += dx * (std::log(y[i]) - my);
    sxx += dx * dx;
  }
  return sxx > 0.0 ? sxy / sxx : nan;
}

std::string checkScalingList(std::vector<int>& resolutions) {
  std::sort(resolutions.begin(), resolutions.end());
  const auto twice = std::adjacent_find(resolutions.begin(), resolutions.end());
  if (twice != resolutions.end())
    return "--scaling: item \"" + std::to_string(*twice) + "\" is listed twice";
  if (resolutions.size() < 2)
    return "--scaling: needs at least two distinct resolutions to fit a growth exponent";
  return "";
}

int runCompare(const CompareSettings& s) {
  fs::create_directories(s.outDir);
  const std::string at =
      s.scene.name + " at resolution " + std::to_string(s.scene.domain.resolution);
  MethodRun runs[2];
  for (int m = 0; m < 2; ++m) {
    const std::string header =
        std::string(kMethodLabels[m]) + " (" + std::to_string(m + 1) + "/2), " + at;
    std::optional<MethodRun> r =
        runMethod(s, m, s.outDir / kMethods[m], s.frames, s.resolution, header);
    if (!r) return kExitFailure;
    runs[m] = std::move(*r);
  }
  if (runs[0].rows.size() != runs[1].rows.size())
    throw std::runtime_error("the runs wrote different frame counts (flip " +
                             std::to_string(runs[0].rows.size()) + ", nbflip " +
                             std::to_string(runs[1].rows.size()) + " stats lines)");

  const std::vector<std::string> phases = phaseNames(runs[0], runs[1]);
  const Totals flip = totalsOf(runs[0], phases), nb = totalsOf(runs[1], phases);
  Report report{s, runs, {flip, nb}, ratiosOf(runs, flip, nb), phases, {}};
  writeReport(report);  // the comparison stands on its own if the scaling study fails
  std::cerr << "== compare: report -> " << (s.outDir / "report.md").string() << "\n";
  if (s.scalingScenes.empty()) return kExitOk;

  const std::size_t total = 2 * s.scalingScenes.size();
  std::size_t done = 0;
  std::vector<ScalingPoint> points;
  for (const Scene& sc : s.scalingScenes) {
    const int res = sc.domain.resolution;
    const auto c = sc.domain.geometry().cells;
    ScalingPoint p{res, {c.x(), c.y(), c.z()}, {}, {}, {}, 0};
    for (int m = 0; m < 2; ++m) {
      const std::string name = std::string(kMethods[m]) + "_" + std::to_string(res);
      const std::string header = "scaling " + std::string(kMethodLabels[m]) + " at " +
                                 std::to_string(res) + " (" + std::to_string(++done) + "/" +
                                 std::to_string(total) + ")";
      const std::optional<MethodRun> r =
          runMethod(s, m, s.outDir / "scaling" / name, s.scalingFrames, res, header);
      if (!r) return kExitFailure;
      const std::size_t first = firstTimedRow(*r);
      p.secondsPerFrame[m] =
          meanFrom(*r, first, [](const FrameStats& f) { return f.solverSeconds(); });
      p.peakRssBytes[m] = r->child.peakRssBytes;
      p.particlesMean[m] = meanFrom(*r, 0, [](const FrameStats& f) { return double(f.particles); });
      p.substepsPerFrame[m] =
          meanFrom(*r, first, [](const FrameStats& f) { return double(f.substeps); });
      p.framesTimed = r->rows.size() - first;
    }
    points.push_back(p);
  }
  report.scaling = std::move(points);
  writeReport(report);
  std::cerr << "== compare: report with scaling -> " << (s.outDir / "report.md").string() << "\n";
  return kExitOk;
}

}  // namespace nbflip
