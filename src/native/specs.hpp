// The descriptions the native core is built and run from, and the records it returns
// (wmm/native.py builds the descriptions from a robot, a controller and a run's parts).
//
// Free of Pinocchio, as engine.hpp and bench.hpp, so that the bindings compile quickly.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace wmm_native {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The kinds of task (wmm.tasks), of trajectory (wmm.trajectories) and of law (controllers).
enum class TaskKind { position, orientation, posture };
enum class TrajectoryKind { none, line, circle, figure_eight, spline };
enum class LawKind { computed_torque, integral, observer, qp, adaptive };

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
};

// One block of task rows (wmm.tasks): a frame position (some axes), an orientation (some of
// its error's rows) held at the first call or fixed, or a joint posture.
struct TaskSpec {
  TaskKind kind = TaskKind::position;
  int frame = -1;
  std::vector<int> rows;  // position: the world axes; orientation: its error's rows (empty: all)
  bool held = true;       // orientation: hold the first orientation, else `target`
  Eigen::Matrix3d target = Eigen::Matrix3d::Identity();
  std::vector<int> columns, idx_q, nq, wrap;  // posture
  Vector posture;
};

// A reference with exact derivatives (wmm.trajectories), from its precomputed constants.
struct TrajectorySpec {
  TrajectoryKind kind = TrajectoryKind::none;
  double ramp = 0.0, w = 0.0, lead = 0.0;
  Vector a, b, c, d;  // line: start, rate; circle: radii, centre, radii w, -radii w^2;
                      // figure-eight: base, first, second; spline: the value at the first
                      // break, at the last, the rate at the first, at the last
  Vector breaks;          // spline: the break times, increasing (pieces + 1)
  RowMatrix coefficients;  // spline: 4 pieces x dim; piece i's rows 4i..4i+3 multiply
                           // s^3, s^2, s, 1 with s = t - breaks[i]
};

// A law and its parameters as the controller has them at a run's start.
struct LawSpec {
  LawKind kind = LawKind::computed_torque;
  Vector kp, kd, ki;  // one per task row (ki: the integral law's)
  double null_damping = 2.0;
  Vector posture;  // empty: damping only
  double posture_gain = 1.0;
  double observer_gain = 20.0;
  // the adaptive law (controllers.adaptive.AdaptivePayload)
  int payload_joint = 0;  // the joint carrying the payload (its id)
  double forgetting_time = 5.0, initial_covariance = 1.0, max_offset = 0.5;
  Vector limits;  // the law's knowledge of the effort limits (empty: none)
  double max_condition = 1e8;  // the controller robot's limit on a task matrix's condition
  // the qp law (controllers.qp.TaskSpaceQP), per nu entry unless said: +-inf for none
  double dt = 1e-3;                       // the joint bounds' horizon [s]
  Vector torque_lower, torque_upper;      // [N m]
  std::vector<int> position_index;        // idx_q of each entry's joint (0: no position limit)
  Vector position_lower, position_upper;  // the planned position range [rad, m]
  Vector velocity_limits, max_acceleration;
  std::vector<int> row_levels;  // each task row's priority level (0 first)
  Vector row_weights;           // each task row's weight
  // the qp law's contact rows (NaN: none); contact_map is the robot's ground contacts'
  // wrench_to_forces (4 + contacts) x 6 (wmm.model.contacts.GroundContacts)
  double traction_mu = std::numeric_limits<double>::quiet_NaN();
  double min_normal = std::numeric_limits<double>::quiet_NaN();
  RowMatrix contact_map;
};

struct DisturbanceSpec {
  int frame = -1;
  Eigen::Matrix<double, 6, 1> wrench = Eigen::Matrix<double, 6, 1>::Zero();
  double start = 0.0, end = 0.0;
};

// What the Python plant tells the core (MuJoCoPlant.native_spec).
struct MujocoSpec {
  std::string library;                // the path of the libmujoco the Python module loaded
  std::uintptr_t model = 0, data = 0;  // its mjModel* and mjData*
  int substeps = 2;
  std::vector<int> actuator_tau;  // index into tau of each actuator
  // the robot's joints after the root: their qpos and qvel addresses, and their place in q
  std::vector<int> joint_qpos, joint_idx_q, joint_nq;
  std::vector<int> nu_dof;  // the qvel index of each entry of nu
  // the wheels, right then left: body, spin dof, radius
  std::vector<int> wheel_body, wheel_dof;
  std::vector<double> wheel_radius;
  std::vector<int> geom_slot;  // each geom's place among the contact normals, or -1
  int floor_geom = -1;
  int normals = 0;             // how many contact normals (two wheels, the casters)
  int ee_site = -1;
  std::vector<int> bad_warnings;  // the warnings that end a run (bad qpos, qvel, qacc, ctrl)
  // the wrenches: each one's body and the frame's point in it
  std::vector<int> disturbance_body;
  std::vector<Eigen::Vector3d> disturbance_point;
  // the model's contact forces beside MuJoCo's (wmm.dynamics.contacts.contact_forces): the
  // robot with MuJoCo's inertias, and its contact set's map from the ground wrench at P to
  // the forces [f_long R L, f_lat R L, normals...]; none when wrench_to_forces is empty
  ModelSpec truth;
  RowMatrix wrench_to_forces;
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
  bool continuous = false;  // the law in every RK4 stage (mode "continuous"), else held
  int check_every = 250;
  MujocoSpec mujoco;   // the MuJoCo plant to step (its model 0: the model plant)
};

struct RunOutput {
  int count = 0;
  std::string status = "completed", message;
  std::string interrupt_type;  // the exception's type name when interrupted
  double failed_at = 0.0, condition = 0.0, limit = 0.0;
  std::string what;  // the singular matrix's name
  Vector t;
  RowMatrix q, nu, tau, tau_commanded, x, xd, error, q_measured, nu_measured, law_series;
  RowMatrix observed;  // the MuJoCo plant's observations per sample (MujocoPlant::observe)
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
  Vector g;  // Gbar: filled for a law written in Python (PythonLaw), which may read it
};

// Timings measured inside C++ [ns per call]: the median and every sample.
struct Timing {
  double median_ns = 0.0;
  Vector samples_ns;
};

// A malformed argument, named in the message (wmm.exceptions.InvalidArgumentError in Python).
struct InvalidArgument : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

}  // namespace wmm_native
