#pragma once
// Small fixed-size vector types used across the solver (Eigen, not hand-written).
#include <Eigen/Core>

namespace nbflip {

using Vec3d = Eigen::Vector3d;
using Vec3f = Eigen::Vector3f;
using Vec3i = Eigen::Vector3i;
using Mat3d = Eigen::Matrix3d;
using Mat3f = Eigen::Matrix3f;

}  // namespace nbflip
