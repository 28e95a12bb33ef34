// `nbflip compare` as a user runs it: the files it writes, a report whose totals, ratios and
// scaling exponents follow from its own per-frame numbers, readable plots, and refused input.
#include <gtest/gtest.h>
#include <png.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/support/Files.h"
#include "tests/support/TempDir.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const fs::path kNbflip = fs::path(NBFLIP_BINARY_DIR) / "cli" / "nbflip";
const fs::path kDamBreak = fs::path(NBFLIP_SOURCE_DIR) / "client_examples/scenes/dam_break.json";
constexpr double kTight = 1e-12;  // relative: the report's numbers are sums of its own doubles

/// Exit code and combined output of `nbflip ARGS`, the output kept in `log`.
struct Outcome {
  int exitCode = -1;
  std::string output;
};

Outcome nbflip(const std::string& args, const fs::path& log) {
  const std::string cmd = kNbflip.string() + " " + args + " > " + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, nbflip::testing::readFile(log)};
}

void expectNear(double expected, double actual, const std::string& what) {
  EXPECT_NEAR(expected, actual, kTight * std::max(1.0, std::abs(expected))) << what;
}

/// A decoded PNG: size and the set of distinct RGB colours.
struct Image {
  unsigned width = 0, height = 0;
  std::vector<unsigned char> rgb;
  bool hasColourNear(int r, int g, int b, int tolerance) const {
    for (std::size_t i = 0; i + 2 < rgb.size(); i += 3)
      if (std::abs(rgb[i] - r) <= tolerance && std::abs(rgb[i + 1] - g) <= tolerance &&
          std::abs(rgb[i + 2] - b) <= tolerance)
        return true;
    return false;
  }
  std::size_t distinctColours() const {
    std::set<std::uint32_t> c;
    for (std::size_t i = 0; i + 2 < rgb.size(); i += 3)
      c.insert(rgb[i] << 16 | rgb[i + 1] << 8 | rgb[i + 2]);
    return c.size();
  }
};

/// Decodes with libpng's simplified API; fails the test (width 0) when the file is no PNG.
Image decodePng(const fs::path& file) {
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  Image img;
  if (!png_image_begin_read_from_file(&png, file.c_str())) {
    ADD_FAILURE() << file << ": " << png.message;
    return img;
  }
  png.format = PNG_FORMAT_RGB;
  img.rgb.resize(PNG_IMAGE_SIZE(png));
  if (!png_image_finish_read(&png, nullptr, img.rgb.data(), 0, nullptr)) {
    ADD_FAILURE() << file << ": " << png.message;
    return img;
  }
  img.width = png.width;
  img.height = png.height;
  return img;
}

/// A readable plot: a real image, not one colour, with both methods' lines in it.
void expectPlotOfBothMethods(const fs::path& file) {
  SCOPED_TRACE(file.filename().string());
  const Image img = decodePng(file);
  EXPECT_GT(img.width, 0u);
  EXPECT_GT(img.height, 0u);
  EXPECT_GT(img.distinctColours(), 2u);  // not one colour: text, axes and lines
  // FLIP is drawn blue (31,119,180), NB-FLIP orange (255,127,14).
  EXPECT_TRUE(img.hasColourNear(31, 119, 180, 12));
  EXPECT_TRUE(img.hasColourNear(255, 127, 14, 12));
}

std::vector<json> statsLines(const fs::path& file) {
  std::vector<json> lines;
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) lines.push_back(json::parse(line));
  return lines;
}

/// Runs `nbflip compare` on the example dam break into a scratch directory; the report is
/// parsed when the run wrote one.
struct CompareRun {
  nbflip::testing::TempDir dir;
  Outcome outcome;
  json report;

  CompareRun(const std::string& tag, const std::string& options) : dir(tag) {
    outcome = nbflip("compare " + kDamBreak.string() + " --out " + out().string() + " " + options,
                     dir.path() / "log.txt");
    if (fs::exists(out() / "report.json"))
      report = json::parse(nbflip::testing::readFile(out() / "report.json"));
  }
  fs::path out() const { return dir.path() / "out"; }
};

/// One compare run shared by the tests that read its report: dam_break at 16 cells across
/// (16x16x4), 3 frames, one thread.
class CompareReportTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    run_ = std::make_unique<CompareRun>("report", "--frames 3 --resolution 16 --threads 1");
  }
  static void TearDownTestSuite() { run_.reset(); }
  void SetUp() override { ASSERT_EQ(run_->outcome.exitCode, 0) << run_->outcome.output; }

  static fs::path out() { return run_->out(); }
  static const json& report() { return run_->report; }

  static inline std::unique_ptr<CompareRun> run_;
};

TEST_F(CompareReportTest, WritesEveryFileAndShowsEachRunsProgress) {
  for (const char* f :
       {"report.json", "report.md", "particles.png", "seconds.png", "kinetic_energy.png",
        "volume.png", "flip/stats.jsonl", "nbflip/stats.jsonl"})
    EXPECT_TRUE(fs::is_regular_file(out() / f)) << f;
  EXPECT_FALSE(fs::exists(out() / "scaling.png"));  // no study asked for
  EXPECT_FALSE(report().contains("scaling"));
  // The header before each run and the children's own progress lines, in order.
  const std::size_t flip = run_->outcome.output.find("== compare: FLIP (1/2)");
  const std::size_t nb = run_->outcome.output.find("== compare: NB-FLIP (2/2)");
  ASSERT_NE(flip, std::string::npos) << run_->outcome.output;
  ASSERT_NE(nb, std::string::npos) << run_->outcome.output;
  EXPECT_LT(flip, nb);
  EXPECT_NE(run_->outcome.output.find("frame 3/3", flip), std::string::npos)
      << run_->outcome.output;
  EXPECT_EQ(report()["scene"], "dam_break");
  EXPECT_EQ(report()["resolution"], 16);
  EXPECT_EQ(report()["cells"], json({16, 16, 4}));
  EXPECT_EQ(report()["frames"], 3);
  EXPECT_EQ(report()["threads"], 1);
}

TEST_F(CompareReportTest, PerFrameArraysAreTheRunsStatsLines) {
  for (const char* m : {"flip", "nbflip"}) {
    SCOPED_TRACE(m);
    const json& pf = report()["methods"][m]["per_frame"];
    const std::vector<json> lines = statsLines(out() / m / "stats.jsonl");
    ASSERT_EQ(lines.size(), 4u);  // frame 0 (initial state) and 3 stepped frames
    ASSERT_EQ(pf["frame"].size(), 4u);
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const json& l = lines[i];
      EXPECT_EQ(pf["frame"][i], l["frame"]);
      EXPECT_EQ(pf["particles"][i], l["particles"]);
      EXPECT_EQ(pf["substeps"][i], l["substeps"]);
      EXPECT_EQ(pf["pcg_iterations"][i], l["pcg_iterations"]);
      EXPECT_EQ(pf["kinetic_energy"][i], l["kinetic_energy"]);
      EXPECT_EQ(pf["liquid_volume"][i], l["liquid_volume"]);
      EXPECT_EQ(pf["wall_seconds"][i], l["wall_seconds"]);
      // Solver seconds: the frame's wall time less its output phase.
      expectNear(l["wall_seconds"].get<double>() - l["phase_seconds"]["output"].get<double>(),
                 pf["seconds"][i].get<double>(), "seconds of frame " + std::to_string(i));
      for (const auto& [phase, s] : l["phase_seconds"].items())
        EXPECT_EQ(pf["phase_seconds"][phase][i], s) << phase;
    }
    EXPECT_EQ(pf["seconds"][0].get<double>(), 0.0);  // frame 0 took no step
  }
}

TEST_F(CompareReportTest, TotalsAndRatiosFollowFromThePerFrameArrays) {
  std::map<std::string, json> totals;
  for (const char* m : {"flip", "nbflip"}) {
    SCOPED_TRACE(m);
    const json& pf = report()["methods"][m]["per_frame"];
    const json& t = report()["methods"][m]["totals"];
    totals[m] = t;
    const std::size_t n = pf["frame"].size();
    double particles = 0, seconds = 0, wall = 0, substeps = 0, pcg = 0;
    for (std::size_t i = 0; i < n; ++i)
      particles += pf["particles"][i].get<double>();
    for (std::size_t i = 1; i < n; ++i) {  // time: stepped frames only
      seconds += pf["seconds"][i].get<double>();
      wall += pf["wall_seconds"][i].get<double>();
      substeps += pf["substeps"][i].get<double>();
      pcg += pf["pcg_iterations"][i].get<double>();
    }
    EXPECT_EQ(t["frames_stepped"], n - 1);
    expectNear(particles, t["particles_sum"].get<double>(), "particles_sum");
    expectNear(particles / n, t["particles_mean"].get<double>(), "particles_mean");
    EXPECT_EQ(t["particles_final"], pf["particles"][n - 1]);
    expectNear(seconds, t["seconds_sum"].get<double>(), "seconds_sum");
    expectNear(seconds / (n - 1), t["seconds_per_frame"].get<double>(), "seconds_per_frame");
    expectNear(wall, t["wall_seconds_sum"].get<double>(), "wall_seconds_sum");
    expectNear(wall / (n - 1), t["wall_seconds_per_frame"].get<double>(), "wall per frame");
    expectNear(substeps, t["substeps_sum"].get<double>(), "substeps_sum");
    expectNear(pcg, t["pcg_iterations_sum"].get<double>(), "pcg_iterations_sum");
    for (const auto& [phase, series] : pf["phase_seconds"].items()) {
      double sum = 0;
      for (std::size_t i = 1; i < n; ++i)
        sum += series[i].get<double>();
      expectNear(sum, t["phase_seconds_sum"][phase].get<double>(), phase + " sum");
      expectNear(sum / (n - 1), t["phase_seconds_per_frame"][phase].get<double>(),
                 phase + " per frame");
    }
    EXPECT_GT(t["peak_rss_bytes"].get<double>(), 1e6);  // a real process: over a megabyte
    EXPECT_GT(t["cpu_seconds"].get<double>(), 0.0);
  }
  const json &f = totals["flip"], &nb = totals["nbflip"], &r = report()["ratios"];
  const auto q = [](const json& a, const json& b, const char* k) {
    return a[k].get<double>() / b[k].get<double>();
  };
  expectNear(q(nb, f, "particles_mean"), r["particles"].get<double>(), "particles ratio");
  expectNear(q(nb, f, "seconds_per_frame"), r["seconds"].get<double>(), "seconds ratio");
  expectNear(q(nb, f, "wall_seconds_per_frame"), r["wall_seconds"].get<double>(), "wall ratio");
  expectNear(q(nb, f, "peak_rss_bytes"), r["memory"].get<double>(), "memory ratio");
  expectNear(q(nb, f, "cpu_seconds"), r["cpu_seconds"].get<double>(), "cpu ratio");
  for (const auto& [phase, v] : r["phases"].items()) {
    const double flip = f["phase_seconds_sum"][phase].get<double>();
    if (flip > 0)
      expectNear(nb["phase_seconds_sum"][phase].get<double>() / flip, v.get<double>(), phase);
    else
      EXPECT_TRUE(v.is_null()) << phase << ": FLIP spent no time in it, so no ratio";
  }
  expectNear(1.0 - r["particles"].get<double>(), report()["reductions"]["particles"].get<double>(),
             "particle reduction");
  expectNear(1.0 - r["seconds"].get<double>(),
             report()["reductions"]["seconds_per_frame"].get<double>(), "time reduction");
  EXPECT_EQ(report()["paper"]["particle_reduction"], 0.862);
  EXPECT_EQ(report()["paper"]["time_per_frame_reduction"], 0.361);
  // NB-FLIP keeps particles only in a band below the surface: fewer than FLIP's full volume.
  EXPECT_LT(r["particles"].get<double>(), 1.0);
}

TEST_F(CompareReportTest, PlotsAreValidPngsShowingBothMethods) {
  for (const char* f : {"particles.png", "seconds.png", "kinetic_energy.png", "volume.png"})
    expectPlotOfBothMethods(out() / f);
}

TEST_F(CompareReportTest, MarkdownHasTheHeadlineTablesAndPlots) {
  const std::string md = nbflip::testing::readFile(out() / "report.md");
  char headline[128];
  std::snprintf(headline, sizeof headline, "**NB-FLIP used %.1f%% fewer particles than FLIP",
                100.0 * report()["reductions"]["particles"].get<double>());
  EXPECT_NE(md.find(headline), std::string::npos) << md;
  for (const char* s :
       {"(paper: 86.2% fewer, Fig. 18)", "(paper: 36.1% less, Fig. 22)",
        "| quantity | FLIP | NB-FLIP | NB/FLIP |", "| phase | FLIP s/frame | NB-FLIP s/frame |",
        "| solver seconds (all but output) |", "![Particles per frame](particles.png)",
        "![Solver seconds per frame](seconds.png)", "(kinetic_energy.png)", "(volume.png)"})
    EXPECT_NE(md.find(s), std::string::npos) << s;
  // The per-frame table lists frames 0..3 (fewer than 60 rows: all of them).
  for (int f = 0; f <= 3; ++f)
    EXPECT_NE(md.find("\n| " + std::to_string(f) + " | "), std::string::npos) << "frame " << f;
}

TEST(CompareScalingTest, ExponentsAreTheLeastSquaresFitOfTheListedPoints) {
  // A one-frame comparison at 12 cells, then both methods at 12 and 16 cells for two frames.
  const CompareRun run("scaling",
                       "--frames 1 --resolution 12 --threads 1 --scaling 16,12 --scaling-frames 2");
  ASSERT_EQ(run.outcome.exitCode, 0) << run.outcome.output;
  const fs::path out = run.out();
  expectPlotOfBothMethods(out / "scaling.png");
  const std::string md = nbflip::testing::readFile(out / "report.md");
  for (const char* s : {"## Scaling with resolution", "![Solver seconds per frame and peak memory",
                        "(scaling.png)", "| seconds per frame ~ N^k |", "| peak memory ~ N^k |"})
    EXPECT_NE(md.find(s), std::string::npos) << s;
  const json& sc = run.report["scaling"];
  EXPECT_EQ(sc["resolutions"], json({12, 16}));  // sorted
  EXPECT_EQ(sc["frames"], 2);
  for (const char* m : {"flip", "nbflip"}) {
    SCOPED_TRACE(m);
    const json& pts = sc["methods"][m]["points"];
    ASSERT_EQ(pts.size(), 2u);
    std::vector<double> lx, ls, lm, lsub;
    for (const json& p : pts) {
      const int res = p["resolution"];
      // Two stepped frames (< 3): both are timed.
      EXPECT_EQ(p["frames_timed"], 2);
      const std::vector<json> lines = statsLines(
          out / "scaling" / (std::string(m) + "_" + std::to_string(res)) / "stats.jsonl");
      ASSERT_EQ(lines.size(), 3u);
      double s = 0, substeps = 0;
      for (std::size_t i = 1; i < lines.size(); ++i) {
        s += lines[i]["wall_seconds"].get<double>() -
             lines[i]["phase_seconds"]["output"].get<double>();
        substeps += lines[i]["substeps"].get<double>();
      }
      expectNear(s / 2, p["seconds_per_frame"].get<double>(), "seconds at " + std::to_string(res));
      expectNear(substeps / 2, p["substeps_per_frame"].get<double>(), "substeps");
      lx.push_back(std::log(res));
      ls.push_back(std::log(p["seconds_per_frame"].get<double>()));
      lm.push_back(std::log(p["peak_rss_bytes"].get<double>()));
      lsub.push_back(
          std::log(p["seconds_per_frame"].get<double>() / p["substeps_per_frame"].get<double>()));
    }
    // Two points: the least-squares slope is the slope through them.
    expectNear((ls[1] - ls[0]) / (lx[1] - lx[0]),
               sc["methods"][m]["seconds_exponent"].get<double>(), "seconds exponent");
    expectNear((lm[1] - lm[0]) / (lx[1] - lx[0]), sc["methods"][m]["memory_exponent"].get<double>(),
               "memory exponent");
    expectNear((lsub[1] - lsub[0]) / (lx[1] - lx[0]),
               sc["methods"][m]["seconds_per_substep_exponent"].get<double>(),
               "seconds per substep exponent");
  }
}

class CompareInputTest : public ::testing::Test {
 protected:
  /// Runs compare into dir_/out; a refused input must not have started any run.
  Outcome compare(const std::string& args) {
    return nbflip("compare " + args + " --out " + (dir_ / "out").string(), dir_ / "log.txt");
  }
  bool anyRunStarted() const { return fs::exists(dir_ / "out" / "flip"); }

  nbflip::testing::TempDir scratch_{
      ::testing::UnitTest::GetInstance()->current_test_info()->name()};
  const fs::path& dir_ = scratch_.path();
};

TEST_F(CompareInputTest, AMissingOrInvalidSceneExits2WithTheValidatorsMessages) {
  Outcome o = compare((dir_ / "nope.json").string());
  EXPECT_EQ(o.exitCode, 2) << o.output;
  EXPECT_NE(o.output.find("cannot read scene file"), std::string::npos) << o.output;
  EXPECT_FALSE(anyRunStarted());

  const fs::path bad = dir_ / "bad.json";
  std::ofstream(bad) << R"({"domain": {"resolution": -3}, "time": {"fps": 0}})";
  o = compare(bad.string());
  EXPECT_EQ(o.exitCode, 2) << o.output;
  EXPECT_NE(o.output.find("/domain/resolution"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("/time/fps"), std::string::npos) << o.output;
  EXPECT_FALSE(anyRunStarted());

  o = compare(kDamBreak.string() + " --resolution 2");
  EXPECT_EQ(o.exitCode, 2) << o.output;
  EXPECT_NE(o.output.find("--resolution"), std::string::npos) << o.output;
  EXPECT_FALSE(anyRunStarted());
}

TEST_F(CompareInputTest, ABadScalingListExits2NamingTheOptionAndTheItem) {
  const std::map<std::string, std::string> cases = {
      {"32,abc", "item \"abc\" is not an integer"},
      {"32,4", "item \"4\" is outside 8..512"},
      {"32,600", "item \"600\" is outside 8..512"},
      {"32,32", "item \"32\" is listed twice"},
      {"32", "needs at least two distinct resolutions"}};
  // CLI11 splits the list and skips empty items, so "32,,48" and "32,48," mean 32,48.
  for (const auto& [list, message] : cases) {
    SCOPED_TRACE(list);
    const Outcome o = compare(kDamBreak.string() + " --frames 1 --scaling " + list);
    EXPECT_EQ(o.exitCode, 2) << o.output;
    EXPECT_NE(o.output.find("--scaling"), std::string::npos) << o.output;
    EXPECT_NE(o.output.find(message), std::string::npos) << o.output;
    EXPECT_FALSE(anyRunStarted());
  }
}

TEST_F(CompareInputTest, AFailingRunExits1NamingTheMethodAndItsExitStatus) {
  // Valid as a scene (the mesh is resolved only when the run builds its obstacles), so the
  // child starts and then fails.
  const fs::path scene = dir_ / "missing_mesh.json";
  std::ofstream(scene) << R"({
    "name": "missing_mesh",
    "domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 8},
    "time": {"duration": 0.1, "fps": 30},
    "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.3, 1]}],
    "obstacles": [{"shape": "mesh", "mesh": "no_such_mesh.obj"}]
  })";
  const Outcome o = compare(scene.string());
  EXPECT_EQ(o.exitCode, 1) << o.output;
  EXPECT_NE(o.output.find("the FLIP run (flip"), std::string::npos) << o.output;
  // The child's missing mesh is bad input (2); compare's own outcome is a failed run (1).
  EXPECT_NE(o.output.find("failed with exit status 2"), std::string::npos) << o.output;
  // The child's own message reached the user.
  EXPECT_NE(o.output.find("no_such_mesh.obj"), std::string::npos) << o.output;
  // The comparison stopped there.
  EXPECT_EQ(o.output.find("== compare: NB-FLIP"), std::string::npos) << o.output;
  EXPECT_FALSE(fs::exists(dir_ / "out" / "report.json"));
}

}  // namespace
