// Pinocchio for the native core: its headers, and its algorithms called with the argument
// types libpinocchio instantiates, so that the core compiles none of them itself (a build
// of seconds, not minutes). Every file that calls an algorithm calls it through these.
#pragma once

#include "specs.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/joint/joints.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/spatial/explog.hpp>

namespace wmm_native {

namespace pin = pinocchio;
using Matrix3 = Eigen::Matrix3d;
using Vector3 = Eigen::Vector3d;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
constexpr auto LWA = pin::LOCAL_WORLD_ALIGNED;

namespace calls {

using CRef = Eigen::Ref<const Vector>;
inline void crba(const pin::Model& m, pin::Data& d, const Vector& q) {
  pin::crba(m, d, CRef(q));
}
inline const Vector& nle(const pin::Model& m, pin::Data& d, const Vector& q, const Vector& v) {
  return pin::nonLinearEffects(m, d, CRef(q), CRef(v));
}
inline const Vector& rnea(const pin::Model& m, pin::Data& d, const Vector& q, const Vector& v,
                          const Vector& a) {
  return pin::rnea(m, d, CRef(q), CRef(v), CRef(a));
}
inline void kinematics(const pin::Model& m, pin::Data& d, const Vector& q, const Vector& v,
                       const Vector& a) {
  pin::forwardKinematics(m, d, CRef(q), CRef(v), CRef(a));
}
inline const Matrix& coriolis(const pin::Model& m, pin::Data& d, const Vector& q,
                              const Vector& v) {
  return pin::computeCoriolisMatrix(m, d, CRef(q), CRef(v));
}
inline const Vector& gravity(const pin::Model& m, pin::Data& d, const Vector& q) {
  return pin::computeGeneralizedGravity(m, d, CRef(q));
}
inline void joint_jacobians(const pin::Model& m, pin::Data& d, const Vector& q) {
  pin::computeJointJacobians(m, d, CRef(q));
}
inline void integrate(const pin::Model& m, const Vector& q, const Vector& v, Vector& out) {
  pin::integrate(m, q, v, out);
}
inline void difference(const pin::Model& m, const Vector& q0, const Vector& q1, Vector& out) {
  pin::difference(m, q0, q1, out);
}

}  // namespace calls
}  // namespace wmm_native
