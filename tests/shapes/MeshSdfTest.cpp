// Mesh SDFs: the BVH queries against brute force, the OpenVDB grid against analytic and exact
// distances, and the winding-number sign on broken meshes.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <random>

#include <tbb/parallel_for.h>

#include "MeshFixtures.h"
#include "solver/shapes/MeshSdf.h"
#include "solver/shapes/ObstacleSet.h"

namespace nbflip {
namespace {

MeshSdf::Options vdb(double voxel, double band) {
  return {MeshSdf::Method::OpenVdb, voxel, band};
}
const MeshSdf::Options kExact{MeshSdf::Method::Exact, 0, 0};

std::vector<Vec3d> randomPoints(int n, const Vec3d& lo, const Vec3d& hi, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Vec3d> pts(n);
  for (auto& p : pts)
    p = lo + Vec3d(u(rng), u(rng), u(rng)).cwiseProduct(hi - lo);
  return pts;
}

TEST(TriangleBvh, ClosestPointMatchesBruteForce) {
  const TriangleMesh m = testing::icosphere(2, 0.3, Vec3d(0.5, 0.5, 0.5));
  const TriangleBvh bvh(m);
  for (const Vec3d& p : randomPoints(500, Vec3d::Constant(-0.5), Vec3d::Constant(1.5), 1)) {
    // Brute force over the triangles by sampling each one densely in barycentric coordinates
    // is too coarse; use the fact that on an icosphere the true distance is within the
    // sagitta of |p - c| - r, and compare with the exhaustive BVH-free minimum below.
    double brute = 1e300;
    for (std::size_t t = 0; t < m.triangles.size(); ++t) {
      TriangleMesh one;
      one.vertices = {m.corner(t, 0), m.corner(t, 1), m.corner(t, 2)};
      one.triangles = {{0, 1, 2}};
      brute = std::min(brute, TriangleBvh(one).closest(p).distanceSquared);
    }
    const TriangleBvh::Closest c = bvh.closest(p);
    ASSERT_DOUBLE_EQ(c.distanceSquared, brute) << p.transpose();
    ASSERT_NEAR((c.point - p).squaredNorm(), c.distanceSquared, 1e-15);
  }
}

TEST(TriangleBvh, ClosestPointRegionsOfOneTriangle) {
  TriangleMesh one;
  one.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  one.triangles = {{0, 1, 2}};
  const TriangleBvh bvh(one);
  // Face region: the plane projection (point-plane).
  EXPECT_TRUE(bvh.closest(Vec3d(0.2, 0.3, 2)).point.isApprox(Vec3d(0.2, 0.3, 0)));
  EXPECT_DOUBLE_EQ(bvh.closest(Vec3d(0.2, 0.3, -2)).distanceSquared, 4.0);
  // Edge regions (point-edge): below the x axis, and beyond the hypotenuse.
  EXPECT_TRUE(bvh.closest(Vec3d(0.5, -1, 1)).point.isApprox(Vec3d(0.5, 0, 0)));
  EXPECT_TRUE(bvh.closest(Vec3d(1, 1, 0)).point.isApprox(Vec3d(0.5, 0.5, 0)));
  // Vertex regions (point-vertex).
  EXPECT_TRUE(bvh.closest(Vec3d(-1, -1, 0.5)).point.isApprox(Vec3d(0, 0, 0)));
  EXPECT_TRUE(bvh.closest(Vec3d(3, -0.5, 0)).point.isApprox(Vec3d(1, 0, 0)));
  EXPECT_TRUE(bvh.closest(Vec3d(-0.2, 4, 0)).point.isApprox(Vec3d(0, 1, 0)));
  // A search bound below the distance (3) finds nothing; above it, the same point.
  EXPECT_EQ(bvh.closest(Vec3d(0, 4, 0), 2.9).triangle, -1);
  EXPECT_TRUE(bvh.closest(Vec3d(0, 4, 0), 3.1).point.isApprox(Vec3d(0, 1, 0)));
}

TEST(TriangleBvh, FastWindingNumberMatchesTheExactSum) {
  const TriangleMesh bunny = testing::bunnyInUnitDomain();
  const TriangleBvh bvh(bunny);
  double worst = 0.0;
  for (const Vec3d& p : randomPoints(2000, Vec3d::Constant(0.1), Vec3d::Constant(0.9), 2)) {
    const double exact = bvh.windingNumberBruteForce(p);
    // A closed surface: the exact sum is an integer (0 outside, 1 inside) away from it.
    ASSERT_LT(std::min(std::abs(exact), std::abs(exact - 1.0)), 1e-6) << p.transpose();
    const double fast = bvh.windingNumber(p);
    ASSERT_EQ(fast >= 0.5, exact >= 0.5) << p.transpose();
    worst = std::max(worst, std::abs(fast - exact));
  }
  // Second-order far field at beta = 2: measured 0.040 here, far below the 1/2 that matters.
  EXPECT_LT(worst, 0.05);
  RecordProperty("max_winding_error", std::to_string(worst));
}

/// The icosphere of radius r = 0.3 (5120 faces) against the analytic sphere, on a 33^3 grid.
TEST(MeshSdf, IcosphereMatchesTheSphere) {
  const double h = 1.0 / 32, r = 0.3;
  const Vec3d c(0.5, 0.5, 0.5);
  const TriangleMesh m = testing::icosphere(4, r, c);
  MeshReport report;
  TriangleMesh cleaned = m;
  report = cleanMesh(cleaned, "icosphere");
  ASSERT_TRUE(report.closedOriented);
  const MeshSdf grid(cleaned, report, vdb(h / 2, 3 * h));
  const MeshSdf exact(cleaned, report, kExact);
  // The flat faces sit inside the sphere by at most r minus the smallest distance from the
  // centre to a face plane: the polyhedron's distance error (about 3.4e-4 m, 0.011 h).
  double sagitta = 0.0;
  for (std::size_t t = 0; t < cleaned.triangles.size(); ++t)
    sagitta = std::max(sagitta,
                       r - std::abs(testing::faceNormal(cleaned, t).dot(cleaned.corner(t, 0) - c)));
  ASSERT_LT(sagitta, 0.02 * h);
  sagitta += 1e-12;
  double worstGrid = 0.0, worstExact = 0.0;
  for (int k = 0; k <= 32; ++k)
    for (int j = 0; j <= 32; ++j)
      for (int i = 0; i <= 32; ++i) {
        const Vec3d p = Vec3d(i, j, k) * h;
        const double truth = (p - c).norm() - r;
        const double g = grid.signedDistance(p), e = exact.signedDistance(p);
        if (std::abs(truth) > sagitta) {
          ASSERT_EQ(g < 0, truth < 0) << p.transpose();
          ASSERT_EQ(e < 0, truth < 0) << p.transpose();
        }
        worstExact = std::max(worstExact, std::abs(e - truth));
        if (std::abs(truth) < 3 * h) {
          worstGrid = std::max(worstGrid, std::abs(g - truth));
        } else {
          // Beyond the band: a lower bound of the distance with the right sign.
          ASSERT_LE(std::abs(g), std::abs(truth) + 0.05 * h) << p.transpose();
          ASSERT_GE(std::abs(g), 3 * h) << p.transpose();
        }
      }
  EXPECT_LT(worstExact, sagitta);
  EXPECT_LT(worstGrid, 0.05 * h);
  RecordProperty("grid_max_error_cells", std::to_string(worstGrid / h));
}

/// The OpenVdb grid against the exact closest-point SDF for the bunny (h = 1/64, voxel h/2).
TEST(MeshSdf, BunnyOpenVdbMatchesExactWithinHalfACell) {
  const double h = 1.0 / 64, band = 3 * h;
  MeshReport report;
  const TriangleMesh bunny = testing::bunnyInUnitDomain(&report);
  const MeshSdf grid(bunny, report, vdb(h / 2, band));
  const MeshSdf exact(bunny, report, kExact);
  double worst = 0.0;
  int inBand = 0;
  for (int k = 0; k <= 64; ++k)
    for (int j = 0; j <= 64; ++j)
      for (int i = 0; i <= 64; ++i) {
        // Off the voxel centres (which hold exact values), where interpolation errs most.
        const Vec3d p = (Vec3d(i, j, k) + Vec3d(0.3, 0.55, 0.8)) * h;
        const double g = grid.signedDistance(p);
        if (std::abs(g) >= band) continue;  // clamped: sure to be outside the band
        const double e = exact.signedDistance(p);
        if (std::abs(e) > band) continue;
        ++inBand;
        worst = std::max(worst, std::abs(g - e));
      }
  EXPECT_GT(inBand, 10000);
  EXPECT_LT(worst, 0.5 * h);
  RecordProperty("max_error_cells", std::to_string(worst / h));
}

/// Deleted triangles (holes) and duplicated faces: the OpenVDB flood fill cannot be trusted, the
/// winding number still classifies every sample like the intact bunny away from the holes.
TEST(MeshSdf, BrokenBunnyClassifiesLikeTheIntactOne) {
  const double h = 1.0 / 32;
  MeshReport intactReport;
  const TriangleMesh intact = testing::bunnyInUnitDomain(&intactReport);
  TriangleMesh broken = intact;
  std::vector<std::array<Vec3d, 3>> holes;
  for (std::size_t t : {100u, 900u, 1700u, 2500u, 3300u}) {
    holes.push_back({intact.corner(t, 0), intact.corner(t, 1), intact.corner(t, 2)});
  }
  for (std::size_t t : {3300u, 2500u, 1700u, 900u, 100u})
    broken.triangles.erase(broken.triangles.begin() + t);
  for (std::size_t t = 0; t < 3000; t += 10)
    broken.triangles.push_back(broken.triangles[t]);
  const MeshReport brokenReport = cleanMesh(broken, "broken bunny");
  ASSERT_FALSE(brokenReport.closedOriented);

  TriangleMesh holeMesh;
  for (const auto& tri : holes) {
    const int base = static_cast<int>(holeMesh.vertices.size());
    holeMesh.vertices.insert(holeMesh.vertices.end(), tri.begin(), tri.end());
    holeMesh.triangles.push_back({base, base + 1, base + 2});
  }
  const TriangleBvh nearHole(holeMesh);

  const MeshSdf intactExact(intact, intactReport, kExact);
  const MeshSdf intactGrid(intact, intactReport, vdb(h / 2, 3 * h));
  const MeshSdf brokenGrid(broken, brokenReport, vdb(h / 2, 3 * h));
  const MeshSdf brokenExact(broken, brokenReport, kExact);
  // Without the closed-surface shortcut every band voxel needs its own winding number.
  EXPECT_EQ(brokenGrid.info().windingEvaluations, brokenGrid.info().activeVoxels);
  EXPECT_LT(intactGrid.info().windingEvaluations, intactGrid.info().activeVoxels / 2);
  int compared = 0, insideCount = 0;
  for (int k = 0; k <= 32; ++k)
    for (int j = 0; j <= 32; ++j)
      for (int i = 0; i <= 32; ++i) {
        const Vec3d p = Vec3d(i, j, k) * h;
        if (nearHole.closest(p).distanceSquared < h * h) continue;
        const double truth = intactExact.signedDistance(p);
        const bool in = truth < 0;
        ASSERT_EQ(brokenExact.signedDistance(p) < 0, in) << p.transpose();
        // Grids interpolate: a sample within their interpolation error (0.05 h, see the
        // icosphere test) of the surface may fall on either side, intact mesh or not.
        if (std::abs(truth) > 0.05 * h) {
          ASSERT_EQ(intactGrid.signedDistance(p) < 0, in) << p.transpose();
          ASSERT_EQ(brokenGrid.signedDistance(p) < 0, in) << p.transpose();
        }
        ++compared;
        insideCount += in;
      }
  EXPECT_GT(compared, 35000);
  // The bunny's volume, 0.0272 m^3 (MeshReport), holds about 0.0272 * 32^3 = 891 samples.
  EXPECT_GT(insideCount, 750);
  EXPECT_LT(insideCount, 1000);
}

/// Inside-out and open, modelled far from the origin: cleanMesh still finds the orientation
/// from the signed volume, so the winding number is +1 inside.
TEST(MeshSdf, InsideOutOpenMeshFarFromTheOriginKeepsItsInside) {
  const Vec3d c(1000, -2000, 500);
  TriangleMesh m = testing::icosphere(3, 1.0, c);
  m.triangles.erase(m.triangles.begin() + 10, m.triangles.begin() + 14);
  for (auto& t : m.triangles)
    std::swap(t[1], t[2]);
  const MeshReport r = cleanMesh(m, "inverted open sphere");
  EXPECT_FALSE(r.closedOriented);
  EXPECT_TRUE(r.reoriented);
  const MeshSdf exact(m, r, kExact);
  EXPECT_NEAR(exact.signedDistance(c), -1.0, 0.01);
  EXPECT_NEAR(exact.signedDistance(c + Vec3d(0, 0, 0.5)), -0.5, 0.01);
  EXPECT_NEAR(exact.signedDistance(c + Vec3d(2, 0, 0)), 1.0, 0.01);
  const MeshSdf grid(m, r, vdb(0.05, 0.2));
  EXPECT_NEAR(grid.signedDistance(c + Vec3d(0, 0.9, 0)), -0.1, 0.01);
  EXPECT_NEAR(grid.signedDistance(c + Vec3d(0, 1.1, 0)), 0.1, 0.01);
  EXPECT_NEAR(grid.signedDistance(c), -0.2, 1e-6);  // beyond the band: the band, inside
}

TEST(MeshSdf, MeshShapeFromTheSceneScalesAndLocates) {
  ShapeSettings s;
  s.kind = ShapeKind::Mesh;
  s.mesh = "builtin:bunny";
  s.transform.scale = Vec3d::Constant(0.05);
  ShapeBuildOptions opt;
  opt.cellSize = 1.0 / 32;
  opt.bandWidth = 0.1;
  const auto shape = makeShape(s, opt);
  const auto& sdf = dynamic_cast<const MeshSdf&>(*shape);
  EXPECT_EQ(sdf.options().voxelSize, opt.cellSize / 2);
  EXPECT_EQ(sdf.options().bandWidth, 0.1);
  const Aabb b = shape->bounds();
  EXPECT_NEAR(b.max.y(), 9.654748 * 0.05, 1e-6);
  for (const Vec3d& p : randomPoints(200, b.min, b.max, 3)) {
    const double e = sdf.exactSignedDistance(p), g = shape->signedDistance(p);
    ASSERT_EQ(g < 0, e < 0) << p.transpose();
    if (std::abs(e) < opt.bandWidth)
      ASSERT_NEAR(g, e, 0.5 / 32) << p.transpose();
    else  // beyond the band: at least the band, at most the distance
      ASSERT_TRUE(std::abs(g) >= opt.bandWidth && std::abs(g) <= std::abs(e) + 0.5 / 32)
          << p.transpose();
  }
  // Far away: a lower bound, the distance to the box.
  EXPECT_NEAR(shape->signedDistance(Vec3d(10, 0, 0)), 10 - b.max.x(), 1e-12);

  // Mirrored along x: the point inside the bunny at +x is inside the mirror at -x.
  s.transform.scale = Vec3d(-0.05, 0.05, 0.05);
  const auto mirror = makeShape(s, opt);
  const Vec3d inside(0.0, 0.2, 0.0);
  ASSERT_LT(sdf.exactSignedDistance(inside), 0);
  EXPECT_LT(mirror->signedDistance(Vec3d(-inside.x(), inside.y(), inside.z())), 0);

  // The locator decides where names point; its errors and the loader's reach the caller.
  opt.locator = [](const std::string& name) -> std::filesystem::path {
    return "/nonexistent/" + name;
  };
  s.mesh = "part.obj";
  try {
    makeShape(s, opt);
    FAIL() << "missing mesh accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/part.obj"), std::string::npos) << e.what();
  }
}

TEST(MeshSdf, ObstacleSetSamplesAMeshInParallel) {
  ObstacleSettings o;
  o.shape.kind = ShapeKind::Mesh;
  o.shape.mesh = "builtin:bunny";
  o.shape.transform.scale = Vec3d::Constant(0.05);
  o.shape.transform.translate = Vec3d(0.5, 0.1, 0.5);
  ShapeBuildOptions opt;
  opt.cellSize = 1.0 / 16;
  const ObstacleSet set({makePlacedShape(o.shape, o.motion, opt)});
  GridGeometry g;
  g.cells = Vec3i(16, 16, 16);
  g.h = 1.0 / 16;
  NodeField phi = makeNodeField(g);
  set.sampleNodes(phi, 0);
  const auto& shape = set.shapes().front();
  int inside = 0;
  for (int k = 0; k <= 16; ++k)
    for (int j = 0; j <= 16; ++j)
      for (int i = 0; i <= 16; ++i) {
        ASSERT_EQ(phi(i, j, k), static_cast<float>(shape.signedDistance(g.node(i, j, k), 0)));
        inside += phi(i, j, k) < 0;
      }
  // The bunny (about 0.5 x 0.48 x 0.38 m, roughly a third of its box) covers tens of nodes.
  EXPECT_GT(inside, 50);
  EXPECT_LT(inside, 600);
}

}  // namespace
}  // namespace nbflip

namespace nbflip {
namespace {

/// The report's measurement (about 15 s, so disabled by default; run it with
/// --gtest_also_run_disabled_tests --gtest_filter='*Bunny128*'): the bunny at 0.5 of the unit
/// domain with h = 1/128, the Exact SDF on all 129^3 nodes against OpenVdb grids at voxel h/2
/// and h, errors in cells at random points of the 3h band.
TEST(MeshSdfMeasure, DISABLED_Bunny128) {
  const double h = 1.0 / 128;
  MeshReport report;
  const TriangleMesh bunny = testing::bunnyInUnitDomain(&report);
  const auto now = [] { return std::chrono::steady_clock::now(); };
  const auto seconds = [](auto a, auto b) { return std::chrono::duration<double>(b - a).count(); };
  const auto t0 = now();
  const MeshSdf exact(bunny, report, kExact);
  std::vector<float> nodes(129 * 129 * 129);
  tbb::parallel_for(0, 129 * 129, [&](int row) {
    for (int i = 0; i <= 128; ++i)
      nodes[i + 129 * row] =
          static_cast<float>(exact.signedDistance(Vec3d(i, row % 129, row / 129) * h));
  });
  std::printf("exact: BVH %.4f s, 129^3 nodes %.2f s\n", exact.info().bvhSeconds,
              seconds(t0, now()));
  std::vector<std::pair<Vec3d, double>> band;
  for (const Vec3d& p : randomPoints(200000, Vec3d::Constant(0.2), Vec3d::Constant(0.8), 5)) {
    if (band.size() == 20000) break;
    const double e = exact.signedDistance(p);
    if (std::abs(e) < 3 * h) band.emplace_back(p, e);
  }
  for (double voxel : {0.5 * h, h}) {
    const auto a = now();
    const MeshSdf grid(bunny, report, vdb(voxel, 3 * h));
    const double build = seconds(a, now());
    double worst = 0, sum = 0, worstNode = 0;
    for (const auto& [p, e] : band) {
      worst = std::max(worst, std::abs(grid.signedDistance(p) - e));
      sum += std::abs(grid.signedDistance(p) - e);
    }
    for (int n = 0; n < 129 * 129 * 129; ++n)
      if (std::abs(nodes[n]) < 3 * h)
        worstNode = std::max(
            worstNode,
            std::abs(grid.signedDistance(Vec3d(n % 129, (n / 129) % 129, n / (129 * 129)) * h) -
                     nodes[n]));
    std::printf(
        "openvdb voxel %.2f h: build %.2f s (OpenVDB band %.2f s, %zu active voxels, %zu winding "
        "numbers); "
        "error at %zu band points max %.3f mean %.4f cells, at band nodes max %.4f cells\n",
        voxel / h, build, grid.info().openvdbSeconds, grid.info().activeVoxels,
        grid.info().windingEvaluations, band.size(), worst / h, sum / band.size() / h,
        worstNode / h);
    EXPECT_LT(worst, 0.5 * h);
  }
}

}  // namespace
}  // namespace nbflip
