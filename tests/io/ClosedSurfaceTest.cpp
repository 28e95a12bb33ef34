// Liquid against the grid box: the level set and the mesh are closed on the walls, the VDB reads
// air outside the box, and output.up_axis turns every file the same way.
#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/VolumeToMesh.h>

#include <Eigen/Geometry>
#include <cstring>
#include <fstream>
#include <sstream>

#include "IoTestUtil.h"
#include "MeshMeasure.h"
#include "solver/io/FrameWriter.h"
#include "solver/io/OutputFrame.h"
#include "solver/io/SurfaceMesh.h"

namespace nbflip {
namespace {

/// Exact signed distance to the box [lo, hi], sampled at cell centres.
CellField boxCellPhi(const GridGeometry& g, const Vec3d& lo, const Vec3d& hi) {
  CellField phi = makeCellField(g);
  for (int k = 0; k < g.cells.z(); ++k)
    for (int j = 0; j < g.cells.y(); ++j)
      for (int i = 0; i < g.cells.x(); ++i) {
        const Vec3d x = phi.position(i, j, k);
        const Vec3d q = (x - 0.5 * (lo + hi)).cwiseAbs() - 0.5 * (hi - lo);
        phi(i, j, k) = static_cast<float>(q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0));
      }
  return phi;
}

openvdb::FloatGrid::Ptr readSurface(const std::filesystem::path& path, std::size_t grids = 1) {
  openvdb::initialize();
  openvdb::io::File file(path.string());
  file.open();
  const openvdb::GridPtrVecPtr all = file.getGrids();
  file.close();
  EXPECT_EQ(all->size(), grids);
  return openvdb::gridPtrCast<openvdb::FloatGrid>(openvdb::findGridByName(*all, "surface"));
}

class WallLiquid : public ::testing::Test {
 protected:
  GridGeometry g = testing::unitCube(24);
  double band = 3.0 / 24;
  testing::TempDir dir;
};

// The case: a column against the x-, y- (floor) and z+ walls. Its box reaches past the
// grid so the liquid fills the wall cells; closed, the mesh encloses the column's 0.3*0.6*0.3 m^3.
TEST_F(WallLiquid, ColumnAgainstThreeWallsIsClosedWithItsVolume) {
  const CellField phi = boxCellPhi(g, Vec3d(-1, -1, 0.7), Vec3d(0.3, 0.6, 2.0));
  const SurfaceMesh mesh = extractSurfaceMesh(phi, band);
  ASSERT_GT(mesh.triangles.size(), 100u);
  EXPECT_EQ(testing::boundaryEdges(mesh), 0u);
  EXPECT_NEAR(testing::enclosedVolume(mesh), 0.3 * 0.6 * 0.3, 0.01 * 0.054);
  // The wall caps lie on the walls and face out of the liquid.
  std::size_t onWall = 0;
  for (std::size_t n = 0; n < mesh.points.size(); ++n) {
    if (std::abs(mesh.points[n].z() - 1.0f) > 1e-5f) continue;
    ++onWall;
    EXPECT_GT(mesh.normals[n].z(), 0.5f);
  }
  EXPECT_GT(onWall, 20u);
}

TEST_F(WallLiquid, FullTankIsTheBoxAndAirOutsideEveryFace) {
  const CellField phi = makeCellField(g, -1.0f);  // liquid in every cell, deep inside
  const SurfaceMesh mesh = extractSurfaceMesh(phi, band);
  EXPECT_EQ(testing::boundaryEdges(mesh), 0u);
  EXPECT_NEAR(testing::enclosedVolume(mesh), 1.0, 1e-4);

  const auto path = dir / "surface_0000.vdb";
  writeLevelSetVdb(path, phi, "surface", band, nullptr);
  const auto grid = readSurface(path);
  ASSERT_TRUE(grid);
  const auto acc = grid->getConstAccessor();
  EXPECT_LT(acc.getValue(openvdb::Coord(12, 12, 12)), 0.0f);
  // Beyond each of the six faces, near (ghost layers) and far (tiles and the root's background).
  for (int a = 0; a < 3; ++a)
    for (int side : {-1, 1})
      for (int d : {1, 2, 4, 9, 40, 100, 1000}) {
        openvdb::Coord c(12, 12, 12);
        c[a] = side < 0 ? -d : 23 + d;
        EXPECT_GT(acc.getValue(c), 0.0f) << "axis " << a << " side " << side << " at " << d;
      }
  // The walls themselves are the surface: half a cell beyond the outer cell centres.
  EXPECT_NEAR(acc.getValue(openvdb::Coord(12, 12, 23)), -0.5 * g.h, 1e-6);
  EXPECT_NEAR(acc.getValue(openvdb::Coord(12, 12, 24)), 0.5 * g.h, 1e-6);
}

TEST_F(WallLiquid, UpAxisZTurnsVdbAndMeshAlike) {
  const CellField phi = boxCellPhi(g, Vec3d(-1, -1, 0.7), Vec3d(0.3, 0.6, 2.0));
  OutputSettings out = testing::allOutputs(false);
  out.surfaceVdb = true;
  out.surfaceMesh = MeshFormat::Ply;
  out.upAxis = UpAxis::Z;
  const MacGrid vel = testing::linearVelocity(g, Vec3d(1.0, 2.0, 3.0));
  const CellField pressure = makeCellField(g);
  const NodeField solid = makeNodeField(g, 1e6f);
  const Particles particles;
  writeFrameFiles(RunLayout(dir.path()), out, FrameInfo{3, 0.1, "z", "flip"},
                  FrameData{phi, vel, pressure, solid, particles, band});

  // The VDB, meshed by OpenVDB itself through its own transform, and our PLY: same bounds.
  const auto grid = readSurface(dir / "frames" / "surface_0003.vdb");
  ASSERT_TRUE(grid);
  EXPECT_EQ(grid->metaValue<std::string>("up_axis"), "z");
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec4I> quads;
  openvdb::tools::volumeToMesh(*grid, points, quads, 0.0);
  ASSERT_FALSE(points.empty());
  Eigen::AlignedBox3d vdbBox, meshBox;
  for (const auto& p : points)
    vdbBox.extend(Vec3d(p.x(), p.y(), p.z()));

  std::ifstream in(dir / "frames" / "surface_0003.ply", std::ios::binary);
  std::string line, header;
  std::size_t vertices = 0;
  while (std::getline(in, line) && line != "end_header") {
    header += line + "\n";
    if (line.rfind("element vertex ", 0) == 0) vertices = std::stoul(line.substr(15));
  }
  EXPECT_NE(header.find("comment up_axis z\n"), std::string::npos) << header;
  EXPECT_NE(header.find("property float vx\nproperty float vy\nproperty float vz\n"),
            std::string::npos);
  std::vector<float> v(9 * vertices);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * 4));
  ASSERT_TRUE(in);
  for (std::size_t n = 0; n < vertices; ++n) {
    const Vec3d p(v[9 * n], v[9 * n + 1], v[9 * n + 2]);
    meshBox.extend(p);
    // Vertex velocity: the grid's (x, 2y, 3z) at the y-up point (x, z', -y'), turned to z-up.
    const Vec3d solver(p.x(), p.z(), -p.y());
    const Vec3d expected =
        toOutputFrame(Vec3d(solver.x(), 2 * solver.y(), 3 * solver.z()), UpAxis::Z);
    ASSERT_NEAR(v[9 * n + 6], expected.x(), 1e-4);
    ASSERT_NEAR(v[9 * n + 7], expected.y(), 1e-4);
    ASSERT_NEAR(v[9 * n + 8], expected.z(), 1e-4);
  }
  // OpenVDB's own mesher rounds the column's edges where ours keeps them sharp: the boxes agree
  // to a tenth of a cell.
  const double tenth = 0.1 * g.h;
  EXPECT_LT((vdbBox.min() - meshBox.min()).cwiseAbs().maxCoeff(), tenth);
  EXPECT_LT((vdbBox.max() - meshBox.max()).cwiseAbs().maxCoeff(), tenth);
  // z-up: the column's 0.6 m height is along z, its depth against the old z+ wall at y = -1.
  EXPECT_NEAR(meshBox.min().z(), 0.0, 1e-5);
  EXPECT_NEAR(meshBox.max().z(), 0.6, tenth);
  EXPECT_NEAR(meshBox.min().y(), -1.0, 1e-5);
  EXPECT_NEAR(meshBox.max().y(), -0.7, tenth);
  EXPECT_NEAR(meshBox.max().x(), 0.3, tenth);
  // Every PLY vertex lies on the VDB's zero set, read through the VDB's own (z-up) transform
  // (within half a cell: trilinear sampling rounds the column's sharp edges, where our vertices
  // sit; a wrong turn would be off by many cells).
  const auto acc = grid->getConstAccessor();
  for (std::size_t n = 0; n < vertices; ++n) {
    const openvdb::Vec3d index =
        grid->worldToIndex(openvdb::Vec3d(v[9 * n], v[9 * n + 1], v[9 * n + 2]));
    ASSERT_LT(std::abs(openvdb::tools::BoxSampler::sample(acc, index)), 0.5 * g.h) << n;
  }
}

TEST(OutputFrame, RotationIsRightHandedAndFieldsFollowIt) {
  EXPECT_EQ(toOutputFrame(Vec3d(1, 2, 3), UpAxis::Z), Vec3d(1, -3, 2));
  EXPECT_EQ(toOutputFrame(Vec3d(1, 2, 3), UpAxis::Y), Vec3d(1, 2, 3));
  // Proper rotation: x cross y = z in both frames.
  const Vec3d x = toOutputFrame(Vec3d::UnitX().eval(), UpAxis::Z);
  const Vec3d y = toOutputFrame(Vec3d::UnitY().eval(), UpAxis::Z);
  EXPECT_EQ(x.cross(y), toOutputFrame(Vec3d::UnitZ().eval(), UpAxis::Z));

  GridGeometry g;
  g.cells = Vec3i(4, 5, 6);
  g.h = 0.5;
  g.origin = Vec3d(1, 2, 3);
  for (Location loc :
       {Location::CellCenter, Location::FaceX, Location::FaceY, Location::FaceZ, Location::Node}) {
    Field3<float> f(g, loc);
    for (std::size_t n = 0; n < f.size(); ++n)
      f[n] = static_cast<float>(n);
    const Field3<float> r = toOutputFrame(f, UpAxis::Z);
    ASSERT_EQ(r.size(), f.size());
    // Every sample keeps its value at its turned world position.
    for (int k = 0; k < f.dims().z(); ++k)
      for (int j = 0; j < f.dims().y(); ++j)
        for (int i = 0; i < f.dims().x(); ++i) {
          const Vec3d p = toOutputFrame(f.position(i, j, k), UpAxis::Z);
          const Vec3d q = r.toSampleSpace(p);
          const Vec3i idx = q.array().round().cast<int>();
          ASSERT_LT((q - idx.cast<double>()).norm(), 1e-9);
          ASSERT_EQ(r(idx.x(), idx.y(), idx.z()), f(i, j, k));
        }
  }
}

}  // namespace
}  // namespace nbflip
