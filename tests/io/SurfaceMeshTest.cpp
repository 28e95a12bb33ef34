#include "solver/io/SurfaceMesh.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "IoTestUtil.h"

namespace nbflip {
namespace {

class SphereMesh : public testing::SphereLiquidTest {};

TEST_F(SphereMesh, ClosedOrientedAndOnTheSphere) {
  const SurfaceMesh mesh = extractSurfaceMesh(phi, band);
  ASSERT_GT(mesh.points.size(), 100u);
  ASSERT_EQ(mesh.normals.size(), mesh.points.size());
  // Euler: a closed genus-0 triangle mesh has V - E + F = 2 with E = 3F/2.
  EXPECT_EQ(2 * mesh.points.size() - mesh.triangles.size(), 4u);

  // Closed: every undirected edge is used by exactly two triangles, once in each direction
  // (consistent orientation).
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (const auto& t : mesh.triangles) {
    for (int e = 0; e < 3; ++e)
      ++directed[{t[e], t[(e + 1) % 3]}];
  }
  for (const auto& [edge, count] : directed) {
    ASSERT_EQ(count, 1) << edge.first << "->" << edge.second;
    ASSERT_EQ(directed.count({edge.second, edge.first}), 1u) << "open edge";
  }

  double worst = 0.0;
  for (std::size_t n = 0; n < mesh.points.size(); ++n) {
    const Vec3d p = mesh.points[n].cast<double>();
    worst = std::max(worst, std::abs((p - centre).norm() - radius));
    // The gradient normal of a sphere is radial.
    EXPECT_GT(mesh.normals[n].cast<double>().dot((p - centre).normalized()), 0.999);
    EXPECT_NEAR(mesh.normals[n].norm(), 1.0f, 1e-5f);
  }
  EXPECT_LT(worst, 0.1 * g.h);

  // Counter-clockwise seen from outside: face normals point away from the centre.
  for (const auto& t : mesh.triangles) {
    const Vec3d a = mesh.points[t[0]].cast<double>(), b = mesh.points[t[1]].cast<double>(),
                c = mesh.points[t[2]].cast<double>();
    ASSERT_GT((b - a).cross(c - a).dot((a + b + c) / 3.0 - centre), 0.0);
  }
}

TEST_F(SphereMesh, ObjFileParsesBack) {
  const SurfaceMesh mesh = extractSurfaceMesh(phi, band);
  const auto path = dir / "surface_0000.obj";
  const std::uint64_t bytes = writeSurfaceMesh(path, mesh, MeshFormat::Obj);
  EXPECT_EQ(bytes, std::filesystem::file_size(path));
  std::ifstream in(path);
  std::string line;
  std::size_t v = 0, vn = 0, f = 0;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string tag;
    s >> tag;
    if (tag == "v") {
      Vec3d p;
      s >> p.x() >> p.y() >> p.z();
      EXPECT_NEAR(p.x(), mesh.points[v].x(), 1e-6);
      ++v;
    } else if (tag == "vn") {
      ++vn;
    } else if (tag == "f") {
      std::string corner;
      for (int c = 0; c < 3; ++c) {
        s >> corner;
        const auto slash = corner.find("//");
        ASSERT_NE(slash, std::string::npos);
        EXPECT_EQ(corner.substr(0, slash), corner.substr(slash + 2));
        EXPECT_EQ(std::stoul(corner.substr(0, slash)), mesh.triangles[f][c] + 1);
      }
      ++f;
    }
  }
  EXPECT_EQ(v, mesh.points.size());
  EXPECT_EQ(vn, mesh.points.size());
  EXPECT_EQ(f, mesh.triangles.size());
}

TEST_F(SphereMesh, PlyBinaryHeaderCountsAndPayload) {
  const SurfaceMesh mesh = extractSurfaceMesh(phi, band);
  const auto path = dir / "surface_0000.ply";
  writeSurfaceMesh(path, mesh, MeshFormat::Ply);
  std::ifstream in(path, std::ios::binary);
  std::string line, header;
  std::size_t vertices = 0, faces = 0;
  while (std::getline(in, line) && line != "end_header") {
    header += line + "\n";
    std::istringstream s(line);
    std::string a, b;
    s >> a >> b;
    if (a == "element" && b == "vertex") s >> vertices;
    if (a == "element" && b == "face") s >> faces;
  }
  ASSERT_EQ(line, "end_header");
  EXPECT_EQ(header.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  EXPECT_EQ(vertices, mesh.points.size());
  EXPECT_EQ(faces, mesh.triangles.size());
  // Payload: 6 floats per vertex, then (uchar 3, 3 ints) per face, nothing more.
  const std::streamoff start = in.tellg();
  std::vector<char> payload((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_EQ(payload.size(), vertices * 24 + faces * 13) << "payload starts at " << start;
  float x;
  std::memcpy(&x, payload.data() + 24, 4);  // second vertex's x (host is little endian here)
  EXPECT_EQ(x, mesh.points[1].x());
  std::int32_t idx;
  EXPECT_EQ(payload[vertices * 24], 3);
  std::memcpy(&idx, payload.data() + vertices * 24 + 1 + 8, 4);
  EXPECT_EQ(static_cast<std::uint32_t>(idx), mesh.triangles[0][2]);
}

TEST_F(SphereMesh, EmptyLiquidGivesEmptyMesh) {
  const CellField dry = makeCellField(g, 1.0f);
  const SurfaceMesh mesh = extractSurfaceMesh(dry, band);
  EXPECT_TRUE(mesh.points.empty());
  EXPECT_TRUE(mesh.triangles.empty());
  EXPECT_THROW(writeSurfaceMesh(dir / "x.obj", mesh, MeshFormat::None), std::runtime_error);
}

}  // namespace
}  // namespace nbflip
