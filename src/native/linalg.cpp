// See linalg.hpp. Each function names the Python function it mirrors.
#include "linalg.hpp"

#include <algorithm>
#include <cstdio>
#include <limits>

namespace wmm_native {

std::string format(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.3g", value);
  std::string text(buffer);
  return text;
}

std::string format6(double value) {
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

// The matrices are small (the task's dimension), where Eigen's blocked LU costs more than
// the arithmetic: Gaussian elimination with partial pivoting (LAPACK's getrf, unblocked)
// applied to [M | I] row by row, then the back substitution; `work` holds both halves,
// row-major.
double inverse_condition(const Matrix& M, std::vector<double>& work, Matrix& inverse) {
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
    if (lu[pivot * n + k] == 0.0) return std::numeric_limits<double>::infinity();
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
  return norm * inverse_norm;
}

void checked_inverse(const Matrix& M, double max_condition, const char* what,
                     std::vector<double>& work, Matrix& inverse) {
  const double condition = inverse_condition(M, work, inverse);
  if (!(condition <= max_condition)) throw singular(condition, max_condition, what);
}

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

}  // namespace wmm_native
