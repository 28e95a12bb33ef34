#include "solver/shapes/TriangleBvh.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "solver/shapes/BoxShape.h"

namespace nbflip {

namespace {

constexpr int kLeafSize = 4;
constexpr int kMaxDepth = 64;

/// Closest point of triangle abc to p by its Voronoi regions (Ericson, Real-Time Collision
/// Detection, 5.1.5): inside the face -> the plane projection; else the nearest edge or vertex.
Vec3d closestOnTriangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const Vec3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

/// Signed solid angle of triangle abc seen from p over 4 pi (Van Oosterom and Strackee 1983).
double windingOfTriangle(const Vec3d& p, const Vec3d& a0, const Vec3d& b0, const Vec3d& c0) {
  const Vec3d a = a0 - p, b = b0 - p, c = c0 - p;
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double det = a.dot(b.cross(c));
  const double div = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return std::atan2(det, div) / (2.0 * std::numbers::pi);
}

}  // namespace

TriangleBvh::TriangleBvh(const TriangleMesh& mesh) {
  const int n = static_cast<int>(mesh.triangles.size());
  std::vector<Vec3d> centroids(n);
  std::vector<int> order(n);
  tris_.resize(n);
  for (int t = 0; t < n; ++t) {
    tris_[t] = {mesh.corner(t, 0), mesh.corner(t, 1), mesh.corner(t, 2)};
    centroids[t] = (tris_[t][0] + tris_[t][1] + tris_[t][2]) / 3.0;
    order[t] = t;
  }
  nodes_.reserve(2 * (n / kLeafSize) + 3);
  nodes_.emplace_back();
  if (n > 0) build(0, 0, n, centroids, order);
  // Store the triangles in leaf order so that a leaf's triangles are contiguous.
  std::vector<Triangle> sorted(n);
  for (int t = 0; t < n; ++t)
    sorted[t] = tris_[order[t]];
  tris_ = std::move(sorted);
  originalIndex_ = std::move(order);
}

void TriangleBvh::build(int node, int first, int count, const std::vector<Vec3d>& centroids,
                        std::vector<int>& order) {
  Aabb box, centroidBox;
  Vec3d areaNormal = Vec3d::Zero(), weighted = Vec3d::Zero();
  double area = 0.0;
  for (int i = first; i < first + count; ++i) {
    const Triangle& t = tris_[order[i]];
    for (const Vec3d& v : t)
      box.extend(v);
    centroidBox.extend(centroids[order[i]]);
    const Vec3d an = 0.5 * (t[1] - t[0]).cross(t[2] - t[0]);
    areaNormal += an;
    area += an.norm();
    weighted += an.norm() * centroids[order[i]];
  }
  const Vec3d center = area > 0 ? Vec3d(weighted / area) : Vec3d(0.5 * (box.min + box.max));
  double radius = 0.0;
  Mat3d moment = Mat3d::Zero();
  for (int i = first; i < first + count; ++i) {
    const Triangle& t = tris_[order[i]];
    for (const Vec3d& v : t)
      radius = std::max(radius, (v - center).norm());
    // The first moment of a triangle is exact at its centroid: int (y - p) dA = A (c - p).
    moment += (centroids[order[i]] - center) * (0.5 * (t[1] - t[0]).cross(t[2] - t[0])).transpose();
  }
  Node& self = nodes_[node];
  self.box = box;
  self.areaNormal = areaNormal;
  self.center = center;
  self.radius = radius;
  self.moment = moment;
  const Vec3d extent = centroidBox.max - centroidBox.min;
  if (count <= kLeafSize || extent.maxCoeff() <= 0.0) {
    self.first = first;
    self.count = count;
    return;
  }
  // Median split along the widest axis of the centroids: depth stays log2(n).
  int axis = 0;
  extent.maxCoeff(&axis);
  const int half = count / 2;
  std::nth_element(order.begin() + first, order.begin() + first + half,
                   order.begin() + first + count,
                   [&](int a, int b) { return centroids[a][axis] < centroids[b][axis]; });
  const int left = static_cast<int>(nodes_.size());
  self.first = left;
  self.count = 0;
  nodes_.emplace_back();  // invalidates `self`
  nodes_.emplace_back();
  build(left, first, half, centroids, order);
  build(left + 1, first + half, count - half, centroids, order);
}

TriangleBvh::Closest TriangleBvh::closest(const Vec3d& p, double maxDistance) const {
  Closest best;
  best.distanceSquared = maxDistance * maxDistance;
  if (tris_.empty()) return best;
  std::array<int, 2 * kMaxDepth> stack;
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    const double lb = boxDistanceLowerBound(p, node.box);
    if (lb * lb >= best.distanceSquared) continue;
    if (node.count > 0) {
      for (int t = node.first; t < node.first + node.count; ++t) {
        const Vec3d q = closestOnTriangle(p, tris_[t][0], tris_[t][1], tris_[t][2]);
        const double d2 = (q - p).squaredNorm();
        if (d2 < best.distanceSquared) best = {d2, originalIndex_[t], q};
      }
      continue;
    }
    // Visit the nearer child first (pushed last) so the far one is usually pruned.
    const double dl = boxDistanceLowerBound(p, nodes_[node.first].box);
    const double dr = boxDistanceLowerBound(p, nodes_[node.first + 1].box);
    const bool leftFirst = dl <= dr;
    stack[top++] = node.first + (leftFirst ? 1 : 0);
    stack[top++] = node.first + (leftFirst ? 0 : 1);
  }
  return best;
}

double TriangleBvh::windingNumber(const Vec3d& p) const {
  if (tris_.empty()) return 0.0;
  double w = 0.0;
  std::array<int, 2 * kMaxDepth> stack;
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    const Vec3d r = node.center - p;
    const double dist = r.norm();
    if (dist > kBeta * node.radius) {
      // w = sum over the patch of grad G(y - p) . n dA with grad G(r) = r / (4 pi |r|^3),
      // expanded about the centre: grad G(r) . N + sum_ij H_ij M_ij, H = Hessian of G.
      const double inv4pi = 1.0 / (4.0 * std::numbers::pi), d2 = dist * dist;
      const double inv3 = 1.0 / (d2 * dist);
      const Mat3d hess = inv4pi * inv3 * (Mat3d::Identity() - 3.0 / d2 * r * r.transpose());
      w += inv4pi * inv3 * r.dot(node.areaNormal) + hess.cwiseProduct(node.moment).sum();
    } else if (node.count > 0) {
      for (int t = node.first; t < node.first + node.count; ++t)
        w += windingOfTriangle(p, tris_[t][0], tris_[t][1], tris_[t][2]);
    } else {
      stack[top++] = node.first;
      stack[top++] = node.first + 1;
    }
  }
  return w;
}

double TriangleBvh::windingNumberBruteForce(const Vec3d& p) const {
  double w = 0.0;
  for (const Triangle& t : tris_)
    w += windingOfTriangle(p, t[0], t[1], t[2]);
  return w;
}

}  // namespace nbflip
