"""The sensor seam: what the controller sees of the true state.

A sensor turns the plant's true ``(q, nu)`` at time ``t`` into the measured ``(q, nu)`` the
controller receives. :class:`ExactSensor`, the default, passes the truth through;
:class:`RobotSensor` adds noise, encoder quantization and a delay of whole periods.
"""

from __future__ import annotations

import abc

import numpy as np


class Sensor(abc.ABC):
    """Turns the true state into the measured one, once per control period."""

    def reset(self, steps: int, dt: float) -> None:  # noqa: B027 - optional hook
        """Prepare for a run of ``steps`` control periods of ``dt`` [s]."""

    def validate(self, steps: int, dt: float) -> None:  # noqa: B027 - optional hook
        """Refuse settings a run of ``steps`` periods of ``dt`` [s] cannot take.

        The loop calls it once before either loop starts.

        Raises:
            InvalidArgumentError: Naming the setting and its range.
        """

    @abc.abstractmethod
    def measure(self, k: int, q: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the measured ``(q, nu)`` at sample ``k`` from the true ones."""

    def native_spec(self) -> dict | None:
        """The native loop's fields of this sensor (``RunSpec``), or None if it has none.

        Called after :meth:`reset`, so that a noise drawn in Python is the one the core
        uses. A sensor of one's own (the default) returns None: its runs keep to Python.
        """
        return None

    @property
    def exact(self) -> bool:
        """Whether the measurement is the true state (the loop then records it once)."""
        return False

    def checks(self) -> dict:
        """Return the sensor's run checks for the result's metadata."""
        return {}


class ExactSensor(Sensor):
    """The true state, unchanged."""

    def measure(self, k: int, q: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(q, nu)`` as they are."""
        return q, nu

    def native_spec(self) -> dict | None:
        """The native loop's exact sensor."""
        return {"exact_sensor": True} if type(self) is ExactSensor else None

    @property
    def exact(self) -> bool:
        """True: the measurement is the truth."""
        return True


class RobotSensor(Sensor):
    r"""Noisy, quantized, delayed measurements, as a robot's encoders and localization give.

    At sample ``k`` the controller sees the true state of sample ``k - delay`` (the initial
    one before that), with

    .. math::

        q_m = \mathrm{quantize}(q \oplus n_q), \quad \nu_m = \mathrm{quantize}(\nu + n_\nu),
        \qquad n_q \sim \mathcal N(0, \sigma_q^2 I_{nv}), \; n_\nu \sim \mathcal N(0,
        \sigma_\nu^2 I),

    the position noise applied on the manifold (``pin.integrate``: platform position [m] and
    heading, joint and wheel angles [rad]). Quantization rounds the joint and wheel angles to
    the encoder resolution ``Q`` [rad] and the rates to ``Q / dt``, the resolution of an
    encoder difference. The noise is drawn once per run from ``seed``, before the run.

    Args:
        robot: The robot whose coordinates are measured.
        position_noise: sigma_q [m, rad], in ``[0, 1e300]`` (larger draws overflow).
        rate_noise: sigma_nu [rad/s, m/s], in ``[0, 1e300]``.
        quantization: Encoder resolution Q [rad]; 0 for none, else in ``[1e-12, 2 pi]``
            (at least one count per turn; finer ones overflow the count of an angle).
        delay: Measurement delay in control periods (an integer >= 0, at most the run's
            number of periods, checked when the run starts).
        seed: Seed of the noise.

    Raises:
        InvalidArgumentError: For a setting out of its range, naming it.
    """

    #: The largest noise level [m, rad, rad/s, m/s]: its draws stay finite.
    MAX_NOISE = 1e300
    #: The range of the encoder resolution [rad].
    QUANTIZATION_RANGE = (1e-12, 2 * np.pi)

    def __init__(self, robot, position_noise: float = 0.0, rate_noise: float = 0.0,
                 quantization: float = 0.0, delay: int = 0, seed: int = 0) -> None:
        from wmm.exceptions import InvalidArgumentError

        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise InvalidArgumentError(f"seed: expected an integer, got {seed!r}")
        self.robot = robot
        self.position_noise, self.rate_noise = position_noise, rate_noise
        self.quantization, self.delay = quantization, delay
        self._check()
        self.position_noise, self.rate_noise = float(position_noise), float(rate_noise)
        self.quantization, self.delay, self.seed = float(quantization), int(delay), int(seed)
        self._joints = [(robot.model.joints[j].idx_q, robot.model.joints[j].nq)
                        for j in range(2, robot.model.njoints)]
        self._history: list[tuple[np.ndarray, np.ndarray]] = []
        self.noise_q = np.zeros((0, robot.nv))
        self.noise_nu = np.zeros((0, robot.nu_size))
        self._dt = 0.0

    def _check(self) -> None:
        from wmm.exceptions import InvalidArgumentError

        for name in ("position_noise", "rate_noise"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.integer, np.floating))
                    and not isinstance(value, bool) and 0 <= value <= self.MAX_NOISE):
                raise InvalidArgumentError(f"{name}: expected a finite number in [0, "
                                           f"{self.MAX_NOISE:g}], got {value!r}")
        value = self.quantization
        low, high = self.QUANTIZATION_RANGE
        if not (isinstance(value, (int, float, np.integer, np.floating))
                and not isinstance(value, bool) and (value == 0 or low <= value <= high)):
            raise InvalidArgumentError(f"quantization: expected 0 (none) or an encoder "
                                       f"resolution in [{low:g}, {high:.6g}] rad, got "
                                       f"{value!r}")
        delay = self.delay
        if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
            raise InvalidArgumentError(f"delay: expected a whole number of control periods "
                                       f">= 0, got {delay!r}")

    def validate(self, steps: int, dt: float) -> None:
        """Refuse a delay longer than the run (and any setting changed out of its range).

        Raises:
            InvalidArgumentError: Naming the setting.
        """
        from wmm.exceptions import InvalidArgumentError

        self._check()
        if self.delay > steps:
            raise InvalidArgumentError(
                f"delay: {self.delay} control periods is longer than the run ({steps} periods "
                f"of {dt:g} s); expected at most {steps}")
        if self.quantization and not np.isfinite(self.quantization / dt):
            raise InvalidArgumentError(f"quantization: {self.quantization:g} rad over dt = "
                                       f"{dt:g} s overflows the rate resolution")

    def reset(self, steps: int, dt: float) -> None:
        """Draw the run's noise from the seed and empty the delay line."""
        rng = np.random.default_rng(self.seed)
        self.noise_q = rng.normal(size=(steps + 1, self.robot.nv)) * self.position_noise
        self.noise_nu = rng.normal(size=(steps + 1, self.robot.nu_size)) * self.rate_noise
        self._history, self._dt = [], dt

    def _quantized(self, q: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        step = self.quantization
        q = q.copy()
        for idx_q, nq in self._joints:
            if nq == 1:
                q[idx_q] = step * np.round(q[idx_q] / step)
            else:
                angle = step * np.round(np.arctan2(q[idx_q + 1], q[idx_q]) / step)
                q[idx_q:idx_q + 2] = np.cos(angle), np.sin(angle)
        rate_step = step / self._dt
        return q, rate_step * np.round(nu / rate_step)

    def measure(self, k: int, q: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the measurement the controller sees at sample ``k``."""
        import pinocchio as pin

        if self.position_noise:
            q = pin.integrate(self.robot.model, q, self.noise_q[k])
        if self.rate_noise:
            nu = nu + self.noise_nu[k]
        if self.quantization:
            q, nu = self._quantized(q, nu)
        self._history.append((q, nu))
        return self._history[max(0, len(self._history) - 1 - self.delay)]

    def native_spec(self) -> dict | None:
        """The native loop's fields: delay, resolution, and the noise drawn at reset."""
        if type(self) is not RobotSensor:
            return None
        spec: dict = {"exact_sensor": self.exact, "delay": self.delay,
                      "quantization": self.quantization}
        if self.position_noise:
            spec["noise_q"] = np.ascontiguousarray(self.noise_q)
        if self.rate_noise:
            spec["noise_nu"] = np.ascontiguousarray(self.noise_nu)
        return spec

    def checks(self) -> dict:
        """The sensor's settings, for the record."""
        return {"position_noise": self.position_noise, "rate_noise": self.rate_noise,
                "quantization": self.quantization, "delay": self.delay, "seed": self.seed}
