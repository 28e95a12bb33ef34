// Simulated liquid against the walls: every frame's mesh is closed and holds the stats'
// liquid_volume, and the surface VDB reads air beyond every face of the domain.
#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include "RunFixture.h"
#include "tests/io/MeshMeasure.h"

namespace nbflip {
namespace {

void expectClosedMeshesWithStatsVolume(const Scene& scene, const testing::RunDir& dir) {
  const auto frames = testing::runScene(scene, dir.path());
  ASSERT_EQ(frames.size(), static_cast<std::size_t>(scene.time.frameCount() + 1));
  for (const FrameStats& st : frames) {
    char name[32];
    std::snprintf(name, sizeof name, "frames/surface_%04d.obj", st.frame);
    const SurfaceMesh mesh = testing::readObj(dir / name);
    ASSERT_GT(mesh.triangles.size(), 100u) << name;
    EXPECT_EQ(testing::boundaryEdges(mesh), 0u) << name;
    const double volume = testing::enclosedVolume(mesh);
    std::printf("frame %d: mesh %.6f m^3, liquid_volume %.6f m^3 (%+.2f%%)\n", st.frame, volume,
                st.liquidVolume, 100.0 * (volume / st.liquidVolume - 1.0));
    EXPECT_NEAR(volume / st.liquidVolume, 1.0, 0.02) << name;
  }
}

// The case: a column against the x-, z+ walls and the floor.
TEST(ClosedSurfaceRun, ColumnAgainstAWall) {
  testing::RunDir dir;
  expectClosedMeshesWithStatsVolume(
      testing::outputScene(Vec3d(1, 1, 1), 24, Vec3d(0, 0, 0.7), Vec3d(0.3, 0.6, 1), 4), dir);
}

// A dam across the whole width of the tank: liquid against four walls at once.
TEST(ClosedSurfaceRun, FullWidthDamBreak) {
  testing::RunDir dir;
  expectClosedMeshesWithStatsVolume(
      testing::outputScene(Vec3d(1, 0.5, 0.25), 32, Vec3d(0, 0, 0), Vec3d(0.3, 0.35, 0.25), 4),
      dir);
}

TEST(ClosedSurfaceRun, SurfaceVdbIsAirOutsideTheDomainOnEverySide) {
  testing::RunDir dir;
  const Scene scene =
      testing::outputScene(Vec3d(1, 1, 1), 16, Vec3d(0, 0, 0.6), Vec3d(0.4, 0.5, 1), 2);
  testing::runScene(scene, dir.path());
  openvdb::initialize();
  for (int frame = 0; frame <= 2; ++frame) {
    char name[32];
    std::snprintf(name, sizeof name, "frames/surface_%04d.vdb", frame);
    openvdb::io::File file((dir / name).string());
    file.open();
    const auto grids = file.getGrids();
    file.close();
    const auto surface =
        openvdb::gridPtrCast<openvdb::FloatGrid>(openvdb::findGridByName(*grids, "surface"));
    const auto velocity =
        openvdb::gridPtrCast<openvdb::Vec3SGrid>(openvdb::findGridByName(*grids, "velocity"));
    ASSERT_TRUE(surface && velocity) << "both grids in " << name;
    EXPECT_EQ(velocity->metaValue<std::string>("units"), "m/s");
    EXPECT_EQ(surface->metaValue<std::string>("up_axis"), "y");
    const auto acc = surface->getConstAccessor();
    // World points beyond each face, from just past the ghost layers to metres away, through
    // the middle of the column and through a corner of the domain.
    const Vec3d probes[] = {Vec3d(0.2, 0.25, 0.8), Vec3d(0.02, 0.02, 0.98)};
    for (const Vec3d& inside : probes) {
      EXPECT_LT(acc.getValue(surface->transform().worldToIndexCellCentered(
                    openvdb::Vec3d{inside.x(), inside.y(), inside.z()})),
                0.0f)
          << name;
      for (int a = 0; a < 3; ++a)
        for (double side : {-1.0, 1.0})
          for (double d : {0.01, 0.05, 0.3, 3.0, 50.0}) {
            Vec3d x = inside;
            x[a] = side < 0 ? -d : 1.0 + d;
            const float v = acc.getValue(
                surface->transform().worldToIndexCellCentered(openvdb::Vec3d{x.x(), x.y(), x.z()}));
            EXPECT_GT(v, 0.0f) << name << " at " << x.transpose();
          }
    }
  }
}

}  // namespace
}  // namespace nbflip
