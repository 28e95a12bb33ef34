// particles_NNNN.h5 /id: one number per particle for the whole run, carried through sorting,
// resampling and emission, and through a checkpoint, so a resumed run writes the same ids.
#include <gtest/gtest.h>

#include <H5Cpp.h>

#include <map>
#include <set>

#include "RunFixture.h"

namespace nbflip {
namespace {

struct ParticleFile {
  std::vector<std::uint64_t> id;
  std::vector<float> position;  // N x 3
  std::string upAxis;
};

ParticleFile readParticles(const std::filesystem::path& path) {
  H5::H5File file(path.string(), H5F_ACC_RDONLY);
  ParticleFile out;
  H5::DataSet ids = file.openDataSet("id");
  hsize_t n = 0;
  ids.getSpace().getSimpleExtentDims(&n);
  out.id.resize(n);
  out.position.resize(3 * n);
  if (n > 0) {
    ids.read(out.id.data(), H5::PredType::NATIVE_UINT64);
    file.openDataSet("position").read(out.position.data(), H5::PredType::NATIVE_FLOAT);
  }
  file.openAttribute("up_axis").read(file.openAttribute("up_axis").getStrType(), out.upAxis);
  return out;
}

std::filesystem::path particlesFile(const std::filesystem::path& run, int frame) {
  char name[40];
  std::snprintf(name, sizeof name, "frames/particles_%04d.h5", frame);
  return run / name;
}

Scene emittingScene() {
  Scene s = testing::outputScene(Vec3d(1, 1, 0.25), 16, Vec3d(0, 0, 0), Vec3d(0.3, 0.4, 0.25), 6);
  EmitterSettings e;
  e.shape = testing::box(Vec3d(0.6, 0.6, 0.05), Vec3d(0.7, 0.7, 0.2));
  e.velocity = Vec3d(0, -1, 0);
  e.end = 0.1;
  s.emitters.push_back(e);
  s.output.surfaceVdb = false;
  s.output.velocityInSurface = false;
  s.output.surfaceMesh = MeshFormat::None;
  s.output.fieldsH5 = false;
  s.output.checkpointEvery = 3;
  return s;
}

TEST(ParticleIds, UniqueAndStableAcrossFrames) {
  testing::RunDir dir;
  const Scene scene = emittingScene();
  testing::runScene(scene, dir.path());
  const double h = 1.0 / 16, maxStep = (scene.solver.cfl * scene.solver.maxSubsteps + 1) * h;
  std::map<std::uint64_t, Vec3d> previous;
  std::uint64_t largest = 0;
  std::size_t kept = 0, total = 0;
  for (int frame = 0; frame <= 6; ++frame) {
    const ParticleFile p = readParticles(particlesFile(dir.path(), frame));
    EXPECT_EQ(p.upAxis, "y");
    ASSERT_FALSE(p.id.empty());
    std::set<std::uint64_t> unique(p.id.begin(), p.id.end());
    EXPECT_EQ(unique.size(), p.id.size()) << "frame " << frame << ": an id used twice";
    std::map<std::uint64_t, Vec3d> now;
    for (std::size_t n = 0; n < p.id.size(); ++n) {
      const Vec3d x(p.position[3 * n], p.position[3 * n + 1], p.position[3 * n + 2]);
      now[p.id[n]] = x;
      largest = std::max(largest, p.id[n]);
      const auto before = previous.find(p.id[n]);
      if (before == previous.end()) continue;
      ++kept;
      // The same particle one frame later is where the flow could have carried it.
      ASSERT_LT((x - before->second).norm(), maxStep) << "id " << p.id[n] << " jumped";
    }
    total += p.id.size();
    previous = std::move(now);
  }
  // Most particles live on from frame to frame; the emitter and resampling hand out new ids.
  EXPECT_GT(kept, total / 2);
  EXPECT_GT(largest + 1, readParticles(particlesFile(dir.path(), 0)).id.size());
}

TEST(ParticleIds, ResumedRunWritesTheSameIds) {
  testing::RunDir dir;
  Scene scene = emittingScene();
  testing::runScene(scene, dir / "whole");
  scene.time.duration = 3 / 30.0;
  testing::runScene(scene, dir / "split");
  scene.time.duration = 6 / 30.0;
  testing::runScene(scene, dir / "split", /*resume=*/true);
  for (int frame = 4; frame <= 6; ++frame) {
    const ParticleFile a = readParticles(particlesFile(dir / "whole", frame));
    const ParticleFile b = readParticles(particlesFile(dir / "split", frame));
    EXPECT_EQ(a.id, b.id) << "frame " << frame;
    EXPECT_EQ(a.position, b.position) << "frame " << frame;
  }
}

}  // namespace
}  // namespace nbflip
