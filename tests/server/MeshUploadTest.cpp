// Uploaded mesh checks: the format from the name and the triangle count from the bytes.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <string>

#include "server/MeshUpload.h"

namespace nbflip::server {
namespace {

constexpr std::uint64_t kLimit = 1000;

TEST(MeshUpload, CountsTrianglesFromEachFormat) {
  // A quad and a triangle: 2 + 1 triangles.
  const std::string obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 1 2 3\n# f 9 9 9\n";
  MeshUploadCheck c = checkMeshUpload("quad.OBJ", obj, kLimit);
  EXPECT_TRUE(c.error.empty()) << c.error;
  EXPECT_EQ(c.extension, "obj");
  EXPECT_EQ(c.triangles, 3u);

  std::string stl(84 + 2 * 50, '\0');
  const std::uint32_t two = 2;
  std::memcpy(stl.data() + 80, &two, 4);
  c = checkMeshUpload("part.stl", stl, kLimit);
  EXPECT_TRUE(c.error.empty()) << c.error;
  EXPECT_EQ(c.triangles, 2u);

  const std::string ascii =
      "solid x\n facet normal 0 0 1\n outer loop\n endloop\n endfacet\nendsolid\n";
  EXPECT_EQ(checkMeshUpload("a.stl", ascii, kLimit).triangles, 1u);

  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_EQ(checkMeshUpload("a.ply", ply, kLimit).triangles, 1u);
}

TEST(MeshUpload, RejectsUnknownFormatsAndEmptyMeshes) {
  EXPECT_FALSE(checkMeshUpload("mesh.fbx", "x", kLimit).error.empty());
  EXPECT_FALSE(checkMeshUpload("noext", "x", kLimit).error.empty());
  EXPECT_FALSE(checkMeshUpload("a.obj", "", kLimit).error.empty());
  EXPECT_FALSE(checkMeshUpload("a.obj", "v 0 0 0\n", kLimit).error.empty());  // no faces
  EXPECT_FALSE(checkMeshUpload("a.stl", "garbage that is not an stl", kLimit).error.empty());
  EXPECT_FALSE(checkMeshUpload("a.ply", "ply\nend_header\n", kLimit).error.empty());
}

}  // namespace
}  // namespace nbflip::server
