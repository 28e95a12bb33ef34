// `nbflip sdf`'s function: the VDB file it writes, read back with OpenVDB.
#include <gtest/gtest.h>

#include <openvdb/openvdb.h>

#include "MeshFixtures.h"
#include "solver/shapes/MeshSdfFile.h"

namespace nbflip {
namespace {

TEST(MeshSdfFile, WritesANamedLevelSetWithItsTransform) {
  const testing::TempDir dir("sdffile");
  // The bunny in its own units (about 10 m long) at 0.25 m cells.
  const double h = 0.25;
  const auto out = dir / "bunny.vdb";
  writeMeshSdfVdb(testing::bunnyPath(), h, out);
  // Nothing but the result is left in the folder: the temporary was renamed.
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 1);

  openvdb::initialize();
  openvdb::io::File file(out.string());
  file.open();
  const openvdb::GridBase::Ptr base = file.readGrid("sdf");
  file.close();
  const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  ASSERT_TRUE(grid);
  EXPECT_EQ(grid->getGridClass(), openvdb::GRID_LEVEL_SET);
  EXPECT_DOUBLE_EQ(grid->voxelSize()[0], h);
  EXPECT_NEAR(grid->background(), kSdfFileBandCells * h, 1e-6);
  EXPECT_GT(grid->activeVoxelCount(), 1000u);

  // Voxel centres hold the exact SDF (to float precision).
  MeshReport r;
  const MeshSdf exact(loadTriangleMesh(testing::bunnyPath(), 1'000'000, &r), r,
                      {MeshSdf::Method::Exact, 0, 0});
  double worst = 0.0;
  int checked = 0;
  for (auto it = grid->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d w = grid->indexToWorld(it.getCoord());
    const double e = exact.signedDistance(Vec3d(w.x(), w.y(), w.z()));
    if (std::abs(e) > 2 * h) continue;
    worst = std::max(worst, std::abs(*it - e));
    ++checked;
  }
  EXPECT_GT(checked, 1000);
  EXPECT_LT(worst, 1e-5 * h);
  // The deep inside (inactive) reads as the negative band.
  const Vec3d inside(0.0, 2.0, 0.0);
  ASSERT_LT(exact.signedDistance(inside), -kSdfFileBandCells * h);
  EXPECT_LT(grid->tree().getValue(grid->transform().worldToIndexCellCentered(
                openvdb::Vec3d(inside.x(), inside.y(), inside.z()))),
            0.0f);
}

TEST(MeshSdfFile, BadArgumentsAreNamed) {
  const testing::TempDir dir("sdfbad");
  EXPECT_THROW(writeMeshSdfVdb(testing::bunnyPath(), 0.0, dir / "a.vdb"), std::runtime_error);
  EXPECT_THROW(writeMeshSdfVdb(testing::bunnyPath(), -1.0, dir / "a.vdb"), std::runtime_error);
  try {
    writeMeshSdfVdb(testing::bunnyPath(), 0.5, dir / "no" / "such" / "a.vdb");
    FAIL() << "missing folder accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
  try {
    writeMeshSdfVdb(dir / "missing.stl", 0.5, dir / "a.vdb");
    FAIL() << "missing mesh accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.stl"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "a.vdb"));
}

}  // namespace
}  // namespace nbflip
