// Every OpenVDB include of the io component lives in this translation unit (they compile slowly).
#include "solver/io/VdbFiles.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "solver/io/AtomicFile.h"
#include "solver/io/OutputFrame.h"
#include "solver/io/SurfaceMesh.h"

namespace nbflip {
namespace {

void initializeOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

/// Index (i,j,k) of the VDB maps to the centre of solver cell (i,j,k), so a voxel's value is the
/// cell's value at the place the solver sampled it; then the output frame's rotation (up_axis).
openvdb::math::Transform::Ptr cellCentredTransform(const GridGeometry& g, UpAxis up) {
  openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(g.h);
  const Vec3d c = g.cellCenter(0, 0, 0);
  xform->postTranslate(openvdb::Vec3d(c.x(), c.y(), c.z()));
  // OpenVDB's x rotation by +90 degrees maps (x, y, z) to (x, -z, y), as toOutputFrame does
  // (the up-axis test checks the two against each other).
  if (up == UpAxis::Z) xform->postRotate(0.5 * openvdb::math::pi<double>(), openvdb::math::X_AXIS);
  return xform;
}

int floorDiv(int a, int b) {
  return a / b - ((a % b != 0) && ((a < 0) != (b < 0)));
}

/// A sparse tree holding the voxels of `box` for which sample(i, j, k, value) returns true. Built
/// in parallel over z-slabs one leaf node (8 voxels) thick and aligned to leaf boundaries, so the
/// per-thread subtrees own disjoint leaves and merging them only moves nodes: the result does not
/// depend on the thread count.
template <class TreeT, class Sample>
typename TreeT::Ptr buildTree(const openvdb::CoordBBox& box,
                              const typename TreeT::ValueType& background, const Sample& sample) {
  using TreePtr = typename TreeT::Ptr;
  constexpr int kSlab = 8;
  const int first = floorDiv(box.min().z(), kSlab), last = floorDiv(box.max().z(), kSlab);
  TreePtr tree = tbb::parallel_reduce(
      tbb::blocked_range<int>(first, last + 1), TreePtr(),
      [&](const tbb::blocked_range<int>& range, TreePtr part) {
        if (!part) part = std::make_shared<TreeT>(background);
        openvdb::tree::ValueAccessor<TreeT> acc(*part);
        typename TreeT::ValueType value;
        const int kBegin = std::max(range.begin() * kSlab, box.min().z());
        const int kEnd = std::min(range.end() * kSlab, box.max().z() + 1);
        for (int k = kBegin; k < kEnd; ++k) {
          for (int j = box.min().y(); j <= box.max().y(); ++j) {
            for (int i = box.min().x(); i <= box.max().x(); ++i) {
              if (sample(i, j, k, value)) acc.setValue(openvdb::Coord(i, j, k), value);
            }
          }
        }
        return part;
      },
      [](TreePtr a, TreePtr b) {
        if (!a) return b;
        if (!b) return a;
        a->merge(*b);
        return a;
      });
  return tree ? tree : std::make_shared<TreeT>(background);
}

openvdb::CoordBBox cellBox(const Vec3i& dims, int margin = 0) {
  return openvdb::CoordBBox(
      openvdb::Coord(-margin),
      openvdb::Coord(dims.x() - 1 + margin, dims.y() - 1 + margin, dims.z() - 1 + margin));
}

/// The liquid level set intersected with the grid box, max(phi, d_box), where d_box is the signed
/// distance to the box (the domain the solver keeps its particles in), in index space (cell
/// centres at integer indices, so the box spans [-1/2, n - 1/2]). Liquid against a wall then has
/// a surface on the wall itself, half a cell beyond the outermost cell centres. Outside the box
/// phi extends as a constant and d_box > 0 wins, so ghost layers there hold the zero crossing
/// between two stored voxels and the mesher closes the surface. Open faces are capped the same
/// way: liquid that crossed one has left the simulation (its particles are deleted), so the
/// surface of what is simulated ends on the face, and the enclosed volume is the liquid_volume
/// the stats report.
struct ClosedLevelSet {
  const CellField& phi;
  Vec3i n = phi.dims();
  double h = phi.geometry().h;

  /// d_box at index point x, metres; its gradient (unit, exact) when asked.
  double box(const Vec3d& x, Vec3d* gradient = nullptr) const {
    Vec3d q, sign;
    for (int a = 0; a < 3; ++a) {
      const double centre = 0.5 * (n[a] - 1);
      q[a] = std::abs(x[a] - centre) - 0.5 * n[a];
      sign[a] = x[a] < centre ? -1.0 : 1.0;
    }
    const Vec3d outside = q.cwiseMax(0.0);
    const double out = outside.norm();
    int axis = 0;
    const double inside = std::min(q.maxCoeff(&axis), 0.0);
    if (gradient) {
      *gradient = out > 0.0 ? Vec3d(outside.cwiseProduct(sign) / out)
                            : Vec3d(Vec3d::Unit(axis) * sign[axis]);
    }
    return (out + inside) * h;
  }
  float liquid(int i, int j, int k) const {
    return phi(std::clamp(i, 0, n.x() - 1), std::clamp(j, 0, n.y() - 1),
               std::clamp(k, 0, n.z() - 1));
  }
  float value(int i, int j, int k) const {
    return std::max(liquid(i, j, k), static_cast<float>(box(Vec3d(i, j, k))));
  }
  /// Trilinear liquid phi (constant beyond the grid) at index point x.
  double liquidAt(const Vec3d& x) const {
    return phi.interpolate(phi.geometry().cellCenter(0, 0, 0) + h * x);
  }
  /// Unit normal of whichever surface is the max at x: the wall's exactly, or the liquid's from
  /// the central difference of its trilinear phi. Exact wall normals are what put the vertices
  /// on the edge where the liquid meets a wall (sharpFeaturePoint).
  Vec3d normal(const Vec3d& x) const {
    Vec3d wall;
    if (box(x, &wall) >= liquidAt(x)) return wall;
    Vec3d g;
    for (int a = 0; a < 3; ++a) {
      const Vec3d e = 0.5 * Vec3d::Unit(a);
      g[a] = liquidAt(x + e) - liquidAt(x - e);
    }
    const double len = g.norm();
    return len > 0.0 ? Vec3d(g / len) : Vec3d::Zero();
  }
};

/// The closed level set as a narrow-band OpenVDB grid (see ClosedLevelSet). With the shell
/// closed, the sign flood fill marks every tile outside the box as air: before, liquid touching
/// the z+ wall ended the tree with negative values, and the z-ordered fill carried "inside" on
/// past it up to the end of the internal node.
openvdb::FloatGrid::Ptr makeLevelSetGrid(const CellField& phi, double bandWidth,
                                         const std::string& name, UpAxis up) {
  if (!(bandWidth > 0.0)) {
    throw std::runtime_error("level set '" + name + "': band width must be > 0, got " +
                             std::to_string(bandWidth));
  }
  const float bw = static_cast<float>(bandWidth);
  const ClosedLevelSet closed{phi};
  const int ghost = std::max(1, static_cast<int>(std::ceil(bandWidth / closed.h + 0.5)));
  openvdb::FloatTree::Ptr tree = buildTree<openvdb::FloatTree>(cellBox(closed.n, ghost), bw,
                                                               [&](int i, int j, int k, float& v) {
                                                                 v = closed.value(i, j, k);
                                                                 return std::abs(v) < bw;
                                                               });
  // Deep-inside tiles get -background, which is what level-set tools (and volumeToMesh) expect.
  openvdb::tools::signedFloodFill(*tree);
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(tree);
  grid->setTransform(cellCentredTransform(phi.geometry(), up));
  grid->setGridClass(openvdb::GRID_LEVEL_SET);
  grid->setName(name);
  return grid;
}

/// Cell-centred velocity (mean of each cell's two faces), in the output frame, stored where the
/// liquid and its band are.
openvdb::Vec3SGrid::Ptr makeVelocityGrid(const MacGrid& velocity, const CellField& liquidPhi,
                                         double bandWidth, UpAxis up) {
  if (velocity.geometry().cells != liquidPhi.dims()) {
    throw std::runtime_error("velocity grid and liquid phi have different cell counts");
  }
  const float bw = static_cast<float>(bandWidth);
  const MacGrid& u = velocity;
  openvdb::Vec3STree::Ptr tree = buildTree<openvdb::Vec3STree>(
      cellBox(liquidPhi.dims()), openvdb::Vec3s(0.0f), [&](int i, int j, int k, openvdb::Vec3s& v) {
        if (!(liquidPhi(i, j, k) < bw)) return false;
        v = toOutputFrame(openvdb::Vec3s(0.5f * (u[0](i, j, k) + u[0](i + 1, j, k)),
                                         0.5f * (u[1](i, j, k) + u[1](i, j + 1, k)),
                                         0.5f * (u[2](i, j, k) + u[2](i, j, k + 1))),
                          up);
        return true;
      });
  openvdb::Vec3SGrid::Ptr grid = openvdb::Vec3SGrid::create(tree);
  grid->setTransform(cellCentredTransform(liquidPhi.geometry(), up));
  grid->setName("velocity");
  // Velocity is a displacement per time: it rotates and scales with the map but never translates.
  grid->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);
  grid->setIsInWorldSpace(true);
  grid->insertMeta("staggering", openvdb::StringMetadata("cell-centred"));
  return grid;
}

void addFrameMetadata(openvdb::GridBase& grid, const char* units, UpAxis up,
                      const FrameInfo* info) {
  grid.insertMeta("units", openvdb::StringMetadata(units));
  grid.insertMeta("up_axis", openvdb::StringMetadata(toString(up)));
  if (!info) return;
  grid.insertMeta("frame", openvdb::Int32Metadata(info->frame));
  grid.insertMeta("time", openvdb::DoubleMetadata(info->time));
  grid.insertMeta("scene", openvdb::StringMetadata(info->sceneName));
  grid.insertMeta("method", openvdb::StringMetadata(info->method));
}

/// The .vdb file format (what io::File writes: the archive on a seekable stream) into memory.
/// Why not io::File: it writes through an std::ofstream of its own and never checks it, so on a
/// full disk a .vdb cut at the disk's last byte was renamed into place and the run carried on
/// (exit 0, every surface_NNNN.vdb 65536 bytes under a 64 kB file-size limit). From memory, our
/// own write fails with the reason.
class VdbImage : public openvdb::io::Archive {
 public:
  std::string of(const openvdb::GridPtrVec& grids) const {
    std::ostringstream out(std::ios_base::out | std::ios_base::binary);
    Archive::write(out, grids, /*seekable=*/true);
    if (!out) throw std::runtime_error("the archive's stream failed");
    return std::move(out).str();
  }
};

std::uint64_t writeGrids(const std::filesystem::path& path, const openvdb::GridPtrVec& grids) {
  std::string image;
  try {
    image = VdbImage().of(grids);
  } catch (const openvdb::Exception& e) {
    throw std::runtime_error("cannot write VDB '" + path.string() + "': " + e.what());
  }
  return writeAtomically(path,
                         [&](const std::filesystem::path& tmp) { writeFileBytes(tmp, image); });
}

/// The 8 corner values of the dual voxel whose lowest sample is c (samples c .. c + 1).
struct VoxelCorners {
  float v[2][2][2];
  VoxelCorners(const openvdb::FloatGrid::ConstAccessor& acc, const openvdb::Coord& c) {
    for (int dz = 0; dz < 2; ++dz)
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx)
          v[dx][dy][dz] = acc.getValue(c.offsetBy(dx, dy, dz));
  }
};

/// Dual contouring's vertex (Ju et al. 2002, "Dual Contouring of Hermite Data", section 2.2):
/// the point of the voxel closest, in least squares, to the tangent planes at its edge
/// crossings, solved by truncated SVD about the crossings' mean so that flat and curved parts
/// stay where the mean puts them and only sharp features (the liquid meeting a wall, a
/// fresh box's edges) move to their corner. The vertex in local voxel coordinates; false when the
/// voxel has no crossing.
bool sharpFeaturePoint(const ClosedLevelSet& closed, const VoxelCorners& c, const Vec3d& voxel,
                       Vec3d& point) {
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Vec3d atb = Vec3d::Zero(), mass = Vec3d::Zero();
  int crossings = 0;
  std::array<std::pair<Vec3d, Vec3d>, 12> hermite;
  for (int axis = 0; axis < 3; ++axis)
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b) {
        int lo[3], hi[3];
        lo[axis] = 0;
        hi[axis] = 1;
        lo[(axis + 1) % 3] = hi[(axis + 1) % 3] = a;
        lo[(axis + 2) % 3] = hi[(axis + 2) % 3] = b;
        const float v0 = c.v[lo[0]][lo[1]][lo[2]], v1 = c.v[hi[0]][hi[1]][hi[2]];
        if ((v0 < 0.0f) == (v1 < 0.0f)) continue;
        Vec3d q(lo[0], lo[1], lo[2]);
        q[axis] = v0 / (v0 - v1);
        hermite[crossings++] = {q, closed.normal(voxel + q)};
        mass += q;
      }
  if (crossings == 0) return false;
  mass /= crossings;
  for (int n = 0; n < crossings; ++n) {
    const auto& [q, normal] = hermite[n];
    ata += normal * normal.transpose();
    atb += normal * normal.dot(q - mass);
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(ata, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Vec3d sigma = svd.singularValues();
  // Directions the planes pin down weakly (a flat or gently curved surface) keep the mean.
  Vec3d inverse = Vec3d::Zero();
  for (int a = 0; a < 3; ++a)
    if (sigma[a] > 0.1 * sigma[0]) inverse[a] = 1.0 / sigma[a];
  point = mass + svd.matrixV() * inverse.asDiagonal() * svd.matrixU().transpose() * atb;
  point = point.cwiseMax(0.0).cwiseMin(1.0);  // inside its voxel: no folded triangles
  return true;
}

}  // namespace

std::uint64_t writeLevelSetVdb(const std::filesystem::path& path, const CellField& phi,
                               const std::string& gridName, double bandWidth, const FrameInfo* info,
                               UpAxis up, const MacGrid* velocity) {
  initializeOpenVdb();
  openvdb::GridPtrVec grids;
  grids.push_back(makeLevelSetGrid(phi, bandWidth, gridName, up));
  addFrameMetadata(*grids.back(), "m", up, info);
  if (velocity) {
    try {
      grids.push_back(makeVelocityGrid(*velocity, phi, bandWidth, up));
    } catch (const std::runtime_error& e) {
      throw std::runtime_error("surface VDB '" + path.string() + "': " + e.what());
    }
    addFrameMetadata(*grids.back(), "m/s", up, info);
  }
  return writeGrids(path, grids);
}

std::uint64_t writeVelocityVdb(const std::filesystem::path& path, const MacGrid& velocity,
                               const CellField& liquidPhi, double bandWidth, UpAxis up,
                               const FrameInfo* info) {
  initializeOpenVdb();
  openvdb::Vec3SGrid::Ptr grid;
  try {
    grid = makeVelocityGrid(velocity, liquidPhi, bandWidth, up);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error("velocity VDB '" + path.string() + "': " + e.what());
  }
  addFrameMetadata(*grid, "m/s", up, info);
  return writeGrids(path, {grid});
}

SurfaceMesh extractSurfaceMesh(const CellField& phi, double bandWidth) {
  initializeOpenVdb();
  const openvdb::FloatGrid::Ptr grid = makeLevelSetGrid(phi, bandWidth, "surface", UpAxis::Y);
  const ClosedLevelSet closed{phi};
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
  // Adaptivity 0: uniform quads, every vertex shared by its neighbours, so the mesh is closed.
  openvdb::tools::volumeToMesh(*grid, points, triangles, quads, 0.0, 0.0);

  // Sharp features: OpenVDB puts each vertex at the mean of its voxel's edge crossings, which
  // rounds off every edge where the liquid meets a wall (and a fresh box's edges), losing about
  // a quarter cell's area along each and 3-5% of a 24-cell column's volume. Dual contouring
  // moves such vertices onto the feature. A voxel OpenVDB split into several vertices (an
  // ambiguous sign pattern) keeps them as they are.
  std::unordered_map<openvdb::Coord, int> perVoxel;
  std::vector<openvdb::Coord> voxelOf(points.size());
  for (std::size_t n = 0; n < points.size(); ++n) {
    const openvdb::Vec3d x = grid->worldToIndex(openvdb::Vec3d(points[n]));
    voxelOf[n] = openvdb::Coord::floor(x);
    ++perVoxel[voxelOf[n]];
  }
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, points.size()),
      [&](const tbb::blocked_range<std::size_t>& range) {
        const openvdb::FloatGrid::ConstAccessor acc = grid->getConstAccessor();
        for (std::size_t n = range.begin(); n < range.end(); ++n) {
          if (perVoxel.at(voxelOf[n]) != 1) continue;
          Vec3d local;
          const openvdb::Coord& c = voxelOf[n];
          if (!sharpFeaturePoint(closed, VoxelCorners(acc, c), Vec3d(c.x(), c.y(), c.z()), local))
            continue;
          const openvdb::Vec3d index =
              voxelOf[n].asVec3d() + openvdb::Vec3d(local.x(), local.y(), local.z());
          points[n] = openvdb::Vec3s(grid->indexToWorld(index));
        }
      });

  SurfaceMesh mesh;
  mesh.points.resize(points.size());
  for (std::size_t n = 0; n < points.size(); ++n) {
    mesh.points[n] = Vec3f(points[n].x(), points[n].y(), points[n].z());
  }
  mesh.triangles.reserve(triangles.size() + 2 * quads.size());
  // OpenVDB orders polygon corners clockwise seen from the outside (positive side); reversing
  // gives the counter-clockwise order OBJ/PLY readers take as front-facing.
  for (const openvdb::Vec3I& t : triangles)
    mesh.triangles.push_back({t[2], t[1], t[0]});
  for (const openvdb::Vec4I& q : quads) {
    mesh.triangles.push_back({q[2], q[1], q[0]});
    mesh.triangles.push_back({q[3], q[2], q[0]});
  }

  // Normals from the central-difference gradient of the trilinear closed level set, not from the
  // faces: smooth shading that follows the simulated field rather than the mesh's facets, and on
  // a wall cap the wall's normal.
  mesh.normals.resize(points.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size()),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      const openvdb::FloatGrid::ConstAccessor acc = grid->getConstAccessor();
                      for (std::size_t n = range.begin(); n < range.end(); ++n) {
                        const openvdb::Vec3d x = grid->worldToIndex(openvdb::Vec3d(points[n]));
                        Vec3d g;
                        for (int a = 0; a < 3; ++a) {
                          openvdb::Vec3d e(0.0);
                          e[a] = 1.0;
                          g[a] = openvdb::tools::BoxSampler::sample(acc, x + e) -
                                 openvdb::tools::BoxSampler::sample(acc, x - e);
                        }
                        const double len = g.norm();
                        mesh.normals[n] =
                            len > 0.0 ? Vec3f((g / len).cast<float>()) : Vec3f(0.0f, 1.0f, 0.0f);
                      }
                    });
  return mesh;
}

}  // namespace nbflip
