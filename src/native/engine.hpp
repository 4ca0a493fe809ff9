// The engine: a controller's terms and law and a model plant, one state at a time, and the
// closed loop (wmm.loop), in C++. It mirrors the Python path function by function (see
// wmm/native.py); the Python path stays the reference the tests compare it with.
//
// Free of Pinocchio so that the bindings compile quickly: the engine's parts live behind a
// pointer (Engine::Impl, engine_impl.hpp).
#pragma once

#include "specs.hpp"

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace wmm_native {

// A law written in Python (wmm.sim.native), called once per control period with the sample
// k, its time, the measured state (q, nu, v = S nu) and its terms computed here: the law's
// stack (value, target, e, edot, J, drift), Hbar, Cbar nu + Gbar and Gbar. It writes the
// torque into `tau`; when the law raises, it keeps the exception and throws LawRaised.
using PythonLaw = std::function<void(int k, double t, const Vector& q, const Vector& nu,
                                     const Vector& v, const Terms& terms, Vector& tau)>;

// A Python law raised (its exception is kept by whoever called it): the run stops there.
struct LawRaised : std::exception {
  const char* what() const noexcept override { return "the Python law raised"; }
};

class Engine {
 public:
  // The robots are fixed for the engine's life; the control part (the tasks, the
  // trajectory and the law) is its description when built, replaced by `configure`.
  Engine(const ModelSpec& controller, const ModelSpec& plant, std::vector<TaskSpec> tasks,
         TrajectorySpec trajectory, LawSpec law);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  // Replaces the tasks, the trajectory and the law (reset); throws InvalidArgument unless
  // they fit the robots.
  void configure(std::vector<TaskSpec> tasks, TrajectorySpec trajectory, LawSpec law);

  int nq() const;
  int nv() const;
  int nu() const;
  int dim() const;
  int reference_dim() const;

  // Throws InvalidArgument unless q and nu have the model's sizes, finite entries and
  // unit cos/sin pairs (wmm.robot.MobileManipulator.check_state), and a vector its size.
  void check_state(const Vector& q, const Vector& nu) const;
  static void check_vector(const Vector& value, int size, const char* name);

  // Each on a state its caller checked (check_state).
  Terms control_terms(const Vector& q, const Vector& nu, double t);
  Vector torque(const Vector& q, const Vector& nu, double t);  // the law, from its reset
  Vector forward_dynamics(const Vector& q, const Vector& nu, const Vector& tau);
  void rk4_step(const Vector& q, const Vector& nu, const Vector& tau, double t, double dt,
                const std::vector<DisturbanceSpec>& disturbances, Vector& q_next,
                Vector& nu_next);
  void reset_law();

  // The closed loop; `interrupted` is polled every `check_every` steps (it may take the
  // interpreter's lock to look at its signals) and stops the run when it returns true.
  // Throws std::invalid_argument on a spec of the wrong sizes.
  // With `python_law`, the law is that one (the engine's own law is not used): its status
  // "law-raised" says the law raised, and the run stopped in that sample.
  RunOutput run(const RunSpec& spec, const std::function<bool(std::string&)>& interrupted,
                const PythonLaw* python_law = nullptr);

  // The parts, for the timings (bench.hpp).
  struct Impl;
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace wmm_native
