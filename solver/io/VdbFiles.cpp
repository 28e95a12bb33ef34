// Every OpenVDB include of the io component lives in this translation unit (they compile slowly).
#include "solver/io/VdbFiles.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>
#include <stdexcept>

#include "solver/io/AtomicFile.h"
#include "solver/io/SurfaceMesh.h"

namespace nbflip {
namespace {

void initializeOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

/// Index (i,j,k) of the VDB maps to the centre of solver cell (i,j,k), so a voxel's value is the
/// cell's value at the place the solver sampled it.
openvdb::math::Transform::Ptr cellCentredTransform(const GridGeometry& g) {
  openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(g.h);
  const Vec3d c = g.cellCenter(0, 0, 0);
  xform->postTranslate(openvdb::Vec3d(c.x(), c.y(), c.z()));
  return xform;
}

/// A sparse tree holding the voxels for which sample(i, j, k, value) returns true. Built in
/// parallel over z-slabs one leaf node (8 voxels) thick, so the per-thread subtrees own disjoint
/// leaves and merging them only moves nodes: the result does not depend on the thread count.
template <class TreeT, class Sample>
typename TreeT::Ptr buildTree(const Vec3i& dims, const typename TreeT::ValueType& background,
                              const Sample& sample) {
  using TreePtr = typename TreeT::Ptr;
  constexpr int kSlab = 8;
  const int slabs = (dims.z() + kSlab - 1) / kSlab;
  TreePtr tree = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, slabs), TreePtr(),
      [&](const tbb::blocked_range<int>& range, TreePtr part) {
        if (!part) part = std::make_shared<TreeT>(background);
        openvdb::tree::ValueAccessor<TreeT> acc(*part);
        typename TreeT::ValueType value;
        const int kEnd = std::min(range.end() * kSlab, dims.z());
        for (int k = range.begin() * kSlab; k < kEnd; ++k) {
          for (int j = 0; j < dims.y(); ++j) {
            for (int i = 0; i < dims.x(); ++i) {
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

openvdb::FloatGrid::Ptr makeLevelSetGrid(const CellField& phi, double bandWidth,
                                         const std::string& name) {
  if (!(bandWidth > 0.0)) {
    throw std::runtime_error("level set '" + name + "': band width must be > 0, got " +
                             std::to_string(bandWidth));
  }
  const float bw = static_cast<float>(bandWidth);
  openvdb::FloatTree::Ptr tree =
      buildTree<openvdb::FloatTree>(phi.dims(), bw, [&](int i, int j, int k, float& v) {
        v = phi(i, j, k);
        return std::abs(v) < bw;
      });
  // Deep-inside tiles get -background, which is what level-set tools (and volumeToMesh) expect.
  openvdb::tools::signedFloodFill(*tree);
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(tree);
  grid->setTransform(cellCentredTransform(phi.geometry()));
  grid->setGridClass(openvdb::GRID_LEVEL_SET);
  grid->setName(name);
  return grid;
}

void addFrameMetadata(openvdb::GridBase& grid, const FrameInfo* info) {
  grid.insertMeta("units", openvdb::StringMetadata("m, s, m/s"));
  if (!info) return;
  grid.insertMeta("frame", openvdb::Int32Metadata(info->frame));
  grid.insertMeta("time", openvdb::DoubleMetadata(info->time));
  grid.insertMeta("scene", openvdb::StringMetadata(info->sceneName));
  grid.insertMeta("method", openvdb::StringMetadata(info->method));
}

std::uint64_t writeGrid(const std::filesystem::path& path, const openvdb::GridBase::Ptr& grid) {
  return writeAtomically(path, [&](const std::filesystem::path& tmp) {
    try {
      openvdb::io::File file(tmp.string());
      file.write(openvdb::GridPtrVec{grid});
      file.close();
    } catch (const openvdb::Exception& e) {
      throw std::runtime_error("cannot write VDB '" + path.string() + "': " + e.what());
    }
  });
}

}  // namespace

std::uint64_t writeLevelSetVdb(const std::filesystem::path& path, const CellField& phi,
                               const std::string& gridName, double bandWidth,
                               const FrameInfo* info) {
  initializeOpenVdb();
  openvdb::FloatGrid::Ptr grid = makeLevelSetGrid(phi, bandWidth, gridName);
  addFrameMetadata(*grid, info);
  return writeGrid(path, grid);
}

std::uint64_t writeVelocityVdb(const std::filesystem::path& path, const MacGrid& velocity,
                               const CellField& liquidPhi, double bandWidth,
                               const FrameInfo* info) {
  initializeOpenVdb();
  if (velocity.geometry().cells != liquidPhi.dims()) {
    throw std::runtime_error("velocity VDB '" + path.string() +
                             "': velocity grid and liquid phi have different cell counts");
  }
  const float bw = static_cast<float>(bandWidth);
  const MacGrid& u = velocity;
  openvdb::Vec3STree::Ptr tree = buildTree<openvdb::Vec3STree>(
      liquidPhi.dims(), openvdb::Vec3s(0.0f), [&](int i, int j, int k, openvdb::Vec3s& v) {
        if (!(liquidPhi(i, j, k) < bw)) return false;
        v = openvdb::Vec3s(0.5f * (u[0](i, j, k) + u[0](i + 1, j, k)),
                           0.5f * (u[1](i, j, k) + u[1](i, j + 1, k)),
                           0.5f * (u[2](i, j, k) + u[2](i, j, k + 1)));
        return true;
      });
  openvdb::Vec3SGrid::Ptr grid = openvdb::Vec3SGrid::create(tree);
  grid->setTransform(cellCentredTransform(liquidPhi.geometry()));
  grid->setName("velocity");
  // Velocity is a displacement per time: it rotates and scales with the map but never translates.
  grid->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);
  grid->setIsInWorldSpace(true);
  grid->insertMeta("staggering", openvdb::StringMetadata("cell-centred"));
  addFrameMetadata(*grid, info);
  return writeGrid(path, grid);
}

SurfaceMesh extractSurfaceMesh(const CellField& phi, double bandWidth) {
  initializeOpenVdb();
  const openvdb::FloatGrid::Ptr grid = makeLevelSetGrid(phi, bandWidth, "surface");
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
  // Adaptivity 0: uniform quads, every vertex shared by its neighbours, so the mesh is closed.
  openvdb::tools::volumeToMesh(*grid, points, triangles, quads, 0.0, 0.0);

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

  // Normals from the central-difference gradient of the trilinear phi, not from the faces:
  // smooth shading that follows the simulated field rather than the mesh's facets.
  mesh.normals.resize(points.size());
  const double d = phi.geometry().h;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size()),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t n = range.begin(); n < range.end(); ++n) {
                        const Vec3d x = mesh.points[n].cast<double>();
                        Vec3d g;
                        for (int a = 0; a < 3; ++a) {
                          const Vec3d e = Vec3d::Unit(a) * d;
                          g[a] = phi.interpolate(x + e) - phi.interpolate(x - e);
                        }
                        const double len = g.norm();
                        mesh.normals[n] =
                            len > 0.0 ? Vec3f((g / len).cast<float>()) : Vec3f(0.0f, 1.0f, 0.0f);
                      }
                    });
  return mesh;
}

}  // namespace nbflip
