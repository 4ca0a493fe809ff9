// Small dense linear algebra and the closed forms the other parts share: the checked
// inverse of wmm.terms, a Cholesky factor, wmm.tasks._beta_gamma,
// wmm.coordinates.planar_dexp_inv, and the failures of the law and the plant with Python's
// number formats.
#pragma once

#include "specs.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace wmm_native {

// A failure of the law or the plant, with the status the loop reports (wmm/loop.py).
struct Failure : std::runtime_error {
  std::string status;
  double condition = 0.0, limit = 0.0;
  std::string what_matrix;
  Failure(std::string status_, const std::string& message)
      : std::runtime_error(message), status(std::move(status_)) {}
};

std::string format(double value);   // Python's format(value, ".3g")
std::string format6(double value);  // Python's format(value, ".6g")

// The failure "<what> is singular: condition number ... exceeds the limit ...".
Failure singular(double condition, double limit, const std::string& what);

// The inverse of a square matrix and its exact 1-norm condition number |M|_1 |M^-1|_1
// (+inf, the inverse left unset, when a pivot is exactly zero); `work` is scratch space.
double inverse_condition(const Matrix& M, std::vector<double>& work, Matrix& inverse);

// wmm.terms.factor_task_jacobian: the inverse of a square matrix, refusing an
// ill-conditioned one (the exact 1-norm condition number); `work` is scratch space.
void checked_inverse(const Matrix& M, double max_condition, const char* what,
                     std::vector<double>& work, Matrix& inverse);

// wmm.tasks._beta_gamma
void beta_gamma(double theta, double& beta, double& gamma);

// wmm.coordinates.planar_dexp_inv
void planar_dexp_inv(double r1, double r2, double th, double w1, double w2, double w3,
                     double& out1, double& out2);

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

}  // namespace wmm_native
