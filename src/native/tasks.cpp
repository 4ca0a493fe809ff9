// See tasks.hpp. Each function names the Python function it mirrors.
#include "tasks.hpp"

#include "linalg.hpp"

#include <string>

namespace wmm_native {

namespace {

void refuse_task(std::size_t task, const std::string& what) {
  throw InvalidArgument("tasks[" + std::to_string(task) + "]: " + what);
}

// `p`, once the tasks are known to fit `robot` and `p` to give the stack's reference rows
// (before they index anything).
TrajectorySpec checked_stack(const std::vector<TaskSpec>& tasks, TrajectorySpec p,
                             const Robot& robot) {
  const int frames = robot.model.nframes, nq = robot.model.nq;
  int ref_dim = 0;
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    const TaskSpec& s = tasks[i];
    if (s.kind != TaskKind::posture && !(0 <= s.frame && s.frame < frames))
      refuse_task(i, "expected a frame index in [0, " + std::to_string(frames) + "), got " +
                    std::to_string(s.frame));
    if (s.kind == TaskKind::position || s.kind == TaskKind::orientation) {
      if (s.kind == TaskKind::position) ref_dim += static_cast<int>(s.rows.size());
      for (int axis : s.rows)
        if (!(0 <= axis && axis < 3))
          refuse_task(i, "expected axes 0, 1 or 2, got " + std::to_string(axis));
    } else if (s.kind == TaskKind::posture) {
      const std::size_t n = s.columns.size();
      if (s.idx_q.size() != n || s.nq.size() != n || s.wrap.size() != n ||
          static_cast<std::size_t>(s.posture.size()) != n)
        refuse_task(i, "expected as many idx_q, nq, wrap and posture entries as columns (" +
                      std::to_string(n) + ")");
      for (std::size_t j = 0; j < n; ++j) {
        if (!(0 <= s.columns[j] && s.columns[j] < robot.nu))
          refuse_task(i, "expected columns in [0, " + std::to_string(robot.nu) + "), got " +
                        std::to_string(s.columns[j]));
        if (!((s.nq[j] == 1 || s.nq[j] == 2) && 0 <= s.idx_q[j] && s.idx_q[j] + s.nq[j] <= nq))
          refuse_task(i, "expected joint coordinates within the " + std::to_string(nq) +
                        " of q, got idx_q " + std::to_string(s.idx_q[j]) + ", nq " +
                        std::to_string(s.nq[j]));
      }
    }
  }
  if (ref_dim == 0) return p;
  const Eigen::Index n = p.a.size();
  bool fits = p.kind != TrajectoryKind::none && n == ref_dim;
  if (p.kind == TrajectoryKind::line) fits = fits && p.b.size() == n;
  if (p.kind == TrajectoryKind::circle)
    fits = fits && n == 5 && p.b.size() == n && p.c.size() == n && p.d.size() == n;
  if (p.kind == TrajectoryKind::figure_eight) fits = fits && p.b.size() == n && p.c.size() == n;
  if (p.kind == TrajectoryKind::spline) {
    const Eigen::Index pieces = p.breaks.size() - 1;
    fits = fits && pieces >= 1 && p.b.size() == n && p.c.size() == n && p.d.size() == n &&
           p.coefficients.rows() == 4 * pieces && p.coefficients.cols() == n;
    for (Eigen::Index i = 0; fits && i < pieces; ++i) fits = p.breaks[i] < p.breaks[i + 1];
  }
  if (!fits)
    throw InvalidArgument("trajectory: the stack takes " + std::to_string(ref_dim) +
                          " rows from a trajectory, and its description gives " +
                          (p.kind == TrajectoryKind::none ? std::string("none")
                                                          : std::to_string(n) + " or misshapen"));
  return p;
}

}  // namespace

Stack::Stack(std::vector<TaskSpec> specs, TrajectorySpec trajectory_spec, const Robot& robot)
    : trajectory(checked_stack(specs, std::move(trajectory_spec), robot)) {
  const int nu = robot.nu;
  for (auto& spec : specs) {
    Task task;
    task.spec = std::move(spec);
    if (task.spec.kind == TaskKind::position) {
      task.dim = task.ref_dim = static_cast<int>(task.spec.rows.size());
    } else if (task.spec.kind == TaskKind::orientation) {
      if (task.spec.rows.empty()) task.spec.rows = {0, 1, 2};  // every axis
      task.dim = static_cast<int>(task.spec.rows.size());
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

void Stack::reset() {
  for (auto& task : tasks) task.have_held = false;
}

void Stack::compute(Kinematics& kin, const Vector& q, const Vector& nu, double t, Terms& out) {
  const int nu_size = kin.robot->nu;
  out.value.resize(dim);
  out.target.resize(dim);
  out.error.resize(dim);
  out.error_rate.resize(dim);
  out.drift.resize(dim);
  out.J.resize(dim, nu_size);
  const Reference* ref = trajectory.spec.kind != TrajectoryKind::none ? &trajectory(t) : nullptr;
  int row = 0;
  for (auto& task : tasks) {
    const auto& s = task.spec;
    if (s.kind == TaskKind::position) {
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
    } else if (s.kind == TaskKind::orientation) {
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
      if (task.dim == 3 && s.rows[0] == 0 && s.rows[1] == 1 && s.rows[2] == 2) {
        out.value.segment<3>(row) = pin::log3(R);
        out.target.segment<3>(row) = pin::log3(Rd);
        out.error.segment<3>(row) = e;
        out.error_rate.segment<3>(row) = e_dot;
        out.J.middleRows<3>(row).noalias() = A * R.transpose() * J_ang;
        out.drift.segment<3>(row) = A_dot_w + A * rest;
      } else {  // some of the rows (FrameOrientation(axes=...)), in the order given
        const Vector3 value = pin::log3(R), target = pin::log3(Rd);
        const Vector3 drift = A_dot_w + A * rest;
        const Matrix J_e = A * R.transpose() * J_ang;
        for (int i = 0; i < task.dim; ++i) {
          const int axis = s.rows[i], r = row + i;
          out.value[r] = value[axis];
          out.target[r] = target[axis];
          out.error[r] = e[axis];
          out.error_rate[r] = e_dot[axis];
          out.J.row(r) = J_e.row(axis);
          out.drift[r] = drift[axis];
        }
      }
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

}  // namespace wmm_native
