// See engine.hpp.
#include "engine_impl.hpp"
#include "mujoco_plant.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace wmm_native {

Engine::Impl::Impl(const ModelSpec& c, const ModelSpec& p, std::vector<TaskSpec> tasks,
                   TrajectorySpec trajectory, LawSpec law_spec)
    : controller(c), plant_robot(p), stack(tasks, trajectory, controller),
      truth_stack(tasks, trajectory, plant_robot),
      law(std::move(law_spec), controller, stack.dim), kin(controller),
      truth_kin(plant_robot), dyn(controller), plant(plant_robot) {
  if (plant_robot.model.nq != controller.model.nq || plant_robot.nu != controller.nu)
    throw std::invalid_argument("plant: its model does not have the controller's coordinates");
}

namespace {

void check_run_size(const Vector& v, int size, const char* name) {
  if (v.size() != size)
    throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(size) +
                                " entries, got " + std::to_string(v.size()));
}

// The sizes Engine::run relies on.
void check_run(const RunSpec& spec, int nq, int nu) {
  check_run_size(spec.q0, nq, "q0");
  check_run_size(spec.nu0, nu, "nu0");
  if (spec.noise_q.size() && spec.noise_q.rows() != spec.steps + 1)
    throw std::invalid_argument("noise_q: expected steps + 1 rows");
  if (spec.noise_nu.size() && spec.noise_nu.rows() != spec.steps + 1)
    throw std::invalid_argument("noise_nu: expected steps + 1 rows");
}

}  // namespace

Engine::Engine(const ModelSpec& controller, const ModelSpec& plant, std::vector<TaskSpec> tasks,
               TrajectorySpec trajectory, LawSpec law)
    : impl_(std::make_unique<Impl>(controller, plant, std::move(tasks), std::move(trajectory),
                                   std::move(law))) {}
Engine::~Engine() = default;

void Engine::configure(std::vector<TaskSpec> tasks, TrajectorySpec trajectory, LawSpec law) {
  auto& m = *impl_;
  Stack stack(tasks, trajectory, m.controller);  // all three built before any is replaced
  Stack truth_stack(std::move(tasks), std::move(trajectory), m.plant_robot);
  Law fresh(std::move(law), m.controller, stack.dim);
  m.stack = std::move(stack);
  m.truth_stack = std::move(truth_stack);
  m.law = std::move(fresh);
}

int Engine::nq() const { return impl_->controller.model.nq; }
int Engine::nv() const { return impl_->controller.model.nv; }
int Engine::nu() const { return impl_->controller.nu; }
int Engine::dim() const { return impl_->stack.dim; }
int Engine::reference_dim() const { return impl_->stack.ref_dim; }

void Engine::check_vector(const Vector& value, int size, const char* name) {
  wmm_native::check_vector(value, size, name);
}

void Engine::check_state(const Vector& q, const Vector& nu) const {
  impl_->controller.check_state(q, nu);
}

Terms Engine::control_terms(const Vector& q, const Vector& nu, double t) {
  auto& m = *impl_;
  const Vector v = m.controller.S.velocity(nu);
  m.kin.pass(q, v);
  Terms out;
  m.stack.compute(m.kin, q, nu, t, out);
  m.dyn.mass(q);
  m.dyn.bias(q, v);
  out.H = m.dyn.H;
  out.h = m.dyn.h;
  return out;
}

Vector Engine::torque(const Vector& q, const Vector& nu, double t) {
  auto& m = *impl_;
  const Vector v = m.controller.S.velocity(nu);
  m.kin.pass(q, v);
  m.stack.compute(m.kin, q, nu, t, m.terms);
  return m.law.compute(t, q, nu, m.terms, m.dyn, v);
}

void Engine::reset_law() {
  impl_->law.reset(impl_->stack.dim);
  impl_->stack.reset();
  impl_->truth_stack.reset();
}

Vector Engine::forward_dynamics(const Vector& q, const Vector& nu, const Vector& tau) {
  auto& m = *impl_;
  Vector out(m.plant_robot.nu);
  m.plant.disturbances.clear();
  m.plant.acceleration(q, tau, m.plant_robot.S.velocity(nu), 0.0, out);
  return out;
}

void Engine::rk4_step(const Vector& q, const Vector& nu, const Vector& tau, double t,
                      double dt, const std::vector<DisturbanceSpec>& disturbances,
                      Vector& q_next, Vector& nu_next) {
  auto& m = *impl_;
  m.plant.disturbances = disturbances;
  m.plant.step(q, nu, tau, t, dt, q_next, nu_next);
}

// wmm.loop._run_steps with the sensor (wmm.sensors.RobotSensor) and the actuator
// (wmm.actuators.Motors) inlined.
RunOutput Engine::run(const RunSpec& spec, const std::function<bool(std::string&)>& interrupted,
                      const PythonLaw* python_law) {
  auto& m = *impl_;
  check_run(spec, nq(), nu());
  if (spec.continuous && (python_law != nullptr || spec.mujoco.model != 0 ||
                          !spec.exact_sensor || spec.limits.size() || spec.lag > 0 ||
                          spec.rate_limit > 0))
    throw std::invalid_argument(
        "continuous: runs the model plant with an exact sensor and actuator and a law the "
        "core implements");
  const auto start_clock = std::chrono::steady_clock::now();
  const int n = spec.steps + 1, nq = m.plant_robot.model.nq, nu_size = m.plant_robot.nu;
  const int dim = m.stack.dim;
  RunOutput out;
  out.t = Vector::Constant(n, std::numeric_limits<double>::quiet_NaN());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  out.q = RowMatrix::Constant(n, nq, nan);
  out.nu = RowMatrix::Constant(n, nu_size, nan);
  out.tau = RowMatrix::Constant(n, nu_size, nan);
  out.tau_commanded = RowMatrix::Constant(n, nu_size, nan);
  out.x = RowMatrix::Constant(n, dim, nan);
  out.xd = RowMatrix::Constant(n, dim, nan);
  out.error = RowMatrix::Constant(n, dim, nan);
  if (!spec.exact_sensor) {
    out.q_measured = RowMatrix::Constant(n, nq, nan);
    out.nu_measured = RowMatrix::Constant(n, nu_size, nan);
  }
  const int series = m.law.series_size();
  if (series) out.law_series = RowMatrix::Constant(n, series, nan);

  m.law.reset(dim);
  m.stack.reset();
  m.truth_stack.reset();
  m.plant.disturbances = spec.disturbances;
  m.plant.max_lateral = 0.0;
  Vector q = spec.q0, nu = spec.nu0, q_next(nq), nu_next(nu_size);
  // the MuJoCo plant: its state is MuJoCo's (the Python plant reset it), read as measured
  std::unique_ptr<MujocoPlant> mujoco;
  // and the model's contact forces beside MuJoCo's, from the robot with MuJoCo's inertias
  std::unique_ptr<Robot> contact_robot;
  std::unique_ptr<Plant> contact_plant;
  Vector held = Vector::Zero(nu_size), contact_nudot(nu_size), contact_v, contact_a;
  int observed = 0;
  if (spec.mujoco.model != 0) {
    mujoco = std::make_unique<MujocoPlant>(spec.mujoco);
    mujoco->read(q, nu);
    observed = mujoco->observed_size();
    int columns = observed;
    if (spec.mujoco.wrench_to_forces.size()) {
      contact_robot = std::make_unique<Robot>(spec.mujoco.truth);
      contact_plant = std::make_unique<Plant>(*contact_robot);
      columns += static_cast<int>(spec.mujoco.wrench_to_forces.rows());
    }
    out.observed = RowMatrix::Constant(n, columns, nan);
  }
  Vector q_m(nq), nu_m(nu_size), v_truth(m.plant_robot.model.nv), v_m(m.controller.model.nv);
  Vector noise_v(m.plant_robot.model.nv);
  std::vector<Vector> history_q, history_nu;
  Vector previous_tau, applied(nu_size);
  bool have_previous = false;
  const double lag_gain = spec.lag > 0 ? 1.0 - std::exp(-spec.dt / spec.lag) : 0.0;
  const bool limited = spec.limits.size() > 0;
  double t = 0.0;
  int recorded = 0;          // samples whose true state is recorded; out.count: whole ones
  bool have_terms = false;   // m.terms are the current sample's (the law's stack evaluated)
  Vector python_tau(nu_size);
  const auto under_ceiling = [&spec](const Vector& tau, double at) {
    const bool finite = tau.allFinite();  // (maxCoeff may pass over a NaN)
    const double peak = finite ? tau.cwiseAbs().maxCoeff() : 0.0;
    if (!finite || !(peak <= spec.max_torque)) {
      const std::string what = finite
          ? "a torque of " + format(peak) + " N m, over the ceiling max_torque = " +
                format(spec.max_torque)
          : std::string("non-finite torques");
      throw Failure("diverged",
                    "the controller returned " + what + " at t = " + format6(at) + " s");
    }
  };
  // continuous control (wmm.loop, mode "continuous": the model plant, an exact sensor and
  // actuator, a law without state): the law at each RK4 stage's time and state
  const Plant::StageTorque stage_torque = [&](double at, const Vector& q_s,
                                              const Vector& nu_s) -> const Vector& {
    m.controller.S.velocity(nu_s, v_m);
    m.kin.pass(q_s, v_m);
    m.stack.compute(m.kin, q_s, nu_s, at, m.terms);
    const Vector& tau = m.law.compute(at, q_s, nu_s, m.terms, m.dyn, v_m);
    under_ceiling(tau, at);
    return tau;
  };
  const Plant::StageTorque* stages = spec.continuous ? &stage_torque : nullptr;
  try {
    for (int k = 0; k <= spec.steps; ++k) {
      t = k * spec.dt;
      have_terms = false;
      if (k % spec.check_every == 0 && k > 0) {
        std::string why;
        if (interrupted(why)) {
          out.status = "interrupted";
          out.message = why;
          break;
        }
      }
      // the envelope (wmm.loop._check_envelope), on the truth
      const double distance = std::max(std::abs(q[0]), std::abs(q[1]));
      const double rate = nu.allFinite() ? nu.cwiseAbs().maxCoeff()
                                         : std::numeric_limits<double>::quiet_NaN();
      if (!(distance <= spec.max_distance && rate <= spec.max_rate))
        throw Failure("diverged", "the state left its envelope at t = " + format6(t) +
                                      " s: |x_P|, |y_P| up to " + format(distance) +
                                      " m (max_distance " + format(spec.max_distance) +
                                      "), |nu| up to " + format(rate) + " (max_rate " +
                                      format(spec.max_rate) + ")");
      out.t[k] = t;
      out.q.row(k) = q.transpose();
      out.nu.row(k) = nu.transpose();
      if (mujoco) mujoco->observe(out.observed.row(k).data());
      if (contact_plant) {  // MuJoCoPlant.observe's model: under the torque MuJoCo holds
        contact_robot->S.velocity(nu, contact_v);
        contact_plant->acceleration(q, held, contact_v, 0.0, contact_nudot);
        contact_robot->S.velocity(contact_nudot, contact_a);
        calls::rnea(contact_robot->model, contact_plant->data, q, contact_v, contact_a);
        const Vector forces = spec.mujoco.wrench_to_forces * contact_plant->data.f[1].toVector();
        out.observed.row(k).segment(observed, forces.size()) = forces.transpose();
      }
      recorded = k + 1;
      // the sensor
      if (spec.exact_sensor) {
        q_m = q;
        nu_m = nu;
      } else {
        if (spec.noise_q.size()) {
          noise_v = spec.noise_q.row(k).transpose();
          calls::integrate(m.plant_robot.model, q, noise_v, q_m);
        } else {
          q_m = q;
        }
        nu_m = spec.noise_nu.size() ? Vector(nu + spec.noise_nu.row(k).transpose()) : nu;
        if (spec.quantization > 0) {
          const double step = spec.quantization, rate_step = step / spec.dt;
          for (std::size_t j = 0; j < m.plant_robot.joint_idx_q.size(); ++j) {
            const int idx = m.plant_robot.joint_idx_q[j];
            if (m.plant_robot.joint_nq[j] == 1) {
              q_m[idx] = step * std::nearbyint(q_m[idx] / step);
            } else {
              const double angle = step * std::nearbyint(std::atan2(q_m[idx + 1], q_m[idx]) / step);
              q_m[idx] = std::cos(angle);
              q_m[idx + 1] = std::sin(angle);
            }
          }
          for (int i = 0; i < nu_size; ++i)
            nu_m[i] = rate_step * std::nearbyint(nu_m[i] / rate_step);
        }
        history_q.push_back(q_m);
        history_nu.push_back(nu_m);
        const int index = std::max(0, static_cast<int>(history_q.size()) - 1 - spec.delay);
        q_m = history_q[index];
        nu_m = history_nu[index];
        out.q_measured.row(k) = q_m.transpose();
        out.nu_measured.row(k) = nu_m.transpose();
      }
      // the law
      m.controller.S.velocity(nu_m, v_m);
      m.kin.pass(q_m, v_m);
      m.stack.compute(m.kin, q_m, nu_m, t, m.terms);
      have_terms = true;
      if (python_law) {  // the law's terms, then the law in Python
        m.dyn.mass(q_m);
        m.dyn.bias(q_m, v_m);
        m.dyn.gravity(q_m);
        m.terms.H = m.dyn.H;
        m.terms.h = m.dyn.h;
        m.terms.g = m.dyn.g;
        (*python_law)(k, t, q_m, nu_m, v_m, m.terms, python_tau);
      }
      const Vector& tau_commanded =
          python_law ? python_tau : m.law.compute(t, q_m, nu_m, m.terms, m.dyn, v_m);
      under_ceiling(tau_commanded, t);
      // the record of the tasks at the truth
      if (spec.shared) {
        out.x.row(k) = m.terms.value.transpose();
        out.xd.row(k) = m.terms.target.transpose();
        out.error.row(k) = m.terms.error.transpose();
      } else {
        m.plant_robot.S.velocity(nu, v_truth);
        m.truth_kin.pass(q, v_truth);
        m.truth_stack.compute(m.truth_kin, q, nu, t, m.truth_terms);
        out.x.row(k) = m.truth_terms.value.transpose();
        out.xd.row(k) = m.truth_terms.target.transpose();
        out.error.row(k) = m.truth_terms.error.transpose();
      }
      if (series) out.law_series.row(k) = m.law.series().transpose();
      // the actuator
      applied = tau_commanded;
      if (have_previous) {
        if (spec.lag > 0) applied = previous_tau + lag_gain * (applied - previous_tau);
        if (spec.rate_limit > 0) {
          const double step = spec.rate_limit * spec.dt;
          applied = previous_tau + (applied - previous_tau).cwiseMax(-step).cwiseMin(step);
        }
      } else if (spec.lag > 0) {
        applied = lag_gain * applied;
      }
      if (limited) {
        const Vector clipped = applied.cwiseMax(-spec.limits).cwiseMin(spec.limits);
        if ((clipped.array() != applied.array()).any()) ++out.saturated_steps;
        applied = clipped;
      }
      if (spec.lag > 0 || spec.rate_limit > 0 || limited) {
        previous_tau = applied;
        have_previous = true;
      }
      out.tau_commanded.row(k) = tau_commanded.transpose();
      out.tau.row(k) = applied.transpose();
      out.count = k + 1;
      if (k == spec.steps) break;
      if (mujoco) {
        held = applied;
        mujoco->step(applied, t, spec.dt, spec.disturbances);
        mujoco->read(q_next, nu_next);
      } else {
        // the law's Hbar and C v + G at this state serve the first stage (the same model)
        m.plant.step(q, nu, applied, t, spec.dt, q_next, nu_next, stages,
                     spec.shared ? &m.dyn : nullptr);
      }
      q = q_next;
      nu = nu_next;
    }
  } catch (Failure& failure) {
    out.status = failure.status;
    out.message = failure.what();
    out.condition = failure.condition;
    out.limit = failure.limit;
    out.what = failure.what_matrix;
  } catch (LawRaised& raised) {  // the Python law's exception is its caller's to report
    out.status = "law-raised";
    out.message = raised.what();
  }
  if (recorded > out.count) {
    // Stopped inside sample k (wmm.loop._Recorder.complete): it keeps its true state (q, nu
    // are still sample k's), gets its task values there, and the torques the plant was
    // receiving, held from the sample before (zero at the start).
    const int k = out.count;
    bool tasks = true;
    if (!spec.shared) {
      m.plant_robot.S.velocity(nu, v_truth);
      m.truth_kin.pass(q, v_truth);
      m.truth_stack.compute(m.truth_kin, q, nu, t, m.truth_terms);
    }
    const Terms* record = spec.shared ? (have_terms ? &m.terms : nullptr) : &m.truth_terms;
    if (record != nullptr) {
      out.x.row(k) = record->value.transpose();
      out.xd.row(k) = record->target.transpose();
      out.error.row(k) = record->error.transpose();
    } else {
      tasks = false;
    }
    if (tasks || k == 0) {  // a run keeps at least its initial state
      if (series) out.law_series.row(k) = m.law.series().transpose();
      if (k > 0) {
        out.tau.row(k) = out.tau.row(k - 1);
        out.tau_commanded.row(k) = out.tau_commanded.row(k - 1);
      } else {
        out.tau.row(k).setZero();
        out.tau_commanded.row(k).setZero();
      }
      out.count = k + 1;
    }
  }
  out.failed_at = out.count ? out.t[out.count - 1] : 0.0;
  out.max_lateral_velocity = m.plant.max_lateral;
  out.elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_clock)
                    .count();
  out.started = std::chrono::duration<double>(start_clock.time_since_epoch()).count();
  return out;
}

}  // namespace wmm_native
