// The model plant (wmm.plants.model.ModelPlant): the reduced forward dynamics under held
// torques and external wrenches, integrated by RK4 on the configuration manifold.
#pragma once

#include "linalg.hpp"
#include "robot.hpp"

#include <functional>
#include <vector>

namespace wmm_native {

struct Plant {
  const Robot* robot;
  pin::Data data;
  Matrix H, frame_J;
  Vector k_chart[4], k_nu[4];  // the RK4 slopes of the chart displacement and of nu
  Vector u, v, rhs, q_stage, q_next, nu_stage, tangent;
  Cholesky cholesky;
  double max_lateral = 0.0;
  std::vector<DisturbanceSpec> disturbances;

  explicit Plant(const Robot& robot_);

  // wmm.terms.reduced_forward_dynamics, with the disturbances at time t; Hbar and C v + G
  // taken from `known` when it holds them at (q, vel) for this plant's model.
  void acceleration(const Vector& q, const Vector& tau, const Vector& vel, double t,
                    Vector& out, const Dynamics* known = nullptr);

  // The law's torque at a stage's time and state (continuous control).
  using StageTorque = std::function<const Vector&(double, const Vector&, const Vector&)>;

  // ModelPlant.step with held torques `tau`, or with `torque` evaluated at every stage (the
  // first too, as the Python plant does): y = (chart displacement, nu), slopes k_s. The
  // first stage takes Hbar and C v + G from `known` (the law's terms, of this very model)
  // when it holds them at (q, S nu): the same numbers, computed once.
  void step(const Vector& q, const Vector& nu, const Vector& tau, double t, double dt,
            Vector& q_out, Vector& nu_out, const StageTorque* torque = nullptr,
            const Dynamics* known = nullptr);
};

}  // namespace wmm_native
