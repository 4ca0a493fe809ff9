// The task stack (wmm.tasks): frame positions, orientations held or fixed, joint
// postures, concatenated into the task vector with its Jacobian and drift.
#pragma once

#include "robot.hpp"
#include "trajectories.hpp"

#include <vector>

namespace wmm_native {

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

  // Throws InvalidArgument unless every task fits `robot` and the trajectory gives the
  // stack's reference rows.
  Stack(std::vector<TaskSpec> specs, TrajectorySpec trajectory_spec, const Robot& robot);

  void reset();

  void compute(Kinematics& kin, const Vector& q, const Vector& nu, double t, Terms& out);
};

}  // namespace wmm_native
