// The engine's parts (Engine::Impl), for engine.cpp and bench.cpp.
#pragma once

#include "engine.hpp"
#include "laws.hpp"
#include "plant.hpp"
#include "robot.hpp"
#include "tasks.hpp"

namespace wmm_native {

struct Engine::Impl {
  Robot controller, plant_robot;
  Stack stack, truth_stack;  // the controller's tasks on its model, and on the plant's
  Law law;
  Kinematics kin, truth_kin;
  Dynamics dyn;
  Plant plant;
  Terms terms, truth_terms;

  Impl(const ModelSpec& c, const ModelSpec& p, std::vector<TaskSpec> tasks,
       TrajectorySpec trajectory, LawSpec law_spec);
};

}  // namespace wmm_native
