"""Replay of recorded torques, sample by sample."""

from __future__ import annotations

import numpy as np

from controllers.base import Controller
from wmm.dynamics.state import State
from wmm.exceptions import InvalidArgumentError


class TorqueReplay(Controller):
    """Returns the recorded ``tau[k]`` for the sample period ``[t_k, t_{k+1})`` containing t.

    With the zero-order-hold loop at the recording's period and start, this reproduces the
    recorded run.

    Args:
        t: Sample times ``(N,)`` [s], increasing.
        tau: Torques ``(N, nu_size)`` [N m]; ``tau[k]`` applies on ``[t_k, t_{k+1})``.
    """

    name = "replay"

    def __init__(self, t: np.ndarray, tau: np.ndarray) -> None:
        self.t = np.asarray(t, dtype=float)
        self.tau = np.asarray(tau, dtype=float)
        if self.t.ndim != 1 or self.tau.ndim != 2 or self.tau.shape[0] != self.t.size:
            raise InvalidArgumentError(
                f"tau: expected shape ({self.t.size}, nu_size) matching t, got {self.tau.shape}")
        if self.t.size < 1 or np.any(np.diff(self.t) <= 0):
            raise InvalidArgumentError("t: expected increasing sample times")
        self._tolerance = 1e-9 * max(1.0, float(np.abs(self.t).max()))

    def compute(self, t: float, state: State | None) -> np.ndarray:
        """Return the recorded torque held at time ``t`` (the state is not read)."""
        k = int(np.searchsorted(self.t, t + self._tolerance, side="right")) - 1
        if k < 0:
            raise InvalidArgumentError(f"t: {t} is before the recording starts ({self.t[0]})")
        return self.tau[k]

    def __call__(self, t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Return the recorded torque held at time ``t``; ``q`` and ``nu`` are not read."""
        return self.compute(float(t), None)
