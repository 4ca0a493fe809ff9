// The qp law's cascade (controllers.qp, qp_cascade, qp_solver, qp_bounds) in C++: the joint
// limits as viable acceleration bounds, one convex QP solved exactly from a guessed active
// set and certified by its KKT conditions, and the cascade of the torque bounds, the joint
// bounds, the task levels and the regularization. Each function names the Python one it
// mirrors. Built with ProxQP's headers (WMM_PROXQP, the default), every path of the
// Python's solve is here; without them, where the guessed active set fails, the primal
// active-set method from the level's feasible start answers, then the start itself (KEPT).
#pragma once

#include "linalg.hpp"

#include <string>
#include <vector>

namespace wmm_native::qp {

// controllers.qp_solver's constants and paths.
constexpr double TOLERANCE = 1e-9;
constexpr int MAX_CORRECTIONS = 10;
enum Path { GUESSED = 0, WARM = 1, PRIMAL = 2, COLD = 3, LOOSE = 4, KEPT = 5 };

// controllers.qp_bounds.joint_bounds: one coordinate's acceleration bounds, lower <= upper.
void joint_bounds(double q, double dq, double q_min, double q_max, double dq_max, double M,
                  double T, double& lower, double& upper);

// The rows [C; I] of a QP and their bounds (qp_solver.Rows).
struct Rows {
  Matrix G;
  Vector lo, hi, lo0, hi0, lo_scale, hi_scale;
  std::vector<char> has_lo, has_hi, pinned;
  void make(const Matrix& C, const Vector& l, const Vector& u, const Vector& lbox,
            const Vector& ubox);
  Eigen::Index size() const { return G.rows(); }
};

// min 1/2 x^T H x + g^T x s.t. A x = b and the rows (qp_solver.Problem).
struct Problem {
  Matrix H, A;
  Vector g, b;
};

// Per row of [C; I]: +1 held at its upper bound, -1 at its lower one, 0 free.
using ActiveSet = std::vector<signed char>;

struct Solution {
  Vector x, y, z;
  ActiveSet active;
  int path = GUESSED;
  int iterations = 0;  // ProxQP's
};

// qp_solver.kkt_residuals, all five at most `tolerance` (NaN fails).
bool kkt_satisfied(const Problem& p, const Rows& r, const Vector& x, const Vector& y,
                   const Vector& z, double tolerance = TOLERANCE);

// qp_solver.solve: the guess refined, ProxQP warm and cold with their polish, the primal
// active-set method from the feasible x0, ProxQP's loose answer, x0 kept; throws Failure
// ("controller-error") naming `what` when none applies.
Solution solve(const Problem& p, const Rows& r, const ActiveSet* guess, const Vector& x0,
               const std::string& what);

// The parameters of one qp law (wmm.specs.LawSpec's qp fields).
struct Settings {
  double dt = 1e-3;
  Vector torque_lower, torque_upper;                 // per nu entry (+-inf: none)
  std::vector<int> position_index;                   // idx_q per nu entry
  Vector position_lower, position_upper;             // per nu entry (+-inf: none)
  Vector velocity_limits, max_acceleration;          // per nu entry (inf: none)
  std::vector<std::vector<int>> level_rows;          // each level's task rows
  std::vector<Vector> level_weights;                 // their weights
};

// What a step records (controllers.qp.TaskSpaceQP.observe).
struct Outcome {
  Vector nudot, tau, bound_slack, residuals;
  double clipped = 0.0;
  std::vector<char> active_torque, active_joint;
  int path = 0, iterations = 0, solves = 0;
};

// controllers.qp_cascade.solve_cascade: the step's acceleration and torque. `guesses`
// (index 0 the joint bounds, 1 + k task level k, last the regularization) are read and
// replaced by this step's; `hint` is the previous step's nudot.
class Cascade {
 public:
  void reset(int n, int levels);
  void step(const Settings& s, const Matrix& H, const Vector& h, const Vector& q,
            const Vector& nu, const Matrix& J, const Vector& target, const Vector& a0,
            Outcome& out);
  // The record's series: [active counts (2), torque bound (n), joint bound (n), slack
  // (1 + levels), iterations, solves, status, clip].
  static int series_size(int n, int levels) { return 2 + 2 * n + 1 + levels + 4; }
  static void series(const Outcome& o, int n, int levels, Vector& out);

 private:
  std::vector<ActiveSet> guesses_, next_;
  std::vector<char> have_, next_have_;
  Vector hint_;
};

}  // namespace wmm_native::qp
