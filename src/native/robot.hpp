// The robot (wmm.robot): its Pinocchio model and the null space S of its rolling
// constraints; one state's kinematics and per-frame quantities (wmm.state.State); the
// reduced dynamics Hbar, Cbar nu + Gbar, Cbar, Gbar (wmm.terms).
#pragma once

#include "pin_calls.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace wmm_native {

// The null space S (nv x nu) of the rolling constraints by its nonzero entries: a
// differential drive's has two per platform row and one per joint, so its products cost a
// few entries instead of dense nv x nu products.
struct NullSpace {
  struct Entry {
    Eigen::Index row, col;
    double value;
  };
  // One product of H(i, j) = sum S(a, i) M(a, b) S(b, j): M's upper-triangle entry (row <= col)
  // and the two weights, in the order the sum takes them.
  struct Product {
    Eigen::Index row, col;
    double left, right;
  };
  Matrix dense;
  std::vector<Entry> entries;                  // column by column
  std::vector<std::size_t> column_start;       // entries of column j: [start[j], start[j + 1])
  std::vector<Product> products;               // H's upper triangle row by row, then each sum
  std::vector<std::size_t> product_start;      // H(i, j)'s: [start[p], start[p + 1])

  explicit NullSpace(const Matrix& S) : dense(S) {
    for (Eigen::Index j = 0; j < S.cols(); ++j) {
      column_start.push_back(entries.size());
      for (Eigen::Index i = 0; i < S.rows(); ++i)
        if (S(i, j) != 0.0) entries.push_back({i, j, S(i, j)});
    }
    column_start.push_back(entries.size());
    for (Eigen::Index i = 0; i < S.cols(); ++i) {
      for (Eigen::Index j = i; j < S.cols(); ++j) {
        product_start.push_back(products.size());
        for (auto a = column_start[i]; a < column_start[i + 1]; ++a) {
          for (auto b = column_start[j]; b < column_start[j + 1]; ++b) {
            const Entry &ea = entries[a], &eb = entries[b];
            products.push_back({std::min(ea.row, eb.row), std::max(ea.row, eb.row), ea.value,
                                eb.value});
          }
        }
      }
    }
    product_start.push_back(products.size());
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
  // H = S^T M S from the upper triangle of M (crba's), entry by entry: each sum over the
  // nonzero entries of columns i and j of S, in the order of the table built above.
  void congruence(const Matrix& M, Matrix& H) const {
    const Eigen::Index n = cols();
    H.resize(n, n);
    const double* m = M.data();
    const Eigen::Index stride = M.outerStride();
    const Product* p = products.data();
    std::size_t k = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = i; j < n; ++j, ++k) {
        double sum = 0.0;
        for (const Product* q = p + product_start[k]; q != p + product_start[k + 1]; ++q)
          sum += q->left * m[q->col * stride + q->row] * q->right;
        H(i, j) = H(j, i) = sum;
      }
    }
  }
};

// Throws InvalidArgument unless `value` has `size` finite entries (wmm._validation).
void check_vector(const Vector& value, int size, const char* name);

// wmm.robot.MobileManipulator: the model (rebuilt joint by joint and frame by frame, the
// frame ids those of Python), S, and the coordinates of the arm's and every joint.
struct Robot {
  pin::Model model;
  NullSpace S;
  std::vector<int> arm_idx_q, arm_nq, joint_idx_q, joint_nq;
  int nu;

  explicit Robot(const ModelSpec& spec);

  double joint_position(const Vector& q, int idx_q, int nq) const {
    return nq == 1 ? q[idx_q] : std::atan2(q[idx_q + 1], q[idx_q]);
  }

  // wmm.robot.MobileManipulator.check_state: the sizes, finite entries and unit cos/sin
  // pairs; throws InvalidArgument.
  void check_state(const Vector& q, const Vector& nu) const;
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

  explicit Kinematics(const Robot& robot_);

  void pass(const Vector& q, const Vector& v);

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

// wmm.terms on the dynamics data: Hbar, Cbar nu + Gbar, Cbar, Gbar. Each of Hbar and
// Cbar nu + Gbar keeps the state it was computed at (and the full C(q, v) v + G(q) of the
// latter), so that a plant of the same model at that very state takes them as they are.
struct Dynamics {
  const Robot* robot;
  pin::Data data;
  Matrix H, C;
  Vector h, g;
  Vector mass_q, bias_q, bias_v, nle;  // H's q; h's q and v, and C v + G before S^T

  explicit Dynamics(const Robot& robot_) : robot(&robot_), data(robot_.model) {}

  void mass(const Vector& q) {
    calls::crba(robot->model, data, q);
    robot->S.congruence(data.M, H);
    mass_q = q;
  }
  void bias(const Vector& q, const Vector& v) {
    nle = calls::nle(robot->model, data, q, v);
    robot->S.project(nle, h);
    bias_q = q;
    bias_v = v;
  }
  // Whether H and h hold the terms at (q, v) (bit for bit the same inputs).
  bool holds(const Vector& q, const Vector& v) const {
    const auto same = [](const Vector& a, const Vector& b) {
      return a.size() == b.size() && (a.array() == b.array()).all();
    };
    return same(mass_q, q) && same(bias_q, q) && same(bias_v, v);
  }
  void gravity(const Vector& q) {
    robot->S.project(calls::gravity(robot->model, data, q), g);
  }
  void coriolis_gravity(const Vector& q, const Vector& v) {
    C.noalias() = robot->S.dense.transpose() *
                  (calls::coriolis(robot->model, data, q, v) * robot->S.dense);
    robot->S.project(calls::gravity(robot->model, data, q), g);
  }
};

}  // namespace wmm_native
