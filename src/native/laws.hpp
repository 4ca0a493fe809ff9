// The laws (controllers): task-space computed torque, its integral law with anti-windup,
// and its disturbance observer with the momentum integrator.
#pragma once

#include "linalg.hpp"
#include "qp.hpp"
#include "robot.hpp"

#include <vector>

namespace wmm_native {

// controllers.observer.MomentumIntegrator
struct MomentumIntegrator {
  double gain = 20.0;
  bool started = false;
  double t_last = 0.0;
  Vector p0, beta_last, integral, r;

  void reset() { started = false; }

  const Vector& update(double t, const Vector& p, const Vector& beta, const Vector& u);
};

struct Law {
  LawSpec spec;
  const Robot* robot;
  bool redundant;
  // integral (controllers.integral.ComputedTorqueIntegral)
  bool have_sample = false;
  double sample_t = 0.0;
  Vector sample_e, sample_e_dot, sample_xi, xi;
  int held_steps = 0;
  // observer (controllers.observer.DisturbanceObserver)
  MomentumIntegrator observer;
  Vector tau_last, estimate;
  // adaptive (controllers.adaptive.AdaptivePayload): the payload regressor's models (every
  // inertia zero but the payload's, one unit parameter each), the filter of its columns
  // (W, column-major), the estimates and their covariance
  std::vector<pin::Model> payload_models;
  std::vector<pin::Data> payload_datas;
  Matrix payload_H[4], payload_C[4];
  Vector payload_G[4];
  MomentumIntegrator regressor_filter;
  Vector theta, filter_p, filter_beta, filter_u, residual;
  Matrix covariance, W, H_hat;
  Vector h_hat;
  bool have_estimate_t = false;
  double estimate_t = 0.0;
  // qp (controllers.qp.TaskSpaceQP)
  qp::Settings qp_settings;
  qp::Cascade cascade;
  qp::Outcome outcome;
  Vector qp_series;
  Matrix wrench_map, contact_force1;  // W1 (6 x nu), F1 ((4 + contacts) x nu)
  Vector contact_force0;              // F0
  // work
  std::vector<double> lu;
  Cholesky cholesky;
  Matrix inverse, H_inv_JT, inverse_lambda;
  Vector command, base, acceleration0, tau0, work, tau;

  // Throws InvalidArgument unless the parameters have the sizes of `dim` task rows and of
  // `robot`.
  Law(LawSpec s, const Robot& robot_, int dim);

  void reset(int dim);

  // controllers.computed_torque.TaskSpaceComputedTorque.torque
  // Writes the torque into `tau`.
  void torque(const Vector& q, const Vector& nu, const Matrix& J, const Vector& a,
              const Matrix& H, const Vector& h);

  // The law's compute: `terms` of the (measured) state, `dyn` its dynamics.
  const Vector& compute(double t, const Vector& q, const Vector& nu, Terms& terms,
                        Dynamics& dyn, const Vector& v);

  // The null-space acceleration a_0 = -K_null nu, less K_posture (theta - theta_ref) on the
  // joints (controllers.qp.null_space_acceleration), into acceleration0.
  void null_space_acceleration(const Vector& q, const Vector& nu);

  // controllers.adaptive.PayloadRegressor.terms: H_i, C_i, G_i of the reduced model.
  void payload_terms(const Vector& q, const Vector& v);

  // controllers.adaptive.AdaptivePayload.compute after the task terms.
  const Vector& adaptive(double t, const Vector& q, const Vector& nu, Terms& terms,
                         Dynamics& dyn, const Vector& v);

  // The law's own series (the integral state, the disturbance estimate, the payload
  // estimate, the qp record), or none.
  int series_size() const;
  const Vector& series() const;
};

}  // namespace wmm_native
