// See laws.hpp. Each function names the Python function it mirrors.
#include "laws.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

namespace wmm_native {

const Vector& MomentumIntegrator::update(double t, const Vector& p, const Vector& beta,
                                         const Vector& u) {
  if (!started) {
    started = true;
    t_last = t;
    p0 = p;
    beta_last = beta;
    integral = Vector::Zero(p.size());
    r = Vector::Zero(p.size());
    return r;
  }
  if (t == t_last) return r;
  integral += (t - t_last) * (u + 0.5 * (beta + beta_last) + r);
  r = gain * (p - p0 - integral);
  t_last = t;
  beta_last = beta;
  return r;
}

namespace {

void check_law_size(const Vector& value, Eigen::Index size, const char* name, const char* what) {
  if (value.size() != size)
    throw InvalidArgument(std::string(name) + ": expected " + std::to_string(size) + " " +
                          what + ", got " + std::to_string(value.size()));
}

}  // namespace

Law::Law(LawSpec s, const Robot& robot_, int dim)
    : spec(std::move(s)), robot(&robot_), redundant(robot_.nu > dim) {
  check_law_size(spec.kp, dim, "kp", "gains (one per task row)");
  check_law_size(spec.kd, dim, "kd", "gains (one per task row)");
  if (spec.kind == LawKind::integral)
    check_law_size(spec.ki, dim, "ki", "gains (one per task row)");
  if (spec.posture.size())
    check_law_size(spec.posture, static_cast<Eigen::Index>(robot_.arm_idx_q.size()), "posture",
                   "joint positions (one per arm joint)");
  if (spec.limits.size()) check_law_size(spec.limits, robot_.nu, "limits", "effort limits");
  if (spec.kind == LawKind::qp) {
    const Eigen::Index n = robot_.nu;
    auto sized = [n](const Vector& v, const char* name) {
      check_law_size(v, n, name, "entries (one per nu entry)");
      return v;
    };
    qp_settings.dt = spec.dt;
    if (!(spec.dt > 0.0)) throw InvalidArgument("dt: expected a positive period");
    qp_settings.torque_lower = sized(spec.torque_lower, "torque_lower");
    qp_settings.torque_upper = sized(spec.torque_upper, "torque_upper");
    qp_settings.position_lower = sized(spec.position_lower, "position_lower");
    qp_settings.position_upper = sized(spec.position_upper, "position_upper");
    qp_settings.velocity_limits = sized(spec.velocity_limits, "velocity_limits");
    qp_settings.max_acceleration = sized(spec.max_acceleration, "max_acceleration");
    if (static_cast<Eigen::Index>(spec.position_index.size()) != n)
      throw InvalidArgument("position_index: expected one index per nu entry");
    for (int index : spec.position_index)
      if (index < 0 || index >= robot_.model.nq)
        throw InvalidArgument("position_index: expected indices into q");
    qp_settings.position_index = spec.position_index;
    check_law_size(spec.row_weights, dim, "row_weights", "weights (one per task row)");
    if (static_cast<int>(spec.row_levels.size()) != dim)
      throw InvalidArgument("row_levels: expected one level per task row");
    int levels = 0;
    for (int level : spec.row_levels) {
      if (level < 0) throw InvalidArgument("row_levels: expected levels >= 0");
      levels = std::max(levels, level + 1);
    }
    qp_settings.level_rows.assign(static_cast<std::size_t>(levels), {});
    for (int row = 0; row < dim; ++row)
      qp_settings.level_rows[static_cast<std::size_t>(spec.row_levels[row])].push_back(row);
    qp_settings.level_weights.clear();
    for (const auto& rows : qp_settings.level_rows) {
      if (rows.empty()) throw InvalidArgument("row_levels: a level holds no row");
      Vector w(static_cast<Eigen::Index>(rows.size()));
      for (std::size_t i = 0; i < rows.size(); ++i) w[static_cast<Eigen::Index>(i)] =
          spec.row_weights[rows[i]];
      qp_settings.level_weights.push_back(w);
    }
    qp_settings.traction_mu = spec.traction_mu;
    qp_settings.min_normal = spec.min_normal;
    if (qp_settings.has_traction() &&
        !(std::isfinite(spec.traction_mu) && spec.traction_mu > 0.0))
      throw InvalidArgument("traction_mu: expected a positive finite friction coefficient "
                            "(NaN: no traction bound)");
    if (qp_settings.has_normal() && !(std::isfinite(spec.min_normal) && spec.min_normal >= 0.0))
      throw InvalidArgument("min_normal: expected a finite force >= 0 [N] (NaN: no "
                            "normal-force bound)");
    if (qp_settings.has_contacts()) {
      if (spec.contact_map.cols() != 6 || spec.contact_map.rows() < 7 ||
          !spec.contact_map.allFinite())
        throw InvalidArgument(
            "contact_map: expected the ground contacts' finite (4 + contacts) x 6 map from "
            "the ground wrench to the contact forces, at least 3 contacts "
            "(wmm.model.contacts.GroundContacts.wrench_to_forces), got " +
            std::to_string(spec.contact_map.rows()) + " x " +
            std::to_string(spec.contact_map.cols()));
      qp_settings.contact_map = spec.contact_map;
    }
  }
  observer.gain = spec.observer_gain;
  if (spec.kind == LawKind::adaptive) {
    if (spec.payload_joint < 1 || spec.payload_joint >= robot_.model.njoints)
      throw InvalidArgument("payload_joint: expected a joint id in [1, " +
                            std::to_string(robot_.model.njoints) + ")");
    for (const auto& [value, name] : {std::pair{spec.forgetting_time, "forgetting_time"},
                                      std::pair{spec.initial_covariance, "initial_covariance"},
                                      std::pair{spec.max_offset, "max_offset"},
                                      std::pair{spec.observer_gain, "observer_gain"}})
      if (!(value > 0.0 && std::isfinite(value)))
        throw InvalidArgument(std::string(name) + ": expected a positive finite number");
    // PayloadRegressor: a unit mass at `lever` with no rotational inertia about the joint's
    // origin (an inertia about the centre of mass that is not physical, and that the
    // algorithms, linear in the inertias, do not mind)
    for (int k = 0; k < 4; ++k) {
      pin::Model model = robot_.model;
      for (auto& inertia : model.inertias) inertia = pin::Inertia::Zero();
      const Vector3 lever = k == 0 ? Vector3::Zero() : Vector3(Vector3::Unit(k - 1));
      const Matrix3 rotational =
          -(lever.squaredNorm() * Matrix3::Identity() - lever * lever.transpose());
      model.inertias[spec.payload_joint] =
          pin::Inertia(1.0, lever, pin::Symmetric3(rotational));
      payload_models.push_back(model);
    }
    for (const auto& model : payload_models) payload_datas.emplace_back(model);
    regressor_filter.gain = spec.observer_gain;
  }
  reset(dim);
}

void Law::reset(int dim) {
  have_sample = false;
  xi = Vector::Zero(dim);
  held_steps = 0;
  observer.reset();
  tau_last = Vector::Zero(robot->nu);
  estimate = Vector::Zero(robot->nu);
  if (spec.kind == LawKind::adaptive) {
    regressor_filter.reset();
    theta = Vector::Zero(4);
    covariance = spec.initial_covariance * Matrix::Identity(4, 4);
    have_estimate_t = false;
  }
  if (spec.kind == LawKind::qp) {
    const int levels = static_cast<int>(qp_settings.level_rows.size());
    cascade.reset(robot->nu, levels);
    qp_series = Vector::Zero(qp::Cascade::series_size(qp_settings, robot->nu));
  }
}

void Law::null_space_acceleration(const Vector& q, const Vector& nu) {
  acceleration0 = nu * -spec.null_damping;
  if (spec.posture.size()) {
    for (std::size_t i = 0; i < robot->arm_idx_q.size(); ++i) {
      const double theta = robot->joint_position(q, robot->arm_idx_q[i], robot->arm_nq[i]);
      acceleration0[2 + i] -= spec.posture_gain * (theta - spec.posture[i]);
    }
  }
}

void Law::torque(const Vector& q, const Vector& nu, const Matrix& J, const Vector& a,
                 const Matrix& H, const Vector& h) {
  if (!redundant) {
    checked_inverse(J, spec.max_condition, "task Jacobian J", lu, inverse);
    work.noalias() = inverse.lazyProduct(a);
    tau = h;
    tau.noalias() += H.lazyProduct(work);
    return;
  }
  null_space_acceleration(q, nu);
  tau0.noalias() = H.lazyProduct(acceleration0);
  if (!cholesky.compute(H))
    throw Failure("controller-error", "Hbar is not positive definite (Cholesky)");
  H_inv_JT = J.transpose();
  cholesky.solve_in_place(H_inv_JT);
  inverse_lambda.noalias() = J * H_inv_JT;
  checked_inverse(inverse_lambda, spec.max_condition * spec.max_condition, "J Hbar^-1 J^T", lu,
                  inverse);
  work = a;
  work.noalias() -= H_inv_JT.transpose() * tau0;
  tau = h + tau0;
  tau.noalias() += J.transpose() * (inverse * work);
}

const Vector& Law::compute(double t, const Vector& q, const Vector& nu, Terms& terms,
                           Dynamics& dyn, const Vector& v) {
  dyn.mass(q);
  dyn.bias(q, v);
  if (spec.kind == LawKind::computed_torque) {
    command = -spec.kd.cwiseProduct(terms.error_rate) - spec.kp.cwiseProduct(terms.error) -
              terms.drift;
    torque(q, nu, terms.J, command, dyn.H, dyn.h);
    return tau;
  }
  if (spec.kind == LawKind::qp) {
    command = -spec.kd.cwiseProduct(terms.error_rate) - spec.kp.cwiseProduct(terms.error) -
              terms.drift;
    null_space_acceleration(q, nu);
    if (!qp_settings.has_contacts()) {
      cascade.step(qp_settings, dyn.H, dyn.h, q, nu, terms.J, command, acceleration0, outcome);
    } else {
      // wmm.dynamics.contacts.ground_wrench_map and contact_force_map: the ground wrench at
      // P is W0 + W1 nudot, W0 = data.f[1] after nonLinearEffects, W1 = data.Fcrb[1] S after
      // the CRBA (both passes of dyn.mass and dyn.bias above)
      robot->S.right(dyn.data.Fcrb[1], wrench_map);
      contact_force0.noalias() = qp_settings.contact_map * dyn.data.f[1].toVector();
      contact_force1.noalias() = qp_settings.contact_map * wrench_map;
      cascade.step(qp_settings, dyn.H, dyn.h, q, nu, terms.J, command, acceleration0, outcome,
                   &contact_force0, &contact_force1);
    }
    qp::Cascade::series(qp_settings, outcome, robot->nu, qp_series);
    return outcome.tau;
  }
  if (spec.kind == LawKind::integral) {
    const Vector& e = terms.error;
    const Vector& e_dot = terms.error_rate;
    Vector held = Vector::Zero(e.size());
    Vector xi_new = held;
    bool integrated = false;
    if (have_sample) {
      held = sample_xi;
      if (t == sample_t) {
        xi_new = held;
      } else {
        xi_new = held + (e_dot - sample_e_dot) + spec.kd.cwiseProduct(e - sample_e) +
                 spec.kp.cwiseProduct((0.5 * (t - sample_t)) * (e + sample_e));
        integrated = true;
      }
    }  // the first sample: xi is the held (zero) integrator, nothing to hold back
    base = -spec.kd.cwiseProduct(e_dot) - spec.kp.cwiseProduct(e) - terms.drift;
    command = base - spec.ki.cwiseProduct(xi_new);
    torque(q, nu, terms.J, command, dyn.H, dyn.h);
    if (spec.limits.size() && integrated &&
        (tau.cwiseAbs().array() > spec.limits.array()).any()) {
      xi_new = held;
      ++held_steps;
      command = base - spec.ki.cwiseProduct(xi_new);
      torque(q, nu, terms.J, command, dyn.H, dyn.h);
    }
    have_sample = true;
    sample_t = t;
    sample_e = e;
    sample_e_dot = e_dot;
    sample_xi = xi_new;
    xi = xi_new;
    return tau;
  }
  if (spec.kind == LawKind::adaptive) return adaptive(t, q, nu, terms, dyn, v);
  // the disturbance observer
  dyn.coriolis_gravity(q, v);
  const Vector p = dyn.H * nu;
  const Vector beta = dyn.C.transpose() * nu - dyn.g;
  estimate = observer.update(t, p, beta, tau_last);
  command = -spec.kd.cwiseProduct(terms.error_rate) - spec.kp.cwiseProduct(terms.error) -
            terms.drift;
  torque(q, nu, terms.J, command, dyn.H, dyn.h);
  tau -= estimate;
  tau_last = spec.limits.size() ? Vector(tau.cwiseMax(-spec.limits).cwiseMin(spec.limits))
                                : tau;
  return tau;
}

void Law::payload_terms(const Vector& q, const Vector& v) {
  const auto& S = robot->S;
  for (int k = 0; k < 4; ++k) {
    const pin::Model& model = payload_models[k];
    pin::Data& data = payload_datas[k];
    calls::crba(model, data, q);
    S.congruence(data.M, payload_H[k]);
    payload_C[k].noalias() = S.dense.transpose() * (calls::coriolis(model, data, q, v) * S.dense);
    S.project(calls::gravity(model, data, q), payload_G[k]);
  }
  for (int k = 1; k < 4; ++k) {  // a first moment: the difference of two unit models
    payload_H[k] -= payload_H[0];
    payload_C[k] -= payload_C[0];
    payload_G[k] -= payload_G[0];
  }
}

namespace {

// controllers.adaptive.physical_payload: the payload nearest theta with |m c| <= r m
void physical_payload(Vector& theta, double r) {
  const double m = theta[0], norm = theta.tail<3>().norm();
  if (norm <= r * m) return;
  if (r * norm <= -m) {
    theta.setZero();
    return;
  }
  const double mass = (m + r * norm) / (1.0 + r * r);
  theta.tail<3>() *= r * mass / norm;
  theta[0] = mass;
}

}  // namespace

const Vector& Law::adaptive(double t, const Vector& q, const Vector& nu, Terms& terms,
                            Dynamics& dyn, const Vector& v) {
  const int n = robot->nu;
  dyn.coriolis_gravity(q, v);
  const Vector p = dyn.H * nu;
  const Vector beta = dyn.C.transpose() * nu - dyn.g;
  const Vector r = observer.update(t, p, beta, tau_last);
  payload_terms(q, v);
  // each parameter's filtered torque: momentum -(H_i nu), force -(C_i^T nu - G_i)
  filter_p.resize(4 * n);
  filter_beta.resize(4 * n);
  for (int k = 0; k < 4; ++k) {
    filter_p.segment(k * n, n).noalias() = -(payload_H[k] * nu);
    filter_beta.segment(k * n, n).noalias() = -(payload_C[k].transpose() * nu - payload_G[k]);
  }
  filter_u = Vector::Zero(4 * n);
  W = Eigen::Map<const Matrix>(regressor_filter.update(t, filter_p, filter_beta, filter_u)
                                   .data(), n, 4);
  if (have_estimate_t && t > estimate_t) {  // recursive least squares with forgetting
    const double forgetting = std::exp(-(t - estimate_t) / spec.forgetting_time);
    const Matrix PWT = covariance * W.transpose();
    const Matrix A = forgetting * Matrix::Identity(n, n) + W * PWT;
    const Matrix gain = A.partialPivLu().solve(PWT.transpose()).transpose();
    residual = r - W * theta;
    theta += gain * residual;
    Matrix P = (covariance - gain * W * covariance) / forgetting;
    P = 0.5 * (P + P.transpose()).eval();
    const double trace = P.trace(), cap = 4.0 * spec.initial_covariance;
    covariance = trace > cap ? Matrix(P * (cap / trace)) : P;
    physical_payload(theta, spec.max_offset);
  }
  have_estimate_t = true;
  estimate_t = t;
  H_hat = dyn.H;
  h_hat = dyn.h;
  for (int k = 0; k < 4; ++k) {
    H_hat += theta[k] * payload_H[k];
    h_hat += theta[k] * (payload_C[k] * nu + payload_G[k]);
  }
  command = -spec.kd.cwiseProduct(terms.error_rate) - spec.kp.cwiseProduct(terms.error) -
            terms.drift;
  torque(q, nu, terms.J, command, H_hat, h_hat);
  tau_last = spec.limits.size() ? Vector(tau.cwiseMax(-spec.limits).cwiseMin(spec.limits))
                                : tau;
  return tau;
}

int Law::series_size() const {
  if (spec.kind == LawKind::qp) return static_cast<int>(qp_series.size());
  if (spec.kind == LawKind::adaptive) return 4;
  return spec.kind == LawKind::integral ? static_cast<int>(xi.size())
                                        : (spec.kind == LawKind::observer ? robot->nu : 0);
}

const Vector& Law::series() const {
  if (spec.kind == LawKind::qp) return qp_series;
  if (spec.kind == LawKind::adaptive) return theta;
  return spec.kind == LawKind::integral ? xi : estimate;
}

}  // namespace wmm_native
