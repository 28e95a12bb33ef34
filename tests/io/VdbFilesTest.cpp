#include "solver/io/VdbFiles.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cmath>

#include "IoTestUtil.h"
#include "solver/io/FrameWriter.h"

namespace nbflip {
namespace {

openvdb::GridBase::Ptr readOnlyGrid(const std::filesystem::path& path) {
  openvdb::initialize();
  openvdb::io::File file(path.string());
  file.open();
  openvdb::GridPtrVecPtr grids = file.getGrids();
  file.close();
  EXPECT_EQ(grids->size(), 1u);
  return grids->front();
}

class SphereVdb : public testing::SphereLiquidTest {
 protected:
  FrameInfo info{7, 0.25, "sphere_drop", "nbflip"};
};

TEST_F(SphereVdb, LevelSetGridClassNameTransformValuesAndMetadata) {
  const auto path = dir / "surface_0007.vdb";
  const std::uint64_t bytes = writeLevelSetVdb(path, phi, "surface", band, &info);
  EXPECT_EQ(bytes, std::filesystem::file_size(path));

  auto base = readOnlyGrid(path);
  auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  ASSERT_TRUE(grid);
  EXPECT_EQ(grid->getName(), "surface");
  EXPECT_EQ(grid->getGridClass(), openvdb::GRID_LEVEL_SET);
  EXPECT_FLOAT_EQ(grid->background(), static_cast<float>(band));
  EXPECT_DOUBLE_EQ(grid->voxelSize()[0], g.h);

  // Voxel (i,j,k) sits at the centre of cell (i,j,k).
  const openvdb::Vec3d w = grid->indexToWorld(openvdb::Coord(3, 5, 30));
  EXPECT_NEAR(w.x(), 3.5 / 32, 1e-12);
  EXPECT_NEAR(w.y(), 5.5 / 32, 1e-12);
  EXPECT_NEAR(w.z(), 30.5 / 32, 1e-12);

  auto acc = grid->getConstAccessor();
  // In the band: cell (16,16,24) has centre (16.5, 16.5, 24.5) h, at distance
  // sqrt(0.5^2 + 0.5^2 + 8.5^2) h = 8.5294 h from the centre, so phi = 0.5294 h.
  const openvdb::Coord inBand(16, 16, 24);
  EXPECT_TRUE(acc.isValueOn(inBand));
  EXPECT_NEAR(acc.getValue(inBand), (std::sqrt(0.5 + 8.5 * 8.5) - 8.0) / 32, 1e-6);
  // Deep inside (phi = -7.13 h) and far outside: not stored, -band and +band.
  EXPECT_FALSE(acc.isValueOn(openvdb::Coord(16, 16, 16)));
  EXPECT_FLOAT_EQ(acc.getValue(openvdb::Coord(16, 16, 16)), -static_cast<float>(band));
  EXPECT_FALSE(acc.isValueOn(openvdb::Coord(0, 0, 0)));
  EXPECT_FLOAT_EQ(acc.getValue(openvdb::Coord(0, 0, 0)), static_cast<float>(band));

  // Exactly the cells with |phi| < band are active.
  std::size_t expected = 0;
  for (std::size_t n = 0; n < phi.size(); ++n)
    expected += std::abs(phi[n]) < band;
  EXPECT_EQ(grid->activeVoxelCount(), expected);
  EXPECT_GT(expected, 1000u);

  EXPECT_EQ(grid->metaValue<openvdb::Int32>("frame"), 7);
  EXPECT_DOUBLE_EQ(grid->metaValue<double>("time"), 0.25);
  EXPECT_EQ(grid->metaValue<std::string>("scene"), "sphere_drop");
  EXPECT_EQ(grid->metaValue<std::string>("method"), "nbflip");
}

TEST_F(SphereVdb, LevelSetWithoutFrameInfoAndBadBand) {
  const auto path = dir / "sdf.vdb";
  writeLevelSetVdb(path, phi, "obstacle", band, nullptr);
  auto grid = readOnlyGrid(path);
  EXPECT_EQ(grid->getName(), "obstacle");
  EXPECT_FALSE(grid->getMetadata<openvdb::Int32Metadata>("frame"));
  EXPECT_THROW(writeLevelSetVdb(dir / "bad.vdb", phi, "surface", 0.0, nullptr), std::runtime_error);
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.vdb"));
}

TEST_F(SphereVdb, VelocityGridIsCellCentredAverage) {
  const MacGrid vel = testing::linearVelocity(g, Vec3d(1.0, -2.0, 3.0));
  const auto path = dir / "velocity_0007.vdb";
  writeVelocityVdb(path, vel, phi, band, UpAxis::Y, &info);
  auto grid = openvdb::gridPtrCast<openvdb::Vec3SGrid>(readOnlyGrid(path));
  ASSERT_TRUE(grid);
  EXPECT_EQ(grid->getName(), "velocity");
  EXPECT_EQ(grid->getVectorType(), openvdb::VEC_CONTRAVARIANT_RELATIVE);
  EXPECT_TRUE(grid->isInWorldSpace());
  EXPECT_EQ(grid->metaValue<std::string>("staggering"), "cell-centred");
  EXPECT_EQ(grid->metaValue<openvdb::Int32>("frame"), 7);

  auto acc = grid->getConstAccessor();
  // Cell (16,16,16) is inside: average of faces at x = 16h and 17h is 16.5h, etc.
  const openvdb::Vec3s v = acc.getValue(openvdb::Coord(16, 16, 16));
  EXPECT_NEAR(v.x(), 16.5 / 32, 1e-6);
  EXPECT_NEAR(v.y(), -2.0 * 16.5 / 32, 1e-6);
  EXPECT_NEAR(v.z(), 3.0 * 16.5 / 32, 1e-6);
  // Far outside the liquid band: not stored, zero.
  EXPECT_FALSE(acc.isValueOn(openvdb::Coord(1, 1, 1)));
  EXPECT_EQ(acc.getValue(openvdb::Coord(1, 1, 1)), openvdb::Vec3s(0.0f));
  std::size_t expected = 0;
  for (std::size_t n = 0; n < phi.size(); ++n)
    expected += phi[n] < band;
  EXPECT_EQ(grid->activeVoxelCount(), expected);
}

TEST_F(SphereVdb, FrameFilesFollowOutputSwitches) {
  OutputSettings out = testing::allOutputs(false);
  out.surfaceVdb = true;
  out.velocityVdb = true;
  const MacGrid vel(g);
  const CellField pressure = makeCellField(g);
  const NodeField solid = makeNodeField(g, 1e6f);
  const Particles particles;
  const FrameData data{phi, vel, pressure, solid, particles, band};
  const auto files = writeFrameFiles(RunLayout(dir.path()), out, info, data);
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0].path, dir / "frames" / "surface_0007.vdb");
  EXPECT_EQ(files[1].path, dir / "frames" / "velocity_0007.vdb");
  for (const auto& f : files)
    EXPECT_EQ(f.bytes, std::filesystem::file_size(f.path));
}

}  // namespace
}  // namespace nbflip
