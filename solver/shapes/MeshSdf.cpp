// The one translation unit of the obstacles component that includes OpenVDB.
#include "solver/shapes/MeshSdf.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tree/LeafManager.h>

#include "solver/errors/Errors.h"
#include "solver/shapes/BoxShape.h"

namespace nbflip {

namespace {

double secondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

TriangleBvh timedBvh(const TriangleMesh& mesh, double& seconds) {
  const auto start = std::chrono::steady_clock::now();
  TriangleBvh bvh(mesh);
  seconds = secondsSince(start);
  return bvh;
}

/// Refuses grids that would not fit in memory: the narrow band holds about
/// (surface area / voxel^2) * (2 * band voxels) values.
void checkGridSize(const TriangleMesh& mesh, double voxel, double bandVoxels) {
  double area = 0.0;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    area +=
        0.5 *
        (mesh.corner(t, 1) - mesh.corner(t, 0)).cross(mesh.corner(t, 2) - mesh.corner(t, 0)).norm();
  const double voxels = area / (voxel * voxel) * 2.0 * bandVoxels;
  if (voxels > 4e8)
    throw BadInput("mesh SDF: about " + std::to_string(static_cast<long long>(voxels)) +
                   " narrow-band voxels at voxel size " + std::to_string(voxel) +
                   " m; use a coarser cell size or scale the mesh down");
}

/// OpenVDB indexes voxels with 32-bit coordinates: a vertex farther than this many voxels from
/// the body origin would wrap them (2^28 leaves the band's margin to 2^31).
constexpr double kMaxVoxelIndex = 268435456.0;

/// The checks on an OpenVdb build that need no grid: the mesh within the voxel index range and
/// its narrow band within memory.
void checkGridFits(const TriangleMesh& mesh, double voxel, double bandVoxels) {
  double reach = 0.0;
  for (const Vec3d& v : mesh.vertices)
    reach = std::max(reach, v.cwiseAbs().maxCoeff());
  if (reach / voxel > kMaxVoxelIndex)
    throw BadInput("mesh SDF: a vertex lies " + std::to_string(reach) +
                   " m from the mesh's origin, more than " +
                   std::to_string(static_cast<long long>(kMaxVoxelIndex)) + " voxels of " +
                   std::to_string(voxel) +
                   " m; model the mesh near its origin and place it with transform.translate");
  checkGridSize(mesh, voxel, bandVoxels);
}

/// Voxel and band of makeMeshShape's SDF, in the units MeshSdf::Options takes.
MeshSdf::Options sdfOptions(const ShapeBuildOptions& opt) {
  MeshSdf::Options o;
  o.method = MeshSdf::Method::OpenVdb;
  o.voxelSize = 0.5 * opt.cellSize;
  o.bandWidth = std::max(opt.bandWidth, 2.0 * opt.cellSize);
  return o;
}

/// The mesh of a mesh shape as its SDF is built from: located, loaded, cleaned, scaled.
TriangleMesh scaledMesh(const ShapeSettings& s, const ShapeBuildOptions& opt, MeshReport& report) {
  if (s.mesh.empty()) throw BadInput("mesh shape: no mesh file given");
  const std::filesystem::path file = locateMesh(s.mesh, opt.locator);
  TriangleMesh mesh = loadTriangleMesh(file, opt.maxTriangles, &report);
  const Vec3d scale = s.transform.scale;
  for (Vec3d& v : mesh.vertices)
    v = v.cwiseProduct(scale);
  // A mirroring scale turns the surface inside out; cleanMesh orients it back when closed.
  if (scale.prod() < 0.0) report = cleanMesh(mesh, file.string());
  return mesh;
}

/// Two voxels more than asked: a trilinear stencil reaches sqrt(3) voxels from the point, so
/// within bandWidth every stencil voxel is an active, true distance.
double bandVoxelsOf(const MeshSdf::Options& o) {
  return std::ceil(o.bandWidth / o.voxelSize) + 2.0;
}

}  // namespace

struct MeshSdf::Grid {
  openvdb::FloatGrid::Ptr grid;
  double invVoxel = 1.0;
};

MeshSdf::MeshSdf(TriangleMesh mesh, const MeshReport& report, const Options& options)
    : mesh_(std::move(mesh)),
      options_(options),
      bounds_(mesh_.bounds()),
      bvh_(timedBvh(mesh_, info_.bvhSeconds)) {
  info_.method = options.method;
  info_.mesh = report;
  if (mesh_.triangles.empty()) throw BadInput("mesh SDF: the mesh has no triangles");
  if (options.method == Method::Exact) return;
  const double voxel = options.voxelSize;
  if (!(voxel > 0.0) || !std::isfinite(voxel) || !(options.bandWidth > 0.0) ||
      !std::isfinite(options.bandWidth))
    throw BadInput("mesh SDF: voxel size and band width must be positive numbers");
  const double bandVoxels = bandVoxelsOf(options);
  checkGridFits(mesh_, voxel, bandVoxels);

  const auto start = std::chrono::steady_clock::now();
  openvdb::initialize();
  const openvdb::math::Transform::Ptr xform =
      openvdb::math::Transform::createLinearTransform(voxel);
  std::vector<openvdb::Vec3s> points;
  points.reserve(mesh_.vertices.size());
  for (const Vec3d& v : mesh_.vertices)
    points.emplace_back(static_cast<float>(v.x()), static_cast<float>(v.y()),
                        static_cast<float>(v.z()));
  std::vector<openvdb::Vec3I> triangles;
  triangles.reserve(mesh_.triangles.size());
  for (const auto& t : mesh_.triangles)
    triangles.emplace_back(static_cast<openvdb::Index32>(t[0]), static_cast<openvdb::Index32>(t[1]),
                           static_cast<openvdb::Index32>(t[2]));
  const std::vector<openvdb::Vec4I> quads;
  const float band = static_cast<float>(bandVoxels);

  // OpenVDB gives the sparse narrow band: which voxels lie within the band of some triangle.
  // Its values are then replaced. Measured on the bunny at 128^3 against exact distances at the
  // nodes, OpenVDB's signed conversion errs by up to 0.27 cells (voxel h/2) and 0.45 cells
  // (voxel h): its flood-fill sign is wrong at voxels next to thin features even on this closed
  // mesh, and its propagated distances drift in the outer band. Each active voxel gets the exact
  // closest-point distance and the winding-number sign, so the grid's only error is trilinear
  // interpolation.
  openvdb::FloatGrid::Ptr grid = openvdb::tools::meshToUnsignedDistanceField<openvdb::FloatGrid>(
      *xform, points, triangles, quads, band);
  info_.openvdbSeconds = secondsSince(start);
  const bool closed = report.closedOriented;
  std::atomic<std::size_t> windings{0};
  openvdb::tree::LeafManager<openvdb::FloatTree> leaves(grid->tree());
  leaves.foreach ([&](openvdb::FloatTree::LeafNodeType& leaf, std::size_t) {
    using Leaf = openvdb::FloatTree::LeafNodeType;
    std::array<signed char, Leaf::SIZE> side;  // 1 inside, 0 outside, -1 not yet known
    side.fill(-1);
    std::size_t local = 0;
    for (auto it = leaf.beginValueOn(); it; ++it) {
      const openvdb::Index n = it.pos();
      const openvdb::Vec3d w = xform->indexToWorld(it.getCoord());
      const Vec3d p(w.x(), w.y(), w.z());
      // OpenVDB's unsigned value is the distance to some triangle, so it bounds the search.
      const double bound = *it * (1.0 + 1e-5) + 1e-6 * voxel;
      TriangleBvh::Closest c = bvh_.closest(p, bound);
      if (c.triangle < 0) c = bvh_.closest(p);
      const double d = std::sqrt(c.distanceSquared);
      // For a closed surface the winding number is constant off the surface: when no
      // triangle is within d of p, a neighbour one voxel away (inside that ball) is on p's
      // side. Offsets run z fastest, then y, then x, so the -z, -y and -x neighbours
      // (n - 1, n - DIM, n - DIM^2) are already done. With holes that argument fails near
      // them, so there every voxel is evaluated.
      if (closed && voxel < d * (1.0 - 1e-9)) {
        const openvdb::Index z = n & (Leaf::DIM - 1), y = (n >> Leaf::LOG2DIM) & (Leaf::DIM - 1);
        if (z > 0 && side[n - 1] >= 0)
          side[n] = side[n - 1];
        else if (y > 0 && side[n - Leaf::DIM] >= 0)
          side[n] = side[n - Leaf::DIM];
        else if (n >= Leaf::DIM * Leaf::DIM && side[n - Leaf::DIM * Leaf::DIM] >= 0)
          side[n] = side[n - Leaf::DIM * Leaf::DIM];
      }
      if (side[n] < 0) {
        side[n] = inside(p) ? 1 : 0;
        ++local;
      }
      it.setValue(static_cast<float>(side[n] ? -d : d));
    }
    windings += local;
  });
  info_.windingEvaluations = windings;
  openvdb::tools::signedFloodFill(grid->tree());
  grid->setGridClass(openvdb::GRID_LEVEL_SET);
  info_.gridSeconds = secondsSince(start);
  info_.activeVoxels = grid->activeVoxelCount();
  grid_ = std::make_unique<Grid>();
  grid_->grid = grid;
  grid_->invVoxel = 1.0 / voxel;
}

MeshSdf::~MeshSdf() = default;

bool MeshSdf::inside(const Vec3d& body) const {
  if (boxDistanceLowerBound(body, bounds_) > 0.0) return false;
  return bvh_.windingNumber(body) >= 0.5;
}

double MeshSdf::exactSignedDistance(const Vec3d& body) const {
  const double d = std::sqrt(bvh_.closest(body).distanceSquared);
  return inside(body) ? -d : d;
}

double MeshSdf::signedDistance(const Vec3d& body) const {
  if (!grid_) return exactSignedDistance(body);
  const double band = options_.bandWidth;
  const double box = boxDistanceLowerBound(body, bounds_);
  // Out of the mesh's box by more than the band: the box distance is the better lower bound,
  // and no voxel lookup is needed (most of a simulation domain is here).
  if (box >= band) return box;
  // An unregistered accessor per query: cheap to make, and no state shared between threads.
  openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc(grid_->grid->tree());
  const openvdb::Vec3R index(body.x() * grid_->invVoxel, body.y() * grid_->invVoxel,
                             body.z() * grid_->invVoxel);
  // Past the band the stencil mixes in the inactive +-background values: clamp to the band,
  // which keeps the magnitude a lower bound of the distance and the value continuous.
  const double v =
      std::clamp(static_cast<double>(openvdb::tools::BoxSampler::sample(acc, index)), -band, band);
  // Outside the box the point is outside the mesh: never let interpolation report it inside.
  return box > 0.0 ? std::max(v, box) : v;
}

void MeshSdf::writeVdb(const std::filesystem::path& file, const std::string& gridName) const {
  if (!grid_) throw std::runtime_error("mesh SDF: the Exact method has no grid to write");
  openvdb::FloatGrid::Ptr copy = grid_->grid->deepCopy();
  copy->setName(gridName);
  copy->setGridClass(openvdb::GRID_LEVEL_SET);
  openvdb::io::File out(file.string());
  out.write({copy});
  out.close();
}

std::shared_ptr<const Shape> makeMeshShape(const ShapeSettings& s, const ShapeBuildOptions& opt) {
  MeshReport report;
  TriangleMesh mesh = scaledMesh(s, opt, report);
  return std::make_shared<MeshSdf>(std::move(mesh), report, sdfOptions(opt));
}

void checkMeshShape(const ShapeSettings& s, const ShapeBuildOptions& opt) {
  MeshReport report;
  const TriangleMesh mesh = scaledMesh(s, opt, report);
  const MeshSdf::Options o = sdfOptions(opt);
  checkGridFits(mesh, o.voxelSize, bandVoxelsOf(o));
}

}  // namespace nbflip
