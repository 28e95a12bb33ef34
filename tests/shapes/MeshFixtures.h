#pragma once
// Meshes the obstacle tests build or read, and writers for the file formats under test (written
// by hand here so that reading is checked against an independent writer).
#include <unistd.h>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "solver/shapes/TriangleMesh.h"
#include "tests/support/TempDir.h"

namespace nbflip::testing {

/// A subdivided icosahedron projected on the sphere (outward-oriented, closed).
inline TriangleMesh icosphere(int levels, double radius, const Vec3d& center) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  TriangleMesh m;
  m.vertices = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  for (auto& v : m.vertices)
    v.normalize();
  m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                 {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                 {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                 {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    const auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      m.vertices.push_back((m.vertices[a] + m.vertices[b]).normalized());
      return mid[key] = static_cast<int>(m.vertices.size()) - 1;
    };
    std::vector<std::array<int, 3>> next;
    for (const auto& f : m.triangles) {
      const int a = midpoint(f[0], f[1]), b = midpoint(f[1], f[2]), c = midpoint(f[2], f[0]);
      next.insert(next.end(), {{f[0], a, c}, {f[1], b, a}, {f[2], c, b}, {a, b, c}});
    }
    m.triangles = std::move(next);
  }
  for (auto& v : m.vertices)
    v = center + radius * v;
  return m;
}

inline std::filesystem::path bunnyPath() {
  return std::string(NBFLIP_SOURCE_DIR) + "/data/bunny.obj";
}

/// The bunny scaled by 0.05 (longest side about 0.5 m) and centred in the unit cube.
inline TriangleMesh bunnyInUnitDomain(MeshReport* report = nullptr) {
  TriangleMesh m = loadTriangleMesh(bunnyPath(), 1'000'000, report);
  for (auto& v : m.vertices)
    v *= 0.05;
  const Aabb b = m.bounds();
  const Vec3d shift = Vec3d::Constant(0.5) - 0.5 * (b.min + b.max);
  for (auto& v : m.vertices)
    v += shift;
  return m;
}

inline void writeText(const std::filesystem::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

inline void writeObj(const TriangleMesh& m, const std::filesystem::path& p) {
  std::ofstream f(p);
  f.precision(17);
  for (const auto& v : m.vertices)
    f << "v " << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
  for (const auto& t : m.triangles)
    f << "f " << t[0] + 1 << ' ' << t[1] + 1 << ' ' << t[2] + 1 << '\n';
}

inline Vec3d faceNormal(const TriangleMesh& m, std::size_t t) {
  return (m.corner(t, 1) - m.corner(t, 0)).cross(m.corner(t, 2) - m.corner(t, 0)).normalized();
}

inline void writeStlAscii(const TriangleMesh& m, const std::filesystem::path& p) {
  std::ofstream f(p);
  f.precision(9);
  f << "solid test\n";
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    const Vec3d n = faceNormal(m, t);
    f << " facet normal " << n.x() << ' ' << n.y() << ' ' << n.z() << "\n  outer loop\n";
    for (int v = 0; v < 3; ++v) {
      const Vec3d c = m.corner(t, v);
      f << "   vertex " << c.x() << ' ' << c.y() << ' ' << c.z() << '\n';
    }
    f << "  endloop\n endfacet\n";
  }
  f << "endsolid test\n";
}

template <class T>
void putLittleEndian(std::ofstream& f, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));  // x86-64 is little-endian, as both formats are here
  f.write(bytes, sizeof(T));
}

/// Binary STL: 80-byte header (not starting with "solid"), count, 50 bytes per triangle.
inline void writeStlBinary(const TriangleMesh& m, const std::filesystem::path& p) {
  std::ofstream f(p, std::ios::binary);
  std::string header(80, ' ');
  header.replace(0, 12, "nbflip test");
  f.write(header.data(), 80);
  putLittleEndian<std::uint32_t>(f, static_cast<std::uint32_t>(m.triangles.size()));
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    const Vec3d n = faceNormal(m, t);
    for (int a = 0; a < 3; ++a)
      putLittleEndian<float>(f, static_cast<float>(n[a]));
    for (int v = 0; v < 3; ++v)
      for (int a = 0; a < 3; ++a)
        putLittleEndian<float>(f, static_cast<float>(m.corner(t, v)[a]));
    putLittleEndian<std::uint16_t>(f, 0);
  }
}

inline void writePly(const TriangleMesh& m, const std::filesystem::path& p, bool binary) {
  std::ofstream f(p, std::ios::binary);
  f << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\n"
    << "element vertex " << m.vertices.size() << "\nproperty float x\nproperty float y\n"
    << "property float z\nelement face " << m.triangles.size()
    << "\nproperty list uchar int vertex_indices\nend_header\n";
  f.precision(9);
  for (const auto& v : m.vertices) {
    if (binary)
      for (int a = 0; a < 3; ++a)
        putLittleEndian<float>(f, static_cast<float>(v[a]));
    else
      f << static_cast<float>(v.x()) << ' ' << static_cast<float>(v.y()) << ' '
        << static_cast<float>(v.z()) << '\n';
  }
  for (const auto& t : m.triangles) {
    if (binary) {
      putLittleEndian<std::uint8_t>(f, 3);
      for (int v : t)
        putLittleEndian<std::int32_t>(f, v);
    } else {
      f << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
    }
  }
}

/// Writes m into dir in every supported format; the file names, one per format.
inline std::vector<std::string> writeEveryFormat(const TriangleMesh& m,
                                                 const std::filesystem::path& dir) {
  writeObj(m, dir / "bunny.obj");
  writeStlAscii(m, dir / "ascii.stl");
  writeStlBinary(m, dir / "binary.stl");
  writePly(m, dir / "ascii.ply", false);
  writePly(m, dir / "binary.ply", true);
  return {"bunny.obj", "ascii.stl", "binary.stl", "ascii.ply", "binary.ply"};
}

}  // namespace nbflip::testing
