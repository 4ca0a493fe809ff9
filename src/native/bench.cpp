// See bench.hpp.
#include "bench.hpp"

#include "engine_impl.hpp"

#include <algorithm>
#include <chrono>
#include <vector>

namespace wmm_native::bench {

namespace {

template <class F>
Timing time_calls(int count, int rounds, F&& call) {
  std::vector<double> samples;
  samples.reserve(static_cast<std::size_t>(count) * rounds);
  for (int i = 0; i < count; ++i) call(i);  // warm-up
  for (int r = 0; r < rounds; ++r) {
    for (int i = 0; i < count; ++i) {
      const auto start = std::chrono::steady_clock::now();
      call(i);
      const auto end = std::chrono::steady_clock::now();
      samples.push_back(std::chrono::duration<double, std::nano>(end - start).count());
    }
  }
  Timing timing;
  timing.samples_ns = Eigen::Map<const Vector>(samples.data(),
                                               static_cast<Eigen::Index>(samples.size()));
  std::nth_element(samples.begin(), samples.begin() + samples.size() / 2, samples.end());
  timing.median_ns = samples[samples.size() / 2];
  return timing;
}

// The bare work of one reduced forward dynamics: crba, nonLinearEffects and a Cholesky
// solve (the plant's own) of a matrix of Hbar's size.
struct ForwardDynamicsFloor {
  const pin::Model& model;
  pin::Data& data;
  Eigen::Index n;
  Matrix H;
  Vector rhs;
  Cholesky cholesky;

  void operator()(const Vector& q, const Vector& v, bool known = false) {
    if (!known) {  // (known: the law's terms at this state, as the plant's first stage)
      calls::crba(model, data, q);
      calls::nle(model, data, q, v);
    }
    H = data.M.topLeftCorner(n, n);
    H.triangularView<Eigen::StrictlyLower>() = H.transpose();
    cholesky.compute(H);
    rhs = data.nle.head(n);
    cholesky.solve_in_place(rhs);
  }
};

// The Pinocchio calls of one control step (benchmarks.cases.floor_call).
struct StepFloor {
  const pin::Model& model;
  pin::Data& data;
  std::vector<int> frames;
  Matrix6x J;
  Vector zero_v;

  StepFloor(const pin::Model& model_, pin::Data& data_, const std::vector<Task>& tasks)
      : model(model_), data(data_), J(6, model_.nv), zero_v(Vector::Zero(model_.nv)) {
    for (const auto& task : tasks)
      if (task.spec.frame >= 0 &&
          std::find(frames.begin(), frames.end(), task.spec.frame) == frames.end())
        frames.push_back(task.spec.frame);
  }

  void operator()(const Vector& q, const Vector& v) {
    calls::kinematics(model, data, q, v, zero_v);
    for (int f : frames) pin::getFrameClassicalAcceleration(model, data, f, LWA);
    for (int f : frames) pin::updateFramePlacement(model, data, f);
    pin::computeJointJacobians(model, data);
    for (int f : frames) {
      J.setZero();
      pin::getFrameJacobian(model, data, f, LWA, J);
    }
    calls::crba(model, data, q);
    calls::nle(model, data, q, v);
  }
};

// One RK4 step's floor: four forward dynamics, three stage integrations, the final one and
// the difference that measures the lateral slip. With `first_known`, the first stage's
// CRBA and RNEA are the control step's (a run whose law's model is the plant's, exact
// sensor: Plant::step takes them).
struct RK4Floor {
  const pin::Model& model;
  ForwardDynamicsFloor dynamics;
  Vector step, q_out, tangent;

  RK4Floor(const pin::Model& model_, pin::Data& data, Eigen::Index nu)
      : model(model_), dynamics{model_, data, nu, {}, {}, {}}, q_out(model_.nq),
        tangent(model_.nv) {}

  void operator()(const Vector& q, const Vector& v, bool first_known = false) {
    step = v * 1e-3;
    for (int stage = 0; stage < 4; ++stage) {
      dynamics(q, v, first_known && stage == 0);
      calls::integrate(model, q, step, q_out);
    }
    calls::difference(model, q, q_out, tangent);
  }
};

// One state of the timing arrays: row i of Q and NU, and v = S nu.
struct Row {
  Vector q, nu, v;

  void load(const RowMatrix& Q, const RowMatrix& NU, Eigen::Index i, const NullSpace& S) {
    q = Q.row(i).transpose();
    nu = NU.row(i).transpose();
    S.velocity(nu, v);
  }
};

}  // namespace

Timing time_step(Engine& engine, const RowMatrix& Q, const RowMatrix& NU, int rounds) {
  auto& m = engine.impl();
  Row s;
  volatile double sink = 0.0;  // keeps the torque observable
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.controller.S);
    m.kin.pass(s.q, s.v);
    m.stack.compute(m.kin, s.q, s.nu, 0.1 * i, m.terms);
    sink += m.law.compute(0.1 * i, s.q, s.nu, m.terms, m.dyn, s.v)[0];
  });
}

Timing time_step_floor(Engine& engine, const RowMatrix& Q, const RowMatrix& NU, int rounds) {
  auto& m = engine.impl();
  StepFloor floor(m.controller.model, m.kin.data, m.stack.tasks);
  Row s;
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.controller.S);
    floor(s.q, s.v);
  });
}

Timing time_forward_dynamics(Engine& engine, const RowMatrix& Q, const RowMatrix& NU,
                             const RowMatrix& TAU, int rounds) {
  auto& m = engine.impl();
  m.plant.disturbances.clear();
  Row s;
  Vector tau, out(m.plant_robot.nu);
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.plant_robot.S);
    tau = TAU.row(i).transpose();
    m.plant.acceleration(s.q, tau, s.v, 0.0, out);
  });
}

Timing time_forward_dynamics_floor(Engine& engine, const RowMatrix& Q, const RowMatrix& NU,
                                   int rounds) {
  auto& m = engine.impl();
  ForwardDynamicsFloor floor{m.plant_robot.model, m.plant.data, m.plant_robot.nu, {}, {}, {}};
  Row s;
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.plant_robot.S);
    floor(s.q, s.v);
  });
}

Timing time_rk4(Engine& engine, const RowMatrix& Q, const RowMatrix& NU, const RowMatrix& TAU,
                int rounds) {
  auto& m = engine.impl();
  m.plant.disturbances.clear();
  Vector q, nu, tau, q_next(m.plant_robot.model.nq), nu_next(m.plant_robot.nu);
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    q = Q.row(i).transpose();
    nu = NU.row(i).transpose();
    tau = TAU.row(i).transpose();
    m.plant.step(q, nu, tau, 0.0, 1e-3, q_next, nu_next);
  });
}

Timing time_rk4_floor(Engine& engine, const RowMatrix& Q, const RowMatrix& NU, int rounds) {
  auto& m = engine.impl();
  const auto& model = m.plant_robot.model;
  RK4Floor floor(model, m.plant.data, m.plant_robot.nu);
  Row s;
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.plant_robot.S);
    floor(s.q, s.v);
  });
}

double time_run_floor(Engine& engine, const RowMatrix& Q, const RowMatrix& NU) {
  // The floor of a whole run along its recorded states: every period, the control step's
  // Pinocchio calls and the RK4 step's floor.
  auto& m = engine.impl();
  const auto& model = m.plant_robot.model;
  StepFloor step(m.controller.model, m.kin.data, m.stack.tasks);
  RK4Floor rk4(model, m.plant.data, m.plant_robot.nu);
  Row s;
  const auto start = std::chrono::steady_clock::now();
  for (Eigen::Index k = 0; k < Q.rows(); ++k) {
    s.load(Q, NU, k, m.controller.S);
    step(s.q, s.v);
    if (k + 1 < Q.rows()) rk4(s.q, s.v, true);  // the run's plant takes the step's terms
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace wmm_native::bench
