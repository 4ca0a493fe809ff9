// See qp.hpp. Each function names the Python function it mirrors.
#include "qp.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>

#ifdef WMM_PROXQP
#include <proxsuite/proxqp/dense/dense.hpp>
#endif

namespace wmm_native::qp {

namespace {

constexpr double INF = std::numeric_limits<double>::infinity();
// qp_cascade's constants
constexpr double RANK_TOLERANCE = 1e-10;
constexpr double REGULARIZATION = 1e-6;
constexpr int MAX_PROXIMAL_STEPS = 20;
constexpr double VIOLATION = 1e-9;
constexpr double ACTIVE = 1e-9;
// qp_solver's
constexpr double MULTIPLIER_SUPPORT = 1e-8;
constexpr double PROXQP_EPS_WARM = 1e-9, PROXQP_EPS_COLD = 1e-10;
constexpr int PROXQP_MAX_ITER = 500;
constexpr double LOOSE_TOLERANCE = 1e-7;

double abs_max(const Vector& v) { return v.size() ? v.cwiseAbs().maxCoeff() : 0.0; }

// At least n entries (a workspace vector whose first n are used: it reallocates only to grow).
void reserve(Vector& v, Eigen::Index n) {
  if (v.size() < n) v.resize(n);
}

// A copy of a matrix in storage that only grows, to compare with (bit for bit) and copy to
// without allocating once the sizes have been seen.
struct Copy {
  Eigen::Index rows = -1, cols = -1;  // none yet
  std::vector<double> data;
  bool equals(const Matrix& m) const {
    return rows == m.rows() && cols == m.cols() &&
           (m.size() == 0 || std::memcmp(data.data(), m.data(),
                                         sizeof(double) * static_cast<std::size_t>(m.size())) == 0);
  }
  void assign(const Matrix& m) {
    rows = m.rows(), cols = m.cols();
    if (data.size() < static_cast<std::size_t>(m.size()))
      data.resize(static_cast<std::size_t>(m.size()));
    if (m.size())
      std::memcpy(data.data(), m.data(), sizeof(double) * static_cast<std::size_t>(m.size()));
  }
};

// A function's workspace, one per thread, reused from call to call. Looked up once per call
// (not inlined): inlined, the compiler recomputes a thread_local's address (a call to
// __tls_get_addr in a shared library) at every use rather than keep it in a register.
template <class T>
[[gnu::noinline]] T& local() {
  thread_local T t;
  return t;
}

// qp_bounds._larger_root
double larger_root(double alpha, double beta, double gamma, double delta) {
  const double root = std::sqrt(delta);
  if (beta <= 0.0) return (-beta + root) / (2.0 * alpha);
  return 2.0 * gamma / (-beta - root);
}

}  // namespace

// --------------------------------------------------------------------------- bounds
void joint_bounds(double q, double dq, double q_min, double q_max, double dq_max, double M,
                  double T, double& lower, double& upper) {
  // position_bounds
  const double stop = -dq / T;
  double p_lo = -INF, p_hi = INF;
  if (q_min > -INF) {
    p_lo = 2.0 / (T * T) * (q_min - q - T * dq);
    if (dq <= 0.0 && p_lo >= stop)
      p_lo = q != q_min ? std::max(dq * dq / (2.0 * (q - q_min)), stop) : 0.0;
  }
  if (q_max < INF) {
    p_hi = 2.0 / (T * T) * (q_max - q - T * dq);
    if (dq > 0.0 && p_hi <= stop)
      p_hi = q != q_max ? std::min(-dq * dq / (2.0 * (q_max - q)), stop) : 0.0;
  }
  // viability_bounds
  double v_lo = -INF, v_hi = INF;
  if (M != INF) {
    const double alpha = T * T;
    if (q_max < INF) {
      const double beta = 2.0 * T * dq + M * alpha;
      const double gamma = dq * dq - 2.0 * M * (q_max - q - T * dq);
      const double delta = beta * beta - 4.0 * alpha * gamma;
      v_hi = delta >= 0.0 ? std::max(larger_root(alpha, beta, gamma, delta), stop) : stop;
    }
    if (q_min > -INF) {
      const double beta = 2.0 * T * dq - M * alpha;
      const double gamma = dq * dq - 2.0 * M * (q + T * dq - q_min);
      const double delta = beta * beta - 4.0 * alpha * gamma;
      v_lo = delta >= 0.0 ? std::min(-larger_root(alpha, -beta, gamma, delta), stop) : stop;
    }
  }
  // velocity_bounds
  double w_lo = -INF, w_hi = INF;
  if (dq_max != INF) {
    w_lo = (-dq_max - dq) / T;
    w_hi = (dq_max - dq) / T;
  }
  lower = std::max({p_lo, v_lo, w_lo});
  upper = std::min({p_hi, v_hi, w_hi});
  if (upper < lower) {
    if (upper == p_hi) lower = upper;
    else upper = lower;
  }
}

// --------------------------------------------------------------------------- rows
void Rows::make(const Matrix& C, const Vector& l, const Vector& u, const Vector& lbox,
                const Vector& ubox) {
  const Eigen::Index m = C.rows(), n = C.cols(), size = m + n;
  G.setZero(size, n);
  G.topRows(m) = C;
  for (Eigen::Index i = 0; i < n; ++i) G(m + i, i) = 1.0;
  lo.resize(size);
  hi.resize(size);
  lo << l, lbox;
  hi << u, ubox;
  lo0.resize(size), hi0.resize(size), lo_scale.resize(size), hi_scale.resize(size);
  has_lo.assign(size, 0), has_hi.assign(size, 0), pinned.assign(size, 0);
  for (Eigen::Index i = 0; i < size; ++i) {
    has_lo[i] = std::isfinite(lo[i]);
    has_hi[i] = std::isfinite(hi[i]);
    lo0[i] = has_lo[i] ? lo[i] : 0.0;
    hi0[i] = has_hi[i] ? hi[i] : 0.0;
    pinned[i] = has_lo[i] && has_hi[i] && lo[i] == hi[i];
    lo_scale[i] = 1.0 / (1.0 + std::abs(lo0[i]));
    hi_scale[i] = 1.0 / (1.0 + std::abs(hi0[i]));
  }
}

// --------------------------------------------------------------------------- the check
// The products of the check and the corrections on plain loops (Eigen's products cost more
// than their flops at these sizes).

// out = M x (M column-major, rows x cols): by columns, each entry's products in the columns'
// order.
void times(const Matrix& M, const double* __restrict x, double* __restrict out) {
  const Eigen::Index rows = M.rows(), cols = M.cols();
  const double* a = M.data();
  for (Eigen::Index i = 0; i < rows; ++i) out[i] = 0.0;
  for (Eigen::Index j = 0; j < cols; ++j) {
    const double xj = x[j];
    const double* __restrict column = a + j * rows;
    for (Eigen::Index i = 0; i < rows; ++i) out[i] += column[i] * xj;
  }
}

// G x for the rows [C; I] (Rows::make puts the identity under C): C x, then x itself.
void rows_times(const Rows& r, const Vector& x, Vector& out) {
  const Eigen::Index n = r.G.cols(), stride = r.size(), m = stride - n;
  out.resize(stride);
  double* __restrict o = out.data();
  const double* G = r.G.data();
  for (Eigen::Index i = 0; i < m; ++i) o[i] = 0.0;
  for (Eigen::Index j = 0; j < n; ++j) {
    const double xj = x[j];
    const double* __restrict column = G + j * stride;
    for (Eigen::Index i = 0; i < m; ++i) o[i] += column[i] * xj;
  }
  for (Eigen::Index j = 0; j < n; ++j) o[m + j] = x[j];
}

// G^T z: C^T z's entries summed over the rows in their order, the rows whose multiplier is
// zero left out (their terms are zeros), then z's last n entries added.
void rows_transpose_times(const Rows& r, const Vector& z, Vector& out) {
  const Eigen::Index n = r.G.cols(), stride = r.size(), m = stride - n;
  out.resize(n);
  double* __restrict o = out.data();
  const double* G = r.G.data();
  for (Eigen::Index j = 0; j < n; ++j) o[j] = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) {
    const double zi = z[i];
    if (zi == 0.0) continue;
    for (Eigen::Index j = 0; j < n; ++j) o[j] += G[i + j * stride] * zi;
  }
  for (Eigen::Index j = 0; j < n; ++j) o[j] += z[m + j];
}

// qp_solver.kkt_residuals' worst (INF for NaN). `Gx`, when given, is G x already computed
// (bit for bit rows_times(r, x)).
double kkt_worst(const Problem& p, const Rows& r, const Vector& x, const Vector& y,
                 const Vector& z, const Vector* known_Gx = nullptr) {
  if (!x.allFinite() || !y.allFinite() || !z.allFinite()) return INF;
  // the workspaces are reused from call to call (no allocation once the sizes have been seen)
  struct Workspace {
    Vector Hx, Gx, Gz, gradient, Ay;
  };
  Workspace& w = local<Workspace>();
  const Eigen::Index n = x.size(), np = p.b.size();
  Vector& Hx = w.Hx;
  Vector& Gz = w.Gz;
  Vector& gradient = w.gradient;
  Hx.resize(n);
  gradient.resize(n);
  times(p.H, x.data(), Hx.data());
  if (known_Gx == nullptr) rows_times(r, x, w.Gx);
  const Vector& Gx = known_Gx != nullptr ? *known_Gx : w.Gx;
  rows_transpose_times(r, z, Gz);
  double scale_terms = 0.0;  // max(|g|, |H x|, |G^T z|)
  for (Eigen::Index j = 0; j < n; ++j) {
    gradient[j] = Hx[j] + p.g[j] + Gz[j];
    scale_terms = std::max({scale_terms, std::abs(p.g[j]), std::abs(Hx[j]), std::abs(Gz[j])});
  }
  double scale = 1.0 + scale_terms;
  double worst = 0.0;
  if (np) {
    Vector& Ay = w.Ay;  // A^T y: A's columns' dot products with y
    Ay.resize(n);
    const double* A = p.A.data();
    double largest = 0.0;
    for (Eigen::Index j = 0; j < n; ++j) {
      double t = 0.0;
      for (Eigen::Index k = 0; k < np; ++k) t += A[k + j * np] * y[k];
      Ay[j] = t;
      gradient[j] += t;
      largest = std::max(largest, std::abs(t));
    }
    scale = std::max(scale, 1.0 + largest);
    double equality = 0.0, b_max = 0.0;  // max |A x - b|, max |b|
    for (Eigen::Index k = 0; k < np; ++k) {
      double t = 0.0;
      for (Eigen::Index j = 0; j < n; ++j) t += A[k + j * np] * x[j];
      equality = std::max(equality, std::abs(t - p.b[k]));
      b_max = std::max(b_max, std::abs(p.b[k]));
    }
    worst = equality / (1.0 + b_max);
  }
  double gradient_max = 0.0;
  for (Eigen::Index j = 0; j < n; ++j) {
    if (std::isnan(gradient[j])) return INF;
    gradient_max = std::max(gradient_max, std::abs(gradient[j]));
  }
  worst = std::max(worst, gradient_max / scale);
  const double z_max = 1.0 + abs_max(z);
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    const double over = r.has_hi[i] ? Gx[i] - r.hi0[i] : 0.0;
    const double under = r.has_lo[i] ? r.lo0[i] - Gx[i] : 0.0;
    double row = std::max(over * r.hi_scale[i], under * r.lo_scale[i]);
    if (z[i] != 0.0 || !std::isfinite(row)) {  // with z_i = 0 the sign and gap terms are 0
      const double up = std::max(z[i], 0.0), down = up - z[i];
      row = std::max({row, std::max(r.has_hi[i] ? 0.0 : up, r.has_lo[i] ? 0.0 : down) / z_max,
                      std::max(up * std::abs(over) * r.hi_scale[i],
                               down * std::abs(under) * r.lo_scale[i]) /
                          (1.0 + std::abs(z[i]))});
    }
    if (std::isnan(row)) return INF;
    worst = std::max(worst, row);
  }
  return std::isnan(worst) ? INF : worst;
}

bool kkt_satisfied(const Problem& p, const Rows& r, const Vector& x, const Vector& y,
                   const Vector& z, double tolerance) {
  return kkt_worst(p, r, x, y, z) <= tolerance;
}

namespace {

// --------------------------------------------------------------------------- active sets
bool held(signed char s) { return s != 0; }

// LU factorization with partial pivoting in place (LAPACK's dgetf2 order, the KKT systems
// being small: Eigen's blocked LU costs more than the flops at these sizes); false when a
// pivot is exactly zero (dgesv's info != 0).
bool lu_factor(Eigen::Ref<Matrix> A, std::vector<Eigen::Index>& perm) {
  const Eigen::Index N = A.rows();
  double* a = A.data();
  perm.resize(static_cast<std::size_t>(N));
  bool regular = true;
  for (Eigen::Index k = 0; k < N; ++k) {
    double* column = a + k * N;
    Eigen::Index pivot = k;
    double best = std::abs(column[k]);
    for (Eigen::Index i = k + 1; i < N; ++i) {
      const double v = std::abs(column[i]);
      if (v > best) best = v, pivot = i;
    }
    perm[static_cast<std::size_t>(k)] = pivot;
    if (best == 0.0) {
      regular = false;
      continue;
    }
    if (pivot != k)
      for (Eigen::Index j = 0; j < N; ++j) std::swap(a[k + j * N], a[pivot + j * N]);
    const double inverse = 1.0 / column[k];
    for (Eigen::Index i = k + 1; i < N; ++i) column[i] *= inverse;
    for (Eigen::Index j = k + 1; j < N; ++j) {
      double* target = a + j * N;
      const double factor = target[k];
      if (factor == 0.0) continue;
      for (Eigen::Index i = k + 1; i < N; ++i) target[i] -= column[i] * factor;
    }
  }
  return regular;
}

// Solves LU x = P b in place from lu_factor's factors.
void lu_solve(const Eigen::Ref<const Matrix>& LU, const std::vector<Eigen::Index>& perm,
              Vector& b) {
  const Eigen::Index N = LU.rows();
  const double* a = LU.data();
  for (Eigen::Index k = 0; k < N; ++k) std::swap(b[k], b[perm[static_cast<std::size_t>(k)]]);
  for (Eigen::Index k = 0; k < N; ++k) {
    const double bk = b[k];
    if (bk == 0.0) continue;
    const double* column = a + k * N;
    for (Eigen::Index i = k + 1; i < N; ++i) b[i] -= column[i] * bk;
  }
  for (Eigen::Index k = N - 1; k >= 0; --k) {
    const double* column = a + k * N;
    b[k] /= column[k];
    const double bk = b[k];
    if (bk == 0.0) continue;
    for (Eigen::Index i = 0; i < k; ++i) b[i] -= column[i] * bk;
  }
}

// Bit for bit the same matrix (NaN included; two empty ones of one shape are the same).
template <class A, class B>
bool same(const A& a, const B& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.size() == 0 ||
          std::memcmp(a.data(), b.data(),
                      sizeof(double) * static_cast<std::size_t>(a.size())) == 0);
}

// A KKT matrix K that is the factored matrix F (LU factors lu, perm) with one unknown more
// or less: a general held row added or released (the rows' lists differ by one entry), or a
// box row (a coordinate fixed at its value or freed; the same general rows), the same
// equalities, every other entry of K equal to F's. Its systems are solved on F's factors:
// an unknown added is F's border, one removed is held at its value (0 for a multiplier) by
// a border that frees its equation. What a solve needs beyond the right-hand side depends
// on K and F alone (kept while both are: a level's proximal steps on a corrected active set
// repeat it).
struct Border {
  bool valid = false;
  bool added = false;        // K has one unknown more than F
  Eigen::Index q = -1;       // the unknown added (K's) or removed (F's)
  Eigen::Index changed = -1;  // the coordinate fixed (a box row added), else -1
  Vector u, c;               // added: K's column q without q, F^-1 u; removed: F^-1 e_q
  double pivot = 0.0;        // added: K(q, q) - u^T F^-1 u; removed: (F^-1)_qq
  std::vector<Eigen::Index> rows;  // K's held general rows and fixed coordinates
  std::vector<char> fixed;
};

// The border of K on F (see Border); false when it does not apply or its pivot is zero.
using MatrixRef = Eigen::Ref<const Matrix>;
bool prepare_border(const MatrixRef& K, const MatrixRef& F, const MatrixRef& lu,
                    const std::vector<Eigen::Index>& perm, const std::vector<Eigen::Index>& rows,
                    const std::vector<char>& fixed, Eigen::Index np, Eigen::Index nu,
                    const std::vector<Eigen::Index>& base_rows,
                    const std::vector<char>& base_fixed, Eigen::Index base_np, Border& border) {
  border.valid = false;
  const Eigen::Index N = K.rows(), M = F.rows();
  if (!F.size()) return false;
  if (np != base_np || std::abs(N - M) != 1) return false;
  const bool added = N == M + 1;
  Eigen::Index q = -1, changed = -1;
  if (fixed == base_fixed) {
    const std::vector<Eigen::Index>& longer = added ? rows : base_rows;
    const std::vector<Eigen::Index>& shorter = added ? base_rows : rows;
    if (longer.size() != shorter.size() + 1) return false;
    std::size_t at = 0;  // the entry of `longer` that `shorter` lacks
    while (at < shorter.size() && longer[at] == shorter[at]) ++at;
    for (std::size_t j = at; j < shorter.size(); ++j)
      if (longer[j + 1] != shorter[j]) return false;
    q = nu + np + static_cast<Eigen::Index>(at);
  } else {
    if (rows != base_rows || fixed.size() != base_fixed.size()) return false;
    Eigen::Index before = 0;  // the free coordinates ahead of the changed one
    for (std::size_t c = 0; c < fixed.size(); ++c) {
      if (fixed[c] != base_fixed[c]) {
        if (changed >= 0) return false;
        changed = static_cast<Eigen::Index>(c);
        q = before;
      } else if (!fixed[c]) {
        ++before;
      }
    }
    // freed: an unknown added (K has one more); fixed: one removed, held at its value
    if (changed < 0 || added != !fixed[static_cast<std::size_t>(changed)]) return false;
    if (added) changed = -1;
  }
  // the larger matrix without row and column q is the smaller one
  const MatrixRef& big = added ? K : F;
  const MatrixRef& small = added ? F : K;
  const Eigen::Index S = small.rows();
  for (Eigen::Index b = 0; b < S; ++b) {
    const double* s = small.data() + b * S;
    const double* l = big.data() + (b < q ? b : b + 1) * (S + 1);
    if (std::memcmp(s, l, sizeof(double) * static_cast<std::size_t>(q)) != 0 ||
        std::memcmp(s + q, l + q + 1, sizeof(double) * static_cast<std::size_t>(S - q)) != 0)
      return false;
  }
  Vector& c = border.c;
  Vector& u = border.u;
  reserve(c, M);
  if (added) {  // F w + u mu = r, u^T w + d mu = beta
    for (Eigen::Index i = 0; i < M; ++i) c[i] = K(i < q ? i : i + 1, q);
    u = c;
    lu_solve(lu, perm, c);
    border.pivot = K(q, q) - u.head(M).dot(c.head(M));
  } else {  // F w + e_q mu = r, w_q = its value
    c.head(M).setZero();
    c[q] = 1.0;
    lu_solve(lu, perm, c);
    border.pivot = c[q];
  }
  if (!(border.pivot != 0.0) || !std::isfinite(border.pivot)) return false;
  border.added = added;
  border.q = q;
  border.changed = changed;
  border.rows = rows;
  border.fixed = fixed;
  border.valid = true;
  return true;
}

// The solution (N entries) of K w = rhs on a prepared border (value: the fixed coordinates'
// values; a removed unknown's rhs column put back at it).
void solve_border(const Border& border, const Vector& rhs, const MatrixRef& F,
                  const MatrixRef& lu, const std::vector<Eigen::Index>& perm,
                  const Vector& value, Vector& a, Vector& solution) {
  const Eigen::Index M = F.rows(), q = border.q;
  const Vector& c = border.c;
  reserve(a, M);
  if (border.added) {
    for (Eigen::Index i = 0; i < M; ++i) a[i] = rhs[i < q ? i : i + 1];
    lu_solve(lu, perm, a);
    const double mu = (rhs[q] - border.u.head(M).dot(a.head(M))) / border.pivot;
    reserve(solution, M + 1);
    for (Eigen::Index i = 0; i < M; ++i) solution[i < q ? i : i + 1] = a[i] - mu * c[i];
    solution[q] = mu;
  } else {
    const double held_at = border.changed >= 0 ? value[border.changed] : 0.0;
    for (Eigen::Index i = 0; i < M; ++i)
      a[i] = i == q ? 0.0 : rhs[i < q ? i : i - 1] + F(i, q) * held_at;
    lu_solve(lu, perm, a);
    const double mu = (a[q] - held_at) / border.pivot;
    reserve(solution, M - 1);
    for (Eigen::Index i = 0; i < M; ++i)
      if (i != q) solution[i < q ? i : i - 1] = a[i] - mu * c[i];
  }
}

// An N x N matrix in storage that only grows (a KKT matrix changes size with its active set:
// as an Eigen matrix, each change of size would allocate).
struct Square {
  std::vector<double> storage;
  Eigen::Index n = 0;
  Eigen::Map<Matrix> resize(Eigen::Index size) {
    n = size;
    if (storage.size() < static_cast<std::size_t>(n * n))
      storage.resize(static_cast<std::size_t>(n * n));
    return map();
  }
  Eigen::Map<Matrix> map() { return Eigen::Map<Matrix>(storage.data(), n, n); }
  Eigen::Map<const Matrix> map() const {
    return Eigen::Map<const Matrix>(storage.data(), n, n);
  }
  void assign(const Eigen::Map<Matrix>& other) {
    resize(other.rows());
    if (n)
      std::memcpy(storage.data(), other.data(),
                  sizeof(double) * static_cast<std::size_t>(n * n));
  }
};

// qp_solver.solve_active_set: the KKT point with the rows of `active` held, or false.
// The held box rows (unit rows) fix their coordinates: they are eliminated, and the LU
// factors the KKT system of the free coordinates, the equalities and the other held rows
// (the same solution as the whole KKT system's, to rounding); a box row's multiplier is
// its coordinate's stationarity residual. Singular, the whole KKT system is solved in the
// least-squares sense, as qp_solver does.
bool solve_active_set(const Problem& p, const Rows& r, const ActiveSet& active, Vector& x,
                      Vector& y, Vector& z) {
  const Eigen::Index n = p.H.rows(), np = p.A.rows(), m = r.size() - n;
  // the workspaces are reused from call to call (no allocation once the sizes have been seen)
  struct Workspace {
    std::vector<Eigen::Index> rows, free, slot, held_at;  // slot: a coordinate's unknown,
                                                        // held_at: the fixed coordinates
    std::vector<char> fixed;
    Square K_storage;
    Vector rhs, solution, value;
    Square lu, factored;  // factored: the matrix `lu` factors (empty: none)
    std::vector<Eigen::Index> perm;
    std::vector<Eigen::Index> base_rows;  // the factored matrix's rows, fixed coordinates
    std::vector<char> base_fixed;         // and equalities
    Eigen::Index base_np = -1;
    Copy base_H, base_A, base_G;  // the H, A and G it was built from
    Border border;                // the last border on it, while valid
    Vector a;
  };
  Workspace& w = local<Workspace>();
  auto& rows = w.rows;
  auto& free = w.free;
  auto& slot = w.slot;
  auto& held_at = w.held_at;
  auto& fixed = w.fixed;
  auto& rhs = w.rhs;
  auto& solution = w.solution;
  auto& value = w.value;
  auto& lu = w.lu;
  auto& factored = w.factored;
  auto& perm = w.perm;
  auto& base_rows = w.base_rows;
  auto& base_fixed = w.base_fixed;
  auto& base_np = w.base_np;
  Border& border = w.border;
  rows.clear();
  free.clear();
  fixed.assign(static_cast<std::size_t>(n), 0);
  value.setZero(n);  // the fixed coordinates' values
  for (Eigen::Index i = 0; i < m; ++i)
    if (held(active[i])) rows.push_back(i);
  for (Eigen::Index i = m; i < r.size(); ++i)
    if (held(active[i])) {
      fixed[static_cast<std::size_t>(i - m)] = 1;
      value[i - m] = active[i] > 0 ? r.hi[i] : r.lo[i];
    }
  slot.assign(static_cast<std::size_t>(n), -1);
  held_at.clear();
  for (Eigen::Index c = 0; c < n; ++c)
    if (!fixed[static_cast<std::size_t>(c)]) {
      slot[static_cast<std::size_t>(c)] = static_cast<Eigen::Index>(free.size());
      free.push_back(c);
    } else {
      held_at.push_back(c);
    }
  const Eigen::Index nu = static_cast<Eigen::Index>(free.size());
  const Eigen::Index ko = static_cast<Eigen::Index>(rows.size()), N = nu + np + ko;
  // the reduced KKT system's right-hand side, the fixed coordinates moved over
  reserve(rhs, N);
  for (Eigen::Index a = 0; a < nu; ++a) {
    const Eigen::Index ca = free[static_cast<std::size_t>(a)];
    double t = -p.g[ca];
    for (const Eigen::Index c : held_at) t -= p.H(ca, c) * value[c];
    rhs[a] = t;
  }
  auto moved = [&](Eigen::Index j, auto&& coefficient, double bound) {
    double t = bound;  // one held row's bound, its fixed coordinates' terms moved over
    for (const Eigen::Index c : held_at) t -= coefficient(c) * value[c];
    rhs[nu + j] = t;
  };
  for (Eigen::Index j = 0; j < np; ++j)
    moved(j, [&](Eigen::Index c) { return p.A(j, c); }, p.b[j]);
  for (Eigen::Index j = 0; j < ko; ++j) {
    const Eigen::Index i = rows[static_cast<std::size_t>(j)];
    moved(np + j, [&](Eigen::Index c) { return r.G(i, c); }, active[i] > 0 ? r.hi[i] : r.lo[i]);
  }
  // The KKT matrix is a function of H, A, G and the held rows alone. The same as the last
  // factored one (a level's proximal steps on an unchanged active set change only g): its LU
  // is reused, the same factors, so the same solution; known without building it when H, A
  // and G are those it was built from and the same rows are held. The factored one with one
  // unknown more or less (a correction): its border is solved on that LU (two solves, not a
  // factorization; one once the border is known, while H, A and G are the factored
  // matrix's). Else K is factored.
  const bool inputs = factored.n && w.base_H.equals(p.H) && w.base_A.equals(p.A) &&
                      w.base_G.equals(r.G);
  bool solved = false, reuse = false;
  if (inputs && np == base_np && rows == base_rows && fixed == base_fixed) {
    reuse = true;
  } else if (inputs && border.valid && rows == border.rows && fixed == border.fixed) {
    solve_border(border, rhs, factored.map(), lu.map(), perm, value, w.a, solution);
    solved = true;
  } else {
    // the reduced KKT matrix
    Eigen::Map<Matrix> K = w.K_storage.resize(N);
    const double* H = p.H.data();
    for (Eigen::Index b = 0; b < nu; ++b) {
      const Eigen::Index cb = free[static_cast<std::size_t>(b)];
      const double* Hc = H + cb * n;
      double* Kc = K.data() + b * N;
      for (Eigen::Index a = 0; a < nu; ++a) Kc[a] = Hc[free[static_cast<std::size_t>(a)]];
    }
    auto constraint = [&](Eigen::Index j, auto&& coefficient) {
      // row nu + j and column nu + j of K: one held row (coefficient(c) its entries)
      for (Eigen::Index c = 0; c < n; ++c) {
        const Eigen::Index a = slot[static_cast<std::size_t>(c)];
        if (a >= 0) {
          const double v = coefficient(c);
          K(nu + j, a) = v, K(a, nu + j) = v;
        }
      }
    };
    for (Eigen::Index j = 0; j < np; ++j)
      constraint(j, [&](Eigen::Index c) { return p.A(j, c); });
    for (Eigen::Index j = 0; j < ko; ++j) {
      const Eigen::Index i = rows[static_cast<std::size_t>(j)];
      constraint(np + j, [&](Eigen::Index c) { return r.G(i, c); });
    }
    K.bottomRightCorner(np + ko, np + ko).setZero();
    if (factored.n && same(K, factored.map())) {
      reuse = true;
    } else if (prepare_border(K, factored.map(), lu.map(), perm, rows, fixed, np, nu, base_rows,
                              base_fixed, base_np, border)) {
      solve_border(border, rhs, factored.map(), lu.map(), perm, value, w.a, solution);
      solved = true;
      border.valid = inputs;  // kept for K only while it is built from the same H, A, G
    } else {
      border.valid = false;
      lu.assign(K);
      if (lu_factor(lu.map(), perm)) {
        factored.assign(K);
        base_rows = rows;
        base_fixed = fixed;
        base_np = np;
        w.base_H.assign(p.H);
        w.base_A.assign(p.A);
        w.base_G.assign(r.G);
        reuse = true;
      } else {
        factored.resize(0);
      }
    }
  }
  if (solved || reuse) {
    if (!solved) {
      reserve(solution, N);
      solution.head(N) = rhs.head(N);
      lu_solve(lu.map(), perm, solution);
    }
    if (!solution.head(N).allFinite()) return false;
    x = value;
    for (Eigen::Index a = 0; a < nu; ++a) x[free[static_cast<std::size_t>(a)]] = solution[a];
    y = solution.segment(nu, np);
    z.setZero(r.size());
    for (Eigen::Index j = 0; j < ko; ++j)
      z[rows[static_cast<std::size_t>(j)]] = solution[nu + np + j];
    // the box rows' multipliers: H x + g + A^T y + G^T z = 0 on their coordinates
    for (const Eigen::Index c : held_at) {
      double t = p.g[c];
      for (Eigen::Index d = 0; d < n; ++d) t += p.H(c, d) * x[d];
      for (Eigen::Index j = 0; j < np; ++j) t += p.A(j, c) * y[j];
      for (Eigen::Index j = 0; j < ko; ++j) t += r.G(rows[static_cast<std::size_t>(j)], c) * solution[nu + np + j];
      z[m + c] = -t;
    }
    return true;
  }
  // dependent active rows: a least-squares solution of the whole KKT system, if it is one
  rows.clear();
  for (Eigen::Index i = 0; i < r.size(); ++i)
    if (held(active[i])) rows.push_back(i);
  const Eigen::Index k = np + static_cast<Eigen::Index>(rows.size());
  Matrix whole = Matrix::Zero(n + k, n + k);
  Vector right(n + k);
  whole.topLeftCorner(n, n) = p.H;
  right.head(n) = -p.g;
  if (np) {
    whole.block(n, 0, np, n) = p.A;
    right.segment(n, np) = p.b;
  }
  for (std::size_t j = 0; j < rows.size(); ++j) {
    const Eigen::Index i = rows[j];
    whole.row(n + np + static_cast<Eigen::Index>(j)).head(n) = r.G.row(i);
    right[n + np + static_cast<Eigen::Index>(j)] = active[i] > 0 ? r.hi[i] : r.lo[i];
  }
  whole.topRightCorner(n, k) = whole.bottomLeftCorner(k, n).transpose();
  Eigen::CompleteOrthogonalDecomposition<Matrix> cod(whole);
  cod.setThreshold(1e-13);
  solution = cod.solve(right);
  if (!((whole * solution - right).cwiseAbs().maxCoeff() <= 1e-9 * (1.0 + abs_max(right))))
    return false;
  x = solution.head(n);
  y = solution.segment(n, np);
  z.setZero(r.size());
  for (std::size_t j = 0; j < rows.size(); ++j)
    z[rows[j]] = solution[n + np + static_cast<Eigen::Index>(j)];
  return true;
}

// qp_solver._correction: false when `active` is right (then Gx is G x), else the next active
// set in `next`.
bool correction(const Rows& r, const ActiveSet& active, const Vector& x, const Vector& z,
                ActiveSet& next, Vector& Gx) {
  const double z_scale = 1.0 + abs_max(z);
  double worst = -INF;
  Eigen::Index at = 0;
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    double wrong = 0.0;
    if (!r.pinned[i]) {
      if (active[i] > 0) wrong = -z[i];
      else if (active[i] < 0) wrong = z[i];
    }
    if (wrong > worst) worst = wrong, at = i;
  }
  if (worst > TOLERANCE * z_scale) {
    next = active;
    next[at] = 0;
    return true;
  }
  rows_times(r, x, Gx);
  double violation = -INF;
  bool upper = false;
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    const bool free = !held(active[i]);
    const double over = (r.has_hi[i] && free) ? (Gx[i] - r.hi0[i]) * r.hi_scale[i] : -1.0;
    const double under = (r.has_lo[i] && free) ? (r.lo0[i] - Gx[i]) * r.lo_scale[i] : -1.0;
    const double v = std::max(over, under);
    if (v > violation) violation = v, at = i, upper = over >= under;
  }
  if (violation <= TOLERANCE) return false;
  next = active;
  next[at] = upper ? 1 : -1;
  return true;
}

// An orthonormal basis of n-vectors: the first `count` columns of `columns` (n x n).
struct Basis {
  Matrix columns;
  Eigen::Index count = 0;
  void reset(Eigen::Index n) {
    columns.resize(n, n);
    count = 0;
  }
  // appends g / size
  void append(const Vector& g, double size) {
    const Eigen::Index n = columns.rows();
    double* b = columns.data() + count * n;
    for (Eigen::Index c = 0; c < n; ++c) b[c] = g[c] / size;
    ++count;
  }
  // this = other, copying its vectors only (the storage kept)
  void assign(const Basis& other) {
    const Eigen::Index n = other.columns.rows();
    columns.resize(n, other.columns.cols());
    std::memcpy(columns.data(), other.columns.data(),
                sizeof(double) * static_cast<std::size_t>(n * other.count));
    count = other.count;
  }
};

// What independent() leaves for the corrections of one refine: `beta`, a lower bound on the
// distance of every held row (normalized) to the span of the equalities and the other held
// rows, and an orthonormal basis of a space holding
// them all. While beta > CERTIFIED every order of the greedy test keeps every held row (in
// any order a row's residual is at least its distance to all the others), so its outcome is
// known without running it. A correction that releases a row keeps the bound (distances to a
// smaller span are larger; the basis then spans more than needed, which only lowers the next
// bounds); one that adds row i multiplies it by i's residual against the basis: its distance
// to the others is that residual at least, and every other row's distance falls by at most
// that factor (in the plane of the two rows' components outside the rest).
struct Certificate {
  bool valid = false;
  double beta = 0.0;
  Basis basis;
  void assign(const Certificate& other) {  // the storage kept
    valid = other.valid;
    beta = other.beta;
    basis.assign(other.basis);
  }
};
// 10 times the greedy test's 1e-9, each residual taken 1e-12 low (rounding).
constexpr double CERTIFIED = 1e-8, RESIDUAL_ROUNDING = 1e-12;

// The residual of G's row i (normalized) off `basis` (classical Gram-Schmidt, twice, as
// independent()), left in g; its norm. The second pass only where the first lost more
// than a half of the row's square norm: where it lost less, the first pass's rounding
// leaves the residual orthogonal to the basis to the rounding of the row itself, and a
// second pass would change its norm by the square of that (Kahan's "twice is enough"
// criterion).
double residual(const Rows& r, Eigen::Index i, const Basis& basis, Vector& g,
                Vector& projection) {
  const Eigen::Index n = r.G.cols(), stride = r.G.rows(), count = basis.count;
  g.resize(n);
  if (projection.size() < std::max<Eigen::Index>(n, 1))  // count <= n: sized once
    projection.resize(std::max<Eigen::Index>(n, 1));
  double* gd = g.data();
  double* pd = projection.data();
  const double* B = basis.columns.data();
  const Eigen::Index ld = basis.columns.rows();
  double squares = 0.0;
  const double* Gi = r.G.data() + i;
  for (Eigen::Index c = 0; c < n; ++c) gd[c] = Gi[c * stride], squares += gd[c] * gd[c];
  const double length = std::sqrt(squares);
  for (Eigen::Index c = 0; c < n; ++c) gd[c] /= length;
  // a box row (Rows::make puts the identity under C) is the unit vector e_k: its first
  // pass's dot products are the basis vectors' entries k (the sums' other terms are zeros:
  // + 0.0 gives a zero entry the sum's sign)
  const Eigen::Index unit = i >= stride - n ? i - (stride - n) : -1;
  for (int pass = 0; pass < 2 && count; ++pass) {
    if (pass == 1) {
      double first = 0.0;
      for (Eigen::Index c = 0; c < n; ++c) first += gd[c] * gd[c];
      if (first > 0.5) return std::sqrt(first);
    }
    Eigen::Index j = 0;
    if (pass == 0 && unit >= 0) {
      for (; j < count; ++j) pd[j] = B[j * ld + unit] + 0.0;
    }
    // the dot products four vectors at a time (each sum in the entries' order: the same
    // sums, g's entries loaded once for the four)
    for (; j + 4 <= count; j += 4) {
      const double* b0 = B + j * ld;
      const double* b1 = b0 + ld;
      const double* b2 = b1 + ld;
      const double* b3 = b2 + ld;
      double t0 = 0.0, t1 = 0.0, t2 = 0.0, t3 = 0.0;
      for (Eigen::Index c = 0; c < n; ++c) {
        const double gc = gd[c];
        t0 += b0[c] * gc, t1 += b1[c] * gc, t2 += b2[c] * gc, t3 += b3[c] * gc;
      }
      pd[j] = t0, pd[j + 1] = t1, pd[j + 2] = t2, pd[j + 3] = t3;
    }
    for (; j < count; ++j) {
      const double* b = B + j * ld;
      double t = 0.0;
      for (Eigen::Index c = 0; c < n; ++c) t += b[c] * gd[c];
      pd[j] = t;
    }
    // the projections taken off four at a time (each entry's subtractions in the vectors'
    // order, as one at a time)
    for (j = 0; j + 4 <= count; j += 4) {
      const double* b0 = B + j * ld;
      const double* b1 = b0 + ld;
      const double* b2 = b1 + ld;
      const double* b3 = b2 + ld;
      const double t0 = pd[j], t1 = pd[j + 1], t2 = pd[j + 2], t3 = pd[j + 3];
      for (Eigen::Index c = 0; c < n; ++c) {
        double v = gd[c];
        v -= b0[c] * t0;
        v -= b1[c] * t1;
        v -= b2[c] * t2;
        v -= b3[c] * t3;
        gd[c] = v;
      }
    }
    for (; j < count; ++j) {
      const double* b = B + j * ld;
      const double t = pd[j];
      for (Eigen::Index c = 0; c < n; ++c) gd[c] -= b[c] * t;
    }
  }
  double size = 0.0;
  for (Eigen::Index c = 0; c < n; ++c) size += gd[c] * gd[c];
  return std::sqrt(size);
}

// qp_solver.independent: `active` without the held rows that depend on the equalities and
// on heavier held rows; `certificate` (when given) what the corrections may skip it on.
void independent(const Problem& p, const Rows& r, ActiveSet& active, const Vector& weight,
                 Certificate* certificate = nullptr) {
  // The outcome depends on A, G and the rows' order alone: the last few calls' are kept
  // for the same A and G (a level's proximal steps start in the rows' order and correct
  // in their multipliers' order, and repeat both), the same rows dropped, bit for bit.
  struct Memo {
    std::vector<Eigen::Index> rows, dropped;
    bool valid = false;
    Certificate certificate;
  };
  constexpr std::size_t MEMOS = 4;
  struct Workspace {
    std::vector<Eigen::Index> rows;
    Memo memos[MEMOS];
    std::size_t memo_next = 0;
    Copy memo_A, memo_G;
    Basis basis;
    Copy seen;                 // the A whose orthonormal basis is A^T (orthonormal) or
    bool orthonormal = false;  // `equalities`
    Matrix equalities;
    Vector g, projection;
  };
  Workspace& w = local<Workspace>();
  auto& rows = w.rows;
  rows.clear();
  for (Eigen::Index i = 0; i < r.size(); ++i)
    if (held(active[i])) rows.push_back(i);
  if (certificate != nullptr) certificate->valid = false;
  if (rows.empty()) return;
  // by decreasing weight, ties in index order (std::stable_sort's order, without its buffer)
  for (std::size_t a = 1; a < rows.size(); ++a) {
    const Eigen::Index i = rows[a];
    std::size_t b = a;
    while (b > 0 && -weight[rows[b - 1]] > -weight[i]) rows[b] = rows[b - 1], --b;
    rows[b] = i;
  }
  if (!w.memo_A.equals(p.A) || !w.memo_G.equals(r.G)) {
    for (Memo& m : w.memos) m.valid = false;
    w.memo_A.assign(p.A);
    w.memo_G.assign(r.G);
  }
  for (const Memo& m : w.memos) {
    if (m.valid && m.rows == rows) {
      for (const Eigen::Index i : m.dropped) active[i] = 0;
      if (certificate != nullptr) certificate->assign(m.certificate);
      return;
    }
  }
  Memo& memo = w.memos[w.memo_next];
  w.memo_next = (w.memo_next + 1) % MEMOS;
  memo.valid = false;  // invalid until this call completes
  memo.dropped.clear();
  const Eigen::Index n = p.H.rows();
  Basis& basis = w.basis;  // an orthonormal basis of the span so far
  basis.reset(n);
  if (p.A.rows()) {
    const Eigen::Index k = std::min(p.A.rows(), n);
    if (!w.seen.equals(p.A)) {  // a level's solves share their equalities
      // The cascade's equalities are orthonormal rows (its held values): they are their
      // own basis. Else the Q of A^T's QR, as qp_solver.
      const Eigen::Index np = p.A.rows();
      bool orthonormal = np <= n;
      const double* A = p.A.data();
      for (Eigen::Index a = 0; a < np && orthonormal; ++a)
        for (Eigen::Index b = a; b < np && orthonormal; ++b) {
          double t = 0.0;
          for (Eigen::Index c = 0; c < n; ++c) t += A[a + c * np] * A[b + c * np];
          orthonormal = std::abs(t - (a == b ? 1.0 : 0.0)) <= 1e-13;
        }
      w.orthonormal = orthonormal;
      if (!orthonormal) {
        Eigen::HouseholderQR<Matrix> qr(p.A.transpose());
        w.equalities = qr.householderQ() * Matrix::Identity(n, k);
      }
      w.seen.assign(p.A);
    }
    if (w.orthonormal) basis.columns.leftCols(k) = p.A.transpose();
    else basis.columns.leftCols(k) = w.equalities;
    basis.count = k;
  }
  // Gram-Schmidt, twice (classical: the projections, then their sum taken off), on plain
  // loops (Eigen's products cost more than their flops at these sizes)
  double beta = 1.0;  // the certificate's bound: the kept rows' residuals' product
  for (const Eigen::Index i : rows) {
    const double size = residual(r, i, basis, w.g, w.projection);
    if (size > 1e-9 && basis.count < n) {
      basis.append(w.g, size);
      beta *= std::max(size - RESIDUAL_ROUNDING, 0.0);
    } else {
      active[i] = 0;
      memo.dropped.push_back(i);
    }
  }
  Certificate& kept = memo.certificate;
  kept.valid = beta > CERTIFIED;
  kept.beta = beta;
  kept.basis.assign(basis);
  if (certificate != nullptr) certificate->assign(kept);
  memo.rows = rows;
  memo.valid = true;
}

// qp_solver.refine; on success Gx is G x (for the KKT check).
bool refine(const Problem& p, const Rows& r, const ActiveSet& start, Vector& x, Vector& y,
            Vector& z, ActiveSet& out, Vector& Gx, const Vector* hint = nullptr) {
  struct Workspace {  // reused from call to call (refine is never nested)
    Vector weight, g, projection;
    ActiveSet active, next;
    Certificate certificate;
  };
  Workspace& w = local<Workspace>();
  Vector& weight = w.weight;
  ActiveSet& active = w.active;
  ActiveSet& next = w.next;
  active = start;
  if (hint != nullptr) weight = hint->cwiseAbs();
  else weight.setZero(r.size());
  Certificate& certificate = w.certificate;
  bool known = false;  // independent()'s outcome known: every held row kept
  for (int c = 0; c <= MAX_CORRECTIONS; ++c) {
    if (!known) independent(p, r, active, weight, &certificate);
    if (!solve_active_set(p, r, active, x, y, z)) return false;
    if (!correction(r, active, x, z, next, Gx)) {
      out = active;
      return true;
    }
    weight = z.cwiseAbs();
    Eigen::Index added = -1;
    for (Eigen::Index i = 0; i < r.size(); ++i)
      if (held(next[i]) && !held(active[i])) weight[i] = INF, added = i;
    known = certificate.valid;  // a release keeps the certificate
    if (known && added >= 0) {  // an addition: the bound times the row's residual
      const double size = residual(r, added, certificate.basis, w.g, w.projection);
      const double beta = certificate.beta * std::max(size - RESIDUAL_ROUNDING, 0.0);
      known = beta > CERTIFIED && certificate.basis.count < r.G.cols();
      if (known) {
        certificate.basis.append(w.g, size);
        certificate.beta = beta;
      }
      certificate.valid = known;
    }
    active.swap(next);
  }
  return false;
}

// qp_solver.tight
ActiveSet tight(const Rows& r, const Vector& x) {
  const Vector Gx = r.G * x;
  ActiveSet out(r.size(), 0);
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    if (r.has_hi[i] && std::abs(Gx[i] - r.hi0[i]) * r.hi_scale[i] <= TOLERANCE)
      out[i] = 1;
    else if (r.has_lo[i] && std::abs(Gx[i] - r.lo0[i]) * r.lo_scale[i] <= TOLERANCE)
      out[i] = -1;
  }
  return out;
}

// qp_solver.primal_active_set (Nocedal and Wright, Algorithm 16.3) from a feasible x0.
bool primal_active_set(const Problem& p, const Rows& r, const Vector& x0, const Vector& weight,
                       Vector& x_out, Vector& y, Vector& z, ActiveSet& out) {
  Vector x = x0, px;
  ActiveSet active = tight(r, x0);
  independent(p, r, active, weight);
  for (int it = 0; it < 4 * MAX_CORRECTIONS; ++it) {
    if (!solve_active_set(p, r, active, px, y, z)) return false;
    const Vector step = px - x;
    if (abs_max(step) <= TOLERANCE * (1.0 + abs_max(x))) {
      double worst = -INF;
      Eigen::Index at = 0;
      for (Eigen::Index i = 0; i < r.size(); ++i) {
        double wrong = 0.0;
        if (!r.pinned[i]) {
          if (active[i] > 0) wrong = -z[i];
          else if (active[i] < 0) wrong = z[i];
        }
        if (wrong > worst) worst = wrong, at = i;
      }
      if (worst <= TOLERANCE * (1.0 + abs_max(z))) {
        x_out = px;
        out = active;
        return true;
      }
      active[at] = 0;
      x = px;
      continue;
    }
    // qp_solver._blocking
    const Vector Gx = r.G * x, Gp = r.G * step;
    double alpha = 1.0;
    Eigen::Index row = -1;
    bool at_upper = false;
    for (Eigen::Index i = 0; i < r.size(); ++i) {
      if (held(active[i])) continue;
      const bool up = r.has_hi[i] && Gp[i] * r.hi_scale[i] > TOLERANCE;
      const bool down = r.has_lo[i] && -Gp[i] * r.lo_scale[i] > TOLERANCE;
      if (!up && !down) continue;
      const double room = (up ? r.hi0[i] : r.lo0[i]) - Gx[i];
      const double candidate = std::max(room / Gp[i], 0.0);
      if (candidate < alpha) alpha = candidate, row = i, at_upper = up;
    }
    x += alpha * step;
    if (row >= 0) active[row] = at_upper ? 1 : -1;
  }
  return false;
}

}  // namespace

namespace {

// qp_solver.support: the active set a solver's multipliers point to.
ActiveSet support(const Rows& r, const Vector& z) {
  const double threshold = MULTIPLIER_SUPPORT * (1.0 + abs_max(z));
  ActiveSet out(r.size(), 0);
  for (Eigen::Index i = 0; i < r.size(); ++i)
    out[i] = (z[i] > threshold && r.has_hi[i]) ? 1 : (z[i] < -threshold && r.has_lo[i]) ? -1 : 0;
  return out;
}

#ifdef WMM_PROXQP
// qp_solver.proxqp_solve: ProxQP's dense solve, warm from x0 (cold when null), with the
// Python's settings.
std::string proxqp_solve(const Problem& p, const Rows& r, const Vector* x0, double eps_abs,
                         Vector& x, Vector& y, Vector& z, int& iterations) {
  namespace pq = proxsuite::proxqp;
  const Eigen::Index n = p.H.rows(), np = p.A.rows(), m = r.size() - n;
  pq::dense::QP<double> qp(n, np, m, true, pq::HessianType::Dense,
                           pq::DenseBackend::PrimalDualLDLT);
  qp.settings.eps_abs = eps_abs;
  qp.settings.eps_rel = 0.0;
  qp.settings.check_duality_gap = true;
  qp.settings.eps_duality_gap_abs = eps_abs;
  qp.settings.eps_duality_gap_rel = 0.0;
  qp.settings.eps_primal_inf = 1e-12;
  qp.settings.max_iter = PROXQP_MAX_ITER;
  qp.settings.initial_guess = pq::InitialGuessStatus::NO_INITIAL_GUESS;
  const Matrix C = r.G.topRows(m);
  const Vector l = r.lo.head(m), u = r.hi.head(m), lb = r.lo.tail(n), ub = r.hi.tail(n);
  qp.init(p.H, p.g, p.A, p.b, C, l, u, lb, ub);
  if (x0 == nullptr) qp.solve();
  else qp.solve(*x0, proxsuite::nullopt, proxsuite::nullopt);
  x = qp.results.x;
  y = qp.results.y;
  z = qp.results.z;
  iterations += static_cast<int>(qp.results.info.iter);
  switch (qp.results.info.status) {
    case pq::QPSolverOutput::PROXQP_SOLVED: return "PROXQP_SOLVED";
    case pq::QPSolverOutput::PROXQP_MAX_ITER_REACHED: return "PROXQP_MAX_ITER_REACHED";
    case pq::QPSolverOutput::PROXQP_PRIMAL_INFEASIBLE: return "PROXQP_PRIMAL_INFEASIBLE";
    case pq::QPSolverOutput::PROXQP_DUAL_INFEASIBLE: return "PROXQP_DUAL_INFEASIBLE";
    default: return "PROXQP_OTHER";
  }
}
#endif

}  // namespace

Solution solve(const Problem& p, const Rows& r, const ActiveSet* guess, const Vector& x0,
               const std::string& what) {
  Solution s;
  solve(p, r, guess, x0, what, s);
  return s;
}

void solve(const Problem& p, const Rows& r, const ActiveSet* guess, const Vector& x0,
           const std::string& what, Solution& s) {
  s.path = GUESSED;
  s.iterations = 0;
  struct Workspace {
    ActiveSet start;  // read from `guess` before `s` is written (it may be s.active)
    Vector weight;    // the primal active-set method's: zero
    Vector Gx;        // G x at a refined answer
  };
  Workspace& w = local<Workspace>();
  ActiveSet& start = w.start;
  Vector& Gx = w.Gx;
  start.assign(static_cast<std::size_t>(r.size()), 0);
  if (guess != nullptr && static_cast<Eigen::Index>(guess->size()) == r.size())
    for (Eigen::Index i = 0; i < r.size(); ++i)  // a bound that has become infinite is free
      start[i] = ((*guess)[i] > 0 && r.has_hi[i]) ? 1 : ((*guess)[i] < 0 && r.has_lo[i]) ? -1 : 0;
  if (refine(p, r, start, s.x, s.y, s.z, s.active, Gx) &&
      kkt_worst(p, r, s.x, s.y, s.z, &Gx) <= TOLERANCE) {
    s.path = GUESSED;
    return;
  }
  // qp_solver.solve's second path: the primal active-set method from the feasible x0, the
  // rows in their order
  {
    Vector& weight = w.weight;
    weight.setZero(r.size());
    if (primal_active_set(p, r, x0, weight, s.x, s.y, s.z, s.active) &&
        kkt_satisfied(p, r, s.x, s.y, s.z)) {
      s.path = PRIMAL;
      return;
    }
  }
  std::string status = "not run";
#ifdef WMM_PROXQP
  // qp_solver._solve_with_proxqp: ProxQP warm (polished; its own answer; the primal
  // active-set method ranked by its multipliers), then cold, then the best loose answer
  int iterations = 0;
  bool have_best = false;
  double best_worst = INF;
  Solution best;
  for (const int path : {WARM, COLD}) {
    const bool warm = path == WARM;
    Vector x, y, z;
    status = proxqp_solve(p, r, warm ? &x0 : nullptr, warm ? PROXQP_EPS_WARM : PROXQP_EPS_COLD,
                          x, y, z, iterations);
    s.iterations = iterations;
    if (refine(p, r, support(r, z), s.x, s.y, s.z, s.active, Gx, &z) &&
        kkt_worst(p, r, s.x, s.y, s.z, &Gx) <= TOLERANCE) {
      s.path = path;
      return;
    }
    const double worst = kkt_worst(p, r, x, y, z);
    if (worst <= TOLERANCE) {  // a vertex the polish cycles on
      s.x = x, s.y = y, s.z = z, s.active = support(r, z), s.path = path;
      return;
    }
    if (warm && primal_active_set(p, r, x0, z.cwiseAbs(), s.x, s.y, s.z, s.active) &&
        kkt_satisfied(p, r, s.x, s.y, s.z)) {
      s.path = WARM;  // (ProxQP's path: the primal method ranked by its multipliers)
      return;
    }
    if (worst <= LOOSE_TOLERANCE && worst < best_worst) {
      best_worst = worst, have_best = true;
      best.x = x, best.y = y, best.z = z, best.active = support(r, z), best.path = LOOSE;
    }
  }
  if (have_best) {
    best.iterations = iterations;
    s = std::move(best);
    return;
  }
  s.iterations = iterations;
#endif
  // the feasible start: every bound and every level above still hold
  bool feasible = x0.allFinite();
  if (feasible && p.A.rows())
    feasible = abs_max(p.A * x0 - p.b) / (1.0 + abs_max(p.b)) <= TOLERANCE;
  if (feasible) {
    const Vector Gx = r.G * x0;
    for (Eigen::Index i = 0; i < r.size() && feasible; ++i) {
      if (r.has_hi[i] && (Gx[i] - r.hi0[i]) * r.hi_scale[i] > TOLERANCE) feasible = false;
      if (r.has_lo[i] && (r.lo0[i] - Gx[i]) * r.lo_scale[i] > TOLERANCE) feasible = false;
    }
  }
  if (feasible) {
    s.x = x0;
    s.y = Vector::Zero(p.A.rows());
    s.z = Vector::Zero(r.size());
    s.active = tight(r, x0);
    s.path = KEPT;
    return;
  }
  Failure failure("controller-error", what + ": not solved (solver status " + status +
                                          "; KKT residuals of the last candidate: none)");
  failure.what_matrix = "qp:" + what + "\n" + status;
  throw failure;
}

// --------------------------------------------------------------------------- the cascade
namespace {

// qp_cascade.Held
struct Held {
  Matrix E;
  Vector e, lower, upper;
  std::vector<char> relaxed;
};

// The thin Q (n x r) of the Householder QR of M (n x r, n >= r, overwritten) when every
// singular value of M certainly exceeds `threshold`; false otherwise (Q then undefined).
// Householder QR is backward stable: M + D = Q R with |D| of the order of the rounding of
// |M|, so sigma_min(M) >= sigma_min(R) - |D|, and sigma_min(R) >= 1 / |R^-1|_F. The bound is
// asked to exceed the threshold four times: then any backward stable SVD's singular values
// (qp_cascade's LAPACK, the fallback's Jacobi) exceed it too, and count all r directions.
bool certified_directions(Matrix& M, double threshold, Matrix& Q, Vector& tau, Matrix& inverse) {
  const Eigen::Index n = M.rows(), r = M.cols();
  tau.resize(r);
  double* m = M.data();
  for (Eigen::Index j = 0; j < r; ++j) {  // the reflector I - tau v v^T of column j
    double* v = m + j * n;
    double squares = 0.0;
    for (Eigen::Index i = j; i < n; ++i) squares += v[i] * v[i];
    const double norm = std::sqrt(squares);
    if (!(norm > 0.0) || !std::isfinite(norm)) return false;
    const double alpha = v[j] >= 0.0 ? -norm : norm;  // R_jj
    const double head = v[j] - alpha;  // v = (head, v[j+1:]) with v_j scaled to 1 below
    for (Eigen::Index i = j + 1; i < n; ++i) v[i] /= head;
    tau[j] = -head / alpha;  // (alpha - v_j) / alpha
    v[j] = alpha;            // R_jj in place; the reflector's v_j = 1 is implicit
    for (Eigen::Index c = j + 1; c < r; ++c) {
      double* column = m + c * n;
      double t = column[j];
      for (Eigen::Index i = j + 1; i < n; ++i) t += v[i] * column[i];
      t *= tau[j];
      column[j] -= t;
      for (Eigen::Index i = j + 1; i < n; ++i) column[i] -= v[i] * t;
    }
  }
  // sigma_min(R) >= 1 / |R^-1|_F: R^-1 by columns (upper triangular)
  inverse.setZero(r, r);
  double squares = 0.0;
  for (Eigen::Index c = 0; c < r; ++c) {
    for (Eigen::Index i = c; i >= 0; --i) {
      double t = i == c ? 1.0 : 0.0;
      for (Eigen::Index k = i + 1; k <= c; ++k) t -= M(i, k) * inverse(k, c);
      inverse(i, c) = t / M(i, i);
      squares += inverse(i, c) * inverse(i, c);
    }
  }
  if (!(1.0 / std::sqrt(squares) > 4.0 * threshold)) return false;
  // Q = H_0 ... H_{r-1} [I; 0]
  Q.setZero(n, r);
  for (Eigen::Index c = 0; c < r; ++c) Q(c, c) = 1.0;
  for (Eigen::Index j = r - 1; j >= 0; --j) {
    const double* v = m + j * n;
    for (Eigen::Index c = j; c < r; ++c) {
      double* column = Q.data() + c * n;
      double t = column[j];
      for (Eigen::Index i = j + 1; i < n; ++i) t += v[i] * column[i];
      t *= tau[j];
      column[j] -= t;
      for (Eigen::Index i = j + 1; i < n; ++i) column[i] -= v[i] * t;
    }
  }
  return true;
}

// qp_cascade.task_directions: an orthonormal basis (n x r') of the task's directions
// outside row(E), the right singular vectors of the projected rows whose singular values
// exceed RANK_TOLERANCE |Jw|_F. When every one certainly does (the usual case), they span
// the projected rows' whole row space, and the Q of a Householder QR is such a basis (the
// same rank, the same space: a basis rotated in it, which the levels below do not see);
// else the SVD's. `level` picks the storage kept (a level's shape is the same from step to
// step).
void task_directions(const Matrix& Jw, const Matrix& E, Matrix& V, std::size_t level) {
  struct Level {  // per level, the storage kept from call to call
    Matrix projected, JE, transposed, inverse;
    Vector tau;
    Eigen::JacobiSVD<Matrix> svd;
  };
  struct Workspace {
    std::vector<Level> levels;
  };
  Workspace& w = local<Workspace>();
  if (w.levels.size() <= level) w.levels.resize(level + 1);
  Level& at = w.levels[level];
  at.projected = Jw;
  if (E.rows()) {
    at.JE.noalias() = Jw * E.transpose();
    at.projected.noalias() -= at.JE * E;
  }
  const double scale = std::max(Jw.norm(), std::numeric_limits<double>::min());
  if (at.projected.rows() && at.projected.rows() <= at.projected.cols()) {
    at.transposed = at.projected.transpose();
    if (certified_directions(at.transposed, RANK_TOLERANCE * scale, V, at.tau, at.inverse))
      return;
  }
  Eigen::JacobiSVD<Matrix>& svd = at.svd;
  svd.compute(at.projected, Eigen::ComputeThinV);
  const Vector& s = svd.singularValues();
  Eigen::Index k = 0;
  while (k < s.size() && s[k] > RANK_TOLERANCE * scale) ++k;
  V = svd.matrixV().leftCols(k);
}

// qp_cascade.widen: false when nothing changed (Cx: storage for C x).
bool widen(Held& held, const Matrix& C, Vector& l, Vector& u, const Vector& x, Vector& Cx) {
  bool changed = false;
  Cx.noalias() = C * x;
  for (Eigen::Index i = 0; i < Cx.size(); ++i) {
    if (Cx[i] < l[i]) l[i] = Cx[i], changed = true;
    if (Cx[i] > u[i]) u[i] = Cx[i], changed = true;
  }
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    if (x[i] < held.lower[i]) held.lower[i] = x[i], changed = true;
    if (x[i] > held.upper[i]) held.upper[i] = x[i], changed = true;
  }
  return changed;
}

// qp_cascade._reached
bool reached(double value, double lower, double upper) {
  return (std::isfinite(lower) && std::abs(value - lower) <= ACTIVE * (1.0 + std::abs(lower))) ||
         (std::isfinite(upper) && std::abs(value - upper) <= ACTIVE * (1.0 + std::abs(upper)));
}

// qp_cascade.orthonormal_rows: an orthonormal basis (r x n) of the row space of M.
Matrix orthonormal_rows(const Matrix& M) {
  if (M.rows() == 0) return M;
  Eigen::JacobiSVD<Matrix> svd(M, Eigen::ComputeThinV);
  const Vector& s = svd.singularValues();
  const double scale = std::max(s.size() ? s[0] : 0.0, std::numeric_limits<double>::min());
  Eigen::Index k = 0;
  while (k < s.size() && s[k] > RANK_TOLERANCE * scale) ++k;
  return svd.matrixV().leftCols(k).transpose();
}

// qp_cascade._within (NaN fails)
bool within(const Matrix& C, const Vector& l, const Vector& u, const Vector& x) {
  const Vector Cx = C * x;
  return ((Cx.array() >= l.array()) && (Cx.array() <= u.array())).all();
}

// qp_cascade._proximal: the proximal steps of a least-violation QP in (x, v) from the
// feasible (x, v), p.g's first n entries the pull towards the anchor; the last solution.
Solution proximal(Problem& p, const Rows& rows, const ActiveSet* guess, const std::string& what,
                  Vector& x, Vector& v, int& steps, int& iterations) {
  const Eigen::Index n = x.size(), k = v.size();
  Vector anchor = x, point(n + k);
  double cost = INF;
  Solution solution;
  for (int step = 0; step < MAX_PROXIMAL_STEPS; ++step) {
    ++steps;
    p.g.head(n) = -REGULARIZATION * anchor;
    point << x, v;
    solve(p, rows, guess, point, what, solution);
    iterations += solution.iterations;
    x = solution.x.head(n);
    v = solution.x.tail(k);
    const double previous = cost;
    cost = 0.5 * v.squaredNorm();
    if (REGULARIZATION * abs_max(x - anchor) <= TOLERANCE * (1.0 + abs_max(v)) ||
        previous - cost <= TOLERANCE * (1.0 + cost))
      break;
    anchor = x;
    guess = &solution.active;
  }
  return solution;
}

// qp_cascade.soften (with soft_rows_problem): the least violation v* of the soft rows
// lower <= R x <= upper under the hard rows l <= C x <= u and E x = e, from `start`.
void soften(const Matrix& C, const Vector& l, const Vector& u, const Matrix& E, const Vector& e,
            const Matrix& R, const Vector& lower, const Vector& upper, const Vector& start,
            const ActiveSet* guess, const std::string& what, Vector& x, Vector& v,
            Solution& solution, int& steps, int& iterations) {
  const Eigen::Index m = C.rows(), n = C.cols(), k = R.rows();
  Matrix G = Matrix::Zero(m + k, n + k);
  G.topLeftCorner(m, n) = C;
  G.bottomLeftCorner(k, n) = R;
  G.bottomRightCorner(k, k) = -Matrix::Identity(k, k);
  Vector gl(m + k), gu(m + k);
  gl << l, lower;
  gu << u, upper;
  Rows rows;
  rows.make(G, gl, gu, Vector::Constant(n + k, -INF), Vector::Constant(n + k, INF));
  Problem p;
  p.H = Matrix::Zero(n + k, n + k);
  p.H.diagonal() << Vector::Constant(n, REGULARIZATION), Vector::Ones(k);
  p.A = Matrix::Zero(E.rows(), n + k);
  p.A.leftCols(n) = E;
  p.b = e;
  p.g = Vector::Zero(n + k);
  x = start;
  const Vector Rx = R * x;
  v = Rx - Rx.cwiseMax(lower).cwiseMin(upper);
  solution = proximal(p, rows, guess, what, x, v, steps, iterations);
}

// qp_cascade._hold_soft: the violated soft rows, and the others' bounds widened to R x.
void hold_soft(const Matrix& R, const Vector& lower, const Vector& upper, const Vector& x,
               const Vector& v, std::vector<char>& violated, Vector& kept_lower,
               Vector& kept_upper) {
  const Vector Rx = R * x;
  const Eigen::Index k = R.rows();
  violated.assign(static_cast<std::size_t>(k), 0);
  kept_lower.resize(k);
  kept_upper.resize(k);
  for (Eigen::Index i = 0; i < k; ++i) {
    const double finite = (std::isfinite(lower[i]) ? std::abs(lower[i]) : 0.0) +
                          (std::isfinite(upper[i]) ? std::abs(upper[i]) : 0.0);
    violated[i] = std::abs(v[i]) > VIOLATION * (1.0 + finite);
    kept_lower[i] = violated[i] ? -INF : std::min(lower[i], Rx[i]);
    kept_upper[i] = violated[i] ? INF : std::max(upper[i], Rx[i]);
  }
}

// qp_cascade.hold_bounds's violated coordinates: the rows of E (unit rows), their flags,
// and the bounds of the others widened to x.
void hold_bounds(const Vector& x, const Vector& slack, const Vector& lower, const Vector& upper,
                 Held& held, Matrix& E) {
  const Eigen::Index n = x.size();
  held.lower = lower;
  held.upper = upper;
  held.relaxed.assign(static_cast<std::size_t>(n), 0);
  std::vector<Eigen::Index> violated;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double finite = (std::isfinite(lower[i]) ? std::abs(lower[i]) : 0.0) +
                          (std::isfinite(upper[i]) ? std::abs(upper[i]) : 0.0);
    if (std::abs(slack[i]) > VIOLATION * (1.0 + finite)) {
      violated.push_back(i);
      held.relaxed[i] = 1;
      held.lower[i] = -INF;
      held.upper[i] = INF;
    } else {
      held.lower[i] = std::min(lower[i], x[i]);
      held.upper[i] = std::max(upper[i], x[i]);
    }
  }
  E = Matrix::Zero(static_cast<Eigen::Index>(violated.size()), n);
  for (std::size_t j = 0; j < violated.size(); ++j)
    E(static_cast<Eigen::Index>(j), violated[j]) = 1.0;
}

}  // namespace

void contact_rows(const Settings& s, const Vector& F0, const Matrix& F1, Matrix& R,
                  Vector& lower, Vector& upper) {
  const Eigen::Index n = F1.cols();
  const int count = s.contact_rows();
  R.resize(count, n);
  lower.resize(count);
  upper.resize(count);
  int row = 0;
  if (s.has_traction()) {
    const double face = s.traction_mu / std::sqrt(2.0);
    for (int wheel = 0; wheel < 2; ++wheel) {
      const int k = 4 + wheel;
      for (const int i : {wheel, 2 + wheel}) {
        for (const double sign : {1.0, -1.0}) {
          R.row(row) = sign * F1.row(i) - face * F1.row(k);
          upper[row] = face * F0[k] - sign * F0[i];
          lower[row] = -INF;
          ++row;
        }
      }
    }
  }
  if (s.has_normal()) {
    for (int k = 4; k < F0.size(); ++k) {
      R.row(row) = F1.row(k);
      lower[row] = s.min_normal - F0[k];
      upper[row] = INF;
      ++row;
    }
  }
}

void Cascade::reset(int n, int levels) {
  // the joint bounds, the levels, the regularization, the contact rows
  guesses_.assign(static_cast<std::size_t>(levels) + 3, ActiveSet());
  have_.assign(static_cast<std::size_t>(levels) + 3, 0);
  hint_ = Vector::Zero(n);
}

void Cascade::step(const Settings& s, const Matrix& H, const Vector& h, const Vector& q,
                   const Vector& nu, const Matrix& J, const Vector& target, const Vector& a0,
                   Outcome& out, const Vector* F0, const Matrix* F1) {
  const Eigen::Index n = H.rows();
  const int levels = static_cast<int>(s.level_rows.size());
  next_.resize(static_cast<std::size_t>(levels) + 3);  // entries kept (storage): next_have_ says
  next_have_.assign(static_cast<std::size_t>(levels) + 3, 0);
  const std::size_t contact_slot = static_cast<std::size_t>(levels) + 2;
  const bool contacts = s.has_contacts() && F0 != nullptr && F1 != nullptr;
  auto guess = [this](std::size_t i) { return have_[i] ? &guesses_[i] : nullptr; };
  int worst = 0, solves = 0, iterations = 0;
  // The step's terms in storage kept from step to step (per level where the sizes differ
  // from level to level): once the sizes have been seen, the step allocates nothing.
  struct Level {
    Problem p;
    Matrix Jk, Jw, V, E;  // E, e: the rows held below this level ([E; V^T])
    Vector rk, sw, wr, c, e;
    Solution solution;
    std::string what;
  };
  struct Work {
    std::vector<Level> levels;  // the task levels, then the regularization
    Matrix I, Q, P, cost_matrix;
    Vector lower, upper, l, u, x, tau, Cx, anchor, product, difference, raw;
    Held held;
  };
  Work& work = local<Work>();
  if (work.levels.size() < static_cast<std::size_t>(levels) + 1)
    work.levels.resize(static_cast<std::size_t>(levels) + 1);
  // the bounds (TaskSpaceQP.bounds)
  Vector& lower = work.lower;
  Vector& upper = work.upper;
  lower.resize(n);
  upper.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double qi = std::isfinite(s.position_lower[i]) || std::isfinite(s.position_upper[i])
                          ? q[s.position_index[i]] : 0.0;
    joint_bounds(qi, nu[i], s.position_lower[i], s.position_upper[i], s.velocity_limits[i],
                 s.max_acceleration[i], s.dt, lower[i], upper[i]);
  }
  const Vector& tl = s.torque_lower;
  const Vector& tu = s.torque_upper;
  // torque_rows
  Vector& l = work.l;
  Vector& u = work.u;
  l = tl - h;
  u = tu - h;
  // _joint_level: feasible_point, else relax_bounds and hold_bounds
  Held& held = work.held;
  held.E.resize(0, n);
  held.e.resize(0);
  held.relaxed.assign(n, 0);
  Vector& x = work.x;
  out.bound_slack.setZero(n);
  // the contact rows (_contact_level, _joint_level_with_contacts)
  Matrix R, C_rows;
  Vector contact_lower, contact_upper;
  std::vector<char> soft_violated;
  out.contact_slack.resize(0);
  if (contacts) {
    contact_rows(s, *F0, *F1, R, contact_lower, contact_upper);
    const Eigen::Index k = R.rows();
    // _contact_level: a candidate that meets the torque and contact rows, else soften
    Eigen::PartialPivLU<Matrix> lu(H);
    const Vector start = lu.solve(Vector(h.cwiseMax(tl).cwiseMin(tu) - h));
    Vector soft_x, soft_lower = contact_lower, soft_upper = contact_upper;
    out.contact_slack = Vector::Zero(k);
    soft_violated.assign(static_cast<std::size_t>(k), 0);
    bool met = false;
    for (int c = 0; c < 3 && !met; ++c) {
      soft_x = c == 0 ? Vector(Vector::Zero(n)) : (c == 1 ? hint_ : start);
      met = within(H, l, u, soft_x) && within(R, contact_lower, contact_upper, soft_x);
    }
    if (!met) {
      Vector v;
      Solution solution;
      soften(H, l, u, Matrix(0, n), Vector(0), R, contact_lower, contact_upper, start,
             guess(contact_slot), "contact rows (relaxed)", soft_x, v, solution, solves,
             iterations);
      worst = std::max(worst, solution.path);
      next_[contact_slot] = solution.active;
      next_have_[contact_slot] = 1;
      out.contact_slack = v;
      hold_soft(R, contact_lower, contact_upper, soft_x, v, soft_violated, soft_lower,
                soft_upper);
    }
    // _joint_level_with_contacts: the hard rows [Hbar; R], the given-up contact rows held
    C_rows.resize(n + k, n);
    C_rows << H, R;
    Vector cl(n + k), cu(n + k);
    cl << l, soft_lower;
    cu << u, soft_upper;
    l.swap(cl);
    u.swap(cu);
    Eigen::Index given_up = 0;
    for (const char v : soft_violated) given_up += v;
    Matrix violated_rows(given_up, n);
    for (Eigen::Index i = 0, j = 0; i < k; ++i)
      if (soft_violated[i]) violated_rows.row(j++) = R.row(i);
    const Matrix E = orthonormal_rows(violated_rows);
    const Vector e = E * soft_x;
    bool done = false;
    const int candidates = E.rows() == 0 ? 3 : 1;
    for (int c = 0; c < candidates && !done; ++c) {
      const Vector candidate = c == 0 ? soft_x : (c == 1 ? Vector(Vector::Zero(n)) : hint_);
      x = candidate.cwiseMax(lower).cwiseMin(upper);
      done = (E.rows() == 0 || (x.array() == candidate.array()).all()) &&
             within(C_rows, l, u, x);
    }
    if (done) {
      held.E = E;
      held.e = e;
      held.lower = lower;
      held.upper = upper;
    } else {
      std::vector<Eigen::Index> bounded;
      for (Eigen::Index i = 0; i < n; ++i)
        if (std::isfinite(lower[i]) || std::isfinite(upper[i])) bounded.push_back(i);
      const Eigen::Index kb = static_cast<Eigen::Index>(bounded.size());
      Matrix Rb = Matrix::Zero(kb, n);
      Vector bl(kb), bu(kb);
      for (Eigen::Index j = 0; j < kb; ++j)
        Rb(j, bounded[j]) = 1.0, bl[j] = lower[bounded[j]], bu[j] = upper[bounded[j]];
      Vector w;
      Solution solution;
      soften(C_rows, l, u, E, e, Rb, bl, bu, soft_x, guess(0), "joint bounds (relaxed)", x, w,
             solution, solves, iterations);
      worst = std::max(worst, solution.path);
      next_[0] = solution.active;
      next_have_[0] = 1;
      for (Eigen::Index j = 0; j < kb; ++j) out.bound_slack[bounded[j]] = w[j];
      Matrix joints;
      hold_bounds(x, out.bound_slack, lower, upper, held, joints);
      Matrix stacked(E.rows() + joints.rows(), n);
      stacked << E, joints;
      held.E = orthonormal_rows(stacked);
      held.e = held.E * x;
    }
  }
  bool found = contacts;
  Vector& tau = work.tau;
  for (int c = 0; c < 2 && !found; ++c) {
    if (c == 0) x.setZero(n);
    else x = hint_;
    x = x.cwiseMax(lower).cwiseMin(upper);
    tau.noalias() = H * x;
    tau += h;
    found = ((tau.array() >= tl.array()) && (tau.array() <= tu.array())).all();
  }
  if (contacts) {  // held above
  } else if (found) {
    held.lower = lower;
    held.upper = upper;
  } else {  // relax_bounds
    std::vector<Eigen::Index> bounded;
    for (Eigen::Index i = 0; i < n; ++i)
      if (std::isfinite(lower[i]) || std::isfinite(upper[i])) bounded.push_back(i);
    const Eigen::Index k = static_cast<Eigen::Index>(bounded.size());
    Eigen::PartialPivLU<Matrix> lu(H);
    x = lu.solve(Vector(h.cwiseMax(tl).cwiseMin(tu) - h));
    Vector v(k);
    for (Eigen::Index j = 0; j < k; ++j) {
      const double xi = x[bounded[j]];
      v[j] = xi - std::min(std::max(xi, lower[bounded[j]]), upper[bounded[j]]);
    }
    Matrix C = Matrix::Zero(n + k, n + k);
    C.topLeftCorner(n, n) = H;
    for (Eigen::Index j = 0; j < k; ++j) C(n + j, bounded[j]) = 1.0, C(n + j, n + j) = -1.0;
    Vector cl(n + k), cu(n + k), lb = Vector::Constant(n + k, -INF),
                                 ub = Vector::Constant(n + k, INF);
    for (Eigen::Index j = 0; j < k; ++j)
      cl[n + j] = lower[bounded[j]], cu[n + j] = upper[bounded[j]];
    cl.head(n) = l;
    cu.head(n) = u;
    Rows rows;
    rows.make(C, cl, cu, lb, ub);
    Problem p;
    p.H = Matrix::Zero(n + k, n + k);
    p.H.diagonal() << Vector::Constant(n, REGULARIZATION), Vector::Ones(k);
    p.A.resize(0, n + k);
    p.b.resize(0);
    p.g = Vector::Zero(n + k);
    const Solution solution =
        proximal(p, rows, guess(0), "joint bounds (relaxed)", x, v, solves, iterations);
    worst = std::max(worst, solution.path);
    next_[0] = solution.active;
    next_have_[0] = 1;
    for (Eigen::Index j = 0; j < k; ++j) out.bound_slack[bounded[j]] = v[j];
    hold_bounds(x, out.bound_slack, lower, upper, held, held.E);
    held.e = held.E * x;  // unit rows: the violated coordinates of x
  }
  const Matrix& C = contacts ? C_rows : H;
  widen(held, C, l, u, x, work.Cx);
  Rows& shared = shared_;  // reused from step to step (its storage, not its contents)
  shared.make(C, l, u, held.lower, held.upper);
  Matrix& I = work.I;
  if (I.rows() != n) I = Matrix::Identity(n, n);
  // the rows held so far (qp_cascade.Held's E and e): the joint level's, then each level's
  // own storage with its directions appended (hold_task)
  const Matrix* E = &held.E;
  const Vector* e = &held.e;
  for (int index = 0; index < levels; ++index) {
    if (E->rows() >= n) break;
    Level& level = work.levels[static_cast<std::size_t>(index)];
    Problem& p = level.p;
    Solution& solution = level.solution;
    // the level's rows (TaskSpaceQP.task_levels) and terms (level_terms)
    const auto& rows = s.level_rows[static_cast<std::size_t>(index)];
    const Vector& w = s.level_weights[static_cast<std::size_t>(index)];
    const Eigen::Index r = static_cast<Eigen::Index>(rows.size());
    Matrix& Jk = level.Jk;
    Vector& rk = level.rk;
    Jk.resize(r, n);
    rk.resize(r);
    for (Eigen::Index i = 0; i < r; ++i) Jk.row(i) = J.row(rows[i]), rk[i] = target[rows[i]];
    level.sw = w.cwiseSqrt();
    Matrix& Jw = level.Jw;
    Jw = level.sw.asDiagonal() * Jk;
    Matrix& V = level.V;
    task_directions(Jw, *E, V, static_cast<std::size_t>(index));
    Matrix& Q = work.Q;
    Q.noalias() = Jw.transpose() * Jw;
    Vector& c = level.c;
    level.wr = w.cwiseProduct(rk);
    c.noalias() = Jk.transpose() * level.wr;
    c = -c;
    const double epsilon = REGULARIZATION * std::max(1.0, Jw.squaredNorm());
    Matrix& P = work.P;
    P = I;
    P.noalias() -= V * V.transpose();
    if (E->rows()) P.noalias() -= E->transpose() * *E;
    work.cost_matrix = Q + epsilon * P;
    p.H = 0.5 * (work.cost_matrix + work.cost_matrix.transpose());
    p.A = *E;
    p.b = *e;
    // solve_task_level: proximal steps
    Vector& anchor = work.anchor;
    anchor = x;
    double cost = INF;
    const double constant = 0.5 * rk.dot(level.wr);
    const ActiveSet* g = guess(1 + index);
    if (level.what.empty()) level.what = "task level " + std::to_string(index);
    for (int step = 0; step < MAX_PROXIMAL_STEPS; ++step) {
      ++solves;
      work.product.noalias() = P * anchor;
      p.g = c - epsilon * work.product;
      solve(p, shared, g, anchor, level.what, solution);
      iterations += solution.iterations;
      x = solution.x;
      work.difference = x - anchor;
      work.product.noalias() = P * work.difference;
      const double pull = epsilon * abs_max(work.product);
      work.product.noalias() = Q * x;
      const double scale = 1.0 + abs_max(c) + abs_max(work.product);
      const double previous = cost;
      cost = 0.5 * x.dot(work.product) + c.dot(x) + constant;
      if (pull <= TOLERANCE * scale || previous - cost <= TOLERANCE * (1.0 + std::abs(cost)))
        break;
      anchor = x;
      g = &solution.active;
    }
    worst = std::max(worst, solution.path);
    next_[1 + index] = solution.active;
    next_have_[1 + index] = 1;
    // hold_task
    if (V.cols()) {
      const Eigen::Index held_rows = E->rows(), k = V.cols();
      level.E.resize(held_rows + k, n);
      level.E.topRows(held_rows) = *E;
      level.E.bottomRows(k) = V.transpose();
      level.e.resize(held_rows + k);
      level.e.head(held_rows) = *e;
      level.e.tail(k).noalias() = V.transpose() * x;
      E = &level.E;
      e = &level.e;
    }
    if (widen(held, C, l, u, x, work.Cx)) shared.make(C, l, u, held.lower, held.upper);
  }
  Solution& last = work.levels[static_cast<std::size_t>(levels)].solution;
  if (E->rows() < n) {  // regularization_problem
    static const std::string what = "regularization level";
    Problem& p = work.levels[static_cast<std::size_t>(levels)].p;
    p.H = 0.5 * (H + H.transpose());
    p.g.noalias() = H * a0;
    p.g = -p.g;
    p.A = *E;
    p.b = *e;
    ++solves;
    solve(p, shared, guess(1 + levels), x, what, last);
    iterations += last.iterations;
    worst = std::max(worst, last.path);
    x = last.x;
    next_[1 + levels] = last.active;
    next_have_[1 + levels] = 1;
  }
  // the record (_record)
  out.residuals.resize(levels);
  for (int index = 0; index < levels; ++index) {
    const auto& rows = s.level_rows[static_cast<std::size_t>(index)];
    const Vector& w = s.level_weights[static_cast<std::size_t>(index)];
    double sum = 0.0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const double d = std::sqrt(w[static_cast<Eigen::Index>(i)]) *
                       (J.row(rows[i]).dot(x) - target[rows[i]]);
      sum += d * d;
    }
    out.residuals[index] = std::sqrt(sum);
  }
  Vector& raw = work.raw;
  raw.noalias() = H * x;
  raw += h;
  out.tau = raw.cwiseMax(tl).cwiseMin(tu);
  out.clipped = 0.0;
  for (Eigen::Index i = 0; i < n; ++i)
    out.clipped = std::max(out.clipped, std::abs(out.tau[i] - raw[i]));
  out.active_torque.assign(n, 0);
  out.active_joint.assign(n, 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    out.active_torque[i] = reached(raw[i], tl[i], tu[i]);
    out.active_joint[i] = reached(x[i], lower[i], upper[i]) || held.relaxed[i];
  }
  out.active_contact.assign(static_cast<std::size_t>(R.rows()), 0);
  if (contacts) {
    const Vector Rx = R * x;
    for (Eigen::Index i = 0; i < R.rows(); ++i)
      out.active_contact[i] = reached(Rx[i], contact_lower[i], contact_upper[i]) ||
                              soft_violated[i];
  }
  out.nudot = x;
  out.path = worst;
  out.iterations = iterations;
  out.solves = solves;
  guesses_.swap(next_);
  have_.swap(next_have_);
  hint_ = x;
}

void Cascade::series(const Settings& s, const Outcome& o, int n, Vector& out) {
  const int levels = static_cast<int>(s.level_rows.size());
  out.resize(series_size(s, n));
  int torque = 0, joint = 0;
  for (int i = 0; i < n; ++i) torque += o.active_torque[i], joint += o.active_joint[i];
  int at = 0;
  out[at++] = torque;
  out[at++] = joint;
  for (int i = 0; i < n; ++i) out[at++] = o.active_torque[i];
  for (int i = 0; i < n; ++i) out[at++] = o.active_joint[i];
  out[at++] = o.bound_slack.norm();
  for (int i = 0; i < levels; ++i) out[at++] = o.residuals[i];
  out[at++] = o.iterations;
  out[at++] = o.solves;
  out[at++] = o.path;
  out[at++] = o.clipped;
  if (!s.has_contacts()) return;
  // TaskSpaceQP._observe_contacts: zeros until a step recorded the contact rows
  const bool recorded = static_cast<int>(o.active_contact.size()) == s.contact_rows();
  out[at++] = recorded ? o.contact_slack.norm() : 0.0;
  int row = 0;
  if (s.has_traction()) {
    for (int wheel = 0; wheel < 2; ++wheel) {
      bool any = false;
      for (int j = 0; j < 4; ++j) any |= recorded && o.active_contact[row + j];
      out[at++] = any;
      row += 4;
    }
  }
  if (s.has_normal())
    for (int k = 0; k < s.contacts(); ++k) out[at++] = recorded && o.active_contact[row + k];
}

}  // namespace wmm_native::qp
