r"""The ``qp`` law's cascade of QPs in ``x = nudot``: bounds, task levels, regularization.

Every reduced coordinate is actuated, ``tau = Hbar x + h`` (``h = Cbar nu + Gbar``). In
order of precedence:

1. **Torque bounds, hard**: ``tau_lower - h <= Hbar x <= tau_upper - h``. Always feasible
   (``Hbar`` is invertible): every QP below keeps them.
   **Contact rows, soft**, next (when the law has ``traction_mu`` or ``min_normal``):
   ``lower <= R x <= upper`` (:class:`ContactRows`), hard when a point meets them with the
   torque bounds; otherwise their least violation ``w*`` under the torque bounds comes
   first (:func:`soften`) and the rows that had to give are held at their values (as
   orthonormal equalities), the others kept as inequalities for every level below.
2. **Joint bounds, soft**: ``lower <= x <= upper`` (the accelerations of
   :mod:`controllers.qp_bounds`). When a point meets both (the common case, found by
   :func:`feasible_point` without a QP), they are hard. Otherwise the violation ``v`` is
   minimized first under the torque bounds, ``min 1/2 |v|^2`` with
   ``lower <= x - v <= upper`` (:func:`relax_bounds`); its minimum ``v*`` is unique. The
   coordinates it violates are then held at their values (``x_j = x*_j``: an equality, which
   is exact -- every optimum puts ``x_j`` at the end of ``[lower_j, upper_j] + v*_j``); the
   others keep their bounds.
3. **Task levels**, highest priority first: level ``k`` minimizes
   ``1/2 |J_k x - r_k|^2_W + 1/2 eps_k x^T P_k x`` (``r_k = a*_k - b_k``, ``W`` the rows'
   weights) under the bounds and the values held so far, ``E x = e``; then it holds its own,
   ``E <- [E; V_k^T]``, ``e <- [e; V_k^T x*]``, with ``V_k`` an orthonormal basis of its
   task directions outside ``row(E)`` (:func:`task_directions`).
   ``P_k = I - E^T E - V_k V_k^T`` regularizes only the directions that neither this task
   nor a higher one touches, so each level is strictly convex and, with no bound active,
   solves its task exactly (no bias); ``eps_k = 1e-6 max(1, |W^1/2 J_k|_F^2)``.
4. **Regularization**: ``min 1/2 (x - a_0)^T Hbar (x - a_0)`` under everything held, with
   ``a_0`` the null-space acceleration (damping, posture). With nothing active this is
   computed torque's dynamically consistent null space exactly; on a square stack the task
   levels already fix ``x`` and it is skipped.

Each QP is solved by :func:`controllers.qp_solver.solve` (exact, verified). The functions
are pure; :func:`solve_cascade` returns, with the answer, the active sets to start the next
control step from.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from controllers.qp_solver import (
    TOLERANCE,
    ActiveSet,
    Problem,
    Rows,
    Solution,
    inequality_rows,
    solve,
)

#: A direction of a task counts when its singular value exceeds this, relative to
#: ``|W^1/2 J|_F``.
RANK_TOLERANCE = 1e-10
#: ``eps_k = REGULARIZATION max(1, |W^1/2 J_k|_F^2)`` on the directions no task touches.
REGULARIZATION = 1e-6
#: The most proximal steps a task level takes (each a QP, usually on the same active set).
MAX_PROXIMAL_STEPS = 20
#: A bound counts as violated when ``|v*_j| > VIOLATION (1 + |lower_j| + |upper_j|)``.
VIOLATION = 1e-9
#: Rows within this (relative) of a bound count as active in the record.
ACTIVE = 1e-9


class TaskLevel(NamedTuple):
    """The rows of one priority level: ``J x`` should be ``target``.

    Attributes:
        jacobian: ``J`` ``(r, n)``.
        target: ``r = a* - b`` ``(r,)``, the commanded task acceleration minus the drift.
        weights: Each row's weight ``(r,)`` (positive).
    """

    jacobian: np.ndarray
    target: np.ndarray
    weights: np.ndarray


class ContactRows(NamedTuple):
    """The ground contacts' rows in ``x``: ``lower <= R x <= upper`` [N].

    The traction pyramids and the normal-force floors of :class:`controllers.qp.TaskSpaceQP`
    (the contact forces are affine in ``x``: :func:`wmm.dynamics.contacts.contact_force_map`).

    Attributes:
        matrix: ``R`` ``(k, n)`` [N per rad/s^2 or m/s^2].
        lower: ``(k,)`` [N] (``-inf`` for none).
        upper: ``(k,)`` [N] (``+inf`` for none).
    """

    matrix: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class Bounds(NamedTuple):
    """The bounds of one control step.

    Attributes:
        torque_lower: ``(n,)`` [N m] (``-inf`` for none).
        torque_upper: ``(n,)`` [N m] (``+inf`` for none).
        lower: Joint acceleration bounds ``(n,)`` [rad/s^2, m/s^2] (``-inf`` for none).
        upper: ``(n,)`` (``+inf`` for none).
        contact: The ground contacts' rows (soft, before the joint bounds), or None.
    """

    torque_lower: np.ndarray
    torque_upper: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    contact: ContactRows | None = None


class Outcome(NamedTuple):
    """What one control step's cascade gives.

    Attributes:
        nudot: The acceleration ``x`` ``(n,)``.
        tau: ``Hbar x + h`` clipped to the torque bounds ``(n,)`` [N m].
        clipped: The largest change the clip made [N m] (rounding: within the KKT check's
            tolerance).
        bound_slack: ``v*`` ``(n,)``: how far the joint bounds had to give (0 when the
            torque bounds let them hold).
        residuals: ``|W^1/2 (J_k x - r_k)|`` of each task level at ``x`` (the level's slack).
        active_torque: Where a torque bound is reached ``(n,)`` (boolean).
        active_joint: Where a joint bound is reached or given up ``(n,)`` (boolean).
        path: The worst solver path over the levels (``qp_solver.GUESSED`` ... ``LOOSE``).
        iterations: ProxQP iterations over the levels.
        solves: QPs solved (a task level's proximal steps each count).
        guesses: Each QP's active set, to start the next step from.
        active_contact: Where a contact row is reached or given up ``(k,)`` (boolean; empty
            without contact rows).
        contact_slack: ``w*`` ``(k,)`` [N]: how far each contact row had to give (0 when the
            torque bounds let them hold).
    """

    nudot: np.ndarray
    tau: np.ndarray
    clipped: float
    bound_slack: np.ndarray
    residuals: np.ndarray
    active_torque: np.ndarray
    active_joint: np.ndarray
    path: int
    iterations: int
    solves: int
    guesses: dict
    active_contact: np.ndarray = np.zeros(0, dtype=bool)
    contact_slack: np.ndarray = np.zeros(0)


class Held(NamedTuple):
    """What the levels below keep: held values and the joint bounds still in force.

    Attributes:
        E: Held rows ``(r, n)``, orthonormal: ``E x = e``.
        e: Their values ``(r,)``.
        lower: Joint bounds still in force ``(n,)`` (``-inf`` where a coordinate is held).
        upper: ``(n,)``.
        relaxed: The coordinates whose bounds gave way ``(n,)`` (boolean).
    """

    E: np.ndarray
    e: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    relaxed: np.ndarray


# --------------------------------------------------------------------------- joint bounds
def torque_rows(H: np.ndarray, h: np.ndarray,
                bounds: Bounds) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The torque bounds as rows in ``x``: ``(C, l, u)`` with ``C = Hbar``."""
    return H, bounds.torque_lower - h, bounds.torque_upper - h


def feasible_point(H: np.ndarray, h: np.ndarray, bounds: Bounds,
                   candidates: list[np.ndarray]) -> np.ndarray | None:
    """The first candidate, clipped to the joint bounds, that meets the torque bounds too."""
    for candidate in candidates:
        x = np.clip(candidate, bounds.lower, bounds.upper)
        tau = H.dot(x) + h
        if np.all(tau >= bounds.torque_lower) and np.all(tau <= bounds.torque_upper):
            return x
    return None


def relaxation_problem(H: np.ndarray, h: np.ndarray, bounds: Bounds,
                       anchor: np.ndarray) -> Problem:
    """Level 2's QP in ``(x, v)``: the least violation of the joint bounds.

    ``min 1/2 |v|^2 + eps/2 |x - anchor|^2`` under the torque rows and
    ``lower <= x - v <= upper``. Only the coordinates with a finite bound get a ``v``. The
    proximal term (``eps`` = :data:`REGULARIZATION`) makes the QP strictly convex;
    :func:`relax_bounds` removes its
    bias.
    """
    n = H.shape[0]
    bounded = np.flatnonzero(np.isfinite(bounds.lower) | np.isfinite(bounds.upper))
    k = bounded.size
    C = np.zeros((n + k, n + k))
    C[:n, :n] = H
    C[n + np.arange(k), bounded] = 1.0
    C[n:, n:] = -np.eye(k)
    _, l_t, u_t = torque_rows(H, h, bounds)
    cost = np.diag(np.concatenate((np.full(n, REGULARIZATION), np.ones(k))))
    free = np.full(n + k, np.inf)
    return Problem(cost, np.concatenate((-REGULARIZATION * anchor, np.zeros(k))),
                   np.zeros((0, n + k)), np.zeros(0), C,
                   np.concatenate((l_t, bounds.lower[bounded])),
                   np.concatenate((u_t, bounds.upper[bounded])), -free, free)


def relax_bounds(H: np.ndarray, h: np.ndarray, bounds: Bounds,
                 guess: ActiveSet | None) -> tuple[np.ndarray, np.ndarray, Solution, int]:
    """Solve level 2: the least violation ``v*`` of the joint bounds the torque bounds allow.

    Proximal steps (as :func:`solve_task_level`): solved again, anchored at its last ``x``,
    until ``eps |x - anchor| <= TOLERANCE (1 + |v|)``; then ``v*`` is the unregularized
    minimum to the KKT check's tolerance. The first anchor is the torque that the bounds
    give ``h``: ``x`` with ``Hbar x + h = clip(h)`` (and ``v`` what it leaves outside the
    joint bounds: a feasible start).

    Returns:
        ``(x*, v*, solution, steps)``: ``v*`` over all ``n`` coordinates (0 where
        unbounded), the last solution and the proximal steps taken.
    """
    n = H.shape[0]
    bounded = np.flatnonzero(np.isfinite(bounds.lower) | np.isfinite(bounds.upper))
    x = np.linalg.solve(H, np.clip(h, bounds.torque_lower, bounds.torque_upper) - h)
    v = x[bounded] - np.clip(x[bounded], bounds.lower[bounded], bounds.upper[bounded])
    x, v, solution, step = _proximal(lambda anchor: relaxation_problem(H, h, bounds, anchor),
                                     x, v, guess, "joint bounds (relaxed)")
    slack = np.zeros(n)
    slack[bounded] = v
    return x, slack, solution, step


def hold_bounds(x: np.ndarray, v: np.ndarray, bounds: Bounds) -> Held:
    """The bounds after level 2: the violated coordinates held at ``x*``, the others kept.

    A kept bound is widened to ``x*`` when ``x*`` passes it by rounding (below
    :data:`VIOLATION`), so ``x*`` is feasible for every level below.
    """
    finite = np.where(np.isfinite(bounds.lower), np.abs(bounds.lower), 0.0) + np.where(
        np.isfinite(bounds.upper), np.abs(bounds.upper), 0.0)
    violated = np.abs(v) > VIOLATION * (1.0 + finite)
    E = np.eye(x.size)[violated]
    lower = np.where(violated, -np.inf, np.minimum(bounds.lower, x))
    upper = np.where(violated, np.inf, np.maximum(bounds.upper, x))
    return Held(E, E.dot(x), lower, upper, violated)


# --------------------------------------------------------------------------- contact rows
def orthonormal_rows(M: np.ndarray) -> np.ndarray:
    """An orthonormal basis ``(r, n)`` of the row space of ``M`` (``r`` its numerical rank)."""
    if M.shape[0] == 0:
        return M
    _, s, Vt = np.linalg.svd(M, full_matrices=False)
    return Vt[s > RANK_TOLERANCE * max(s[0], np.finfo(float).tiny)]


def _within(C: np.ndarray, l: np.ndarray, u: np.ndarray, x: np.ndarray) -> bool:
    Cx = C.dot(x)
    return bool(np.all(Cx >= l) and np.all(Cx <= u))


class Softened(NamedTuple):
    """Rows given up by the least amount: what a soft level leaves for the levels below.

    Attributes:
        x: The point found ``(n,)``: it meets the hard rows and ``E x = e``.
        slack: ``v*`` per soft row ``(k,)`` (0 where it holds).
        violated: The soft rows that had to give ``(k,)`` (boolean): held at ``x``.
        lower: The soft rows' bounds still in force ``(k,)`` (``-inf`` where held, widened
            to ``x`` where it passes them by rounding).
        upper: ``(k,)``.
        solutions: The QPs solved (none when a candidate met every row).
        steps: Their proximal steps.
    """

    x: np.ndarray
    slack: np.ndarray
    violated: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    solutions: list
    steps: int


def soft_rows_problem(C: np.ndarray, l: np.ndarray, u: np.ndarray, E: np.ndarray,
                      e: np.ndarray, R: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      anchor: np.ndarray) -> Problem:
    """The QP in ``(x, v)`` of the least violation of the soft rows ``lower <= R x <= upper``.

    ``min 1/2 |v|^2 + eps/2 |x - anchor|^2`` under the hard rows ``l <= C x <= u``, the held
    values ``E x = e`` and ``lower <= R x - v <= upper`` (the general form of
    :func:`relaxation_problem`, whose soft rows are the joint bounds, ``R = I``).
    """
    m, n = C.shape
    k = R.shape[0]
    G = np.zeros((m + k, n + k))
    G[:m, :n] = C
    G[m:, :n] = R
    G[m:, n:] = -np.eye(k)
    cost = np.diag(np.concatenate((np.full(n, REGULARIZATION), np.ones(k))))
    free = np.full(n + k, np.inf)
    A = np.hstack((E, np.zeros((E.shape[0], k))))
    return Problem(cost, np.concatenate((-REGULARIZATION * anchor, np.zeros(k))), A, e, G,
                   np.concatenate((l, lower)), np.concatenate((u, upper)), -free, free)


def soften(C: np.ndarray, l: np.ndarray, u: np.ndarray, E: np.ndarray, e: np.ndarray,
           R: np.ndarray, lower: np.ndarray, upper: np.ndarray, start: np.ndarray,
           guess: ActiveSet | None, what: str) -> tuple[np.ndarray, np.ndarray, Solution, int]:
    """Solve :func:`soft_rows_problem` exactly: proximal steps, as :func:`relax_bounds`.

    ``start`` meets the hard rows and ``E x = e`` (a feasible start, with ``v`` what it
    leaves outside the soft rows).

    Returns:
        ``(x*, v*, solution, steps)``.
    """
    Rx = R.dot(start)
    v = Rx - np.clip(Rx, lower, upper)
    return _proximal(lambda anchor: soft_rows_problem(C, l, u, E, e, R, lower, upper, anchor),
                     start, v, guess, what)


def _proximal(problem_at: Callable[[np.ndarray], Problem], x: np.ndarray, v: np.ndarray,
              guess: ActiveSet | None, what: str
              ) -> tuple[np.ndarray, np.ndarray, Solution, int]:
    """The proximal steps of a least-violation QP in ``(x, v)``, from the feasible ``(x, v)``.

    ``problem_at(anchor)`` is the QP regularized towards ``anchor``; it is solved again,
    anchored at its last ``x``, until ``eps |x - anchor| <= TOLERANCE (1 + |v|)`` or the
    violation's cost stops falling.

    Returns:
        ``(x*, v*, solution, steps)``, the solution's iterations summed over the steps.
    """
    n = x.size
    anchor, iterations, cost, step = x, 0, np.inf, 0
    for _ in range(MAX_PROXIMAL_STEPS):
        step += 1
        solution = solve(problem_at(anchor), guess, np.concatenate((x, v)), what)
        iterations += solution.iterations
        x, v = solution.x[:n], solution.x[n:]
        previous, cost = cost, 0.5 * float(v.dot(v))
        if (REGULARIZATION * abs(x - anchor).max() <= TOLERANCE * (1.0 + abs(v).max(initial=0.0))
                or previous - cost <= TOLERANCE * (1.0 + cost)):
            break
        anchor, guess = x, solution.active
    return x, v, solution._replace(iterations=iterations), step


def _hold_soft(R: np.ndarray, lower: np.ndarray, upper: np.ndarray, x: np.ndarray,
               v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The violated soft rows (held at ``x``) and the bounds of the others, widened to ``x``."""
    finite = np.where(np.isfinite(lower), np.abs(lower), 0.0) + np.where(
        np.isfinite(upper), np.abs(upper), 0.0)
    violated = np.abs(v) > VIOLATION * (1.0 + finite)
    Rx = R.dot(x)
    return (violated, np.where(violated, -np.inf, np.minimum(lower, Rx)),
            np.where(violated, np.inf, np.maximum(upper, Rx)))


def _contact_level(H: np.ndarray, h: np.ndarray, bounds: Bounds, hint: np.ndarray,
                   guesses: dict, out: dict) -> Softened:
    """The contact rows, soft under the torque bounds: a feasible point, or the relaxation."""
    contact = bounds.contact
    assert contact is not None
    n = H.shape[0]
    C, l, u = torque_rows(H, h, bounds)
    R, lower, upper = contact
    start = np.linalg.solve(H, np.clip(h, bounds.torque_lower, bounds.torque_upper) - h)
    for candidate in (np.zeros(n), hint, start):
        if _within(C, l, u, candidate) and _within(R, lower, upper, candidate):
            return Softened(candidate, np.zeros(R.shape[0]), np.zeros(R.shape[0], dtype=bool),
                            lower, upper, [], 0)
    x, v, solution, steps = soften(C, l, u, np.zeros((0, n)), np.zeros(0), R, lower, upper,
                                   start, guesses.get("contacts"), "contact rows (relaxed)")
    out["contacts"] = solution.active
    violated, kept_lower, kept_upper = _hold_soft(R, lower, upper, x, v)
    return Softened(x, v, violated, kept_lower, kept_upper, [solution], steps)


def _joint_level_with_contacts(H: np.ndarray, h: np.ndarray, bounds: Bounds,
                               soft: Softened, hint: np.ndarray, guesses: dict, out: dict
                               ) -> tuple[Held, np.ndarray, np.ndarray, np.ndarray,
                                          np.ndarray, np.ndarray, list, int]:
    """Level 2 after the contact rows: the joint bounds soft under torque and contact rows.

    Returns:
        ``(held, C, l, u, x, v, solutions, steps)``: the held set, the hard rows
        ``[Hbar; R]`` with their bounds (the contact rows that gave way are held in
        ``held.E`` instead), the point, the joint bounds' violation, the QPs and their steps.
    """
    contact = bounds.contact
    assert contact is not None
    n = H.shape[0]
    C_t, l_t, u_t = torque_rows(H, h, bounds)
    C = np.vstack((C_t, contact.matrix))
    l, u = np.concatenate((l_t, soft.lower)), np.concatenate((u_t, soft.upper))
    E = orthonormal_rows(contact.matrix[soft.violated])
    e = E.dot(soft.x)
    candidates = ([soft.x, np.zeros(n), hint] if E.shape[0] == 0 else [soft.x])
    for candidate in candidates:
        x = np.clip(candidate, bounds.lower, bounds.upper)
        if (E.shape[0] == 0 or np.array_equal(x, candidate)) and _within(C, l, u, x):
            return (Held(E, e, bounds.lower, bounds.upper, np.zeros(n, dtype=bool)), C, l, u,
                    x, np.zeros(n), soft.solutions, soft.steps)
    bounded = np.flatnonzero(np.isfinite(bounds.lower) | np.isfinite(bounds.upper))
    x, w, solution, steps = soften(C, l, u, E, e, np.eye(n)[bounded], bounds.lower[bounded],
                                   bounds.upper[bounded], soft.x, guesses.get("bounds"),
                                   "joint bounds (relaxed)")
    out["bounds"] = solution.active
    v = np.zeros(n)
    v[bounded] = w
    joints = hold_bounds(x, v, bounds)
    E = orthonormal_rows(np.vstack((E, joints.E)))
    return (joints._replace(E=E, e=E.dot(x)), C, l, u, x, v, [*soft.solutions, solution],
            soft.steps + steps)


# --------------------------------------------------------------------------- task levels
def task_directions(J: np.ndarray, weights: np.ndarray, E: np.ndarray) -> np.ndarray:
    """An orthonormal basis ``(n, r')`` of the task's directions outside ``row(E)``.

    The right singular vectors of ``W^1/2 J (I - E^T E)`` whose singular values exceed
    :data:`RANK_TOLERANCE` ``|W^1/2 J|_F``.
    """
    Jw = np.sqrt(weights)[:, None] * J
    projected = Jw - Jw.dot(E.T).dot(E) if E.shape[0] else Jw
    _, s, Vt, info = lapack.dgesdd(projected, full_matrices=0)
    if info != 0:
        _, s, Vt = np.linalg.svd(projected, full_matrices=False)
    scale = np.linalg.norm(Jw)
    return Vt[s > RANK_TOLERANCE * max(scale, np.finfo(float).tiny)].T


class LevelTerms(NamedTuple):
    """A task level's cost ``1/2 x^T Q x + c^T x`` and its regularization ``eps P``.

    Attributes:
        Q: ``J^T W J`` ``(n, n)``.
        c: ``-J^T W r`` ``(n,)``.
        epsilon: ``eps_k``.
        P: The projector on the directions untouched by the task and the held rows.
    """

    Q: np.ndarray
    c: np.ndarray
    epsilon: float
    P: np.ndarray


def level_terms(level: TaskLevel, held: Held, directions: np.ndarray) -> LevelTerms:
    """The cost of a task level and its regularization (see :class:`LevelTerms`)."""
    J, w = level.jacobian, level.weights
    Jw = np.sqrt(w)[:, None] * J
    untouched = np.eye(J.shape[1]) - held.E.T.dot(held.E) - directions.dot(directions.T)
    return LevelTerms(Jw.T.dot(Jw), -J.T.dot(w * level.target),
                      REGULARIZATION * max(1.0, float(np.sum(Jw * Jw))), untouched)


def task_problem(terms: LevelTerms, held: Held, C: np.ndarray, l: np.ndarray, u: np.ndarray,
                 anchor: np.ndarray) -> Problem:
    """Level ``k``'s QP: its cost plus ``eps_k |P_k (x - anchor)|^2 / 2``.

    The regularization acts only on the directions that neither this level's task nor the
    held rows touch, and pulls towards ``anchor`` (a proximal term: see
    :func:`solve_task_level`).
    """
    cost = terms.Q + terms.epsilon * terms.P
    return Problem(0.5 * (cost + cost.T), terms.c - terms.epsilon * terms.P.dot(anchor),
                   held.E, held.e, C, l, u, held.lower, held.upper)


def solve_task_level(level: TaskLevel, held: Held, C: np.ndarray, l: np.ndarray,
                     u: np.ndarray, x: np.ndarray, guess: ActiveSet | None, what: str,
                     bounds: Rows | None = None) -> tuple[Solution, np.ndarray, int]:
    """Solve one task level exactly: proximal steps on the regularized QP.

    The regularized QP (:func:`task_problem`) is strictly convex but, where an inequality
    couples the untouched directions to the task, biased by ``O(eps)``. Its solution is a
    KKT point of the level's own (unregularized) QP up to the regularization's gradient
    ``eps P (x - anchor)``; so the QP is solved again, anchored at its last solution (the
    proximal point method), until that gradient is below ``TOLERANCE (1 + |c| + |Q x|)``:
    then ``x`` solves the level's task to the KKT check's tolerance. With no inequality
    active, the first solve is already there; with one, a few steps.

    The steps also stop when the task's cost ``f = 1/2 |W^1/2 (J x - r)|^2`` improves by
    less than ``TOLERANCE (1 + f)`` in a step: that is a level whose optimum lies far away
    along a direction of almost no curvature (a bound blocks the task but for a sliver),
    where the exact optimum would buy a negligible gain in the task with a large
    acceleration in directions no task asks for. The damped solution stands there.

    Args:
        level: The task level.
        held: What the levels above hold.
        C: Torque rows.
        l: Their lower bounds.
        u: Their upper bounds.
        x: The previous level's solution (feasible here): the first anchor.
        guess: The level's active set at the previous step.
        what: The level, in words.
        bounds: The inequality rows ``[C; I]`` with their bounds, when already computed.

    Returns:
        The solution (its iterations summed over the steps), the level's task directions,
        and the proximal steps it took.
    """
    directions = task_directions(level.jacobian, level.weights, held.E)
    terms = level_terms(level, held, directions)
    anchor, iterations, cost, step = x, 0, np.inf, 0
    constant = 0.5 * float(level.target.dot(level.weights * level.target))
    for _ in range(MAX_PROXIMAL_STEPS):
        step += 1
        solution = solve(task_problem(terms, held, C, l, u, anchor), guess, anchor, what,
                         bounds)
        iterations += solution.iterations
        x = solution.x
        pull = terms.epsilon * abs(terms.P.dot(x - anchor)).max()
        scale = 1.0 + abs(terms.c).max() + abs(terms.Q.dot(x)).max()
        previous, cost = cost, 0.5 * float(x.dot(terms.Q.dot(x))) + float(terms.c.dot(x)) + \
            constant
        if pull <= TOLERANCE * scale or previous - cost <= TOLERANCE * (1.0 + abs(cost)):
            break
        anchor, guess = x, solution.active
    return solution._replace(iterations=iterations), directions, step


def regularization_problem(H: np.ndarray, a0: np.ndarray, held: Held, C: np.ndarray,
                           l: np.ndarray, u: np.ndarray) -> Problem:
    """The last QP: ``min 1/2 (x - a_0)^T Hbar (x - a_0)`` under everything held."""
    return Problem(0.5 * (H + H.T), -H.dot(a0), held.E, held.e, C, l, u, held.lower,
                   held.upper)


def hold_task(held: Held, directions: np.ndarray, x: np.ndarray) -> Held:
    """Add a level's task values ``V_k^T x = V_k^T x*`` to the held ones."""
    if directions.shape[1] == 0:
        return held
    E = np.vstack((held.E, directions.T))
    return held._replace(E=E, e=np.concatenate((held.e, directions.T.dot(x))))


# --------------------------------------------------------------------------- the cascade
def widen(held: Held, C: np.ndarray, l: np.ndarray, u: np.ndarray,
          x: np.ndarray) -> tuple[Held, np.ndarray, np.ndarray]:
    """The bounds widened to a level's solution ``x`` where it passes them by rounding.

    A level's answer meets its bounds to the KKT check's tolerance, not exactly; the levels
    below hold its values exactly, so a bound it passes by ``1e-9`` would leave them an
    empty (or, to a solver, hopelessly thin) feasible set. Widening keeps ``x`` feasible for
    every level below; the final torque is clipped to the true bounds (and the clip
    recorded). Returns the same objects when nothing changes.
    """
    Cx = C.dot(x)
    if np.any(Cx < l):
        l = np.minimum(l, Cx)
    if np.any(Cx > u):
        u = np.maximum(u, Cx)
    if np.any(x < held.lower) or np.any(x > held.upper):
        held = held._replace(lower=np.minimum(held.lower, x), upper=np.maximum(held.upper, x))
    return held, l, u


def _joint_level(H: np.ndarray, h: np.ndarray, bounds: Bounds, hint: np.ndarray,
                 guesses: dict, out: dict) -> tuple[Held, np.ndarray, np.ndarray, list, int]:
    """Level 2 (joint bounds): a feasible point, or the relaxation; the held set after it."""
    n = H.shape[0]
    x = feasible_point(H, h, bounds, [np.zeros(n), hint])
    if x is not None:
        return (Held(np.zeros((0, n)), np.zeros(0), bounds.lower, bounds.upper,
                     np.zeros(n, dtype=bool)), x, np.zeros(n), [], 0)
    x, v, solution, steps = relax_bounds(H, h, bounds, guesses.get("bounds"))
    out["bounds"] = solution.active
    return hold_bounds(x, v, bounds), x, v, [solution], steps


def _reached(value: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Where ``value`` is within :data:`ACTIVE` (relative) of a finite bound."""
    finite_lo, finite_hi = np.isfinite(lower), np.isfinite(upper)
    lo, hi = np.where(finite_lo, lower, 0.0), np.where(finite_hi, upper, 0.0)
    return ((finite_lo & (abs(value - lo) <= ACTIVE * (1.0 + abs(lo))))
            | (finite_hi & (abs(value - hi) <= ACTIVE * (1.0 + abs(hi)))))


def _record(H: np.ndarray, h: np.ndarray, x: np.ndarray, bounds: Bounds,
            held: Held) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """The clipped torque, the clip, and the torque and joint bounds reached at ``x``."""
    raw = H.dot(x) + h
    tau = np.clip(raw, bounds.torque_lower, bounds.torque_upper)
    joint = _reached(x, bounds.lower, bounds.upper) | held.relaxed
    return (tau, float(abs(tau - raw).max()),
            _reached(raw, bounds.torque_lower, bounds.torque_upper), joint)


def solve_cascade(H: np.ndarray, h: np.ndarray, bounds: Bounds, levels: list[TaskLevel],
                  a0: np.ndarray, guesses: dict, hint: np.ndarray) -> Outcome:
    """One control step's cascade (see the module docstring).

    Args:
        H: ``Hbar`` ``(n, n)``.
        h: ``Cbar nu + Gbar`` ``(n,)`` [N m].
        bounds: The torque and joint acceleration bounds.
        levels: The task levels, highest priority first.
        a0: The regularization's acceleration ``(n,)`` (null-space damping, posture).
        guesses: The active sets of the previous step (``{}`` at the start).
        hint: A point to try as feasible for the bounds (the previous step's ``x``).

    Returns:
        The outcome.

    Raises:
        QPSolverError: A QP was not solved (a solver failure, never a conflict).
    """
    out: dict = {}
    soft = None
    if bounds.contact is None:
        C, l, u = torque_rows(H, h, bounds)
        held, x, v, solutions, solves = _joint_level(H, h, bounds, hint, guesses, out)
    else:
        soft = _contact_level(H, h, bounds, hint, guesses, out)
        held, C, l, u, x, v, solutions, solves = _joint_level_with_contacts(
            H, h, bounds, soft, hint, guesses, out)
    n = H.shape[0]
    held, l, u = widen(held, C, l, u, x)
    shared = inequality_rows(C, l, u, held.lower, held.upper)  # the same for every level
    for index, level in enumerate(levels):
        if held.E.shape[0] >= n:
            break
        solution, directions, steps = solve_task_level(level, held, C, l, u, x,
                                                       guesses.get(index),
                                                       f"task level {index}", shared)
        solves += steps
        out[index] = solution.active
        solutions.append(solution)
        x = solution.x
        held = hold_task(held, directions, x)
        widened = widen(held, C, l, u, x)
        if widened[0] is not held or widened[1] is not l or widened[2] is not u:
            held, l, u = widened
            shared = inequality_rows(C, l, u, held.lower, held.upper)
    if held.E.shape[0] < n:
        solution = solve(regularization_problem(H, a0, held, C, l, u), guesses.get("rest"), x,
                         "regularization level", shared)
        out["rest"] = solution.active
        solutions.append(solution)
        solves += 1
        x = solution.x
    residuals = np.array([np.linalg.norm(np.sqrt(level.weights) * (
        level.jacobian.dot(x) - level.target)) for level in levels])
    tau, clipped, active_torque, active_joint = _record(H, h, x, bounds, held)
    outcome = Outcome(x, tau, clipped, v, residuals, active_torque, active_joint,
                      max((s.path for s in solutions), default=0),
                      sum(s.iterations for s in solutions), solves, out)
    if soft is None or bounds.contact is None:
        return outcome
    contact = bounds.contact
    reached = _reached(contact.matrix.dot(x), contact.lower, contact.upper) | soft.violated
    return outcome._replace(active_contact=reached, contact_slack=soft.slack)


__all__ = ["Bounds", "ContactRows", "Held", "Outcome", "TaskLevel", "feasible_point",
           "hold_bounds", "hold_task", "orthonormal_rows", "regularization_problem",
           "relax_bounds", "relaxation_problem", "soft_rows_problem", "soften",
           "solve_cascade", "task_directions", "task_problem", "torque_rows"]
