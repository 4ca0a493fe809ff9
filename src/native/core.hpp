// The native core of wmm: the terms, the laws, the model plant and the closed loop in C++,
// against the pin wheel's Pinocchio. It mirrors the Python path function by function (see
// wmm/native.py); the Python path stays the reference the tests compare it with.
//
// This header is free of Pinocchio so that the bindings compile quickly; the engine's state
// lives behind a pointer (Engine::Impl, core.cpp).
#pragma once

#include <Eigen/Core>

#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace wmm_native {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// One joint of the model, as Pinocchio's Python side describes it (wmm/native.py).
struct JointSpec {
  std::string kind;  // the JointModel's shortname
  std::string name;
  int parent = 0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // placement in the parent joint
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // unaligned joints
  double mass = 0.0;
  Eigen::Vector3d lever = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();  // about the centre of mass
};

struct FrameSpec {
  std::string name;
  int parent_joint = 0, parent_frame = 0, type = 0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};

// A robot: its Pinocchio model (rebuilt joint by joint and frame by frame, the frame ids
// those of Python), the constant null space S of its rolling constraints and the
// coordinates of its arm joints.
struct ModelSpec {
  std::vector<JointSpec> joints;  // after the universe
  std::vector<FrameSpec> frames;  // after the universe frame
  Eigen::Vector3d gravity = Eigen::Vector3d(0.0, 0.0, -9.81);
  Matrix S;                            // nv x nu
  std::vector<int> arm_idx_q, arm_nq;  // the paper's theta_i: position in q, 1 or 2 entries
  std::vector<int> joint_idx_q, joint_nq;  // every joint after the root (encoders)
  double max_condition = 1e8;
};

// One block of task rows (wmm.tasks): a frame position (some axes), an orientation held at
// the first call or fixed, or a joint posture.
struct TaskSpec {
  int kind = 0;  // 0 position, 1 orientation, 2 posture
  int frame = -1;
  std::vector<int> rows;  // position: the world axes
  bool held = true;       // orientation: hold the first orientation, else `target`
  Eigen::Matrix3d target = Eigen::Matrix3d::Identity();
  std::vector<int> columns, idx_q, nq, wrap;  // posture
  Vector posture;
};

// A reference with exact derivatives (wmm.trajectories), from its precomputed constants.
struct TrajectorySpec {
  int kind = -1;  // -1 none, 0 line, 1 circle, 2 figure-eight
  double ramp = 0.0, w = 0.0, lead = 0.0;
  Vector a, b, c, d;  // line: start, rate; circle: radii, centre, radii w, -radii w^2;
                      // figure-eight: base, first, second
};

struct LawSpec {
  int kind = 0;  // 0 computed torque, 1 integral, 2 disturbance observer
  Vector kp, kd, ki;
  double null_damping = 2.0;
  Vector posture;  // empty: damping only
  double posture_gain = 1.0;
  double observer_gain = 20.0;
  Vector limits;  // the law's knowledge of the effort limits (empty: none)
};

struct DisturbanceSpec {
  int frame = -1;
  Eigen::Matrix<double, 6, 1> wrench = Eigen::Matrix<double, 6, 1>::Zero();
  double start = 0.0, end = 0.0;
};

struct RunSpec {
  int steps = 0;
  double dt = 1e-3;
  Vector q0, nu0;
  double max_torque = 1e6, max_rate = 1e4, max_distance = 1e4;
  bool exact_sensor = true;
  int delay = 0;
  RowMatrix noise_q, noise_nu;  // (steps + 1) x nv, x nu, or empty
  double quantization = 0.0;
  Vector limits;  // the motors' (empty: none)
  double rate_limit = 0.0, lag = 0.0;
  std::vector<DisturbanceSpec> disturbances;
  bool shared = true;  // the controller's model is the plant's and the sensor exact
  int check_every = 250;
};

struct RunOutput {
  int count = 0;
  std::string status = "completed", message;
  double failed_at = 0.0, condition = 0.0, limit = 0.0;
  std::string what;  // the singular matrix's name
  Vector t;
  RowMatrix q, nu, tau, tau_commanded, x, xd, error, q_measured, nu_measured, law_series;
  double max_lateral_velocity = 0.0;
  int saturated_steps = 0;
  double elapsed = 0.0;  // [s] of the loop itself
  double started = 0.0;  // [s] when it started, on the steady clock (runs compare theirs)
};

// The terms of one state and time for the controller's stack (wmm.tasks.TaskTerms) and
// the reduced model's Hbar and Cbar nu + Gbar.
struct Terms {
  Matrix H, J;
  Vector h, value, target, error, error_rate, drift;
};

// Timings measured inside C++ [ns per call]: the median and every sample.
struct Timing {
  double median = 0.0;
  std::vector<double> samples;
};

// A malformed argument, named in the message (wmm.exceptions.InvalidArgumentError in Python).
struct InvalidArgument : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

class Engine {
 public:
  Engine(const ModelSpec& controller, const ModelSpec& plant, std::vector<TaskSpec> tasks,
         TrajectorySpec trajectory, LawSpec law);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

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
  RunOutput run(const RunSpec& spec, const std::function<bool(std::string&)>& interrupted);

  // Timings inside C++ over the given states (rows of Q, NU, TAU), `rounds` times each.
  Timing time_step(const RowMatrix& Q, const RowMatrix& NU, int rounds);
  Timing time_step_floor(const RowMatrix& Q, const RowMatrix& NU, int rounds);
  Timing time_forward_dynamics(const RowMatrix& Q, const RowMatrix& NU, const RowMatrix& TAU,
                               int rounds);
  Timing time_forward_dynamics_floor(const RowMatrix& Q, const RowMatrix& NU, int rounds);
  Timing time_rk4(const RowMatrix& Q, const RowMatrix& NU, const RowMatrix& TAU, int rounds);
  Timing time_rk4_floor(const RowMatrix& Q, const RowMatrix& NU, int rounds);
  // The Pinocchio calls of a whole run, alone, along the states a run recorded.
  double time_run_floor(const RowMatrix& Q, const RowMatrix& NU);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace wmm_native
