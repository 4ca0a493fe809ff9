"""The closed loop and its parts: plants, sensors, actuators, disturbances, mismatch.

The loop owns time and calls controller, actuator, plant and sensor in that order, once per
period; the native core (:mod:`wmm.sim.native`) runs the same loop in C++.
"""

from wmm.sim.loop import DivergenceLimits, simulate

__all__ = ["DivergenceLimits", "simulate"]
