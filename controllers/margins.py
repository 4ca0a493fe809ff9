r"""Loop transfers and stability margins of the laws, per task row, for stated gains.

With the model exact, every law makes each task row a double integrator driven by the
commanded task acceleration, ``eddot = u + d``. Broken at ``u``, the loops are

.. math::

    L_{CT}(s) = \frac{K_d s + K_p}{s^2} e^{-sT}, \qquad
    L_{I}(s) = \frac{(K_d + K_i) s^2 + (K_p + K_d K_i) s + K_p K_i}{s^3} e^{-sT},

the second for the integral law, and for the disturbance observer with ``K_i = K_O`` (its
first-order estimate of ``d`` closes the same loop). ``T`` is the delay of the loop: half a
period for the zero-order hold at ``dt``, plus any measurement delay. The adaptive law adds
a slow parameter loop to computed torque; its margins are computed torque's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq


class Margins(NamedTuple):
    """Stability margins of one loop.

    Attributes:
        crossover: Gain crossover frequency [rad/s].
        phase_margin: Phase margin [deg].
        delay_margin: Extra delay the loop tolerates [s].
        gain_margin: Gain margin [-] (inf without delay).
        phase_crossover: Where the phase is -180 deg [rad/s] (inf without delay).
    """

    crossover: float
    phase_margin: float
    delay_margin: float
    gain_margin: float
    phase_crossover: float


def loop_transfer(w: np.ndarray, kp: float, kd: float, ki: float = 0.0,
                  delay: float = 0.0) -> np.ndarray:
    """Return ``L(j w)`` of computed torque (``ki = 0``) or of the integral law."""
    s = 1j * np.asarray(w, dtype=float)
    if ki == 0.0:
        loop = (kd * s + kp) / s ** 2
    else:
        loop = ((kd + ki) * s ** 2 + (kp + kd * ki) * s + kp * ki) / s ** 3
    return loop * np.exp(-s * delay)


def _phase(w: float, kp: float, kd: float, ki: float, delay: float) -> float:
    """The unwrapped phase of L(j w) [rad]: the rational part's, minus w T."""
    numerator = (kd * 1j * w + kp) if ki == 0.0 else (
        (kd + ki) * (1j * w) ** 2 + (kp + kd * ki) * 1j * w + kp * ki)
    poles = 2 if ki == 0.0 else 3
    return float(np.angle(numerator) - poles * math.pi / 2 - w * delay)


def margins(kp: float, kd: float, ki: float = 0.0, delay: float = 0.0) -> Margins:
    """Return the margins of the loop of :func:`loop_transfer` (scalar gains)."""
    magnitude = lambda w: abs(loop_transfer(w, kp, kd, ki, 0.0)) - 1.0  # noqa: E731
    crossover = brentq(magnitude, 1e-6, 1e6, xtol=1e-14, rtol=1e-14)
    phase = _phase(crossover, kp, kd, ki, delay)
    phase_margin = math.degrees(math.pi + phase)
    delay_margin = (math.pi + phase) / crossover
    if delay == 0.0:
        return Margins(crossover, phase_margin, delay_margin, math.inf, math.inf)
    crossing = lambda w: _phase(w, kp, kd, ki, delay) + math.pi  # noqa: E731
    grid = np.geomspace(crossover, 1e7, 4000)
    values = np.array([crossing(w) for w in grid])
    index = int(np.flatnonzero(values < 0)[0])
    phase_crossover = brentq(crossing, grid[index - 1], grid[index], xtol=1e-12)
    gain_margin = 1.0 / abs(loop_transfer(phase_crossover, kp, kd, ki, delay))
    return Margins(crossover, phase_margin, delay_margin, float(gain_margin), phase_crossover)
