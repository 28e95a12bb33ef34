// Reading meshes: the shipped bunny, every supported format, and every kind of bad file.
#include <gtest/gtest.h>

#include <limits>

#include "MeshFixtures.h"
#include "solver/shapes/MeshSdf.h"

namespace nbflip {
namespace {

using testing::TempDir;

/// Expects loadTriangleMesh(file) to throw a message that names the file and contains `reason`.
void expectMeshError(const std::filesystem::path& file, const std::string& reason,
                     std::size_t maxTriangles = 1'000'000) {
  try {
    loadTriangleMesh(file, maxTriangles);
    FAIL() << file << " was accepted";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(file.string()), std::string::npos) << m;
    EXPECT_NE(m.find(reason), std::string::npos) << m;
  }
}

TEST(MeshFile, BunnyIsClosedAndOutwardOriented) {
  MeshReport r;
  const TriangleMesh m = loadTriangleMesh(testing::bunnyPath(), 1'000'000, &r);
  EXPECT_EQ(m.vertices.size(), 1839u);
  EXPECT_EQ(m.triangles.size(), 3674u);
  // Euler: V - E + F = 2 for a closed genus-0 surface with E = 3F/2.
  EXPECT_EQ(1839 - 3674 * 3 / 2 + 3674, 2);
  EXPECT_TRUE(r.closedOriented);
  EXPECT_FALSE(r.reoriented);
  EXPECT_EQ(r.degenerateRemoved, 0u);
  EXPECT_GT(r.volume, 0.0);
}

TEST(MeshFile, InsideOutClosedMeshIsFlipped) {
  TriangleMesh m = testing::icosphere(1, 1.0, Vec3d::Zero());
  for (auto& t : m.triangles)
    std::swap(t[1], t[2]);
  const MeshReport r = cleanMesh(m, "inverted");
  EXPECT_TRUE(r.closedOriented);
  EXPECT_TRUE(r.reoriented);
  // Volume of the 80-face icosphere inscribed in the unit sphere: a bit under 4/3 pi.
  EXPECT_GT(r.volume, 3.5);
  EXPECT_LT(r.volume, 4.0 / 3.0 * M_PI);
}

TEST(MeshFile, BadFilesNameTheFileAndTheReason) {
  const TempDir dir("bad");
  expectMeshError(dir / "missing.obj", "not a readable file");
  expectMeshError(dir.path(), "not a readable file");

  testing::writeText(dir / "empty.obj", "");
  expectMeshError(dir / "empty.obj", "is empty");
  testing::writeText(dir / "comments.obj",
                     std::string(20, '#') + "\n# only comments, no geometry\n");
  expectMeshError(dir / "comments.obj", "no triangles");
  testing::writeText(dir / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  expectMeshError(dir / "points.obj", "no triangles");

  testing::writeText(dir / "garbage.stl", "this is not a mesh file at all");
  expectMeshError(dir / "garbage.stl", "cannot be read");
  testing::writeText(dir / "garbage.xyz123", "v 0 0 0\n");
  expectMeshError(dir / "garbage.xyz123", "cannot be read");

  // NaN in a binary STL, where no parser can reject it before us.
  TriangleMesh tri;
  tri.vertices = {{0, 0, 0}, {1, 0, 0}, {0, std::numeric_limits<double>::quiet_NaN(), 0}};
  tri.triangles = {{0, 1, 2}};
  testing::writeStlBinary(tri, dir / "nan.stl");
  expectMeshError(dir / "nan.stl", "NaN or infinite");
  tri.vertices[2] = {0, std::numeric_limits<double>::infinity(), 0};
  testing::writePly(tri, dir / "inf.ply", true);
  expectMeshError(dir / "inf.ply", "NaN or infinite");

  testing::writeText(dir / "flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 5 5 5\nf 1 2 3\nf 1 1 4\n");
  expectMeshError(dir / "flat.obj", "all 2 triangles are degenerate");

  // Counted before assimp reads it, and only as far as the limit.
  expectMeshError(testing::bunnyPath(), "has at least 1001 triangles, more than the limit 1000",
                  1000);
}

TEST(MeshFile, DegenerateTrianglesAreDroppedFromAGoodMesh) {
  TriangleMesh m = testing::icosphere(1, 1.0, Vec3d::Zero());
  const std::size_t n = m.triangles.size();
  m.triangles.push_back({0, 0, 1});
  m.vertices.push_back(0.5 * (m.vertices[0] + m.vertices[1]));
  m.triangles.push_back({0, 1, static_cast<int>(m.vertices.size()) - 1});
  const MeshReport r = cleanMesh(m, "icosphere");
  EXPECT_EQ(r.degenerateRemoved, 2u);
  EXPECT_EQ(m.triangles.size(), n);
  EXPECT_TRUE(r.closedOriented);
}

/// Every format, written by hand from the bunny, reads back as the same closed surface with
/// the same SDF (to the float precision the binary formats store).
TEST(MeshFile, StlAndPlyAsciiAndBinaryRoundTrip) {
  const TempDir dir("formats");
  const TriangleMesh bunny = testing::bunnyInUnitDomain();
  const MeshSdf::Options exact{MeshSdf::Method::Exact, 0, 0};
  const MeshSdf reference(bunny, MeshReport{}, exact);
  for (const std::string& name : testing::writeEveryFormat(bunny, dir.path())) {
    SCOPED_TRACE(name);
    MeshReport r;
    TriangleMesh m = loadTriangleMesh(dir / name, 1'000'000, &r);
    EXPECT_EQ(m.triangles.size(), 3674u);
    EXPECT_EQ(m.vertices.size(), 1839u);  // STL repeats corners: welding restores sharing
    EXPECT_TRUE(r.closedOriented);
    const MeshSdf sdf(std::move(m), r, exact);
    double worst = 0.0;
    for (int k = 0; k <= 8; ++k)
      for (int j = 0; j <= 8; ++j)
        for (int i = 0; i <= 8; ++i) {
          const Vec3d p = Vec3d(i, j, k) / 8.0;
          const double a = reference.signedDistance(p), b = sdf.signedDistance(p);
          ASSERT_EQ(a < 0, b < 0) << p.transpose();
          worst = std::max(worst, std::abs(a - b));
        }
    EXPECT_LT(worst, 1e-6);  // float coordinates of a 0.5 m object: ~3e-8 m rounding
  }
}

}  // namespace
}  // namespace nbflip
