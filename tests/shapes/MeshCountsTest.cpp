// Mesh files whose headers lie (issue 13, problem 2): each format's counts are judged against the
// file's bytes and the triangle limit before any reader allocates for them, quickly and with a
// reason; honest files of every format count what they hold.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <cstdint>
#include <string>

#include "MeshFixtures.h"
#include "solver/errors/Errors.h"
#include "solver/shapes/MeshCounts.h"
#include "tests/support/Files.h"

namespace nbflip {
namespace {

using testing::TempDir;

constexpr std::uint64_t kLimit = 5'000'000;

/// A binary PLY header for `vertices` xyz-float vertices and `faces` uchar/int index lists,
/// followed by `body` bytes.
std::string binaryPly(std::uint64_t vertices, std::uint64_t faces, std::size_t body) {
  return "ply\nformat binary_little_endian 1.0\ncomment crafted\nelement vertex " +
         std::to_string(vertices) +
         "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
         std::to_string(faces) + "\nproperty list uchar int vertex_indices\nend_header\n" +
         std::string(body, '\0');
}

std::string asciiPly(std::uint64_t vertices, std::uint64_t faces, const std::string& body) {
  return "ply\nformat ascii 1.0\nelement vertex " + std::to_string(vertices) +
         "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
         std::to_string(faces) + "\nproperty list uchar int vertex_indices\nend_header\n" + body;
}

std::string errorOf(MeshFileFormat f, const std::string& bytes, std::uint64_t limit = kLimit) {
  return countMeshElements(f, bytes, limit).error;
}

TEST(MeshCounts, APlyHeaderMustFitTheBytesThatFollowIt) {
  // The file: 226 bytes claiming 300 million vertices (12 bytes each in binary).
  const std::string lie = binaryPly(300'000'000, 1, 226 - binaryPly(300'000'000, 1, 0).size());
  ASSERT_EQ(lie.size(), 226u);
  EXPECT_EQ(errorOf(MeshFileFormat::Ply, lie),
            "cannot be read as PLY: the header declares 300000000 'vertex' entries of at least 12 "
            "bytes each (binary), more than the 33 bytes after the header can hold");
  // Text: 10 million faces of at least "0 " each in a few hundred bytes.
  const std::string text = asciiPly(3, 10'000'000, "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_NE(errorOf(MeshFileFormat::Ply, text)
                .find("10000000 'face' entries of at least 2 bytes each (ascii)"),
            std::string::npos)
      << errorOf(MeshFileFormat::Ply, text);
  // Exactly enough bytes is fine: 3 vertices of 12 bytes and one empty index list of 1 byte.
  const MeshCounts fits = countMeshElements(MeshFileFormat::Ply, binaryPly(3, 1, 37), kLimit);
  EXPECT_EQ(fits.error, "");
  EXPECT_EQ(fits.vertices, 3u);
  EXPECT_EQ(fits.triangles, 1u);
  EXPECT_NE(errorOf(MeshFileFormat::Ply, binaryPly(3, 1, 36)), "");
  // Counts beyond 64 bits, or not numbers at all.
  for (const char* count : {"99999999999999999999999", "-5", "1e9", "12abc"}) {
    const std::string ply = "ply\nformat ascii 1.0\nelement vertex " + std::string(count) +
                            "\nproperty float x\nelement face 0\nproperty uchar a\nend_header\n";
    EXPECT_NE(errorOf(MeshFileFormat::Ply, ply).find("'vertex' is not a whole number"),
              std::string::npos)
        << count;
  }
}

TEST(MeshCounts, APlyHeaderMustBeOne) {
  EXPECT_NE(errorOf(MeshFileFormat::Ply, "solid x\n").find("does not start with 'ply'"),
            std::string::npos);
  EXPECT_NE(errorOf(MeshFileFormat::Ply, "ply\nformat ascii 1.0\n" + std::string(70000, 'c'))
                .find("no 'end_header' line in the first 65536 bytes"),
            std::string::npos);
  // An element of no properties would make a reader loop for nothing, however many it claims.
  EXPECT_NE(errorOf(MeshFileFormat::Ply,
                    "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nelement "
                    "face 0\nproperty uchar a\nend_header\n")
                .find("declares 4000000000 entries but no properties"),
            std::string::npos);
  EXPECT_NE(errorOf(MeshFileFormat::Ply,
                    "ply\nformat ascii 1.0\nelement vertex 0\nproperty "
                    "quaternion q\nelement face 0\nend_header\n")
                .find("unknown property type"),
            std::string::npos);
  EXPECT_NE(
      errorOf(MeshFileFormat::Ply, "ply\nelement face 0\nend_header\n").find("no 'format' line"),
      std::string::npos);
  EXPECT_NE(errorOf(MeshFileFormat::Ply,
                    "ply\nformat ascii 1.0\nelement vertex 0\nproperty "
                    "float x\nend_header\n")
                .find("no 'element face N' line"),
            std::string::npos);
}

TEST(MeshCounts, ABinaryStlCountMustMatchTheFileSize) {
  // 84 bytes claiming 2^32 - 1 triangles (214 GB of them).
  std::string stl(84, '\0');
  for (int b = 80; b < 84; ++b)
    stl[b] = '\xff';
  EXPECT_NE(errorOf(MeshFileFormat::Stl, stl)
                .find("its count says 4294967295 triangles, the file has 84 bytes"),
            std::string::npos)
      << errorOf(MeshFileFormat::Stl, stl);
  std::string two(84 + 2 * 50, '\0');
  two[80] = 2;
  EXPECT_EQ(countMeshElements(MeshFileFormat::Stl, two, kLimit).triangles, 2u);
  EXPECT_EQ(errorOf(MeshFileFormat::Stl, two, 1), "has 2 triangles, more than the limit 1");
}

TEST(MeshCounts, TextFormatsAreCountedAgainstTheLimit) {
  std::string obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
  for (int i = 0; i < 10; ++i)
    obj += "f 1 2 3 4\n";  // two triangles each
  EXPECT_EQ(countMeshElements(MeshFileFormat::Obj, obj, kLimit).triangles, 20u);
  EXPECT_EQ(errorOf(MeshFileFormat::Obj, obj, 19),
            "has at least 20 triangles, more than the limit 19");
  // Unused vertices beyond 3 per allowed triangle.
  EXPECT_NE(errorOf(MeshFileFormat::Obj, obj + "f 1 2 3\n", 1).find("triangles"),
            std::string::npos);
  EXPECT_NE(errorOf(MeshFileFormat::Obj, "v 0 0 0\nv 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n", 1)
                .find("has at least 4 vertices, more than the limit 3"),
            std::string::npos);
  const std::string ascii =
      "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 "
      "1 0\n  endloop\n endfacet\nendsolid x\n";
  const MeshCounts a = countMeshElements(MeshFileFormat::Stl, ascii, kLimit);
  EXPECT_EQ(a.error, "");
  EXPECT_EQ(a.triangles, 1u);
  EXPECT_EQ(a.vertices, 3u);
  EXPECT_NE(errorOf(MeshFileFormat::Stl, "not an stl at all").find("nor an ASCII STL"),
            std::string::npos);
}

TEST(MeshCounts, HonestFilesOfEveryFormatCountWhatTheyHold) {
  const TempDir dir("counts");
  const TriangleMesh bunny = testing::bunnyInUnitDomain();
  for (const std::string& name : testing::writeEveryFormat(bunny, dir.path())) {
    SCOPED_TRACE(name);
    const auto format = meshFormatOf(name);
    ASSERT_TRUE(format.has_value());
    const MeshCounts c = countMeshElements(*format, nbflip::testing::readFile(dir / name), kLimit);
    EXPECT_EQ(c.error, "");
    EXPECT_EQ(c.triangles, 3674u);
  }
  EXPECT_EQ(meshFormatOf("BUNNY.PLY"), MeshFileFormat::Ply);
  EXPECT_FALSE(meshFormatOf("bunny.fbx").has_value());
  EXPECT_FALSE(meshFormatOf("bunny").has_value());
}

/// The run's loader refuses each lying file at once, naming the file, before assimp reads it.
TEST(MeshCounts, TheLoaderRefusesLyingFilesQuickly) {
  const TempDir dir("lies");
  std::string stl(84, '\0');
  for (int b = 80; b < 84; ++b)
    stl[b] = '\xff';
  const std::pair<const char*, std::string> files[] = {
      {"vertices.ply", binaryPly(300'000'000, 1, 41)},
      {"faces.ply", asciiPly(3, 10'000'000, "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")},
      {"count.stl", stl},
  };
  for (const auto& [name, bytes] : files) {
    SCOPED_TRACE(name);
    nbflip::testing::writeFile(dir / name, bytes);
    const auto start = std::chrono::steady_clock::now();
    try {
      loadTriangleMesh(dir / name, kLimit);
      ADD_FAILURE() << "accepted";
    } catch (const std::runtime_error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find((dir / name).string()), std::string::npos) << m;
      EXPECT_NE(m.find("cannot be read as"), std::string::npos) << m;
    }
    // Opening the FIFO would block forever; a load takes milliseconds. The bound is loose because
  // this runs beside the rest of the suite on a loaded machine (1 s failed once at load 9).
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 10.0);
  }
  nbflip::testing::writeFile(dir / "bunny.fbx", "v 0 0 0\n");
  EXPECT_THROW(loadTriangleMesh(dir / "bunny.fbx", kLimit), BadInput);
}

TEST(MeshCounts, TheLoaderOpensNoFileButTheMesh) {
  // An OBJ naming a FIFO as its material library: opening it would block forever.
  const TempDir dir("sidefile");
  ASSERT_EQ(mkfifo((dir / "evil.mtl").c_str(), 0600), 0);
  nbflip::testing::writeFile(dir / "tri.obj",
                             "mtllib evil.mtl\nmtllib /dev/zero\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
                             "v 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n");
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(loadTriangleMesh(dir / "tri.obj", kLimit).triangles.size(), 4u);
  // Opening the FIFO would block forever; a load takes milliseconds. The bound is loose because
  // this runs beside the rest of the suite on a loaded machine (1 s failed once at load 9).
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 10.0);
}

}  // namespace
}  // namespace nbflip
