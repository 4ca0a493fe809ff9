// See plant.hpp.
#include "plant.hpp"

#include <cmath>

namespace wmm_native {

Plant::Plant(const Robot& robot_)
    : robot(&robot_), data(robot_.model),
      frame_J(6, robot_.model.nv), q_stage(robot_.model.nq), q_next(robot_.model.nq),
      tangent(robot_.model.nv) {
  for (auto& k : k_nu) k.resize(robot_.nu);
}

void Plant::acceleration(const Vector& q, const Vector& tau, const Vector& vel, double t,
                         Vector& out, const Dynamics* known) {
  rhs = tau;
  for (const auto& d : disturbances) {
    if (d.start <= t && t < d.end) {
      frame_J.setZero();
      calls::joint_jacobians(robot->model, data, q);
      pin::getFrameJacobian(robot->model, data, d.frame, LWA, frame_J);
      robot->S.project(frame_J.transpose() * d.wrench, rhs, true);
    }
  }
  if (known != nullptr && known->holds(q, vel)) {
    H = known->H;
    robot->S.project_subtract(known->nle, rhs);
  } else {
    calls::crba(robot->model, data, q);
    robot->S.congruence(data.M, H);
    robot->S.project_subtract(calls::nle(robot->model, data, q, vel), rhs);
  }
  if (!cholesky.compute(H)) throw Failure("diverged", "Hbar is not positive definite (Cholesky)");
  cholesky.solve_in_place(rhs);
  out = rhs;
}

void Plant::step(const Vector& q, const Vector& nu, const Vector& tau, double t, double dt,
                 Vector& q_out, Vector& nu_out, const StageTorque* torque,
                 const Dynamics* known) {
  static const double fractions[3] = {0.5, 0.5, 1.0};
  static const double weights[4] = {1.0 / 6.0, 2.0 / 6.0, 2.0 / 6.0, 1.0 / 6.0};
  robot->S.velocity(nu, k_chart[0]);  // Jr(0) = I
  acceleration(q, torque ? (*torque)(t, q, nu) : tau, k_chart[0], t, k_nu[0], known);
  for (int stage = 1; stage < 4; ++stage) {
    const double h = fractions[stage - 1] * dt;
    u = k_chart[stage - 1] * h;
    nu_stage = nu + k_nu[stage - 1] * h;
    calls::integrate(robot->model, q, u, q_stage);
    Vector& slope = k_chart[stage];
    robot->S.velocity(nu_stage, v);
    slope = v;
    planar_dexp_inv(u[0], u[1], u[2], v[0], v[1], v[2], slope[0], slope[1]);
    acceleration(q_stage, torque ? (*torque)(t + h, q_stage, nu_stage) : tau, v, t + h,
                 k_nu[stage]);
  }
  u = weights[0] * k_chart[0];
  nu_stage = weights[0] * k_nu[0];
  for (int stage = 1; stage < 4; ++stage) {
    u += weights[stage] * k_chart[stage];
    nu_stage += weights[stage] * k_nu[stage];
  }
  u *= dt;
  nu_out = nu + nu_stage * dt;
  calls::integrate(robot->model, q, u, q_next);
  if (!std::isfinite(q_next.sum() + nu_out.sum()))
    throw Failure("diverged", "the state is no longer finite");
  calls::difference(robot->model, q, q_next, tangent);
  const double lateral = std::abs(tangent[1]) / dt;
  if (lateral > max_lateral) max_lateral = lateral;
  q_out = q_next;
}

}  // namespace wmm_native
