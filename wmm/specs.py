"""What a part tells the native core about itself: plain, frozen descriptions.

Each task, trajectory, law and loop part that the native core implements describes itself
through a public ``native_spec()`` method returning one of these (None: the core has no such
part, and the run keeps to the Python loop). :mod:`wmm.sim.native` turns them into the core's
typed structures (``wmm._native``); nothing reads a part's private fields. The fields mirror
``src/native/specs.hpp``; arrays are in the units of the part they describe.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

TaskKind = Literal["position", "orientation", "posture"]
TrajectoryKind = Literal["none", "line", "circle", "figure_eight", "spline"]
LawKind = Literal["computed_torque", "integral", "observer", "qp", "adaptive"]


@dataclass(frozen=True)
class TaskSpec:
    """One bound task's rows.

    Attributes:
        kind: ``position`` (some world axes of a frame's origin), ``orientation`` (some rows
            of a frame's rotation error) or ``posture`` (joint positions).
        frame: The frame's index (position, orientation).
        rows: The world axes of a position task, 0 to 2; the kept rows of an orientation's
            error (its frame's axes).
        held: Orientation: hold the first orientation (else ``target``).
        target: Orientation: the fixed desired rotation ``(3, 3)``.
        columns: Posture: each row's index in ``nu``.
        idx_q: Posture: each joint's index in ``q``.
        nq: Posture: each joint's number of ``q`` entries (1, or 2 for a cos/sin pair).
        wrap: Posture: whether each joint's error wraps to ``(-pi, pi]``.
        posture: Posture: the target positions [rad, m].
    """

    kind: TaskKind
    frame: int = -1
    rows: tuple[int, ...] = ()
    held: bool = True
    target: np.ndarray | None = None
    columns: tuple[int, ...] = ()
    idx_q: tuple[int, ...] = ()
    nq: tuple[int, ...] = ()
    wrap: tuple[bool, ...] = ()
    posture: np.ndarray | None = None


@dataclass(frozen=True)
class TrajectorySpec:
    """A reference by its precomputed constants.

    Attributes:
        kind: ``line``, ``circle``, ``figure_eight`` or ``spline`` (``none``: no reference).
        ramp: Length of the smooth start from rest [s].
        w: Angular rate [rad/s] (circle, figure-eight).
        lead: Angle of E ahead of C on the circle [rad].
        a, b, c, d: The constant vectors: line (start, rate); circle (radii, centre, radii w,
            -radii w^2); figure-eight (base, first harmonic, second harmonic); spline (the
            value at the first break, at the last, the rate at the first, at the last).
        breaks: Spline: the break times ``(pieces + 1,)`` [s], increasing.
        coefficients: Spline: ``(4 pieces, dim)``, piece ``i``'s rows ``4i .. 4i + 3`` the
            coefficients of ``s^3, s^2, s, 1`` with ``s = t - breaks[i]``.
    """

    kind: TrajectoryKind
    ramp: float = 0.0
    w: float = 0.0
    lead: float = 0.0
    a: np.ndarray | None = None
    b: np.ndarray | None = None
    c: np.ndarray | None = None
    d: np.ndarray | None = None
    breaks: np.ndarray | None = None
    coefficients: np.ndarray | None = None


@dataclass(frozen=True)
class LawSpec:
    """A law of the computed-torque family or the ``qp`` law, as its gains are now.

    Attributes:
        kind: ``computed_torque``, ``integral``, ``observer``, ``qp`` or ``adaptive``.
        kp: Proportional gains, one per task row [1/s^2].
        kd: Derivative gains, one per task row [1/s].
        max_condition: Largest condition number of a task matrix the law inverts.
        null_damping: Null-space damping of a redundant robot [1/s].
        posture_gain: Null-space posture gain [1/s^2].
        posture: Null-space posture (the joints after ``phi``) [rad, m], or None.
        ki: The integral law's gains, one per row [1/s].
        observer_gain: The observer's gain [1/s] (the adaptive law's filter's too).
        payload_joint: adaptive: the joint carrying the payload (its id).
        forgetting_time: adaptive: the least squares' forgetting time T_f [s].
        initial_covariance: adaptive: ``P_0 = p_0 I`` [kg^2].
        max_offset: adaptive: the farthest the payload's centre lies from its joint [m].
        limits: The law's knowledge of the effort limits [N m, N], or None.
        dt: qp: the joint bounds' horizon, the control period [s].
        torque_lower: qp: the torque bounds per ``nu`` entry [N m, N] (``-inf``: none).
        torque_upper: qp: (``+inf``: none).
        position_index: qp: each ``nu`` entry's index in ``q`` (0 where no position limit).
        position_lower: qp: the planned position range per ``nu`` entry [rad, m] (``-inf``).
        position_upper: qp: (``+inf``: none).
        velocity_limits: qp: the planned velocity limits per ``nu`` entry (``inf``: none).
        max_acceleration: qp: the viability bounds' braking deceleration per ``nu`` entry.
        row_levels: qp: each task row's priority level (0 first, no gap).
        row_weights: qp: each task row's weight.
        traction_mu: qp: the traction pyramids' friction coefficient [-], or None.
        min_normal: qp: the least normal force of every contact [N], or None.
        contact_map: qp, with either: the ground contacts' map from the ground wrench at P
            to the contact forces ``(4 + contacts, 6)``
            (:attr:`wmm.model.contacts.GroundContacts.wrench_to_forces`).
    """

    kind: LawKind
    kp: np.ndarray
    kd: np.ndarray
    max_condition: float
    null_damping: float = 2.0
    posture_gain: float = 1.0
    posture: np.ndarray | None = None
    ki: np.ndarray | None = None
    observer_gain: float = 20.0
    payload_joint: int = 0
    forgetting_time: float = 5.0
    initial_covariance: float = 1.0
    max_offset: float = 0.5
    limits: np.ndarray | None = None
    dt: float | None = None
    torque_lower: np.ndarray | None = None
    torque_upper: np.ndarray | None = None
    position_index: tuple[int, ...] | None = None
    position_lower: np.ndarray | None = None
    position_upper: np.ndarray | None = None
    velocity_limits: np.ndarray | None = None
    max_acceleration: np.ndarray | None = None
    row_levels: tuple[int, ...] | None = None
    row_weights: np.ndarray | None = None
    traction_mu: float | None = None
    min_normal: float | None = None
    contact_map: np.ndarray | None = None


def gains(value: object, dim: int) -> np.ndarray:
    """Gains one per task row (a scalar, as the laws take it, for every row)."""
    array = np.asarray(value, dtype=float)
    return np.full(dim, float(array)) if array.ndim == 0 else array.copy()


__all__ = ["LawKind", "LawSpec", "TaskKind", "TaskSpec", "TrajectoryKind", "TrajectorySpec",
           "gains"]
