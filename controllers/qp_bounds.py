r"""Joint position and velocity limits as bounds on the acceleration, in discrete time.

Del Prete's viable bounds (A. Del Prete, "Joint position and velocity bounds in discrete-time
acceleration/torque control of robot manipulators", IEEE RA-L 3(1), 2018), as TSID's
``TaskJointPosVelAccBounds`` computes them, with one horizon ``T`` recomputed at each call.
Per coordinate, independently; an absent limit is ``+-inf`` and gives no bound. With the
acceleration ``a`` held over ``[0, T]``,

.. math::

    q(t) = q + t \dot q + \tfrac12 t^2 a , \qquad \dot q^+ = \dot q + T a ,
    \qquad q^+ = q(T) ,

* **position**: ``q_min <= q(t) <= q_max`` on all of ``[0, T]`` (the end point, or the
  parabola's vertex when the motion reverses inside the horizon);
* **viability**: the next state can still stop before the limit braking with ``M``,
  ``-sqrt(2 M (q^+ - q_min)) <= qdot^+ <= sqrt(2 M (q_max - q^+))``;
* **velocity**: ``|qdot^+| <= qdot_max``.

:func:`joint_bounds` intersects them and resolves a conflict (an empty intersection) as TSID
does, so that ``lower <= upper`` always; :func:`acceleration_bounds` does it for every
coordinate. The functions are pure, on floats (one coordinate at a time, as a C++ port
would loop).
"""

from __future__ import annotations

import math

import numpy as np

from wmm.model.robot import MobileManipulator

_INF = math.inf


def _larger_root(alpha: float, beta: float, gamma: float, delta: float) -> float:
    """The larger root of ``alpha a^2 + beta a + gamma`` (``alpha > 0``, ``delta >= 0``).

    In the form without cancellation: ``(-beta + sqrt(delta)) / (2 alpha)`` for ``beta <= 0``,
    ``2 gamma / (-beta - sqrt(delta))`` otherwise (Vieta: the roots' product is
    ``gamma / alpha``).
    """
    root = math.sqrt(delta)
    if beta <= 0.0:
        return (-beta + root) / (2.0 * alpha)
    return 2.0 * gamma / (-beta - root)


def position_bounds(q: float, dq: float, q_min: float, q_max: float,
                    T: float) -> tuple[float, float]:
    """Accelerations that keep ``q(t)`` inside ``[q_min, q_max]`` over ``[0, T]``.

    TSID's ``computeAccLimitsFromPosLimits``: the end-point condition, or the vertex of the
    parabola when the joint, moving towards a limit, reverses inside the horizon. At exactly
    a limit while moving into it the bound is 0 (TSID's choice: no acceleration keeps it).

    Args:
        q: Position [rad or m].
        dq: Velocity [rad/s or m/s].
        q_min: Lower limit (``-inf`` for none).
        q_max: Upper limit (``+inf`` for none).
        T: Horizon [s].

    Returns:
        ``(lower, upper)`` accelerations [rad/s^2 or m/s^2].
    """
    stop = -dq / T  # the acceleration that stops the joint at the horizon
    lower, upper = -_INF, _INF
    if q_min > -_INF:
        lower = 2.0 / (T * T) * (q_min - q - T * dq)  # the end point
        if dq <= 0.0 and lower >= stop:  # the motion reverses inside: the vertex
            lower = max(dq * dq / (2.0 * (q - q_min)), stop) if q != q_min else 0.0
    if q_max < _INF:
        upper = 2.0 / (T * T) * (q_max - q - T * dq)
        if dq > 0.0 and upper <= stop:
            upper = min(-dq * dq / (2.0 * (q_max - q)), stop) if q != q_max else 0.0
    return lower, upper


def viability_bounds(q: float, dq: float, q_min: float, q_max: float, M: float,
                     T: float) -> tuple[float, float]:
    """Accelerations after which the joint can still stop before its limits braking with M.

    TSID's ``computeAccLimitsFromViability``: ``qdot^+ <= sqrt(2 M (q_max - q^+))`` squared
    is a quadratic in ``a``; its larger root bounds ``a`` above (and ``a <= -dq / T``, which
    ends the step at rest or moving away, always passes). A state that is not viable (no
    real root) is asked to stop in one step, ``-dq / T``. The same for the lower limit.

    Args:
        q: Position [rad or m].
        dq: Velocity [rad/s or m/s].
        q_min: Lower limit (``-inf`` for none).
        q_max: Upper limit (``+inf`` for none).
        M: The deceleration the joint can brake with [rad/s^2 or m/s^2] (``inf``: no bound).
        T: Horizon [s].

    Returns:
        ``(lower, upper)`` accelerations.
    """
    if M == _INF:
        return -_INF, _INF
    stop = -dq / T
    alpha = T * T
    lower, upper = -_INF, _INF
    if q_max < _INF:
        beta = 2.0 * T * dq + M * alpha
        gamma = dq * dq - 2.0 * M * (q_max - q - T * dq)
        delta = beta * beta - 4.0 * alpha * gamma
        upper = max(_larger_root(alpha, beta, gamma, delta), stop) if delta >= 0.0 else stop
    if q_min > -_INF:
        beta = 2.0 * T * dq - M * alpha
        gamma = dq * dq - 2.0 * M * (q + T * dq - q_min)
        delta = beta * beta - 4.0 * alpha * gamma
        # the smaller root of alpha a^2 + beta a + gamma, as minus the larger one of a -> -a
        lower = min(-_larger_root(alpha, -beta, gamma, delta), stop) if delta >= 0.0 else stop
    return lower, upper


def velocity_bounds(dq: float, dq_max: float, T: float) -> tuple[float, float]:
    """Accelerations that keep ``|qdot + T a| <= dq_max`` (``inf`` for none)."""
    if dq_max == _INF:
        return -_INF, _INF
    return (-dq_max - dq) / T, (dq_max - dq) / T


def joint_bounds(q: float, dq: float, q_min: float, q_max: float, dq_max: float, M: float,
                 T: float) -> tuple[float, float]:
    """The intersection of one coordinate's position, viability and velocity bounds.

    TSID's ``computeAccLimits`` (without its acceleration bounds): ``lower`` is the largest
    of the lower bounds, ``upper`` the smallest of the upper ones. Where they cross
    (``upper < lower``), the position upper bound wins when it is the one binding
    (``lower = upper``); otherwise the lower bound wins (``upper = lower``). So
    ``lower <= upper`` always.

    Args:
        q: Position [rad or m] (any value when ``q_min``, ``q_max`` are infinite).
        dq: Velocity.
        q_min: Lower position limit (``-inf`` for none).
        q_max: Upper position limit (``+inf`` for none).
        dq_max: Velocity limit (``inf`` for none).
        M: The braking deceleration of the viability bounds (``inf``: no viability bound).
        T: Horizon [s] (> 0).

    Returns:
        ``(lower, upper)`` accelerations, ``lower <= upper``.
    """
    position = position_bounds(q, dq, q_min, q_max, T)
    viable = viability_bounds(q, dq, q_min, q_max, M, T)
    velocity = velocity_bounds(dq, dq_max, T)
    lower = max(position[0], viable[0], velocity[0])
    upper = min(position[1], viable[1], velocity[1])
    if upper < lower:
        if upper == position[1]:
            lower = upper
        else:
            upper = lower
    return lower, upper


def acceleration_bounds(q: np.ndarray, dq: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                        dq_max: np.ndarray, M: np.ndarray,
                        T: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`joint_bounds` of every coordinate: ``(lower, upper)`` arrays (``lower <= upper``).

    Args:
        q: Positions ``(n,)`` (any value where ``q_min``, ``q_max`` are infinite).
        dq: Velocities ``(n,)``.
        q_min: Lower position limits ``(n,)`` (``-inf`` for none).
        q_max: Upper position limits ``(n,)``.
        dq_max: Velocity limits ``(n,)`` (``inf`` for none).
        M: Braking decelerations ``(n,)`` (``inf`` for no viability bound).
        T: Horizon [s].
    """
    pairs = [joint_bounds(a, b, c, d, e, f, T) for a, b, c, d, e, f in zip(
        q.tolist(), dq.tolist(), q_min.tolist(), q_max.tolist(), dq_max.tolist(), M.tolist(),
        strict=True)]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def joint_columns(robot: MobileManipulator) -> list[tuple[str, int, int, int]]:
    """``(name, column in nu, idx_q, nq)`` of every joint after the root, in ``nu`` order."""
    column_of = {int(v): i for i, v in enumerate(robot.independent_v)}
    model = robot.model
    out = [(model.names[j], column_of[model.joints[j].idx_v], model.joints[j].idx_q,
            model.joints[j].nq) for j in range(2, model.njoints)]
    return sorted(out, key=lambda item: item[1])


__all__ = ["acceleration_bounds", "joint_bounds", "joint_columns", "position_bounds",
           "velocity_bounds", "viability_bounds"]
