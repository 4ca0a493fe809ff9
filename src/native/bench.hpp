// The native core's timings, made and measured inside C++ (benchmarks/native.py): the
// engine's control step, forward dynamics and RK4 step over given states, and the floors
// they are reported against, the bare Pinocchio calls of the same work. Apart from the
// engine: they borrow its parts.
#pragma once

#include "engine.hpp"
#include "specs.hpp"

namespace wmm_native::bench {

// Each over the states in the rows of Q, NU (and TAU), `rounds` times, after a warm-up.
Timing time_step(Engine& engine, const RowMatrix& Q, const RowMatrix& NU, int rounds);
Timing time_step_floor(Engine& engine, const RowMatrix& Q, const RowMatrix& NU, int rounds);
Timing time_forward_dynamics(Engine& engine, const RowMatrix& Q, const RowMatrix& NU,
                             const RowMatrix& TAU, int rounds);
Timing time_forward_dynamics_floor(Engine& engine, const RowMatrix& Q, const RowMatrix& NU,
                                   int rounds);
Timing time_rk4(Engine& engine, const RowMatrix& Q, const RowMatrix& NU, const RowMatrix& TAU,
                int rounds);
Timing time_rk4_floor(Engine& engine, const RowMatrix& Q, const RowMatrix& NU, int rounds);
// The Pinocchio calls of a whole run, alone, along the states a run recorded [s].
double time_run_floor(Engine& engine, const RowMatrix& Q, const RowMatrix& NU);

}  // namespace wmm_native::bench
