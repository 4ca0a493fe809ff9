"""How close a recorded run came to the URDF's joint limits.

A view of a :class:`~wmm.io.record.Record` and the robot's model: position, velocity and
effort of each independent joint relative to its limits, with every violation flagged.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from wmm.io.record import Record
    from wmm.model.robot import MobileManipulator


class LimitUsage(NamedTuple):
    """The largest use of one joint's limits over a run (1.0 = at the limit).

    Attributes:
        joint: Joint name.
        position: ``max |theta - mid| / half range`` (NaN for continuous joints).
        velocity: ``max |rate| / velocity limit``.
        effort: ``max |tau| / effort limit``.
    """

    joint: str
    position: float
    velocity: float
    effort: float

    @property
    def violated(self) -> bool:
        """Whether any limit was exceeded."""
        return any(value > 1.0 for value in (self.position, self.velocity, self.effort)
                   if not math.isnan(value))


def limit_usage(robot: MobileManipulator, result: Record) -> list[LimitUsage]:
    """Return the limit usage of every independent joint (wheels first, as in ``nu``).

    Over the samples the run recorded: a partial run's unfilled (NaN) rows are left out.
    """
    model = robot.model
    rows = []
    index_of = {int(v): i for i, v in enumerate(robot.independent_v)}
    for joint in model.joints[2:]:
        column = index_of[joint.idx_v]
        name = model.names[joint.id]
        rate = _peak(result.nu[:, column])
        torques = np.abs(result.tau[:, column])
        torques = torques[np.isfinite(torques)]
        effort = torques.max() if torques.size else math.nan
        position = math.nan
        if joint.nq == 1:
            lower = model.lowerPositionLimit[joint.idx_q]
            upper = model.upperPositionLimit[joint.idx_q]
            if np.isfinite(lower) and np.isfinite(upper) and upper > lower:
                offset = _peak(result.q_pin[:, joint.idx_q] - 0.5 * (lower + upper))
                position = float(offset / (0.5 * (upper - lower)))
        rows.append(LimitUsage(name, position, _ratio(rate, model.velocityLimit[joint.idx_v]),
                               _ratio(effort, model.effortLimit[joint.idx_v])))
    return sorted(rows, key=lambda row: index_of[model.joints[model.getJointId(row.joint)].idx_v])


def _peak(values: np.ndarray) -> float:
    """Largest ``|value|`` over the samples a run recorded (NaN rows are ones it did not)."""
    values = np.abs(values[~np.isnan(values)])
    return float(values.max()) if values.size else math.nan


def _ratio(value: float, limit: float) -> float:
    return float(value / limit) if np.isfinite(limit) and limit > 0 else math.nan


def limits_table(rows: list[LimitUsage]) -> str:
    """Format :func:`limit_usage` as a text table, violations marked."""
    lines = [f"{'joint':<20}{'position':>10}{'velocity':>10}{'effort':>10}  (1.0 = at the limit)"]
    for row in rows:
        cells = "".join(f"{'-' if math.isnan(v) else format(v, '.3f'):>10}"
                        for v in (row.position, row.velocity, row.effort))
        lines.append(f"{row.joint:<20}{cells}  {'VIOLATED' if row.violated else ''}")
    return "\n".join(lines)


def qp_table(result: Record, joints: list[str]) -> str | None:
    """A ``qp`` run's bounds: the time each coordinate spent at each bound, and the slacks.

    Reads the law's series (``qp_torque_bound``, ``qp_joint_bound``, ``qp_slack``,
    ``qp_status``); None for a run without them. ``joints`` names the ``nu`` entries.
    """
    series = result.series
    if "qp_torque_bound" not in series:
        return None
    dt = float(result.t[1] - result.t[0]) if len(result.t) > 1 else 0.0
    torque = np.nan_to_num(np.asarray(series["qp_torque_bound"]))
    joint = np.nan_to_num(np.asarray(series["qp_joint_bound"]))
    lines = [f"{'qp: time at a bound':<20}{'torque':>10}{'joint':>10}  [s]"]
    for i, name in enumerate(joints):
        lines.append(f"{name:<20}{torque[:, i].sum() * dt:>10.3f}{joint[:, i].sum() * dt:>10.3f}")
    slack = np.asarray(series["qp_slack"])
    largest = np.nanmax(np.abs(slack), axis=0) if np.isfinite(slack).any() else slack[0]
    levels = ", ".join(f"level {k} {v:.3g}" for k, v in enumerate(largest[1:]))
    status = np.asarray(series["qp_status"])
    unexact = int(np.count_nonzero(np.nan_to_num(status) >= 4))
    lines.append(f"qp: largest slack: joint bounds {largest[0]:.3g} rad/s^2, {levels} "
                 f"(weighted task residuals); steps not solved exactly: {unexact}")
    lines.extend(_contact_lines(series, dt))
    return "\n".join(lines)


def _contact_lines(series: dict, dt: float) -> list[str]:
    """The qp law's contact rows (``traction_mu``, ``min_normal``): time at them, slack."""
    parts = []
    for key, what, names in (("qp_traction_bound", "traction", ("right wheel", "left wheel")),
                             ("qp_normal_bound", "normal", ())):
        if key not in series:
            continue
        active = np.nan_to_num(np.asarray(series[key]))
        labels = names or ("right wheel", "left wheel",
                           *(f"caster {k}" for k in range(active.shape[1] - 2)))
        parts.append(f"{what} " + ", ".join(f"{label} {active[:, i].sum() * dt:.3f}"
                                            for i, label in enumerate(labels)))
    if not parts:
        return []
    slack = np.nan_to_num(np.asarray(series.get("qp_contact_slack", np.zeros(1))))
    return [f"qp: time at a contact bound [s]: {'; '.join(parts)}; largest contact slack "
            f"{float(np.max(slack, initial=0.0)):.3g} N"]
