#pragma once
// A bounding volume hierarchy over a triangle mesh for the two queries a mesh SDF needs: the
// closest surface point (the paper's Algorithm 1 -- point-plane, point-edge, point-vertex -- with
// whole subtrees pruned by their boxes) and the generalised winding number (Jacobson, Kavan,
// Sorkine-Hornung 2013) that decides inside/outside even for meshes with holes, flipped or
// duplicated faces, evaluated hierarchically with far-field dipoles (Barill, Dickson, Schmidt,
// Levin, Jacobson, "Fast Winding Numbers for Soups and Clouds", SIGGRAPH 2018).
#include <array>
#include <vector>

#include "solver/shapes/TriangleMesh.h"

namespace nbflip {

class TriangleBvh {
 public:
  struct Closest {
    double distanceSquared = 1e300;
    int triangle = -1;  ///< index into the mesh's triangles
    Vec3d point = Vec3d::Zero();
  };

  explicit TriangleBvh(const TriangleMesh& mesh);

  /// Nearest point of the surface (exact, up to round-off).
  Closest closest(const Vec3d& p) const { return closest(p, 1e150); }
  /// The same, searching only within maxDistance (faster when a bound is known); triangle = -1
  /// when nothing is that close.
  Closest closest(const Vec3d& p, double maxDistance) const;
  /// Generalised winding number: 1 inside a closed outward-oriented surface, 0 outside, smooth
  /// across holes. A cluster seen from farther than kBeta times its radius contributes its
  /// far-field Taylor expansion to second order (Barill et al. section 3.2) instead of its
  /// triangles.
  double windingNumber(const Vec3d& p) const;
  /// The same sum over every triangle with no approximation: the reference for tests.
  double windingNumberBruteForce(const Vec3d& p) const;

  static constexpr double kBeta = 2.0;

  std::size_t triangleCount() const { return tris_.size(); }
  const Aabb& bounds() const { return nodes_.front().box; }

 private:
  struct Node {
    Aabb box;
    int first = 0;  ///< leaf: first triangle; inner: index of the left child (right = first + 1)
    int count = 0;  ///< leaf: number of triangles; 0 for an inner node
    Vec3d areaNormal = Vec3d::Zero();  ///< sum of the triangles' area-weighted normals
    Vec3d center = Vec3d::Zero();      ///< area-weighted centroid: the expansion point
    /// Second moment sum_t (c_t - center) (A_t n_t)^T for the order-2 far-field term.
    Mat3d moment = Mat3d::Zero();
    double radius = 0.0;  ///< max distance from center to the cluster's vertices
  };
  using Triangle = std::array<Vec3d, 3>;

  void build(int node, int first, int count, const std::vector<Vec3d>& centroids,
             std::vector<int>& order);

  std::vector<Triangle> tris_;      ///< in leaf order
  std::vector<int> originalIndex_;  ///< tris_[n] is mesh triangle originalIndex_[n]
  std::vector<Node> nodes_;
};

}  // namespace nbflip
