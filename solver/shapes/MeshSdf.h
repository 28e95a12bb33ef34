#pragma once
// The signed distance field of a triangle mesh in its body frame, by either of two methods:
//  - OpenVdb (production): a sparse OpenVDB narrow band (the topology of OpenVDB's mesh to
//    volume conversion) holding at each voxel the exact closest-point distance with the sign of
//    the generalised winding number, flood-filled to +-band beyond it, sampled once and queried
//    by trilinear interpolation. The winding number (not OpenVDB's flood-fill sign, which
//    mislabels voxels next to thin features and is documented to need a closed surface) makes
//    a few holes or duplicated faces harmless.
//  - Exact (reference): the paper's Algorithm 1, the closest triangle point (point-plane,
//    point-edge, point-vertex) over all triangles, accelerated by a BVH, with the winding-number
//    sign; exact at every point, slower per query.
#include <filesystem>
#include <memory>
#include <string>

#include "solver/shapes/Shape.h"
#include "solver/shapes/TriangleBvh.h"
#include "solver/shapes/TriangleMesh.h"

namespace nbflip {

class MeshSdf final : public Shape {
 public:
  enum class Method { OpenVdb, Exact };
  struct Options {
    Method method = Method::OpenVdb;
    double voxelSize = 0.005;  ///< m, OpenVdb only: spacing of the stored samples
    double bandWidth = 0.03;   ///< m, OpenVdb only: |phi| is accurate up to this distance
  };
  /// What the build did and how long it took.
  struct BuildInfo {
    Method method = Method::OpenVdb;
    std::size_t activeVoxels = 0;
    std::size_t windingEvaluations = 0;  ///< voxels whose sign needed a winding number
    double bvhSeconds = 0.0;
    double gridSeconds = 0.0;     ///< all of the grid: OpenVDB band plus the exact values
    double openvdbSeconds = 0.0;  ///< OpenVDB's mesh-to-volume conversion alone
    MeshReport mesh;
  };

  /// `mesh` must have passed cleanMesh (loadTriangleMesh does it); `report` is its result.
  MeshSdf(TriangleMesh mesh, const MeshReport& report, const Options& options);
  ~MeshSdf() override;
  MeshSdf(const MeshSdf&) = delete;
  MeshSdf& operator=(const MeshSdf&) = delete;

  /// Negative inside. OpenVdb: beyond bandWidth the value is +-bandWidth (outside the mesh's
  /// box: the larger of that and the distance to the box), a lower bound with the right sign.
  double signedDistance(const Vec3d& body) const override;
  Aabb bounds() const override { return bounds_; }

  /// The Exact method's value, whichever method was built.
  double exactSignedDistance(const Vec3d& body) const;
  double windingNumber(const Vec3d& body) const { return bvh_.windingNumber(body); }
  /// Winding number >= 1/2. Signed on purpose: just outside a duplicated patch the winding
  /// number is about -1/2, and an inside-out mesh was already flipped by cleanMesh.
  bool inside(const Vec3d& body) const;

  const BuildInfo& info() const { return info_; }
  const Options& options() const { return options_; }
  const TriangleMesh& mesh() const { return mesh_; }

  /// Writes the OpenVdb grid as a FloatGrid level set named `gridName`, transform included, to
  /// `file` (not atomically; see writeMeshSdfVdb). Throws for the Exact method (no grid).
  void writeVdb(const std::filesystem::path& file, const std::string& gridName) const;

 private:
  struct Grid;  // OpenVDB stays out of headers

  BuildInfo info_;  // first: the BVH's build time is recorded while bvh_ is constructed
  TriangleMesh mesh_;
  Options options_;
  Aabb bounds_;
  TriangleBvh bvh_;
  std::unique_ptr<Grid> grid_;
};

/// makeShape's mesh case: locates the file (opt.locator, or builtinMeshPath for "builtin:"
/// names, or the name as a path), loads it, scales the vertices by the transform's scale and
/// builds the OpenVdb SDF at voxel size cellSize / 2 with a band of max(bandWidth, 2 cells).
std::shared_ptr<const Shape> makeMeshShape(const ShapeSettings& s, const ShapeBuildOptions& opt);
/// Every check makeMeshShape makes, without building the grid (nbflip validate): the file is
/// found and parses within opt.maxTriangles, and the scaled mesh fits the grid's voxel index
/// range and memory. Throws what makeMeshShape would.
void checkMeshShape(const ShapeSettings& s, const ShapeBuildOptions& opt);

}  // namespace nbflip
