#include "solver/io/FrameWriter.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>

#include "IoTestUtil.h"

namespace nbflip {
namespace {

/// A frame as the solver would hand it over: a sphere falling into a pool on a 64^3 grid, with
/// 8 particles per cell in the liquid's narrow band.
struct PoolFrame {
  GridGeometry g = testing::unitCube(64);
  double band = 3.0 / 64;
  CellField phi = testing::sphereCellPhi(g, Vec3d(0.5, 0.6, 0.5), 0.2);
  MacGrid velocity = testing::linearVelocity(g, Vec3d(0.1, -1.0, 0.2));
  CellField pressure = makeCellField(g);
  NodeField solid = testing::sphereNodePhi(g, Vec3d(0.8, 0.1, 0.25), 0.12);
  Particles particles;

  PoolFrame() {
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> jitter(0.0f, 1.0f);
    for (int k = 0; k < 64; ++k)
      for (int j = 0; j < 64; ++j)
        for (int i = 0; i < 64; ++i) {
          const Vec3d x = phi.position(i, j, k);
          const double pool = x.y() - 0.2;
          phi(i, j, k) = static_cast<float>(std::min<double>(phi(i, j, k), pool));
          pressure(i, j, k) = static_cast<float>(std::max(0.0, -pool) * 1000.0 * 9.81);
          if (phi(i, j, k) > 0.0f || phi(i, j, k) < -band) continue;
          for (int n = 0; n < 8; ++n) {
            const Vec3f p = (g.node(i, j, k) + g.h * Vec3d(jitter(rng), jitter(rng), jitter(rng)))
                                .cast<float>();
            particles.add(p, velocity.velocity(p.cast<double>()).cast<float>());
          }
        }
  }
  FrameData data() const { return FrameData{phi, velocity, pressure, solid, particles, band}; }
};

TEST(FrameFiles, EveryOutputAt64CubedWithSizesAndTimes) {
  testing::TempDir dir;
  const PoolFrame frame;
  const FrameInfo info{42, 1.4, "pool", "nbflip"};
  const FrameData data = frame.data();

  const auto start = std::chrono::steady_clock::now();
  const auto files = writeFrameFiles(RunLayout(dir.path()), testing::allOutputs(true), info, data);
  const double total =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const char* names[] = {"surface_0042.vdb",   "velocity_0042.vdb", "surface_0042.obj",
                         "fields_0042.h5",     "fields_0042.xmf",   "particles_0042.h5",
                         "particles_0042.xmf", "preview_0042.png"};
  ASSERT_EQ(files.size(), 8u);
  std::uint64_t bytes = 0;
  for (std::size_t n = 0; n < files.size(); ++n) {
    EXPECT_EQ(files[n].path, dir / "frames" / names[n]);
    EXPECT_EQ(files[n].bytes, std::filesystem::file_size(files[n].path));
    EXPECT_GT(files[n].bytes, 0u);
    bytes += files[n].bytes;
  }
  // Only the eight final names: no temporary file is left behind.
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir / "frames"))
    ++entries;
  EXPECT_EQ(entries, 8u);

  // Each output on its own, for the per-file cost.
  std::printf("64^3 frame, %zu particles: all eight files %.3f s, %llu bytes\n",
              frame.particles.size(), total, static_cast<unsigned long long>(bytes));
  struct Single {
    const char* label;
    bool OutputSettings::*flag;  ///< null for the mesh, chosen by its format
    MeshFormat mesh;
  };
  const Single singles[] = {
      {"surface vdb", &OutputSettings::surfaceVdb, MeshFormat::None},
      {"velocity vdb", &OutputSettings::velocityVdb, MeshFormat::None},
      {"surface obj", nullptr, MeshFormat::Obj},
      {"surface ply", nullptr, MeshFormat::Ply},
      {"fields h5", &OutputSettings::fieldsH5, MeshFormat::None},
      {"particles h5", &OutputSettings::particlesH5, MeshFormat::None},
      {"preview png", &OutputSettings::previewPng, MeshFormat::None},
  };
  for (const Single& single : singles) {
    OutputSettings one = testing::allOutputs(false);
    if (single.flag) one.*single.flag = true;
    one.surfaceMesh = single.mesh;
    const auto t0 = std::chrono::steady_clock::now();
    const auto written = writeFrameFiles(RunLayout(dir / "single"), one, info, data);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // An HDF5 file comes with its XDMF description.
    ASSERT_EQ(written.size(), single.flag == &OutputSettings::fieldsH5 ||
                                      single.flag == &OutputSettings::particlesH5
                                  ? 2u
                                  : 1u);
    std::printf("  %-13s %10llu bytes %7.3f s\n", single.label,
                static_cast<unsigned long long>(written[0].bytes), s);
  }
  EXPECT_LT(total, 10.0);
}

TEST(FrameFiles, NothingAskedNothingWritten) {
  testing::TempDir dir;
  const PoolFrame frame;
  EXPECT_TRUE(
      writeFrameFiles(RunLayout(dir.path()), testing::allOutputs(false), FrameInfo{}, frame.data())
          .empty());
  EXPECT_TRUE(std::filesystem::is_directory(dir / "frames"));
}

TEST(FrameFiles, FramesDirectoryThatIsAFileIsAClearError) {
  testing::TempDir dir;
  std::ofstream(dir / "frames") << "not a directory";
  const PoolFrame frame;
  try {
    writeFrameFiles(RunLayout(dir.path()), testing::allOutputs(true), FrameInfo{}, frame.data());
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("frames directory"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace nbflip
