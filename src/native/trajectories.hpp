// The references of wmm.trajectories (PaperLine, Circle, FigureEight, Spline) with their exact
// derivatives, from their precomputed constants.
#pragma once

#include "specs.hpp"

namespace wmm_native {

struct Reference {
  Vector xd, xd_dot, xd_ddot;
};

// wmm.trajectories._ramped_time
void ramped_time(double t, double ramp, double& s, double& s_dot, double& s_ddot);

struct Trajectory {
  TrajectorySpec spec;
  Reference ref;

  explicit Trajectory(TrajectorySpec s);

  // The number of rows it gives (0 for none).
  int dim() const { return static_cast<int>(ref.xd.size()); }

  // wmm.trajectories.PaperLine / Circle / FigureEight / Spline .__call__
  const Reference& operator()(double t);
};

}  // namespace wmm_native
