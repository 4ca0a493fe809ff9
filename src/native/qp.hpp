// The qp law's cascade (controllers.qp, qp_cascade, qp_solver, qp_bounds) in C++: the joint
// limits as viable acceleration bounds, one convex QP solved exactly from a guessed active
// set and certified by its KKT conditions, and the cascade of the torque bounds, the joint
// bounds, the task levels and the regularization. Each function names the Python one it
// mirrors. Built with ProxQP's headers (WMM_PROXQP, the default), every path of the
// Python's solve is here; without them, where the guessed active set fails, the primal
// active-set method from the level's feasible start answers, then the start itself (KEPT).
#pragma once

#include "linalg.hpp"

#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace wmm_native::qp {

// controllers.qp_solver's constants and paths.
constexpr double TOLERANCE = 1e-9;
constexpr int MAX_CORRECTIONS = 10;
enum Path { GUESSED = 0, PRIMAL = 1, WARM = 2, COLD = 3, LOOSE = 4, KEPT = 5 };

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

// qp_solver.solve: the guess refined, the primal active-set method from the feasible x0,
// ProxQP warm (with its polish, then the primal method ranked by its multipliers) and cold,
// ProxQP's loose answer, x0 kept; throws Failure ("controller-error") naming `what` when none
// applies.
Solution solve(const Problem& p, const Rows& r, const ActiveSet* guess, const Vector& x0,
               const std::string& what);
// The same into `s`, reusing its storage; `guess` may be &s.active, `x0` must not be s.x.
void solve(const Problem& p, const Rows& r, const ActiveSet* guess, const Vector& x0,
           const std::string& what, Solution& s);

// The parameters of one qp law (wmm.specs.LawSpec's qp fields).
struct Settings {
  double dt = 1e-3;
  Vector torque_lower, torque_upper;                 // per nu entry (+-inf: none)
  std::vector<int> position_index;                   // idx_q per nu entry
  Vector position_lower, position_upper;             // per nu entry (+-inf: none)
  Vector velocity_limits, max_acceleration;          // per nu entry (inf: none)
  std::vector<std::vector<int>> level_rows;          // each level's task rows
  std::vector<Vector> level_weights;                 // their weights
  // the contact rows (controllers.qp.contact_rows): the friction pyramids of traction_mu and
  // the normal-force floor min_normal (NaN: none), on the forces contact_map W, W the ground
  // wrench at P (wmm.dynamics.contacts.contact_force_map)
  double traction_mu = std::numeric_limits<double>::quiet_NaN();
  double min_normal = std::numeric_limits<double>::quiet_NaN();
  Matrix contact_map;  // (4 + contacts) x 6, empty without contact rows
  bool has_traction() const { return !std::isnan(traction_mu); }
  bool has_normal() const { return !std::isnan(min_normal); }
  bool has_contacts() const { return has_traction() || has_normal(); }
  int contacts() const { return static_cast<int>(contact_map.rows()) - 4; }
  // The number of contact rows: 8 traction rows, then one per contact.
  int contact_rows() const { return (has_traction() ? 8 : 0) + (has_normal() ? contacts() : 0); }
};

// controllers.qp.contact_rows: lower <= R x <= upper from the forces F0 + F1 x.
void contact_rows(const Settings& s, const Vector& F0, const Matrix& F1, Matrix& R,
                  Vector& lower, Vector& upper);

// What a step records (controllers.qp.TaskSpaceQP.observe).
struct Outcome {
  Vector nudot, tau, bound_slack, residuals;
  double clipped = 0.0;
  std::vector<char> active_torque, active_joint;
  int path = 0, iterations = 0, solves = 0;
  std::vector<char> active_contact;  // per contact row: reached or given up
  Vector contact_slack;              // w* per contact row [N]
};

// controllers.qp_cascade.solve_cascade: the step's acceleration and torque. `guesses`
// (index 0 the joint bounds, 1 + k task level k, last the regularization) are read and
// replaced by this step's; `hint` is the previous step's nudot.
class Cascade {
 public:
  void reset(int n, int levels);
  // With contact rows (s.has_contacts()), F0 and F1 are the contact forces F0 + F1 nudot.
  void step(const Settings& s, const Matrix& H, const Vector& h, const Vector& q,
            const Vector& nu, const Matrix& J, const Vector& target, const Vector& a0,
            Outcome& out, const Vector* F0 = nullptr, const Matrix* F1 = nullptr);
  // The record's series: [active counts (2), torque bound (n), joint bound (n), slack
  // (1 + levels), iterations, solves, status, clip], then with contact rows [contact slack,
  // traction bound per wheel (2, with traction), normal bound per contact (with a floor)].
  static int series_size(const Settings& s, int n) {
    const int levels = static_cast<int>(s.level_rows.size());
    return 2 + 2 * n + 1 + levels + 4 +
           (s.has_contacts() ? 1 + (s.has_traction() ? 2 : 0) +
                                   (s.has_normal() ? s.contacts() : 0)
                             : 0);
  }
  static void series(const Settings& s, const Outcome& o, int n, Vector& out);

 private:
  std::vector<ActiveSet> guesses_, next_;
  std::vector<char> have_, next_have_;
  Vector hint_;
  Rows shared_;  // the levels' rows [C; I], its storage kept from step to step
};

}  // namespace wmm_native::qp
