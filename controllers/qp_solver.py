r"""One convex QP solved exactly: guess the active set, verify the KKT conditions, fall back.

The problem, in proxsuite's form (``n`` variables, ``p`` equalities, ``m`` general rows and a
box on every variable, infinite entries for absent bounds):

.. math::

    \min_x \tfrac12 x^T H x + g^T x \quad \text{s.t.} \quad A x = b, \;
    l \le C x \le u, \; l_{box} \le x \le u_{box} .

The inequality rows are numbered ``[C; I]`` (general rows first, then the box), and so are
the multipliers ``z``: stationarity reads ``H x + g + A^T y + C^T z_C + z_{box} = 0``, with
``z_i > 0`` on an active upper bound and ``z_i < 0`` on an active lower one (proxsuite's
convention).

A convex QP's KKT point is optimal, so :func:`kkt_residuals` certifies an answer whatever
produced it. :func:`solve` tries, in order, until one passes the check at :data:`TOLERANCE`:

1. the active set ``guess`` (the same level's at the previous control step), refined by a
   few primal-dual active-set corrections (:func:`refine`) -- no solver call;
2. the primal active-set method (:func:`primal_active_set`) from ``x0``, which every level
   has feasible (the previous level's solution), its working set in the rows' order: exact,
   it does not cycle where the guess's corrections do (a degenerate vertex) and it may make
   more changes than they may (one row at a time, up to ``4 MAX_CORRECTIONS`` solves);
3. ProxQP (dense, primal-dual LDLT) warm-started from ``x0``, then refined from the support
   of its multipliers (the polish: an exact KKT solve on the active set); ProxQP's own
   answer when the polish fails but that answer passes (at a degenerate vertex, where the
   polish's KKT systems are ill-conditioned); then the primal active-set method again, its
   working set ranked by ProxQP's multipliers;
4. ProxQP from a cold start, then refined as in 3;
5. the best of ProxQP's own answers if it meets the KKT conditions at
   :data:`LOOSE_TOLERANCE` (a degenerate vertex where every exact path failed; recorded);
6. the feasible start ``x0`` itself (:data:`KEPT`): the level is not minimized at that
   step, but every bound and every level above it still hold (recorded);

and raises :class:`wmm.QPSolverError` when none applies (no feasible start). ProxQP alone
stops at about its ``eps_abs``; the refinement makes the answer exact to rounding. The
functions are pure.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from wmm.exceptions import QPSolverError

#: The KKT check's tolerance (relative; see :func:`kkt_residuals`).
TOLERANCE = 1e-9
#: A multiplier counts as nonzero beyond this, relative to ``1 + max |z|`` (the polish).
MULTIPLIER_SUPPORT = 1e-8
#: Active-set corrections a refinement may make before it gives up.
MAX_CORRECTIONS = 10
#: ProxQP's settings: absolute accuracy of a warm and of a cold solve, and its iteration cap.
PROXQP_EPS_WARM, PROXQP_EPS_COLD, PROXQP_MAX_ITER = 1e-9, 1e-10, 500

#: The last resort's tolerance: ProxQP's best answer is taken when it meets the KKT
#: conditions this well (at a degenerate vertex where the exact paths all fail), and the
#: level's record says so (:data:`LOOSE`).
LOOSE_TOLERANCE = 1e-7

#: How a level was solved: the guessed active set, ProxQP warm (and polished), the primal
#: active-set method from the feasible start (tried before ProxQP, and after its warm
#: solve), ProxQP cold (and polished), ProxQP's best answer at :data:`LOOSE_TOLERANCE`, or
#: not at all: the feasible start kept.
GUESSED, PRIMAL, WARM, COLD, LOOSE, KEPT = 0, 1, 2, 3, 4, 5


class Problem(NamedTuple):
    """A convex QP in proxsuite's form (see the module docstring).

    Attributes:
        H: Hessian ``(n, n)``, symmetric positive semidefinite.
        g: Linear cost ``(n,)``.
        A: Equality rows ``(p, n)`` (``p`` may be 0).
        b: Their right-hand side ``(p,)``.
        C: General inequality rows ``(m, n)``.
        l: Their lower bounds ``(m,)`` (``-inf`` for none).
        u: Their upper bounds ``(m,)`` (``+inf`` for none).
        lbox: Lower bounds on ``x`` ``(n,)`` (``-inf`` for none).
        ubox: Upper bounds on ``x`` ``(n,)``.
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    lbox: np.ndarray
    ubox: np.ndarray


class ActiveSet(NamedTuple):
    """The inequality rows ``[C; I]`` held at their upper and at their lower bounds.

    Attributes:
        upper: Boolean ``(m + n,)``.
        lower: Boolean ``(m + n,)``, never true with ``upper`` on the same row.
    """

    upper: np.ndarray
    lower: np.ndarray


class Solution(NamedTuple):
    """A verified KKT point.

    Attributes:
        x: The minimizer ``(n,)``.
        y: Equality multipliers ``(p,)``.
        z: Inequality multipliers ``(m + n,)`` (rows ``[C; I]``).
        active: Its active set.
        path: :data:`GUESSED`, :data:`PRIMAL`, :data:`WARM` or :data:`COLD`.
        iterations: ProxQP iterations it took (0 on the guessed path).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    active: ActiveSet
    path: int
    iterations: int


class Rows(NamedTuple):
    """The inequality rows ``G = [C; I]`` and their bounds, computed once per problem.

    Attributes:
        G: ``(m + n, n)``.
        lo: Lower bounds ``(m + n,)`` (``-inf`` for none).
        hi: Upper bounds ``(m + n,)``.
        has_lo: Where ``lo`` is finite.
        has_hi: Where ``hi`` is finite.
        lo0: ``lo`` with 0 for an absent bound (arithmetic without infinities).
        hi0: ``hi`` likewise.
        pinned: Rows with equal bounds (an equality: a multiplier of either sign).
        lo_scale: ``1 / (1 + |lo0|)``, the relative scale of a lower bound's violation.
        hi_scale: ``1 / (1 + |hi0|)``.
    """

    G: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    has_lo: np.ndarray
    has_hi: np.ndarray
    lo0: np.ndarray
    hi0: np.ndarray
    pinned: np.ndarray
    lo_scale: np.ndarray
    hi_scale: np.ndarray


def inequality_rows(C: np.ndarray, l: np.ndarray, u: np.ndarray, lbox: np.ndarray,
                    ubox: np.ndarray) -> Rows:
    """The rows ``G = [C; I]`` with bounds ``[l; lbox]``, ``[u; ubox]`` (see :class:`Rows`)."""
    m, n = C.shape
    G = np.zeros((m + n, n))
    G[:m] = C
    G[m + np.arange(n), np.arange(n)] = 1.0
    lo, hi = np.concatenate((l, lbox)), np.concatenate((u, ubox))
    has_lo, has_hi = np.isfinite(lo), np.isfinite(hi)
    lo0, hi0 = np.where(has_lo, lo, 0.0), np.where(has_hi, hi, 0.0)
    return Rows(G, lo, hi, has_lo, has_hi, lo0, hi0, has_lo & has_hi & (lo == hi),
                1.0 / (1.0 + np.abs(lo0)), 1.0 / (1.0 + np.abs(hi0)))


def rows(problem: Problem) -> Rows:
    """The inequality rows ``G = [C; I]`` of ``problem`` with their bounds."""
    return inequality_rows(problem.C, problem.l, problem.u, problem.lbox, problem.ubox)


def empty_active_set(problem: Problem) -> ActiveSet:
    """No row active."""
    size = problem.C.shape[0] + problem.H.shape[0]
    return ActiveSet(np.zeros(size, dtype=bool), np.zeros(size, dtype=bool))


# --------------------------------------------------------------------------- the check
def kkt_residuals(problem: Problem, x: np.ndarray, y: np.ndarray, z: np.ndarray,
                  bounds: Rows | None = None) -> dict[str, float]:
    """The KKT conditions' residuals at ``(x, y, z)``, each relative (0 at an exact optimum).

    With ``G, lo, hi`` the rows ``[C; I]`` and their bounds, and
    ``s = 1 + max(|g|, |H x|, |A^T y|, |G^T z|)`` (the largest term of the gradient):

    * ``stationarity``: ``max |H x + g + A^T y + G^T z| / s``;
    * ``equality``: ``max |A x - b| / (1 + max |b|)``;
    * ``inequality``: the largest violation of a bound ``i``, over ``1 + |bound_i|``;
    * ``sign``: the largest multiplier on an infinite bound, or of the wrong sign, over
      ``1 + max |z|`` (``z_i > 0`` needs a finite upper bound, ``z_i < 0`` a finite lower);
    * ``complementarity``: the largest ``z_i^+ |hi_i - G_i x|`` (and ``z_i^- |G_i x -
      lo_i|``) over ``(1 + |z_i|)(1 + |bound_i|)``: a multiplier whose row is off its bound,
      relative to both (what a solver's own residuals miss when a warm start stops early).

    Args:
        problem: The QP.
        x: Primal point ``(n,)``.
        y: Equality multipliers ``(p,)``.
        z: Inequality multipliers ``(m + n,)``.
        bounds: ``rows(problem)``, when already computed.

    Returns:
        The residuals by name.
    """
    r = bounds if bounds is not None else rows(problem)
    H, g, A, b = problem.H, problem.g, problem.A, problem.b
    Hx, Gx, Gz = H.dot(x), r.G.dot(x), r.G.T.dot(z)
    gradient = Hx + g + Gz
    scale = 1.0 + max(abs(g).max(), abs(Hx).max(), abs(Gz).max())
    if b.size:
        Ay = A.T.dot(y)
        gradient += Ay
        scale = max(scale, 1.0 + abs(Ay).max())
        equality = abs(A.dot(x) - b).max() / (1.0 + abs(b).max())
    else:
        equality = 0.0
    over, under = (Gx - r.hi0) * r.has_hi, (r.lo0 - Gx) * r.has_lo
    z_up = np.maximum(z, 0.0)
    z_down = z_up - z
    size = 1.0 / (1.0 + abs(z))
    sign = np.maximum(z_up * ~r.has_hi, z_down * ~r.has_lo).max() / (1.0 + abs(z).max())
    gap = np.maximum(z_up * abs(over) * r.hi_scale, z_down * abs(under) * r.lo_scale) * size
    return {"stationarity": float(abs(gradient).max() / scale), "equality": float(equality),
            "inequality": max(float(np.maximum(over * r.hi_scale, under * r.lo_scale).max()),
                              0.0),
            "sign": float(sign), "complementarity": float(gap.max())}


def kkt_satisfied(residuals: dict[str, float], tolerance: float = TOLERANCE) -> bool:
    """Whether every residual is at most ``tolerance`` (NaN fails)."""
    return all(value <= tolerance for value in residuals.values())


# --------------------------------------------------------------------------- active sets
def solve_active_set(problem: Problem, active: ActiveSet,
                     bounds: Rows | None = None) -> tuple[np.ndarray, ...] | None:
    r"""The KKT point with the rows of ``active`` held as equalities, or None if singular.

    Solves :math:`\begin{bmatrix} H & M^T \\ M & 0 \end{bmatrix}
    \begin{bmatrix} x \\ \lambda \end{bmatrix} = \begin{bmatrix} -g \\ m \end{bmatrix}`
    with ``M = [A; G_active]`` (LU; a least-squares solve when the active rows are dependent)
    and returns ``(x, y, z)``, ``z`` zero off the active rows.
    """
    r = bounds if bounds is not None else rows(problem)
    n, p = problem.H.shape[0], problem.A.shape[0]
    held = np.flatnonzero(active.upper | active.lower)
    k = p + held.size
    K = np.zeros((n + k, n + k))
    K[:n, :n] = problem.H
    K[n:n + p, :n] = problem.A
    K[n + p:, :n] = r.G[held]
    K[:n, n:] = K[n:, :n].T
    rhs = np.concatenate((-problem.g, problem.b, np.where(active.upper[held], r.hi[held],
                                                          r.lo[held])))
    _, _, solution, info = lapack.dgesv(K, rhs)
    if info != 0:  # dependent active rows: a least-squares solution, if it is one
        solution = np.linalg.lstsq(K, rhs, rcond=1e-13)[0]
        if not abs(K.dot(solution) - rhs).max() <= 1e-9 * (1.0 + abs(rhs).max()):
            return None
    elif not np.isfinite(solution).all():
        return None
    z = np.zeros(r.G.shape[0])
    z[held] = solution[n + p:]
    return solution[:n], solution[n:n + p], z


def support(problem: Problem, z: np.ndarray, bounds: Rows | None = None) -> ActiveSet:
    """The active set a solver's multipliers ``z`` point to: their support, by sign."""
    r = bounds if bounds is not None else rows(problem)
    threshold = MULTIPLIER_SUPPORT * (1.0 + np.abs(z).max(initial=0.0))
    return ActiveSet((z > threshold) & r.has_hi, (z < -threshold) & r.has_lo)


def _correction(r: Rows, active: ActiveSet, x: np.ndarray, z: np.ndarray) -> ActiveSet | None:
    """The next active set of a primal-dual active-set step, or None if ``active`` is right.

    A held row whose multiplier has the wrong sign is released (the worst one); else the
    most violated free row is held on its violated side. A row with equal bounds is an
    equality: either sign is right.
    """
    loose = ~r.pinned
    wrong = np.maximum(-z * (active.upper & loose), z * (active.lower & loose))
    i = int(np.argmax(wrong))
    if wrong[i] > TOLERANCE * (1.0 + abs(z).max()):
        upper, lower = active.upper.copy(), active.lower.copy()
        upper[i] = lower[i] = False
        return ActiveSet(upper, lower)
    Gx = r.G.dot(x)
    free = ~(active.upper | active.lower)
    over = ((Gx - r.hi0) * r.hi_scale) * (r.has_hi & free) - 1.0 * ~(r.has_hi & free)
    under = ((r.lo0 - Gx) * r.lo_scale) * (r.has_lo & free) - 1.0 * ~(r.has_lo & free)
    violation = np.maximum(over, under)
    i = int(np.argmax(violation))
    if violation[i] <= TOLERANCE:
        return None
    upper, lower = active.upper.copy(), active.lower.copy()
    upper[i], lower[i] = over[i] >= under[i], over[i] < under[i]
    return ActiveSet(upper, lower)


def independent(problem: Problem, active: ActiveSet, weight: np.ndarray,
                bounds: Rows | None = None) -> ActiveSet:
    """``active`` without the held rows that depend on the equalities and heavier held rows.

    Held rows are taken by decreasing ``weight`` (a multiplier's size: the rows that matter
    most first) and kept when they add a direction (Gram-Schmidt, twice, on unit rows; a
    residual below 1e-9 means dependent). A degenerate vertex holds more tight rows than it
    needs, and its KKT matrix is singular with all of them.
    """
    r = bounds if bounds is not None else rows(problem)
    held = np.flatnonzero(active.upper | active.lower)
    if held.size == 0:
        return active
    basis = (np.linalg.qr(problem.A.T)[0].T if problem.A.shape[0]
             else np.zeros((0, problem.H.shape[0])))
    keep = []
    for i in held[np.argsort(-weight[held], kind="stable")]:
        g = r.G[i] / np.linalg.norm(r.G[i])
        for _ in range(2):
            g = g - basis.T.dot(basis.dot(g))
        size = np.linalg.norm(g)
        if size > 1e-9:
            basis = np.vstack((basis, g / size))
            keep.append(i)
    if len(keep) == held.size:
        return active
    dropped = np.setdiff1d(held, keep)
    upper, lower = active.upper.copy(), active.lower.copy()
    upper[dropped] = lower[dropped] = False
    return ActiveSet(upper, lower)


def refine(problem: Problem, active: ActiveSet, corrections: int = MAX_CORRECTIONS,
           bounds: Rows | None = None,
           hint: np.ndarray | None = None) -> tuple[tuple[np.ndarray, ...], ActiveSet] | None:
    """Solve on ``active``, correcting it up to ``corrections`` times; None if it fails.

    Before each solve, held rows that depend on others are released (:func:`independent`,
    the smallest multipliers first: ``hint`` at the start, the last solve's after, a row
    just added counting most). Returns the KKT point ``(x, y, z)`` and its active set once
    no multiplier has the wrong sign and no free row is violated (the caller still runs the
    full KKT check).
    """
    r = bounds if bounds is not None else rows(problem)
    weight = np.abs(hint) if hint is not None else np.zeros(r.G.shape[0])
    for _ in range(corrections + 1):
        active = independent(problem, active, weight, r)
        point = solve_active_set(problem, active, r)
        if point is None:
            return None
        nxt = _correction(r, active, point[0], point[2])
        if nxt is None:
            return point, active
        weight = np.abs(point[2])
        weight[(nxt.upper | nxt.lower) & ~(active.upper | active.lower)] = np.inf
        active = nxt
    return None


def tight(problem: Problem, x: np.ndarray, bounds: Rows | None = None) -> ActiveSet:
    """The rows ``x`` meets at a bound, within :data:`TOLERANCE` (relative)."""
    r = bounds if bounds is not None else rows(problem)
    Gx = r.G.dot(x)
    upper = r.has_hi & (abs(Gx - r.hi0) * r.hi_scale <= TOLERANCE)
    return ActiveSet(upper, r.has_lo & ~upper & (abs(Gx - r.lo0) * r.lo_scale <= TOLERANCE))


def _blocking(r: Rows, active: ActiveSet, x: np.ndarray,
              step: np.ndarray) -> tuple[float, int, bool]:
    """The longest move ``x + alpha step`` (``alpha <= 1``) that keeps the free rows inside.

    Returns ``alpha``, the row that blocks (-1 if none) and whether at its upper bound.
    """
    Gx, Gp = r.G.dot(x), r.G.dot(step)
    free = ~(active.upper | active.lower)
    # a row the whole step moves by less than the check's tolerance does not block: at a
    # degenerate vertex, rounding would otherwise block at once the row just released
    moves_up = (Gp * r.hi_scale > TOLERANCE) & r.has_hi
    moves_down = (-Gp * r.lo_scale > TOLERANCE) & r.has_lo
    alpha, row, upper = 1.0, -1, False
    for i in np.flatnonzero(free & (moves_up | moves_down)):
        to_upper = bool(moves_up[i])
        room = (r.hi0[i] if to_upper else r.lo0[i]) - Gx[i]
        candidate = max(room / Gp[i], 0.0)  # a row passed by rounding blocks at once
        if candidate < alpha:
            alpha, row, upper = candidate, int(i), bool(to_upper)
    return alpha, row, upper


def primal_active_set(problem: Problem, x0: np.ndarray, weight: np.ndarray,
                      bounds: Rows | None = None,
                      iterations: int = 4 * MAX_CORRECTIONS) -> tuple[tuple[np.ndarray, ...],
                                                                      ActiveSet] | None:
    """The primal active-set method (Nocedal and Wright, Algorithm 16.3) from a feasible x0.

    For a QP strictly convex on ``A x = b``. The working set starts as the rows ``x0`` meets
    (the independent ones, larger ``weight`` first) and changes one row at a time: a step to
    the minimizer on the working face, stopped by the first row it would cross (added); at
    the minimizer, the row whose multiplier has the wrong sign is dropped, until none has.
    Every iterate stays feasible and the working set independent, so, unlike the
    primal-dual corrections of :func:`refine`, it does not cycle on a degenerate vertex in
    practice. Returns the KKT point and its active set, or None.
    """
    r = bounds if bounds is not None else rows(problem)
    x = x0
    active = independent(problem, tight(problem, x0, r), weight, r)
    for _ in range(iterations):
        point = solve_active_set(problem, active, r)
        if point is None:
            return None
        step = point[0] - x
        if abs(step).max() <= TOLERANCE * (1.0 + abs(x).max()):
            z = point[2]
            wrong = np.maximum(-z * (active.upper & ~r.pinned), z * (active.lower & ~r.pinned))
            i = int(np.argmax(wrong))
            if wrong[i] <= TOLERANCE * (1.0 + abs(z).max()):
                return point, active
            upper, lower = active.upper.copy(), active.lower.copy()
            upper[i] = lower[i] = False
            active, x = ActiveSet(upper, lower), point[0]
            continue
        alpha, row, at_upper = _blocking(r, active, x, step)
        x = x + alpha * step
        if row >= 0:
            upper, lower = active.upper.copy(), active.lower.copy()
            upper[row], lower[row] = at_upper, not at_upper
            active = ActiveSet(upper, lower)
    return None


# --------------------------------------------------------------------------- ProxQP
def proxqp_solve(problem: Problem, x0: np.ndarray | None,
                 eps_abs: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, str, int]:
    """ProxQP's dense solve, warm from ``x0`` (cold when None): ``(x, y, z, status, iter)``.

    Settings: primal-dual LDLT, ``eps_abs`` with ``eps_rel = 0``, the duality gap checked at
    ``eps_abs`` (without it a warm start can stop on a wrong active set), primal
    infeasibility declared below 1e-12 only (every level is feasible by construction), and
    no warm start of ``z`` (with box constraints ProxQP mishandles it).
    """
    from proxsuite import proxqp

    n, p, m = problem.H.shape[0], problem.A.shape[0], problem.C.shape[0]
    qp = proxqp.dense.QP(n, p, m, True, proxqp.dense.HessianType.Dense,
                         proxqp.dense.DenseBackend.PrimalDualLDLT)
    settings = qp.settings
    settings.eps_abs, settings.eps_rel = eps_abs, 0.0
    settings.check_duality_gap = True
    settings.eps_duality_gap_abs, settings.eps_duality_gap_rel = eps_abs, 0.0
    settings.eps_primal_inf = 1e-12
    settings.max_iter = PROXQP_MAX_ITER
    settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
    qp.init(problem.H, problem.g, problem.A, problem.b, problem.C, problem.l, problem.u,
            problem.lbox, problem.ubox)
    if x0 is None:
        qp.solve()
    else:
        qp.solve(x0, None, None)
    results = qp.results
    return (np.array(results.x), np.array(results.y), np.array(results.z),
            str(results.info.status).rpartition(".")[2], int(results.info.iter))


def _verified(problem: Problem, r: Rows,
              found: tuple[tuple[np.ndarray, ...], ActiveSet] | None, path: int,
              iterations: int) -> Solution | None:
    if found is None:
        return None
    (x, y, z), active = found
    if not kkt_satisfied(kkt_residuals(problem, x, y, z, r)):
        return None
    return Solution(x, y, z, active, path, iterations)


def _proxqp_path(problem: Problem, r: Rows, x0: np.ndarray | None, path: int,
                 iterations: int) -> tuple[Solution | None, Solution | None, str, dict, int]:
    """One ProxQP attempt (warm from ``x0`` or cold) with its polish and fallbacks.

    Returns the verified solution (or None), ProxQP's own answer when it meets
    :data:`LOOSE_TOLERANCE` (or None), its status, residuals and the iterations so far.
    """
    warm = path == WARM
    x, y, z, status, count = proxqp_solve(problem, x0 if warm else None,
                                          PROXQP_EPS_WARM if warm else PROXQP_EPS_COLD)
    iterations += count
    polished = refine(problem, support(problem, z, r), bounds=r, hint=z)
    solution = _verified(problem, r, polished, path, iterations)
    residuals = kkt_residuals(problem, x, y, z, r)
    if solution is None and kkt_satisfied(residuals):  # a vertex the polish cycles on
        solution = Solution(x, y, z, support(problem, z, r), path, iterations)
    if solution is None and warm and x0 is not None:  # from the feasible x0 (ProxQP's path)
        found = primal_active_set(problem, x0, np.abs(z), r)
        solution = _verified(problem, r, found, WARM, iterations)
    loose = (Solution(x, y, z, support(problem, z, r), LOOSE, iterations)
             if max(residuals.values()) <= LOOSE_TOLERANCE else None)
    return solution, loose, status, residuals, iterations


def _solve_with_proxqp(problem: Problem, x0: np.ndarray | None, what: str,
                       r: Rows) -> Solution:
    """Steps 3 to 6 of :func:`solve` (the guess and the primal active-set method failed)."""
    iterations, status = 0, "not run"
    residuals: dict[str, float] = {}
    best: tuple[float, Solution] | None = None
    for path in ((WARM, COLD) if x0 is not None else (COLD,)):
        solution, loose, status, residuals, iterations = _proxqp_path(problem, r, x0, path,
                                                                      iterations)
        if solution is not None:
            return solution
        worst = max(residuals.values())
        if loose is not None and (best is None or worst < best[0]):
            best = worst, loose
    if best is not None:
        return best[1]._replace(iterations=iterations)
    if x0 is not None:  # the feasible start: every bound and every level above still hold
        p, size = problem.A.shape[0], r.G.shape[0]
        start = kkt_residuals(problem, x0, np.zeros(p), np.zeros(size), r)
        if max(start["equality"], start["inequality"]) <= TOLERANCE:
            return Solution(x0, np.zeros(p), np.zeros(size), tight(problem, x0, r), KEPT,
                            iterations)
    raise QPSolverError(what, status, residuals)


def solve(problem: Problem, guess: ActiveSet | None, x0: np.ndarray | None, what: str,
          bounds: Rows | None = None) -> Solution:
    """Solve ``problem`` exactly (see the module docstring), or raise.

    Args:
        problem: The QP (convex; strictly convex, or with a unique quantity of interest).
        guess: An active set to start from (the previous step's); None for the empty one.
        x0: A feasible point to warm-start ProxQP from (the previous level's solution).
        what: The level, in words, for the error message.
        bounds: ``rows(problem)``, when already computed (levels sharing their rows).

    Returns:
        The verified solution, with the path that produced it.

    Raises:
        QPSolverError: No path gave a point that passes the KKT check.
    """
    r = bounds if bounds is not None else rows(problem)
    start = empty_active_set(problem)
    if guess is not None and guess.upper.shape == start.upper.shape:
        # a bound that has become infinite is not held
        start = ActiveSet(guess.upper & r.has_hi, guess.lower & r.has_lo)
    solution = _verified(problem, r, refine(problem, start, bounds=r), GUESSED, 0)
    if solution is not None:
        return solution
    if x0 is not None:  # from the feasible x0, the rows in their order
        found = primal_active_set(problem, x0, np.zeros(r.G.shape[0]), r)
        solution = _verified(problem, r, found, PRIMAL, 0)
        if solution is not None:
            return solution
    return _solve_with_proxqp(problem, x0, what, r)


__all__ = ["COLD", "GUESSED", "KEPT", "LOOSE", "PRIMAL", "TOLERANCE", "WARM", "ActiveSet",
           "Problem", "Rows", "Solution", "independent", "inequality_rows", "kkt_residuals",
           "kkt_satisfied", "primal_active_set", "proxqp_solve", "refine", "solve",
           "solve_active_set", "support", "tight"]
