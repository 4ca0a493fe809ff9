r"""Cubic splines through waypoints, with their exact derivatives; read from a CSV file."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from wmm.exceptions import InvalidArgumentError
from wmm.specs import TrajectorySpec
from wmm.trajectories.base import Reference, _freeze

Ends = Literal["clamped", "natural"]
_ENDS = ("clamped", "natural")


def _coefficients(times: np.ndarray, points: np.ndarray, ends: str) -> np.ndarray:
    """The cubic pieces' coefficients ``(pieces, 4, dim)``, highest power first.

    Raises:
        InvalidArgumentError: If they overflow float64.
    """
    from scipy.interpolate import CubicSpline

    with np.errstate(all="ignore"):  # an overflow is refused below, with its cause
        try:
            c = CubicSpline(times, points, bc_type=ends, axis=0).c  # (4, pieces, dim)
        except ValueError:  # slopes that overflow already
            c = None
    if c is None or not np.all(np.isfinite(c)):
        raise InvalidArgumentError(
            f"Spline: its coefficients overflow float64 (points up to "
            f"{float(np.abs(points).max()):.3g}, the closest times "
            f"{float(np.diff(times).min()):.3g} s apart); expected points and time steps "
            f"whose slopes are finite")
    return np.ascontiguousarray(np.transpose(c, (1, 0, 2)))


@dataclass(frozen=True, eq=False)
class Spline:
    r"""A cubic spline through ``points`` at ``times``: C2, with exact derivatives.

    On each interval ``[t_i, t_{i+1})``, with ``s = t - t_i``,

    .. math::

        x_d = c_{i0} s^3 + c_{i1} s^2 + c_{i2} s + c_{i3}, \quad
        \dot x_d = 3 c_{i0} s^2 + 2 c_{i1} s + c_{i2}, \quad
        \ddot x_d = 6 c_{i0} s + 2 c_{i1},

    the coefficients those of :class:`scipy.interpolate.CubicSpline` (continuous value,
    velocity and acceleration at every waypoint). The ends:

    - ``clamped`` (default): zero velocity at the first and the last waypoint; the reference
      starts and ends at rest, and holds the end points outside ``[t_0, t_n]`` (velocity
      continuous there, the acceleration steps to zero);
    - ``natural``: zero acceleration at both ends; outside ``[t_0, t_n]`` the reference goes
      on in a straight line at the end velocity (C2 everywhere).

    The native core evaluates the same coefficients (kind ``spline``), so a law with a spline
    stays on the native loop.

    Attributes:
        times: Waypoint times ``(n,)`` [s], strictly increasing, ``n >= 2``.
        points: Waypoints ``(n, dim)`` [m]: one column per row of the task stack it feeds.
        ends: ``clamped`` or ``natural``.
        columns: Names of the columns (from a CSV header), for messages.
    """

    times: np.ndarray
    points: np.ndarray
    ends: Ends = "clamped"
    columns: tuple[str, ...] = ()

    if TYPE_CHECKING:  # the constants __post_init__ stores (_freeze), not fields
        _breaks: np.ndarray = field(init=False)
        _coefficients: np.ndarray = field(init=False)
        _start: np.ndarray = field(init=False)
        _start_rate: np.ndarray = field(init=False)
        _end: np.ndarray = field(init=False)
        _end_rate: np.ndarray = field(init=False)
        _zero: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        try:
            times = np.array(self.times, dtype=float)
            points = np.array(self.points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"Spline: expected numbers for times and points: {exc}"
                                       ) from exc
        if points.ndim == 1:
            points = points[:, None]
        if times.ndim != 1 or times.size < 2:
            raise InvalidArgumentError(f"Spline.times: expected at least 2 times in a 1-D "
                                       f"array, got shape {times.shape}")
        if points.ndim != 2 or points.shape[0] != times.size or points.shape[1] == 0:
            raise InvalidArgumentError(f"Spline.points: expected shape ({times.size}, dim), "
                                       f"one row per time, got {points.shape}")
        if not np.all(np.isfinite(times)) or not np.all(np.isfinite(points)):
            raise InvalidArgumentError("Spline: expected finite times and points")
        steps = np.diff(times)
        if not np.all(steps > 0):
            i = int(np.flatnonzero(~(steps > 0))[0])
            raise InvalidArgumentError(
                f"Spline.times: expected strictly increasing times, got "
                f"{float(times[i + 1])!r} after {float(times[i])!r} (index {i + 1})")
        if self.ends not in _ENDS:
            raise InvalidArgumentError(f"Spline.ends: expected 'clamped' or 'natural', got "
                                       f"{self.ends!r}")
        columns = tuple(self.columns) or tuple(f"x{i}" for i in range(points.shape[1]))
        if len(columns) != points.shape[1]:
            raise InvalidArgumentError(f"Spline.columns: expected {points.shape[1]} names, got "
                                       f"{list(columns)}")
        times.flags.writeable = points.flags.writeable = False
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "columns", columns)
        coefficients = _coefficients(times, points, self.ends)  # pieces, 4, dim
        last, h = coefficients[-1], times[-1] - times[-2]
        _freeze(self, breaks=times, coefficients=coefficients,
                start=coefficients[0, 3].copy(), start_rate=coefficients[0, 2].copy(),
                end=((last[0] * h + last[1]) * h + last[2]) * h + last[3],
                end_rate=(3.0 * last[0] * h + 2.0 * last[1]) * h + last[2],
                zero=np.zeros(points.shape[1]))

    @property
    def dim(self) -> int:
        """The number of rows it gives."""
        return int(self.points.shape[1])

    @classmethod
    def from_csv(cls, path: str | Path, ends: Ends = "clamped") -> Spline:
        """Read waypoints from a CSV file: a header ``t, x, y[, z]`` then one row per waypoint.

        The first column is the time [s], strictly increasing; the others are the points'
        coordinates [m], one column per row of the task stack the spline feeds (named as
        the header names them; ``x, y`` for a planar point, ``x, y, z`` for a frame, five
        for the paper's stack). Blank lines and lines starting with ``#`` are skipped.

        Raises:
            InvalidArgumentError: The file cannot be read, or it is malformed: the message
                names the file, the line and the column.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as exc:
            raise InvalidArgumentError(f"Spline.from_csv: {str(path)!r}: cannot be read: "
                                       f"{getattr(exc, 'strerror', None) or exc}") from exc
        where = f"Spline.from_csv: {str(path)!r}"
        header: list[str] | None = None
        times: list[float] = []
        rows: list[list[float]] = []
        reader = csv.reader(text.splitlines())
        for fields in reader:
            line = reader.line_num
            if not fields or not "".join(fields).strip() or fields[0].lstrip().startswith("#"):
                continue
            fields = [f.strip() for f in fields]
            if header is None:
                header = _csv_header(f"{where}, line {line}", fields)
                continue
            values = _csv_values(f"{where}, line {line}", header, fields)
            if times and not values[0] > times[-1]:
                raise InvalidArgumentError(
                    f"{where}, line {line}, column 't': expected times that increase, got "
                    f"{values[0]!r} after {times[-1]!r}")
            times.append(values[0])
            rows.append(values[1:])
        if header is None:
            raise InvalidArgumentError(f"{where}: is empty; expected a header 't, x, y[, z]' "
                                       "and at least 2 waypoints")
        if len(times) < 2:
            raise InvalidArgumentError(f"{where}: has {len(times)} waypoint(s); a spline needs "
                                       "at least 2")
        return cls(np.array(times), np.array(rows), ends, tuple(header[1:]))

    def native_spec(self) -> TrajectorySpec:
        """The native core's spline: breaks, coefficients and the ends' values and rates."""
        pieces, _, dim = self._coefficients.shape
        return TrajectorySpec("spline", a=self._start, b=self._end, c=self._start_rate,
                              d=self._end_rate, breaks=self._breaks,
                              coefficients=self._coefficients.reshape(pieces * 4, dim))

    def __call__(self, t: float) -> Reference:
        """Return ``(xd, xd_dot, xd_ddot)`` at time ``t`` [s]."""
        breaks = self._breaks
        if t < breaks[0]:
            return self._start + self._start_rate * (t - breaks[0]), self._start_rate, self._zero
        if t > breaks[-1]:
            return self._end + self._end_rate * (t - breaks[-1]), self._end_rate, self._zero
        i = min(int(np.searchsorted(breaks, t, side="right")) - 1, breaks.size - 2)
        c0, c1, c2, c3 = self._coefficients[i]
        s = t - breaks[i]
        return (((c0 * s + c1) * s + c2) * s + c3, (3.0 * c0 * s + 2.0 * c1) * s + c2,
                6.0 * c0 * s + 2.0 * c1)

    def __repr__(self) -> str:
        return (f"Spline({self.times.size} waypoints over [{self.times[0]:g}, "
                f"{self.times[-1]:g}] s, columns {list(self.columns)}, ends={self.ends!r})")


def _csv_header(where: str, fields: list[str]) -> list[str]:
    if fields[0] != "t" or len(fields) < 2:
        raise InvalidArgumentError(f"{where}: expected a header 't, x, y[, z]' (the time first, "
                                   f"then at least one coordinate), got {', '.join(fields)!r}")
    if len(set(fields)) != len(fields) or not all(fields):
        raise InvalidArgumentError(f"{where}: expected distinct, non-empty column names, got "
                                   f"{fields}")
    return fields


def _csv_values(where: str, header: list[str], fields: list[str]) -> list[float]:
    if len(fields) != len(header):
        raise InvalidArgumentError(f"{where}: expected {len(header)} values "
                                   f"({', '.join(header)}), got {len(fields)}")
    values = []
    for name, value in zip(header, fields, strict=True):
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not math.isfinite(number):
            raise InvalidArgumentError(f"{where}, column {name!r}: expected a finite number, "
                                       f"got {value!r}")
        values.append(number)
    return values


__all__ = ["Ends", "Spline"]
