// Box and sphere SDFs against values worked out by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include "solver/shapes/Shape.h"
#include "tests/support/Shapes.h"

namespace nbflip {
namespace {

using testing::box;
using testing::sphere;

TEST(BoxShape, ExactDistanceInsideAndOutside) {
  const auto b = makeShape(box(Vec3d(0, 0, 0), Vec3d(2, 1, 1)), {});
  EXPECT_DOUBLE_EQ(b->signedDistance(Vec3d(3, 0.5, 0.5)), 1.0);           // face region
  EXPECT_DOUBLE_EQ(b->signedDistance(Vec3d(3, 2, 0.5)), std::sqrt(2.0));  // edge region
  EXPECT_DOUBLE_EQ(b->signedDistance(Vec3d(3, 2, 2)), std::sqrt(3.0));    // corner region
  EXPECT_DOUBLE_EQ(b->signedDistance(Vec3d(1, 0.5, 0.5)), -0.5);          // centre: nearest face
  EXPECT_NEAR(b->signedDistance(Vec3d(1.9, 0.5, 0.5)), -0.1, 1e-15);
  EXPECT_DOUBLE_EQ(b->signedDistance(Vec3d(2, 0.5, 0.5)), 0.0);
  EXPECT_EQ(b->bounds().min, Vec3d(0, 0, 0));
  EXPECT_EQ(b->bounds().max, Vec3d(2, 1, 1));
}

TEST(BoxShape, ScaleAppliesPerAxisAndMirrors) {
  const auto b = makeShape(box(Vec3d(0, 0, 0), Vec3d(1, 1, 1), Vec3d(2, -1, 0.5)), {});
  EXPECT_EQ(b->bounds().min, Vec3d(0, -1, 0));
  EXPECT_EQ(b->bounds().max, Vec3d(2, 0, 0.5));
  EXPECT_DOUBLE_EQ(b->signedDistance(Vec3d(1, -0.5, 0.25)), -0.25);
  EXPECT_DOUBLE_EQ(b->signedDistance(Vec3d(5, -0.5, 0.25)), 3.0);
}

TEST(SphereShape, ExactDistance) {
  const auto s = makeShape(sphere(Vec3d(1, 2, 3), 0.5), {});
  EXPECT_DOUBLE_EQ(s->signedDistance(Vec3d(1, 2, 3)), -0.5);
  EXPECT_DOUBLE_EQ(s->signedDistance(Vec3d(1, 2, 5)), 1.5);
  EXPECT_NEAR(s->signedDistance(Vec3d(2, 3, 4)), std::sqrt(3.0) - 0.5, 1e-15);
  // Uniform scale scales the centre and the radius.
  const auto t = makeShape(sphere(Vec3d(1, 0, 0), 1.0, Vec3d::Constant(2)), {});
  EXPECT_DOUBLE_EQ(t->signedDistance(Vec3d(2, 0, 0)), -2.0);
  EXPECT_DOUBLE_EQ(t->signedDistance(Vec3d(7, 0, 0)), 3.0);
}

TEST(SphereShape, NonUniformScaleIsAConservativeEllipsoid) {
  // Semi-axes (3, 1, 1) about the origin.
  const auto e = makeShape(sphere(Vec3d::Zero(), 1.0, Vec3d(3, 1, 1)), {});
  // Exact on the axes' surface points and at the centre's nearest surface point.
  EXPECT_NEAR(e->signedDistance(Vec3d(3, 0, 0)), 0.0, 1e-15);
  EXPECT_NEAR(e->signedDistance(Vec3d(0, 1, 0)), 0.0, 1e-15);
  EXPECT_DOUBLE_EQ(e->signedDistance(Vec3d(0, 0, 0)), -1.0);
  // Beyond the tip the true distance is 1; the bounding-box bound gives it exactly.
  EXPECT_DOUBLE_EQ(e->signedDistance(Vec3d(4, 0, 0)), 1.0);
  // Sign right and |phi| never above the true distance. The true distance from a point to the
  // ellipsoid is checked against a dense sampling of its surface.
  for (double x = -4; x <= 4; x += 0.5)
    for (double y = -2; y <= 2; y += 0.5) {
      const Vec3d p(x, y, 0.3);
      double dmin = 1e30;
      for (int a = 0; a < 1000; ++a)
        for (int b = 0; b <= 100; ++b) {
          const double th = 2 * M_PI * a / 1000, ph = M_PI * b / 100;
          const Vec3d q(3 * std::sin(ph) * std::cos(th), std::sin(ph) * std::sin(th), std::cos(ph));
          dmin = std::min(dmin, (p - q).norm());
        }
      const double inside = (p.x() / 3) * (p.x() / 3) + p.y() * p.y() + p.z() * p.z() - 1.0;
      const double phi = e->signedDistance(p);
      EXPECT_EQ(phi < 0, inside < 0) << p.transpose();
      EXPECT_LE(std::abs(phi), dmin + 1e-2) << p.transpose();
    }
}

TEST(Shape, BadParametersAreNamed) {
  EXPECT_THROW(makeShape(sphere(Vec3d::Zero(), 0.0), {}), std::runtime_error);
  EXPECT_THROW(makeShape(box(Vec3d(1, 0, 0), Vec3d(0, 1, 1)), {}), std::runtime_error);
  try {
    makeShape(box(Vec3d(0, 0, 0), Vec3d(1, 1, 1), Vec3d(1, 0, 1)), {});
    FAIL() << "zero scale accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("scale"), std::string::npos) << e.what();
  }
}

TEST(BuiltinMesh, ResolvesBunnyAndListsKnownNames) {
  const auto p = builtinMeshPath("builtin:bunny");
  EXPECT_EQ(p.filename(), "bunny.obj");
  EXPECT_TRUE(std::filesystem::is_regular_file(p));
  try {
    builtinMeshPath("builtin:teapot");
    FAIL() << "unknown builtin accepted";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("builtin:teapot"), std::string::npos) << m;
    EXPECT_NE(m.find("builtin:bunny"), std::string::npos) << m;
  }
}

TEST(BuiltinMesh, LocateMeshTriesBuiltinNamesBeforeTheLocator) {
  EXPECT_TRUE(isBuiltinMeshName("builtin:bunny"));
  EXPECT_TRUE(isBuiltinMeshName("builtin:teapot"));  // unknown, but a builtin name
  EXPECT_FALSE(isBuiltinMeshName("bunny.obj"));
  EXPECT_FALSE(isBuiltinMeshName("my/builtin:bunny"));
  int calls = 0;
  const MeshLocator uploads = [&](const std::string& name) {
    ++calls;
    return std::filesystem::path("/uploads") / name;
  };
  EXPECT_EQ(locateMesh("builtin:bunny", uploads), builtinMeshPath("builtin:bunny"));
  EXPECT_EQ(calls, 0);
  EXPECT_EQ(locateMesh("duck.obj", uploads), std::filesystem::path("/uploads/duck.obj"));
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(locateMesh("rel/duck.obj", nullptr), std::filesystem::path("rel/duck.obj"));
  EXPECT_THROW(locateMesh("builtin:teapot", uploads), std::runtime_error);
}

TEST(BuiltinMesh, EnvironmentOverridesTheDataDir) {
  const auto dir = std::filesystem::temp_directory_path() / "nbflip_obst_datadir";
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(std::string(NBFLIP_SOURCE_DIR) + "/data/bunny.obj", dir / "bunny.obj",
                             std::filesystem::copy_options::overwrite_existing);
  setenv("NBFLIP_DATA_DIR", dir.c_str(), 1);
  EXPECT_EQ(builtinMeshPath("builtin:bunny"), dir / "bunny.obj");
  setenv("NBFLIP_DATA_DIR", (dir / "missing").c_str(), 1);
  EXPECT_THROW(builtinMeshPath("builtin:bunny"), std::runtime_error);
  unsetenv("NBFLIP_DATA_DIR");
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace nbflip
