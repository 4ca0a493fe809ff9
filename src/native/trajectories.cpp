// See trajectories.hpp.
#include "trajectories.hpp"

#include <algorithm>
#include <cmath>

namespace wmm_native {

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

Trajectory::Trajectory(TrajectorySpec s) : spec(std::move(s)) {
  const int n = spec.kind == TrajectoryKind::none ? 0 : static_cast<int>(spec.a.size());
  ref.xd.resize(n);
  ref.xd_dot.resize(n);
  ref.xd_ddot.resize(n);
}

const Reference& Trajectory::operator()(double t) {
  const auto& p = spec;
  if (p.kind == TrajectoryKind::line) {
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
  } else if (p.kind == TrajectoryKind::circle) {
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
  } else if (p.kind == TrajectoryKind::figure_eight) {
    const double w = p.w;
    const double s1 = std::sin(w * t), c1 = std::cos(w * t);
    const double s2 = std::sin(2 * w * t), c2 = std::cos(2 * w * t);
    ref.xd = p.a + p.b * s1 + p.c * s2;
    ref.xd_dot = p.b * (w * c1) + p.c * (2 * w * c2);
    ref.xd_ddot = p.b * (-w * w * s1) + p.c * (-4 * w * w * s2);
  } else if (p.kind == TrajectoryKind::spline) {
    const Eigen::Index last = p.breaks.size() - 1;
    if (t < p.breaks[0]) {
      ref.xd = p.a + p.c * (t - p.breaks[0]);
      ref.xd_dot = p.c;
      ref.xd_ddot.setZero();
    } else if (t > p.breaks[last]) {
      ref.xd = p.b + p.d * (t - p.breaks[last]);
      ref.xd_dot = p.d;
      ref.xd_ddot.setZero();
    } else {
      const double* begin = p.breaks.data();
      const Eigen::Index i = std::min<Eigen::Index>(
          std::upper_bound(begin, begin + last + 1, t) - begin - 1, last - 1);
      const double s = t - p.breaks[i];
      const auto c0 = p.coefficients.row(4 * i).transpose();
      const auto c1 = p.coefficients.row(4 * i + 1).transpose();
      const auto c2 = p.coefficients.row(4 * i + 2).transpose();
      const auto c3 = p.coefficients.row(4 * i + 3).transpose();
      ref.xd = ((c0 * s + c1) * s + c2) * s + c3;
      ref.xd_dot = (3.0 * c0 * s + 2.0 * c1) * s + c2;
      ref.xd_ddot = 6.0 * c0 * s + 2.0 * c1;
    }
  }
  return ref;
}

}  // namespace wmm_native
