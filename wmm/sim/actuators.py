"""The actuator seam: how commanded torques become the torques the plant receives.

:class:`ExactActuator`, the default, applies the command as it is; :class:`Motors` saturate
(at the URDF's effort limits or given ones), limit the torque rate and lag.
"""

from __future__ import annotations

import abc

import numpy as np

from wmm.model.limits import effort_limits


class Actuator(abc.ABC):
    """Turns the controller's commanded torques into applied ones, once per period."""

    def reset(self, steps: int, dt: float) -> None:  # noqa: B027 - optional hook
        """Prepare for a run of ``steps`` control periods of ``dt`` [s]."""

    def validate(self, steps: int, dt: float) -> None:  # noqa: B027 - optional hook
        """Refuse settings a run of ``steps`` periods of ``dt`` [s] cannot take.

        The loop calls it once before either loop starts.

        Raises:
            InvalidArgumentError: Naming the setting and its range.
        """

    @abc.abstractmethod
    def apply(self, k: int, tau: np.ndarray) -> np.ndarray:
        """Return the torques applied over period ``k`` for the command ``tau`` [N m]."""

    def native_spec(self) -> dict | None:
        """The native loop's fields of this actuator (``RunSpec``), or None if it has none."""
        return None

    @property
    def exact(self) -> bool:
        """Whether the applied torque is the command."""
        return False

    def checks(self) -> dict:
        """Return the actuator's run checks for the result's metadata."""
        return {}


class ExactActuator(Actuator):
    """The command, applied unchanged."""

    def apply(self, k: int, tau: np.ndarray) -> np.ndarray:
        """Return ``tau``."""
        return tau

    def native_spec(self) -> dict | None:
        """The native loop's exact actuator."""
        return {} if type(self) is ExactActuator else None

    @property
    def exact(self) -> bool:
        """True: the applied torque is the command."""
        return True


class Motors(Actuator):
    r"""Motors with saturation, and optionally a torque rate limit and a first-order lag.

    Per control period ``k`` of length ``dt``, from the command ``u_k``:

    .. math::

        y_k = y_{k-1} + (1 - e^{-dt/T})(u_k - y_{k-1})                  \text{(lag)}

        y_k \leftarrow y_{k-1} + \mathrm{clip}(y_k - y_{k-1}, \pm R\, dt) \text{(rate)}

        \tau_k = \mathrm{clip}(y_k, \pm \tau_{max})                      \text{(saturation)}

    Args:
        robot: The robot (for ``"urdf"`` limits and the torque size).
        effort_limit: None (no saturation), ``"urdf"`` (the model's effort limits) or limits
            [N m], one or one per independent velocity.
        rate_limit: Largest torque change [N m/s], or None.
        time_constant: Motor lag T [s], or None.

    Attributes:
        limits: The effort limits in ``nu`` order (inf where none).
        saturated_steps: Periods in which some torque was clipped to its limit.
    """

    def __init__(self, robot, effort_limit: object = None, rate_limit: float | None = None,
                 time_constant: float | None = None) -> None:
        from wmm._validation import check_positive

        self.size = robot.nu_size
        self.limits = (np.full(self.size, np.inf) if effort_limit is None
                       else effort_limits(robot, effort_limit))
        self.rate_limit = None if rate_limit is None else check_positive("rate_limit",
                                                                         rate_limit)
        self.time_constant = (None if time_constant is None
                              else check_positive("time_constant", time_constant))
        self.saturated_steps = 0
        self._previous: np.ndarray | None = None
        self._dt = 0.0

    def validate(self, steps: int, dt: float) -> None:
        """Refuse limits, a rate limit or a lag changed out of range since construction.

        Raises:
            InvalidArgumentError: Naming the setting.
        """
        from wmm._validation import check_positive
        from wmm.exceptions import InvalidArgumentError

        limits = np.asarray(self.limits, dtype=float)
        if limits.shape != (self.size,) or not (np.all(limits > 0) and (
                np.all(np.isfinite(limits)) or np.all(np.isinf(limits)))):
            raise InvalidArgumentError(f"effort_limit: expected {self.size} positive finite "
                                       f"limits (or none), got {self.limits!r}")
        for name, value in (("rate_limit", self.rate_limit),
                            ("time_constant", self.time_constant)):
            if value is not None:
                check_positive(name, value)

    def reset(self, steps: int, dt: float) -> None:
        """Start from zero torque, with the period ``dt``."""
        self._previous, self._dt, self.saturated_steps = None, dt, 0

    def apply(self, k: int, tau: np.ndarray) -> np.ndarray:
        """Return the applied torques for the command ``tau`` over period ``k``."""
        y = tau
        previous = self._previous
        if previous is not None:
            if self.time_constant is not None:
                y = previous + (1.0 - np.exp(-self._dt / self.time_constant)) * (y - previous)
            if self.rate_limit is not None:
                step = self.rate_limit * self._dt
                y = previous + np.clip(y - previous, -step, step)
        elif self.time_constant is not None:
            y = (1.0 - np.exp(-self._dt / self.time_constant)) * y  # from rest
        applied = np.clip(y, -self.limits, self.limits)
        if np.any(applied != y):
            self.saturated_steps += 1
        self._previous = applied
        return applied

    def native_spec(self) -> dict | None:
        """The native loop's fields: the limits (1e300 for none), rate limit and lag."""
        if type(self) is not Motors:
            return None
        spec: dict = {"rate_limit": self.rate_limit or 0.0, "lag": self.time_constant or 0.0}
        if np.any(np.isfinite(self.limits)):
            spec["limits"] = np.where(np.isfinite(self.limits), self.limits, 1e300)
        return spec

    def checks(self) -> dict:
        """The time spent in saturation [s] and the limits."""
        return {"saturation_time": self.saturated_steps * self._dt,
                "effort_limits": [float(x) for x in self.limits]}
