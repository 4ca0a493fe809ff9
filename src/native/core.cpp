// The native core: see core.hpp. Each function names the Python function it mirrors.
#include "core.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/joint/joints.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/spatial/explog.hpp>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace wmm_native {

namespace pin = pinocchio;
using Matrix3 = Eigen::Matrix3d;
using Vector3 = Eigen::Vector3d;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
constexpr auto LWA = pin::LOCAL_WORLD_ALIGNED;

namespace {

// Pinocchio's algorithms, called with the argument types libpinocchio instantiates, so this
// file compiles none of them itself (a build of seconds, not minutes).
using CRef = Eigen::Ref<const Vector>;
inline void crba(const pin::Model& m, pin::Data& d, const Vector& q) {
  pin::crba(m, d, CRef(q));
}
inline const Vector& nle(const pin::Model& m, pin::Data& d, const Vector& q, const Vector& v) {
  return pin::nonLinearEffects(m, d, CRef(q), CRef(v));
}
inline void kinematics(const pin::Model& m, pin::Data& d, const Vector& q, const Vector& v,
                       const Vector& a) {
  pin::forwardKinematics(m, d, CRef(q), CRef(v), CRef(a));
}
inline const Matrix& coriolis(const pin::Model& m, pin::Data& d, const Vector& q,
                              const Vector& v) {
  return pin::computeCoriolisMatrix(m, d, CRef(q), CRef(v));
}
inline const Vector& gravity(const pin::Model& m, pin::Data& d, const Vector& q) {
  return pin::computeGeneralizedGravity(m, d, CRef(q));
}
inline void integrate(const pin::Model& m, const Vector& q, const Vector& v, Vector& out) {
  pin::integrate(m, q, v, out);
}
inline void difference(const pin::Model& m, const Vector& q0, const Vector& q1, Vector& out) {
  pin::difference(m, q0, q1, out);
}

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

// A failure of the law or the plant, with the status the loop reports (wmm/loop.py).
struct Failure : std::runtime_error {
  std::string status;
  double condition = 0.0, limit = 0.0;
  std::string what_matrix;
  Failure(std::string status_, const std::string& message)
      : std::runtime_error(message), status(std::move(status_)) {}
};

std::string format(double value) {  // Python's format(value, ".3g")
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.3g", value);
  std::string text(buffer);
  return text;
}

std::string format6(double value) {  // Python's format(value, ".6g")
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.6g", value);
  return std::string(buffer);
}

Failure singular(double condition, double limit, const std::string& what) {
  Failure failure("singular", what + " is singular: condition number " + format(condition) +
                                  " exceeds the limit " + format(limit));
  failure.condition = condition;
  failure.limit = limit;
  failure.what_matrix = what;
  return failure;
}

// wmm.terms.factor_task_jacobian: the inverse of a square matrix, refusing an
// ill-conditioned one (the exact 1-norm condition number). The matrices are small (the
// task's dimension), where Eigen's blocked LU costs more than the arithmetic: Gaussian
// elimination with partial pivoting (LAPACK's getrf, unblocked) applied to [M | I] row by
// row, then the back substitution; `work` holds both halves, row-major.
void checked_inverse(const Matrix& M, double max_condition, const char* what,
                     std::vector<double>& work, Matrix& inverse) {
  const Eigen::Index n = M.rows();
  work.assign(static_cast<std::size_t>(2 * n * n), 0.0);
  double* lu = work.data();
  double* x = lu + n * n;
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) lu[i * n + j] = M(i, j);
    x[i * n + i] = 1.0;
  }
  for (Eigen::Index k = 0; k < n; ++k) {
    Eigen::Index pivot = k;
    for (Eigen::Index i = k + 1; i < n; ++i)
      if (std::abs(lu[i * n + k]) > std::abs(lu[pivot * n + k])) pivot = i;
    if (lu[pivot * n + k] == 0.0)
      throw singular(std::numeric_limits<double>::infinity(), max_condition, what);
    if (pivot != k) {
      std::swap_ranges(lu + k * n, lu + (k + 1) * n, lu + pivot * n);
      std::swap_ranges(x + k * n, x + (k + 1) * n, x + pivot * n);
    }
    const double inverse_pivot = 1.0 / lu[k * n + k];
    for (Eigen::Index i = k + 1; i < n; ++i) {
      const double factor = lu[i * n + k] * inverse_pivot;
      if (factor == 0.0) continue;
      for (Eigen::Index j = k + 1; j < n; ++j) lu[i * n + j] -= factor * lu[k * n + j];
      for (Eigen::Index j = 0; j < n; ++j) x[i * n + j] -= factor * x[k * n + j];
    }
  }
  for (Eigen::Index i = n - 1; i >= 0; --i) {  // U X = L^-1 P
    double* row = x + i * n;
    for (Eigen::Index k = i + 1; k < n; ++k) {
      const double u = lu[i * n + k];
      const double* other = x + k * n;
      for (Eigen::Index j = 0; j < n; ++j) row[j] -= u * other[j];
    }
    const double inverse_diagonal = 1.0 / lu[i * n + i];
    for (Eigen::Index j = 0; j < n; ++j) row[j] *= inverse_diagonal;
  }
  inverse.resize(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) inverse(i, j) = x[i * n + j];
  double norm = 0.0, inverse_norm = 0.0;
  for (Eigen::Index j = 0; j < n; ++j) {
    norm = std::max(norm, M.col(j).cwiseAbs().sum());
    inverse_norm = std::max(inverse_norm, inverse.col(j).cwiseAbs().sum());
  }
  const double condition = norm * inverse_norm;
  if (!(condition <= max_condition)) throw singular(condition, max_condition, what);
}

// wmm.tasks._beta_gamma
void beta_gamma(double theta, double& beta, double& gamma) {
  if (theta < 0.5) {
    const double t2 = theta * theta;
    beta = 1.0 / 12 + t2 * (1.0 / 720 + t2 * (1.0 / 30240 + t2 * (1.0 / 1209600 + t2 * (
        1.0 / 47900160 + t2 * 691.0 / 1307674368000.0))));
    gamma = 1.0 / 360 + t2 * (1.0 / 7560 + t2 * (1.0 / 201600 + t2 * (1.0 / 5987520 + t2 * (
        691.0 / 130767436800.0 + t2 / 6227020800.0))));
    return;
  }
  const double half_cot = 1.0 / std::tan(0.5 * theta);
  beta = 1.0 / (theta * theta) - half_cot / (2.0 * theta);
  const double s = std::sin(0.5 * theta);
  const double beta_prime = -2.0 / (theta * theta * theta) +
                            (theta / (s * s) + 2.0 * half_cot) / (4.0 * theta * theta);
  gamma = beta_prime / theta;
}

// wmm.coordinates.planar_dexp_inv
void planar_dexp_inv(double r1, double r2, double th, double w1, double w2, double w3,
                     double& out1, double& out2) {
  if (!std::isfinite(r1 + r2 + th + w1 + w2 + w3))
    throw Failure("diverged", "the chart velocity of a non-finite state");
  double s, f1, f2;
  if (std::abs(th) < 1e-4) {
    const double th2 = th * th;
    s = 1.0 - th2 / 6.0;
    f1 = th / 6.0 - th * th2 / 120.0;
    f2 = 0.5 - th2 / 24.0;
  } else {
    const double sn = std::sin(th), cs = std::cos(th);
    s = sn / th;
    f1 = (th - sn) / (th * th);
    f2 = (1.0 - cs) / (th * th);
  }
  const double cp = th * f2;
  const double y1 = w1 - (r1 * f1 - r2 * f2) * w3;
  const double y2 = w2 - (r1 * f2 + r2 * f1) * w3;
  const double det = s * s + cp * cp;
  if (!(det > 1e-12))
    throw Failure("diverged", "the platform turned " + format(th) +
                                  " rad within one step: diverged");
  out1 = (s * y1 - cp * y2) / det;
  out2 = (cp * y1 + s * y2) / det;
}

// wmm.trajectories._ramped_time
void ramped_time(double t, double ramp, double& s, double& s_dot, double& s_ddot) {
  if (t >= ramp || ramp == 0.0) {
    s = t - 0.5 * ramp;
    s_dot = 1.0;
    s_ddot = 0.0;
    return;
  }
  const double w = M_PI / ramp;
  s = 0.5 * (t - std::sin(w * t) / w);
  s_dot = 0.5 * (1.0 - std::cos(w * t));
  s_ddot = 0.5 * w * std::sin(w * t);
}

// The Cholesky factor of a small symmetric positive definite matrix and its solves
// (LAPACK's potrf and potrs, unblocked: at the sizes of Hbar, Eigen's blocked LLT costs
// more than the arithmetic).
struct Cholesky {
  Matrix L;  // lower triangle

  bool compute(const Matrix& A) {
    const Eigen::Index n = A.rows();
    L.resize(n, n);
    for (Eigen::Index j = 0; j < n; ++j) {
      double d = A(j, j);
      for (Eigen::Index k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
      if (!(d > 0.0)) return false;
      L(j, j) = std::sqrt(d);
      const double inverse = 1.0 / L(j, j);
      for (Eigen::Index i = j + 1; i < n; ++i) {
        double x = A(i, j);
        for (Eigen::Index k = 0; k < j; ++k) x -= L(i, k) * L(j, k);
        L(i, j) = x * inverse;
      }
    }
    return true;
  }

  // b <- A^-1 b, for each column of b.
  template <class Derived>
  void solve_in_place(Eigen::MatrixBase<Derived>& b) const {
    const Eigen::Index n = L.rows();
    for (Eigen::Index c = 0; c < b.cols(); ++c) {
      for (Eigen::Index i = 0; i < n; ++i) {
        double x = b(i, c);
        for (Eigen::Index k = 0; k < i; ++k) x -= L(i, k) * b(k, c);
        b(i, c) = x / L(i, i);
      }
      for (Eigen::Index i = n - 1; i >= 0; --i) {
        double x = b(i, c);
        for (Eigen::Index k = i + 1; k < n; ++k) x -= L(k, i) * b(k, c);
        b(i, c) = x / L(i, i);
      }
    }
  }
};

}  // namespace

// The null space S (nv x nu) of the rolling constraints by its nonzero entries: a
// differential drive's has two per platform row and one per joint, so its products cost a
// few entries instead of dense nv x nu products.
struct NullSpace {
  struct Entry {
    Eigen::Index row, col;
    double value;
  };
  Matrix dense;
  std::vector<Entry> entries;                  // column by column
  std::vector<std::size_t> column_start;       // entries of column j: [start[j], start[j + 1])

  explicit NullSpace(const Matrix& S) : dense(S) {
    for (Eigen::Index j = 0; j < S.cols(); ++j) {
      column_start.push_back(entries.size());
      for (Eigen::Index i = 0; i < S.rows(); ++i)
        if (S(i, j) != 0.0) entries.push_back({i, j, S(i, j)});
    }
    column_start.push_back(entries.size());
  }
  Eigen::Index rows() const { return dense.rows(); }
  Eigen::Index cols() const { return dense.cols(); }

  // v = S nu
  void velocity(const Vector& nu, Vector& v) const {
    v.setZero(rows());
    for (const auto& e : entries) v[e.row] += e.value * nu[e.col];
  }
  Vector velocity(const Vector& nu) const {
    Vector v;
    velocity(nu, v);
    return v;
  }
  // out (+)= S^T f
  template <class F>
  void project(const F& f, Vector& out, bool accumulate = false) const {
    if (!accumulate) out.setZero(cols());
    for (const auto& e : entries) out[e.col] += e.value * f[e.row];
  }
  template <class F>
  void project_subtract(const F& f, Vector& out) const {
    for (const auto& e : entries) out[e.col] -= e.value * f[e.row];
  }
  // out = A S
  template <class A, class Out>
  void right(const A& a, Out& out) const {
    out.setZero(a.rows(), cols());
    for (const auto& e : entries) out.col(e.col) += e.value * a.col(e.row);
  }
  // H = S^T M S from the upper triangle of M (crba's), entry by entry.
  void congruence(const Matrix& M, Matrix& H) const {
    const Eigen::Index n = cols();
    H.resize(n, n);
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = i; j < n; ++j) {
        double sum = 0.0;
        for (auto a = column_start[i]; a < column_start[i + 1]; ++a) {
          const Entry& ea = entries[a];
          for (auto b = column_start[j]; b < column_start[j + 1]; ++b) {
            const Entry& eb = entries[b];
            const double m = ea.row <= eb.row ? M(ea.row, eb.row) : M(eb.row, ea.row);
            sum += ea.value * m * eb.value;
          }
        }
        H(i, j) = H(j, i) = sum;
      }
    }
  }
};

// --------------------------------------------------------------------------- the robot
struct Robot {
  pin::Model model;
  NullSpace S;
  std::vector<int> arm_idx_q, arm_nq, joint_idx_q, joint_nq;
  double max_condition;
  int nu;

  explicit Robot(const ModelSpec& spec)
      : S(spec.S), arm_idx_q(spec.arm_idx_q), arm_nq(spec.arm_nq),
        joint_idx_q(spec.joint_idx_q), joint_nq(spec.joint_nq),
        max_condition(spec.max_condition) {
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

  double joint_position(const Vector& q, int idx_q, int nq) const {
    return nq == 1 ? q[idx_q] : std::atan2(q[idx_q + 1], q[idx_q]);
  }
};

// The kinematics pass of one state and its per-frame quantities, computed once each
// (wmm.state.State).
struct Kinematics {
  const Robot* robot;
  pin::Data data;
  Vector zero_v;
  Matrix6x frame_J;
  std::vector<char> have_J, have_drift, have_placement;
  std::vector<Matrix> J;  // 6 x nu per frame
  std::vector<Eigen::Matrix<double, 6, 1>> drift;

  explicit Kinematics(const Robot& robot_)
      : robot(&robot_), data(robot_.model), zero_v(Vector::Zero(robot_.model.nv)),
        frame_J(6, robot_.model.nv) {
    const auto frames = robot_.model.nframes;
    have_J.assign(frames, 0);
    have_drift.assign(frames, 0);
    have_placement.assign(frames, 0);
    J.assign(frames, Matrix());
    drift.assign(frames, Eigen::Matrix<double, 6, 1>::Zero());
  }

  void pass(const Vector& q, const Vector& v) {
    kinematics(robot->model, data, q, v, zero_v);
    pin::computeJointJacobians(robot->model, data);
    std::fill(have_J.begin(), have_J.end(), 0);
    std::fill(have_drift.begin(), have_drift.end(), 0);
    std::fill(have_placement.begin(), have_placement.end(), 0);
  }

  const pin::SE3& placement(int frame) {
    if (!have_placement[frame]) {
      pin::updateFramePlacement(robot->model, data, frame);
      have_placement[frame] = 1;
    }
    return data.oMf[frame];
  }

  const Matrix& jacobian(int frame) {
    if (!have_J[frame]) {
      frame_J.setZero();
      pin::getFrameJacobian(robot->model, data, frame, LWA, frame_J);
      robot->S.right(frame_J, J[frame]);
      have_J[frame] = 1;
    }
    return J[frame];
  }

  const Eigen::Matrix<double, 6, 1>& frame_drift(int frame) {
    if (!have_drift[frame]) {
      drift[frame] = pin::getFrameClassicalAcceleration(robot->model, data, frame, LWA)
                         .toVector();
      have_drift[frame] = 1;
    }
    return drift[frame];
  }
};

// --------------------------------------------------------------------------- the stack
struct Reference {
  Vector xd, xd_dot, xd_ddot;
};

struct Trajectory {
  TrajectorySpec spec;
  Reference ref;

  explicit Trajectory(TrajectorySpec s) : spec(std::move(s)) {
    const int n = spec.kind < 0 ? 0 : static_cast<int>(spec.a.size());
    ref.xd.resize(n);
    ref.xd_dot.resize(n);
    ref.xd_ddot.resize(n);
  }

  // wmm.trajectories.PaperLine / Circle / FigureEight .__call__
  const Reference& operator()(double t) {
    const auto& p = spec;
    if (p.kind == 0) {
      if (t >= p.ramp) {
        ref.xd = p.a + p.b * (t - 0.5 * p.ramp);
        ref.xd_dot = p.b;
        ref.xd_ddot.setZero();
      } else {
        double s, s_dot, s_ddot;
        ramped_time(t, p.ramp, s, s_dot, s_ddot);
        ref.xd = p.a + p.b * s;
        ref.xd_dot = p.b * s_dot;
        ref.xd_ddot = p.b * s_ddot;
      }
    } else if (p.kind == 1) {
      double s, s_dot, s_ddot;
      ramped_time(t, p.ramp, s, s_dot, s_ddot);
      const double theta = -M_PI / 2 + p.w * s;
      const double c = std::cos(theta), sn = std::sin(theta);
      const double ce = std::cos(theta + p.lead), se = std::sin(theta + p.lead);
      Eigen::Matrix<double, 5, 1> cs, sc;
      cs << ce, se, 0.0, c, sn;
      sc << -se, ce, 0.0, -sn, c;
      if (s_dot == 1.0) {
        ref.xd = p.b + p.a.cwiseProduct(cs);
        ref.xd_dot = p.c.cwiseProduct(sc);
        ref.xd_ddot = p.d.cwiseProduct(cs);
      } else {
        const double rate = p.w * s_dot, acceleration = p.w * s_ddot;
        ref.xd = p.b + p.a.cwiseProduct(cs);
        ref.xd_dot = p.a.cwiseProduct(sc) * rate;
        ref.xd_ddot = p.a.cwiseProduct(sc * acceleration - cs * (rate * rate));
      }
    } else if (p.kind == 2) {
      const double w = p.w;
      const double s1 = std::sin(w * t), c1 = std::cos(w * t);
      const double s2 = std::sin(2 * w * t), c2 = std::cos(2 * w * t);
      ref.xd = p.a + p.b * s1 + p.c * s2;
      ref.xd_dot = p.b * (w * c1) + p.c * (2 * w * c2);
      ref.xd_ddot = p.b * (-w * w * s1) + p.c * (-4 * w * w * s2);
    }
    return ref;
  }
};

struct Task {
  TaskSpec spec;
  int dim = 0, ref_offset = 0, ref_dim = 0;
  bool have_held = false;
  Matrix3 held;
  Matrix selection;  // posture rows of the identity
};

// wmm.tasks.TaskStack.compute and each task's compute, into `out`.
struct Stack {
  std::vector<Task> tasks;
  Trajectory trajectory;
  int dim = 0, ref_dim = 0;

  Stack(std::vector<TaskSpec> specs, TrajectorySpec trajectory_spec, int nu)
      : trajectory(std::move(trajectory_spec)) {
    for (auto& spec : specs) {
      Task task;
      task.spec = std::move(spec);
      if (task.spec.kind == 0) {
        task.dim = task.ref_dim = static_cast<int>(task.spec.rows.size());
      } else if (task.spec.kind == 1) {
        task.dim = 3;
      } else {
        task.dim = static_cast<int>(task.spec.columns.size());
        task.selection = Matrix::Zero(task.dim, nu);
        for (int i = 0; i < task.dim; ++i) task.selection(i, task.spec.columns[i]) = 1.0;
      }
      task.ref_offset = ref_dim;
      ref_dim += task.ref_dim;
      dim += task.dim;
      tasks.push_back(std::move(task));
    }
  }

  void reset() {
    for (auto& task : tasks) task.have_held = false;
  }

  void compute(Kinematics& kin, const Vector& q, const Vector& nu, double t, Terms& out) {
    const int nu_size = kin.robot->nu;
    out.value.resize(dim);
    out.target.resize(dim);
    out.error.resize(dim);
    out.error_rate.resize(dim);
    out.drift.resize(dim);
    out.J.resize(dim, nu_size);
    const Reference* ref = trajectory.spec.kind >= 0 ? &trajectory(t) : nullptr;
    int row = 0;
    for (auto& task : tasks) {
      const auto& s = task.spec;
      if (s.kind == 0) {
        const auto& position = kin.placement(s.frame).translation();
        const auto& J = kin.jacobian(s.frame);
        const auto& drift = kin.frame_drift(s.frame);
        for (int i = 0; i < task.dim; ++i) {
          const int axis = s.rows[i], r = row + i, k = task.ref_offset + i;
          out.value[r] = position[axis];
          out.target[r] = ref->xd[k];
          out.error[r] = position[axis] - ref->xd[k];
          out.J.row(r) = J.row(axis);
          out.error_rate[r] = J.row(axis).dot(nu) - ref->xd_dot[k];
          out.drift[r] = drift[axis] - ref->xd_ddot[k];
        }
      } else if (s.kind == 1) {
        const Matrix3& R = kin.placement(s.frame).rotation();
        if (s.held && !task.have_held) {
          task.held = R;
          task.have_held = true;
        }
        const Matrix3& Rd = s.held ? task.held : s.target;
        const auto J_ang = kin.jacobian(s.frame).bottomRows<3>();
        const Matrix3 Re = Rd.transpose() * R;
        const Vector3 e = pin::log3(Re);
        Matrix3 A;
        pin::Jlog3(Re, A);
        const Vector3 omega = J_ang * nu;
        const Vector3 w = R.transpose() * omega;  // omega_d = 0
        const Vector3 e_dot = A * w;
        double beta, gamma;
        beta_gamma(std::sqrt(e.dot(e)), beta, gamma);
        const Vector3 ew = e.cross(w);
        const Vector3 A_dot_w = 0.5 * e_dot.cross(w) + gamma * e.dot(e_dot) * e.cross(ew) +
                                beta * (e_dot.cross(ew) + e.cross(e_dot.cross(w)));
        const Vector3 rest = R.transpose() * kin.frame_drift(s.frame).tail<3>();
        out.value.segment<3>(row) = pin::log3(R);
        out.target.segment<3>(row) = pin::log3(Rd);
        out.error.segment<3>(row) = e;
        out.error_rate.segment<3>(row) = e_dot;
        out.J.middleRows<3>(row).noalias() = A * R.transpose() * J_ang;
        out.drift.segment<3>(row) = A_dot_w + A * rest;
      } else {
        for (int i = 0; i < task.dim; ++i) {
          const int r = row + i;
          const double theta = kin.robot->joint_position(q, s.idx_q[i], s.nq[i]);
          double e = theta - s.posture[i];
          if (s.wrap[i]) e = std::atan2(std::sin(e), std::cos(e));
          out.value[r] = theta;
          out.target[r] = s.posture[i];
          out.error[r] = e;
          out.error_rate[r] = nu[s.columns[i]];
          out.drift[r] = 0.0;
        }
        out.J.middleRows(row, task.dim) = task.selection;
      }
      row += task.dim;
    }
  }
};

// --------------------------------------------------------------------------- the laws
// wmm.terms on the dynamics data: Hbar, Cbar nu + Gbar, Cbar, Gbar.
struct Dynamics {
  const Robot* robot;
  pin::Data data;
  Matrix H, C;
  Vector h, g;

  explicit Dynamics(const Robot& robot_) : robot(&robot_), data(robot_.model) {}

  void mass(const Vector& q) {
    crba(robot->model, data, q);
    robot->S.congruence(data.M, H);
  }
  void bias(const Vector& q, const Vector& v) {
    robot->S.project(nle(robot->model, data, q, v), h);
  }
  void coriolis_gravity(const Vector& q, const Vector& v) {
    C.noalias() = robot->S.dense.transpose() *
                  (coriolis(robot->model, data, q, v) * robot->S.dense);
    robot->S.project(gravity(robot->model, data, q), g);
  }
};

// controllers.observer.MomentumIntegrator
struct MomentumIntegrator {
  double gain = 20.0;
  bool started = false;
  double t_last = 0.0;
  Vector p0, beta_last, integral, r;

  void reset() { started = false; }

  const Vector& update(double t, const Vector& p, const Vector& beta, const Vector& u) {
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
  // work
  std::vector<double> lu;
  Cholesky cholesky;
  Matrix inverse, H_inv_JT, inverse_lambda;
  Vector command, base, acceleration0, tau0, work, tau;

  Law(LawSpec s, const Robot& robot_, int dim)
      : spec(std::move(s)), robot(&robot_), redundant(robot_.nu > dim) {
    observer.gain = spec.observer_gain;
    reset(dim);
  }

  void reset(int dim) {
    have_sample = false;
    xi = Vector::Zero(dim);
    held_steps = 0;
    observer.reset();
    tau_last = Vector::Zero(robot->nu);
    estimate = Vector::Zero(robot->nu);
  }

  // controllers.computed_torque.TaskSpaceComputedTorque.torque
  // Writes the torque into `tau`.
  void torque(const Vector& q, const Vector& nu, const Matrix& J, const Vector& a,
              const Matrix& H, const Vector& h) {
    if (!redundant) {
      checked_inverse(J, robot->max_condition, "task Jacobian J", lu, inverse);
      work.noalias() = inverse.lazyProduct(a);
      tau = h;
      tau.noalias() += H.lazyProduct(work);
      return;
    }
    acceleration0 = nu * -spec.null_damping;
    if (spec.posture.size()) {
      for (std::size_t i = 0; i < robot->arm_idx_q.size(); ++i) {
        const double theta = robot->joint_position(q, robot->arm_idx_q[i], robot->arm_nq[i]);
        acceleration0[2 + i] -= spec.posture_gain * (theta - spec.posture[i]);
      }
    }
    tau0.noalias() = H.lazyProduct(acceleration0);
    if (!cholesky.compute(H))
      throw Failure("controller-error", "Hbar is not positive definite (Cholesky)");
    H_inv_JT = J.transpose();
    cholesky.solve_in_place(H_inv_JT);
    inverse_lambda.noalias() = J * H_inv_JT;
    checked_inverse(inverse_lambda, robot->max_condition * robot->max_condition,
                    "J Hbar^-1 J^T", lu, inverse);
    work = a;
    work.noalias() -= H_inv_JT.transpose() * tau0;
    tau = h + tau0;
    tau.noalias() += J.transpose() * (inverse * work);
  }

  // The law's compute: `terms` of the (measured) state, `dyn` its dynamics.
  const Vector& compute(double t, const Vector& q, const Vector& nu, Terms& terms, Dynamics& dyn,
                 const Vector& v) {
    dyn.mass(q);
    dyn.bias(q, v);
    if (spec.kind == 0) {
      command = -spec.kd.cwiseProduct(terms.error_rate) - spec.kp.cwiseProduct(terms.error) -
                terms.drift;
      torque(q, nu, terms.J, command, dyn.H, dyn.h);
      return tau;
    }
    if (spec.kind == 1) {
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

  int series_size() const {
    return spec.kind == 1 ? static_cast<int>(xi.size())
                          : (spec.kind == 2 ? robot->nu : 0);
  }
  const Vector& series() const { return spec.kind == 1 ? xi : estimate; }
};

// --------------------------------------------------------------------------- the plant
// wmm.plants.model.ModelPlant
struct Plant {
  const Robot* robot;
  pin::Data data;
  Matrix H, frame_J;
  Vector k_chart[4], k_nu[4];  // the RK4 slopes of the chart displacement and of nu
  Vector u, v, rhs, q_stage, q_next, nu_stage, tangent;
  Cholesky cholesky;
  double max_lateral = 0.0;
  std::vector<DisturbanceSpec> disturbances;

  explicit Plant(const Robot& robot_)
      : robot(&robot_), data(robot_.model),
        frame_J(6, robot_.model.nv), q_stage(robot_.model.nq), q_next(robot_.model.nq),
        tangent(robot_.model.nv) {
    for (auto& k : k_nu) k.resize(robot_.nu);
  }

  // wmm.terms.reduced_forward_dynamics, with the disturbances at time t
  void acceleration(const Vector& q, const Vector& tau, const Vector& vel, double t,
                    Vector& out) {
    rhs = tau;
    for (const auto& d : disturbances) {
      if (d.start <= t && t < d.end) {
        frame_J.setZero();
        pin::computeJointJacobians(robot->model, data, CRef(q));
        pin::getFrameJacobian(robot->model, data, d.frame, LWA, frame_J);
        robot->S.project(frame_J.transpose() * d.wrench, rhs, true);
      }
    }
    crba(robot->model, data, q);
    robot->S.congruence(data.M, H);
    robot->S.project_subtract(nle(robot->model, data, q, vel), rhs);
    if (!cholesky.compute(H)) throw Failure("diverged", "Hbar is not positive definite (Cholesky)");
    cholesky.solve_in_place(rhs);
    out = rhs;
  }

  // ModelPlant.step with held torques: y = (chart displacement, nu), slopes k_s.
  void step(const Vector& q, const Vector& nu, const Vector& tau, double t, double dt,
            Vector& q_out, Vector& nu_out) {
    static const double fractions[3] = {0.5, 0.5, 1.0};
    static const double weights[4] = {1.0 / 6.0, 2.0 / 6.0, 2.0 / 6.0, 1.0 / 6.0};
    robot->S.velocity(nu, k_chart[0]);  // Jr(0) = I
    acceleration(q, tau, k_chart[0], t, k_nu[0]);
    for (int stage = 1; stage < 4; ++stage) {
      const double h = fractions[stage - 1] * dt;
      u = k_chart[stage - 1] * h;
      nu_stage = nu + k_nu[stage - 1] * h;
      integrate(robot->model, q, u, q_stage);
      Vector& slope = k_chart[stage];
      robot->S.velocity(nu_stage, v);
      slope = v;
      planar_dexp_inv(u[0], u[1], u[2], v[0], v[1], v[2], slope[0], slope[1]);
      acceleration(q_stage, tau, v, t + h, k_nu[stage]);
    }
    u = weights[0] * k_chart[0];
    nu_stage = weights[0] * k_nu[0];
    for (int stage = 1; stage < 4; ++stage) {
      u += weights[stage] * k_chart[stage];
      nu_stage += weights[stage] * k_nu[stage];
    }
    u *= dt;
    nu_out = nu + nu_stage * dt;
    integrate(robot->model, q, u, q_next);
    if (!std::isfinite(q_next.sum() + nu_out.sum()))
      throw Failure("diverged", "the state is no longer finite");
    difference(robot->model, q, q_next, tangent);
    const double lateral = std::abs(tangent[1]) / dt;
    if (lateral > max_lateral) max_lateral = lateral;
    q_out = q_next;
  }
};

// --------------------------------------------------------------------------- the engine
struct Engine::Impl {
  Robot controller, plant_robot;
  Stack stack, truth_stack;
  Law law;
  Kinematics kin, truth_kin;
  Dynamics dyn;
  Plant plant;
  Terms terms, truth_terms;

  Impl(const ModelSpec& c, const ModelSpec& p, std::vector<TaskSpec> tasks,
       TrajectorySpec trajectory, LawSpec law_spec)
      : controller(c), plant_robot(p), stack(tasks, trajectory, controller.nu),
        truth_stack(tasks, trajectory, plant_robot.nu),
        law(std::move(law_spec), controller, stack.dim), kin(controller),
        truth_kin(plant_robot), dyn(controller), plant(plant_robot) {
    if (plant_robot.model.nq != controller.model.nq || plant_robot.nu != controller.nu)
      throw std::invalid_argument("plant: its model does not have the controller's coordinates");
  }
};

Engine::Engine(const ModelSpec& controller, const ModelSpec& plant, std::vector<TaskSpec> tasks,
               TrajectorySpec trajectory, LawSpec law)
    : impl_(std::make_unique<Impl>(controller, plant, std::move(tasks), std::move(trajectory),
                                   std::move(law))) {}
Engine::~Engine() = default;

int Engine::nq() const { return impl_->controller.model.nq; }
int Engine::nv() const { return impl_->controller.model.nv; }
int Engine::nu() const { return impl_->controller.nu; }
int Engine::dim() const { return impl_->stack.dim; }
int Engine::reference_dim() const { return impl_->stack.ref_dim; }

void Engine::check_vector(const Vector& value, int size, const char* name) {
  if (value.size() != size)
    throw InvalidArgument(std::string(name) + ": expected shape (" + std::to_string(size) +
                          ",), got shape (" + std::to_string(value.size()) + ",)");
  if (!value.allFinite()) throw InvalidArgument(std::string(name) + ": expected finite values");
}

void Engine::check_state(const Vector& q, const Vector& nu) const {
  const auto& model = impl_->controller.model;
  check_vector(q, model.nq, "q");
  check_vector(nu, impl_->controller.nu, "nu");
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
RunOutput Engine::run(const RunSpec& spec, const std::function<bool(std::string&)>& interrupted) {
  auto& m = *impl_;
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
      const double rate = nu.cwiseAbs().maxCoeff();
      if (!(distance <= spec.max_distance && rate <= spec.max_rate))
        throw Failure("diverged",
                      "the state left its envelope at t = " + format6(t) + " s: |x_P|, |y_P| up to " +
                          format(distance) + " m (max_distance " + format(spec.max_distance) +
                          "), |nu| up to " + format(rate) + " (max_rate " + format(spec.max_rate) +
                          ")");
      out.t[k] = t;
      out.q.row(k) = q.transpose();
      out.nu.row(k) = nu.transpose();
      recorded = k + 1;
      // the sensor
      if (spec.exact_sensor) {
        q_m = q;
        nu_m = nu;
      } else {
        if (spec.noise_q.size()) {
          noise_v = spec.noise_q.row(k).transpose();
          integrate(m.plant_robot.model, q, noise_v, q_m);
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
      const Vector& tau_commanded = m.law.compute(t, q_m, nu_m, m.terms, m.dyn, v_m);
      const double peak = tau_commanded.cwiseAbs().maxCoeff();
      if (!(peak <= spec.max_torque)) {
        const std::string what = std::isfinite(peak)
            ? "a torque of " + format(peak) + " N m, over the ceiling max_torque = " +
                  format(spec.max_torque)
            : std::string("non-finite torques");
        throw Failure("diverged", "the controller returned " + what + " at t = " + format6(t) + " s");
      }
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
      m.plant.step(q, nu, applied, t, spec.dt, q_next, nu_next);
      q = q_next;
      nu = nu_next;
    }
  } catch (Failure& failure) {
    out.status = failure.status;
    out.message = failure.what();
    out.condition = failure.condition;
    out.limit = failure.limit;
    out.what = failure.what_matrix;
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

// --------------------------------------------------------------------------- timings
namespace {
template <class F>
Timing time_calls(int count, int rounds, F&& call) {
  Timing timing;
  timing.samples.reserve(static_cast<std::size_t>(count) * rounds);
  for (int i = 0; i < count; ++i) call(i);  // warm-up
  for (int r = 0; r < rounds; ++r) {
    for (int i = 0; i < count; ++i) {
      const auto start = std::chrono::steady_clock::now();
      call(i);
      const auto end = std::chrono::steady_clock::now();
      timing.samples.push_back(std::chrono::duration<double, std::nano>(end - start).count());
    }
  }
  std::vector<double> sorted = timing.samples;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  timing.median = sorted[sorted.size() / 2];
  return timing;
}
}  // namespace

namespace {
// The bare work of one reduced forward dynamics: crba, nonLinearEffects and a Cholesky
// solve (the plant's own) of a matrix of Hbar's size.
struct ForwardDynamicsFloor {
  const pin::Model& model;
  pin::Data& data;
  Eigen::Index n;
  Matrix H;
  Vector rhs;
  Cholesky cholesky;

  void operator()(const Vector& q, const Vector& v) {
    crba(model, data, q);
    nle(model, data, q, v);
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
    kinematics(model, data, q, v, zero_v);
    for (int f : frames) pin::getFrameClassicalAcceleration(model, data, f, LWA);
    for (int f : frames) pin::updateFramePlacement(model, data, f);
    pin::computeJointJacobians(model, data);
    for (int f : frames) {
      J.setZero();
      pin::getFrameJacobian(model, data, f, LWA, J);
    }
    crba(model, data, q);
    nle(model, data, q, v);
  }
};

// One RK4 step's floor: four forward dynamics, three stage integrations, the final one and
// the difference that measures the lateral slip.
struct RK4Floor {
  const pin::Model& model;
  ForwardDynamicsFloor dynamics;
  Vector step, q_out, tangent;

  RK4Floor(const pin::Model& model_, pin::Data& data, Eigen::Index nu)
      : model(model_), dynamics{model_, data, nu, {}, {}, {}}, q_out(model_.nq),
        tangent(model_.nv) {}

  void operator()(const Vector& q, const Vector& v) {
    step = v * 1e-3;
    for (int stage = 0; stage < 4; ++stage) {
      dynamics(q, v);
      integrate(model, q, step, q_out);
    }
    difference(model, q, q_out, tangent);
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

Timing Engine::time_step(const RowMatrix& Q, const RowMatrix& NU, int rounds) {
  auto& m = *impl_;
  Row s;
  volatile double sink = 0.0;  // keeps the torque observable
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.controller.S);
    m.kin.pass(s.q, s.v);
    m.stack.compute(m.kin, s.q, s.nu, 0.1 * i, m.terms);
    sink += m.law.compute(0.1 * i, s.q, s.nu, m.terms, m.dyn, s.v)[0];
  });
}

Timing Engine::time_step_floor(const RowMatrix& Q, const RowMatrix& NU, int rounds) {
  auto& m = *impl_;
  StepFloor floor(m.controller.model, m.kin.data, m.stack.tasks);
  Row s;
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.controller.S);
    floor(s.q, s.v);
  });
}

Timing Engine::time_forward_dynamics(const RowMatrix& Q, const RowMatrix& NU,
                                     const RowMatrix& TAU, int rounds) {
  auto& m = *impl_;
  m.plant.disturbances.clear();
  Row s;
  Vector tau, out(m.plant_robot.nu);
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.plant_robot.S);
    tau = TAU.row(i).transpose();
    m.plant.acceleration(s.q, tau, s.v, 0.0, out);
  });
}


Timing Engine::time_forward_dynamics_floor(const RowMatrix& Q, const RowMatrix& NU, int rounds) {
  auto& m = *impl_;
  ForwardDynamicsFloor floor{m.plant_robot.model, m.plant.data, m.plant_robot.nu, {}, {}, {}};
  Row s;
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.plant_robot.S);
    floor(s.q, s.v);
  });
}

Timing Engine::time_rk4(const RowMatrix& Q, const RowMatrix& NU, const RowMatrix& TAU,
                        int rounds) {
  auto& m = *impl_;
  m.plant.disturbances.clear();
  Vector q, nu, tau, q_next(m.plant_robot.model.nq), nu_next(m.plant_robot.nu);
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    q = Q.row(i).transpose();
    nu = NU.row(i).transpose();
    tau = TAU.row(i).transpose();
    m.plant.step(q, nu, tau, 0.0, 1e-3, q_next, nu_next);
  });
}

Timing Engine::time_rk4_floor(const RowMatrix& Q, const RowMatrix& NU, int rounds) {
  auto& m = *impl_;
  const auto& model = m.plant_robot.model;
  RK4Floor floor(model, m.plant.data, m.plant_robot.nu);
  Row s;
  return time_calls(static_cast<int>(Q.rows()), rounds, [&](int i) {
    s.load(Q, NU, i, m.plant_robot.S);
    floor(s.q, s.v);
  });
}

double Engine::time_run_floor(const RowMatrix& Q, const RowMatrix& NU) {
  // The floor of a whole run along its recorded states: every period, the control step's
  // Pinocchio calls and the RK4 step's floor.
  auto& m = *impl_;
  const auto& model = m.plant_robot.model;
  StepFloor step(m.controller.model, m.kin.data, m.stack.tasks);
  RK4Floor rk4(model, m.plant.data, m.plant_robot.nu);
  Row s;
  const auto start = std::chrono::steady_clock::now();
  for (Eigen::Index k = 0; k < Q.rows(); ++k) {
    s.load(Q, NU, k, m.controller.S);
    step(s.q, s.v);
    if (k + 1 < Q.rows()) rk4(s.q, s.v);
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace wmm_native
