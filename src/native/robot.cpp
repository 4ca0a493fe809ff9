// See robot.hpp.
#include "robot.hpp"

#include "linalg.hpp"

#include <stdexcept>
#include <string>

namespace wmm_native {

namespace {

pin::JointModel joint_model(const JointSpec& spec) {
  const std::string& k = spec.kind;
  if (k == "JointModelPlanar") return pin::JointModelPlanar();
  if (k == "JointModelRX") return pin::JointModelRX();
  if (k == "JointModelRY") return pin::JointModelRY();
  if (k == "JointModelRZ") return pin::JointModelRZ();
  if (k == "JointModelRUBX") return pin::JointModelRUBX();
  if (k == "JointModelRUBY") return pin::JointModelRUBY();
  if (k == "JointModelRUBZ") return pin::JointModelRUBZ();
  if (k == "JointModelPX") return pin::JointModelPX();
  if (k == "JointModelPY") return pin::JointModelPY();
  if (k == "JointModelPZ") return pin::JointModelPZ();
  if (k == "JointModelRevoluteUnaligned") return pin::JointModelRevoluteUnaligned(spec.axis);
  if (k == "JointModelRevoluteUnboundedUnaligned")
    return pin::JointModelRevoluteUnboundedUnaligned(spec.axis);
  if (k == "JointModelPrismaticUnaligned") return pin::JointModelPrismaticUnaligned(spec.axis);
  throw std::invalid_argument("native: joint " + spec.name + " of type " + k +
                              " is not supported");
}

}  // namespace

void check_vector(const Vector& value, int size, const char* name) {
  if (value.size() != size)
    throw InvalidArgument(std::string(name) + ": expected shape (" + std::to_string(size) +
                          ",), got shape (" + std::to_string(value.size()) + ",)");
  if (!value.allFinite()) throw InvalidArgument(std::string(name) + ": expected finite values");
}

Robot::Robot(const ModelSpec& spec)
    : S(spec.S), arm_idx_q(spec.arm_idx_q), arm_nq(spec.arm_nq),
      joint_idx_q(spec.joint_idx_q), joint_nq(spec.joint_nq) {
  for (const auto& joint : spec.joints) {
    const pin::SE3 placement(joint.rotation, joint.translation);
    const auto id = model.addJoint(static_cast<pin::JointIndex>(joint.parent),
                                   joint_model(joint), placement, joint.name);
    model.appendBodyToJoint(id, pin::Inertia(joint.mass, joint.lever, joint.inertia),
                            pin::SE3::Identity());
  }
  for (const auto& frame : spec.frames) {
    model.addFrame(pin::Frame(frame.name, static_cast<pin::JointIndex>(frame.parent_joint),
                              static_cast<pin::FrameIndex>(frame.parent_frame),
                              pin::SE3(frame.rotation, frame.translation),
                              static_cast<pin::FrameType>(frame.type)),
                   false);
  }
  model.gravity.linear(spec.gravity);
  if (S.rows() != model.nv) throw std::invalid_argument("S: expected nv rows");
  nu = static_cast<int>(S.cols());
}

void Robot::check_state(const Vector& q, const Vector& nu_) const {
  check_vector(q, model.nq, "q");
  check_vector(nu_, nu, "nu");
  for (pin::JointIndex j = 1; j < static_cast<pin::JointIndex>(model.njoints); ++j) {
    const auto& joint = model.joints[j];
    if (joint.nq() - joint.nv() != 1) continue;  // the cos/sin pairs: planar, continuous
    const int start = joint.idx_q() + joint.nq() - 2;
    const double c = q[start], s = q[start + 1];
    if (std::abs(c * c + s * s - 1.0) > 2e-9)
      throw InvalidArgument("q: the cos/sin pair q[" + std::to_string(start) + ":" +
                            std::to_string(start + 2) + "] of joint '" + model.names[j] +
                            "' must have unit length, got " + format6(std::sqrt(c * c + s * s)));
  }
}

Kinematics::Kinematics(const Robot& robot_)
    : robot(&robot_), data(robot_.model), zero_v(Vector::Zero(robot_.model.nv)),
      frame_J(6, robot_.model.nv) {
  const auto frames = robot_.model.nframes;
  have_J.assign(frames, 0);
  have_drift.assign(frames, 0);
  have_placement.assign(frames, 0);
  J.assign(frames, Matrix());
  drift.assign(frames, Eigen::Matrix<double, 6, 1>::Zero());
}

void Kinematics::pass(const Vector& q, const Vector& v) {
  calls::kinematics(robot->model, data, q, v, zero_v);
  pin::computeJointJacobians(robot->model, data);
  std::fill(have_J.begin(), have_J.end(), 0);
  std::fill(have_drift.begin(), have_drift.end(), 0);
  std::fill(have_placement.begin(), have_placement.end(), 0);
}

}  // namespace wmm_native
