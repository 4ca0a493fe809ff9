"""Position tasks: a frame's position along world axes, and a planar point."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from wmm.exceptions import InvalidArgumentError
from wmm.trajectories import Reference

if TYPE_CHECKING:
    from wmm.dynamics.state import State
    from wmm.model.robot import MobileManipulator
from wmm.specs import TaskSpec
from wmm.tasks.task import Task, TaskTerms

_AXES = {"x": 0, "y": 1, "z": 2}


class FramePosition(Task):
    r"""A frame's world position, or some of its axes.

    .. math::

        e = p(q) - p_d(t), \quad J = J_{q,lin} S, \quad b = \dot J \nu - \ddot p_d

    with ``p`` the frame origin's world position [m] and the reference from the trajectory.

    Args:
        frame: Frame name.
        axes: World axes to track, in order, e.g. ``"xyz"`` or ``"xz"``.
        name: Label suffix (labels ``x_<name>``...); the frame name by default.
        title: Name for figures and tables.
        weight: Weight inside its priority level (positive; default 1).
        priority: Priority level, an integer >= 0 (0, the default, is the highest).
    """

    units = "m"
    _frame_index: int  # set when bound

    def __init__(self, frame: str, axes: str = "xyz", name: str | None = None,
                 title: str | None = None, *, weight: float = 1.0, priority: int = 0) -> None:
        super().__init__(name if name is not None else str(frame), title, weight=weight,
                         priority=priority)
        if (not isinstance(axes, str) or not axes or any(a not in _AXES for a in axes)
                or len(set(axes)) != len(axes)):
            raise InvalidArgumentError(f"{type(self).__name__}.axes: expected distinct letters "
                                       f"of 'xyz', got {axes!r}")
        self.frame, self.axes = frame, axes
        rows = [_AXES[a] for a in axes]
        contiguous = rows == list(range(rows[0], rows[0] + len(rows)))
        #: The axes' indices: a slice when contiguous (a view, not a copy).
        self.rows = slice(rows[0], rows[0] + len(rows)) if contiguous else np.array(rows)
        self.dim = self.reference_dim = len(axes)
        self.labels = tuple(f"{a}_{self.name}" for a in axes)

    def _resolve(self, robot: MobileManipulator) -> None:
        self._frame_index = self._frame_id(robot, self.frame)

    def compute(self, state: State, t: float, reference: Reference | None) -> TaskTerms:
        """Return the terms of the frame position against ``reference`` (see the class)."""
        rows, frame_id = self.rows, self._frame_index
        x = state.frame_position(frame_id)[rows]
        J = state.frame_jacobian(frame_id)[rows]
        assert reference is not None  # the stack gives a position task its rows
        xd, xd_dot, xd_ddot = reference
        return TaskTerms(x, xd, x - xd, J.dot(state.nu) - xd_dot, J,
                         state.frame_drift(frame_id)[rows] - xd_ddot)

    def native_spec(self) -> TaskSpec | None:
        """The native core's position rows: the frame and its world axes."""
        rows = self.rows
        axes = range(rows.start, rows.stop) if isinstance(rows, slice) else rows
        return TaskSpec("position", frame=self._frame_index, rows=tuple(int(r) for r in axes))

    def describe(self) -> dict:
        """Return a JSON-ready description, with the frame and axes."""
        return {**super().describe(), "frame": self.frame, "axes": self.axes}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.frame!r}, axes={self.axes!r})"


class PlanarPoint(FramePosition):
    """A frame's world ``x, y``: the paper's platform point C.

    Args:
        frame: Frame name.
        name: Label suffix; the frame name by default.
        title: Name for figures and tables.
        weight: Weight inside its priority level (positive; default 1).
        priority: Priority level, an integer >= 0 (0, the default, is the highest).
    """

    def __init__(self, frame: str, name: str | None = None, title: str | None = None, *,
                 weight: float = 1.0, priority: int = 0) -> None:
        super().__init__(frame, "xy", name, title, weight=weight, priority=priority)

    def __repr__(self) -> str:
        return f"PlanarPoint({self.frame!r})"
