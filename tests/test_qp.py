"""The ``qp`` law (task-space inverse dynamics as a cascade of QPs), each claim against an
independent reference: computed torque, the linear error dynamics, the URDF's limits,
active-set enumeration, scipy's SLSQP and brute force over the joint bounds' parabolas."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import random_paper_state, shared
from scipy.optimize import minimize
from test_simulation import departure

import wmm
from controllers import TaskSpaceComputedTorque
from controllers import qp_solver as qs
from controllers.qp import TaskSpaceQP
from controllers.qp_bounds import joint_bounds
from controllers.qp_cascade import Bounds, TaskLevel, solve_cascade
from wmm import paper, scenarios, trajectories
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.io.limit_report import limit_usage
from wmm.model.robots import tiago
from wmm.scenarios.builtin import PAPER_LIMITS
from wmm.scenarios.scenario import Perturbations
from wmm.sim.mismatch import Mismatch, Payload
from wmm.tasks import FramePosition, PlanarPoint, TaskStack

UNBOUNDED = dict(effort_limit=None, position_limits=None, velocity_limits=None)


@pytest.fixture(scope=shared("module"))
def tiago_robot():
    return tiago()


# --------------------------------------------------------------------------- no bound active
def test_with_no_bound_active_the_qp_torque_is_computed_torque(robot, rng):
    traj = trajectories.paper_line()
    qp = TaskSpaceQP(robot, traj, **UNBOUNDED)
    ct = TaskSpaceComputedTorque(robot, traj)
    worst = 0.0
    for _ in range(200):
        qpaper, nu = random_paper_state(rng)
        q, t = paper.q_from_paper(robot, qpaper), float(rng.uniform(0.0, 40.0))
        expected = ct.compute(t, State(robot, q, nu))
        got = qp.compute(t, State(robot, q, nu))
        worst = max(worst, float(np.abs(got - expected).max() / np.abs(expected).max()))
    assert worst < 1e-8, worst


def test_on_tiago_every_row_follows_the_linear_error_dynamics(tiago_robot):
    """Continuous mode: e_ddot + Kd e_dot + Kp e = 0 on every row, as computed torque does
    (test_tiago), with the redundancy resolved in the same null space."""
    scenario = scenarios.get("tiago-line")
    setup = scenario.setup(tiago_robot)
    law = TaskSpaceQP(tiago_robot, setup.trajectory, **UNBOUNDED,
                      **scenario.options_for("qp", tiago_robot))
    run = wmm.simulate(tiago_robot, law, setup.q0, setup.nu0, 0.5, 1e-3, mode="continuous")
    assert run.completed
    assert departure(tiago_robot, run, setup.trajectory).max() < 1e-8


# --------------------------------------------------------------------------- bounds hold
@pytest.fixture(scope=shared("module"))
def limited():
    """paper-line-limited, 13 s: qp with E at priority 0 and C at 1, and computed torque
    (clipped by the motors)."""
    scenario = scenarios.get("paper-line-limited")
    setup = scenario.setup()
    return scenario, {
        "qp": scenario.run("qp", setup=setup, duration=13.0,
                           gains={"priorities": {"E": 0, "C": 1}}),
        "ct": scenario.run("computed-torque", setup=setup, duration=13.0)}


def _norms(result, rows):
    return np.linalg.norm(result.error[:, rows], axis=1)


def test_the_limited_line_respects_the_torques_and_the_priority_helps(limited):
    scenario, runs = limited
    qp, ct = runs["qp"], runs["ct"]
    assert qp.completed and ct.completed
    limits = np.array(PAPER_LIMITS)
    commanded = qp.series["tau_commanded"]
    # the commanded torque within its bounds; the clip that put it there is rounding
    assert np.all(np.abs(commanded) <= limits)
    assert qp.series["qp_torque_clip"].max() <= qs.TOLERANCE * (1.0 + limits.max())
    assert np.abs(ct.series["tau_commanded"]).max(axis=0)[0] > 3 * limits[0]  # CT asks more
    assert qp.series["qp_active_bounds"][:, 0].max() >= 1
    ee, c = slice(0, 3), slice(3, 5)
    late = qp.t >= scenario.transient
    for run in (qp, ct):
        assert _norms(run, ee)[late].max() < 1e-6 and _norms(run, c)[late].max() < 1e-6
    # E at priority 0: the largest error of both is the initial one (1.98085 m, to 1e-6);
    # after the first approach (0.8 s) E's rebound stays lower (1.146 m against 1.263 m)
    for run in (qp, ct):
        assert _norms(run, ee).max() == pytest.approx(_norms(run, ee)[0], abs=1e-5)
    after = qp.t >= 0.8
    assert _norms(qp, ee)[after].max() < _norms(ct, ee)[after].max() - 0.05


def test_a_known_payload_under_50_nm_completes_where_computed_torque_diverges():
    scenario = scenarios.get("paper-line")
    setup = scenario.setup()
    heavy = setup._replace(robot=Mismatch(payload=Payload(2.0)).apply(setup.robot))
    limits = Perturbations(effort_limit=50.0)
    gains = {"kp": 400.0, "kd": 40.0}
    ct = scenario.run("computed-torque", limits, setup=heavy, duration=3.0, gains=gains)
    qp = scenario.run("qp", limits, setup=heavy, duration=3.0, gains=gains)
    assert ct.status == "diverged"
    assert qp.completed, qp.meta.get("cause")
    assert np.abs(qp.series["tau_commanded"]).max() <= 50.0
    assert qp.series["qp_active_bounds"][:, 0].max() == 5


@pytest.fixture(scope=shared("module"))
def tiago_limits(tiago_robot):
    scenario = scenarios.get("tiago-limits")
    setup = scenario.setup(tiago_robot)
    return {law: scenario.run(law, setup=setup, duration=2.0)
            for law in ("computed-torque", "qp")}


def test_tiago_stays_within_its_urdf_limits_where_computed_torque_leaves_them(tiago_robot,
                                                                              tiago_limits):
    ct, qp = tiago_limits["computed-torque"], tiago_limits["qp"]
    assert qp.completed, qp.meta.get("cause")
    left = [row.joint for row in limit_usage(tiago_robot, ct)
            if row.position > 1.0 or row.velocity > 1.0]
    assert "arm_7_joint" in left
    for row in limit_usage(tiago_robot, qp):
        assert not row.position > 1.0 and not row.velocity > 1.0, row
    assert qp.series["qp_active_bounds"][:, 1].max() >= 1  # the joint limits did act


# --------------------------------------------------------------------------- KKT references
def _enumerate(problem: qs.Problem) -> np.ndarray:
    """The minimizer of a strictly convex QP by trying every active set (3^rows)."""
    r = qs.rows(problem)
    best, value = None, np.inf
    for choice in itertools.product((0, 1, 2), repeat=r.G.shape[0]):
        choice = np.array(choice)
        active = qs.ActiveSet((choice == 2) & r.has_hi, (choice == 1) & r.has_lo)
        if np.count_nonzero(active.upper | active.lower) != np.count_nonzero(choice):
            continue
        point = qs.solve_active_set(problem, active, r)
        if point is None or not qs.kkt_satisfied(qs.kkt_residuals(problem, *point, r), 1e-10):
            continue
        x = point[0]
        f = 0.5 * x @ problem.H @ x + problem.g @ x
        if f < value:
            best, value = x, f
    assert best is not None
    return best


def test_each_solution_is_the_one_active_set_enumeration_finds(rng):
    for _ in range(40):
        n = 3
        M = rng.normal(size=(n, n))
        H = M @ M.T + 0.1 * np.eye(n)
        C = rng.normal(size=(n, n))
        centre = rng.normal(size=n)
        l, u = C @ centre - rng.uniform(0.1, 1, n), C @ centre + rng.uniform(0.1, 1, n)
        lbox, ubox = centre - rng.uniform(0.1, 1, n), centre + rng.uniform(0.1, 1, n)
        problem = qs.Problem(H, 3 * rng.normal(size=n), np.zeros((0, n)), np.zeros(0), C,
                             l, u, lbox, ubox)
        solution = qs.solve(problem, None, centre, "test")
        np.testing.assert_allclose(solution.x, _enumerate(problem), atol=1e-10)
        assert qs.kkt_satisfied(qs.kkt_residuals(problem, solution.x, solution.y,
                                                 solution.z), 1e-9)
        # ProxQP alone, checked by the same KKT conditions, agrees to its own accuracy
        x = qs.proxqp_solve(problem, None, 1e-10)[0]
        np.testing.assert_allclose(x, solution.x, atol=1e-7)


def test_a_guess_that_needs_more_corrections_than_allowed_is_settled_by_the_primal_method(rng):
    """13 box rows bind, the guess (none held) may add 10: before ProxQP, the primal
    active-set method from the feasible start answers, exact (BVLS, an independent active-set
    solver on the same cost as a least-squares problem, to 1e-10)."""
    from scipy.optimize import lsq_linear

    for _ in range(5):
        n = 16
        M = rng.normal(size=(n, n))
        H = np.eye(n) + 0.1 * M @ M.T / n
        target = rng.choice([-1.0, 1.0], n) * rng.uniform(1.5, 4.0, n)  # the free minimizer
        target[:3] = rng.uniform(-0.5, 0.5, 3)
        g = -H @ target
        problem = qs.Problem(H, g, np.zeros((0, n)), np.zeros(0), np.zeros((0, n)),
                             np.zeros(0), np.zeros(0), -np.ones(n), np.ones(n))
        assert qs.refine(problem, qs.empty_active_set(problem)) is None  # the guess fails
        solution = qs.solve(problem, None, np.zeros(n), "box")
        assert solution.path == qs.PRIMAL and solution.iterations == 0  # no ProxQP call
        assert np.count_nonzero(solution.active.upper | solution.active.lower) == 13
        assert qs.kkt_satisfied(qs.kkt_residuals(problem, solution.x, solution.y,
                                                 solution.z), 1e-9)
        # 1/2 x^T H x + g^T x = 1/2 |L^T x + L^-1 g|^2 + const, H = L L^T
        L = np.linalg.cholesky(H)
        reference = lsq_linear(L.T, -np.linalg.solve(L, g), bounds=(-1.0, 1.0),
                               method="bvls", tol=1e-15)
        np.testing.assert_allclose(solution.x, reference.x, atol=1e-10)


def _cost(level: TaskLevel):
    return lambda y: float(np.sum(level.weights * (level.jacobian @ y - level.target) ** 2))


def test_the_cascade_is_lexicographic_by_slsqp_at_random_states(robot, rng):
    """At random states with tight torques: level 0's residual is SLSQP's minimum under the
    bounds, and level 1's its minimum with level 0's held."""
    traj = trajectories.paper_line()
    law = TaskSpaceQP(robot, traj, effort_limit=3.0, position_limits=None,
                      velocity_limits=None, priorities={"E": 0, "C": 1})
    checked = 0
    for _ in range(12):
        qpaper, nu = random_paper_state(rng)
        state = State(robot, paper.q_from_paper(robot, qpaper), 0.2 * nu)
        H, h = terms.mass_matrix(state), terms.bias(state)
        levels = law.task_levels(1.0, state)
        x = law.compute(1.0, State(robot, state.q, state.nu)) - h
        x = np.linalg.solve(H, x)
        torque = {"type": "ineq", "fun": lambda y, H=H, h=h: np.concatenate(
            (3.0 - (H @ y + h), 3.0 + (H @ y + h)))}
        options = {"ftol": 1e-14, "maxiter": 500}
        start = np.linalg.solve(H, np.clip(h, -3, 3) - h)
        first = minimize(_cost(levels[0]), start, constraints=[torque], method="SLSQP",
                         options=options)
        assert _cost(levels[0])(x) <= first.fun + 1e-6 * (1 + first.fun)
        f0 = _cost(levels[0])
        held = {"type": "ineq", "fun": lambda y, best=first.fun, f=f0:
                best + 1e-9 * (1 + best) - f(y)}
        second = minimize(_cost(levels[1]), x, constraints=[torque, held], method="SLSQP",
                          options=options)
        if second.success:
            assert _cost(levels[1])(x) <= second.fun + 1e-5 * (1 + second.fun)
            checked += 1
        assert np.all(np.abs(H @ x + h) <= 3.0 * (1 + 1e-9))
    assert checked >= 8


def test_a_conflict_between_torque_and_joint_bounds_is_resolved_in_order(rng):
    """Joint bounds the torque bounds forbid give way by the least amount (v*), never the
    torque bounds; the run goes on."""
    n = 3
    M = rng.normal(size=(n, n))
    H = M @ M.T + np.eye(n)
    h = rng.normal(size=n)
    bounds = Bounds(-np.ones(n), np.ones(n), np.full(n, 50.0), np.full(n, 60.0))
    level = TaskLevel(np.eye(n)[:2], np.zeros(2), np.ones(2))
    outcome = solve_cascade(H, h, bounds, [level], np.zeros(n), {}, np.zeros(n))
    tau = H @ outcome.nudot + h
    assert np.all(np.abs(tau) <= 1 + 1e-9)
    assert np.abs(outcome.bound_slack).max() > 1.0
    # the least violation: SLSQP on min |x - clip(x, 50, 60)|^2 under the torque bounds
    ref = minimize(lambda y: float(np.sum(np.minimum(y - 50.0, 0) ** 2)), np.zeros(n),
                   constraints=[{"type": "ineq", "fun": lambda y: 1 - np.abs(H @ y + h)}],
                   method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
    assert np.sum(outcome.bound_slack ** 2) == pytest.approx(ref.fun, rel=1e-6)


def test_the_joint_bounds_are_those_of_the_parabolas_by_brute_force(rng):
    T, M = 1e-2, 10.0
    for _ in range(200):
        q_min, q_max, dq_max = -1.0, 1.0, 2.0
        q = rng.uniform(-0.99, 0.99)
        dq = rng.uniform(-1.9, 1.9)
        if dq * dq > 2 * M * (q_max - q if dq > 0 else q - q_min):
            continue  # not viable: the bounds then ask for the best effort
        lower, upper = joint_bounds(q, dq, q_min, q_max, dq_max, M, T)
        grid = np.linspace(lower - 50, upper + 50, 4001)
        t = np.linspace(0, T, 101)[:, None]
        path = q + t * dq + 0.5 * t * t * grid
        q1, dq1 = q + T * dq + 0.5 * T * T * grid, dq + T * grid
        ok = ((path.min(axis=0) >= q_min) & (path.max(axis=0) <= q_max)
              & (np.abs(dq1) <= dq_max)
              & (dq1 <= np.sqrt(np.maximum(2 * M * (q_max - q1), 0)))
              & (dq1 >= -np.sqrt(np.maximum(2 * M * (q1 - q_min), 0))))
        step = grid[1] - grid[0]
        assert grid[ok].min() == pytest.approx(lower, abs=step)
        assert grid[ok].max() == pytest.approx(upper, abs=step)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("make, message", [
    (lambda: FramePosition("ee_link", weight=-1.0), r"FramePosition\('ee_link'\)\.weight"),
    (lambda: FramePosition("ee_link", weight=float("nan")), r"\.weight: expected a positive"),
    (lambda: PlanarPoint("C", priority=1.5), r"PlanarPoint\('C'\)\.priority"),
    (lambda: PlanarPoint("C", priority=-1), r"\.priority: expected an integer >= 0"),
])
def test_a_bad_weight_or_priority_is_refused_naming_the_task(make, message):
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        make()


@pytest.mark.parametrize("options, message", [
    (dict(effort_limit=[1.0, 2.0]), "effort_limit"),
    (dict(position_limits=([0.0, 0.0, 0.0], [1.0, -1.0, 1.0])), r"lower > upper.*joint"),
    (dict(position_limits=([0.0], [1.0])), "position_limits: expected lower as 3"),
    (dict(velocity_limits=[1.0, 2.0]), "velocity_limits"),
    (dict(priorities={"E": 0, "C": 2}), "priorities: no task holds level 1"),
    (dict(priorities={"X": 0}), "priorities: no task named 'X'"),
    # two names of one task (its name and the end effector's alias): one would win silently
    (dict(priorities={"ee": 0, "E": 1}), "priorities: 'ee' and 'E' both name the task 'E'"),
    (dict(weights={"E": 1.0, "ee": 2.0}), "weights: 'E' and 'ee' both name the task 'E'"),
    (dict(weights={"E": 0.0}), r"weights\['E'\]\.weight"),
    (dict(limit_margin=1.0), "limit_margin"),
    # three contacts share 598.4 N at rest: a floor of 200 N on each cannot hold
    (dict(min_normal=200.0), r"min_normal: 200 N on each of the 3 contacts.*at most 199\.5 N"),
])
def test_bad_law_options_are_refused_at_construction(robot, options, message):
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        TaskSpaceQP(robot, trajectories.paper_line(), **options)


def test_a_level_no_task_holds_is_refused(robot):
    stack = TaskStack([FramePosition(robot.ee_frame, name="E"),
                       PlanarPoint(robot.c_frame, name="C", priority=2)])
    with pytest.raises(wmm.InvalidArgumentError, match="no task holds level 1"):
        TaskSpaceQP(robot, trajectories.paper_line(), tasks=stack)


def test_a_solver_failure_ends_the_run_with_its_cause_and_keeps_the_partial_result(
        robot, monkeypatch):
    import controllers.qp_cascade as cascade

    real = cascade.solve_task_level
    calls = {"n": 0}

    def failing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 100:
            raise wmm.QPSolverError("task level 0", "PROXQP_MAX_ITER_REACHED",
                                    {"inequality": 1e-3})
        return real(*args, **kwargs)

    monkeypatch.setattr(cascade, "solve_task_level", failing)
    scenario = scenarios.get("paper-line-limited")
    result = scenario.run("qp", duration=1.0, backend="python")  # the Python cascade's
    assert result.status == "controller-error"
    assert "QPSolverError: task level 0: not solved" in result.meta["cause"]
    assert "PROXQP_MAX_ITER_REACHED" in result.meta["cause"]
    assert 0.09 < result.last_time < 0.11
    assert np.isfinite(result.series["qp_slack"][:99]).all()


def test_the_cli_takes_priorities_and_reports_the_bounds(tmp_path):
    from click.testing import CliRunner

    from wmm.cli import main

    args = ["simulate", "--scenario", "paper-line-limited", "--controller", "qp",
            "--duration", "0.3", "--no-progress", "--out", str(tmp_path / "run"),
            "--priority", "ee,platform", "--weights", "E=2"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "qp: time at a bound" in result.output and "qp: largest slack" in result.output
    wheel = next(line for line in result.output.splitlines()
                 if line.startswith("wheel_right_joint") and len(line.split()) == 3)
    assert float(wheel.split()[1]) == pytest.approx(0.3, abs=2e-3)  # at 3 N m throughout
    assert (tmp_path / "run" / "qp_bounds.png").is_file()
    stored = wmm.Result.load(tmp_path / "run")
    assert stored.meta["controller_parameters"]["task_priorities"] == [0, 1]
    assert stored.meta["controller_parameters"]["task_weights"] == [2.0, 1.0]
    bad = CliRunner().invoke(main, [*args[:-4], "--priority", "ee,nothing"])
    assert bad.exit_code == 2 and "no task named 'nothing'" in bad.output


def test_the_cli_gives_the_qp_options_to_the_laws_that_take_them(tmp_path):
    """--priority, --weights, --traction-mu, --min-normal go to qp in a comparison with a law
    that lacks them; refused, naming the option, when no law of the run takes them."""
    from click.testing import CliRunner

    from wmm.cli import main

    args = ["simulate", "--controller", "computed-torque", "--controller", "qp", "--duration",
            "0.01", "--no-progress", "--no-plots", "--out", str(tmp_path / "run"),
            "--priority", "ee,platform", "--weights", "E=2", "--traction-mu", "0.8"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    qp = wmm.Result.load(tmp_path / "run" / "qp").meta["controller_parameters"]
    assert qp["task_priorities"] == [0, 1] and qp["task_weights"] == [2.0, 1.0]
    assert qp["traction_mu"] == 0.8
    alone = CliRunner().invoke(main, [*args[:3], *args[5:], "--out", str(tmp_path / "b")])
    assert alone.exit_code == 2 and "Invalid value for --priority" in alone.output
    assert "Traceback" not in alone.output


@pytest.mark.parametrize(("option", "value", "words"), [
    ("--priority", "ee,EE", "named twice"),       # the later would silently win
    ("--weights", "E=1,E=2", "named twice"),
    ("--priority", "ee,E", "'ee' and 'E' both name the task 'E'"),
    ("--priority", "ee+,platform", "expected task names"),
    ("--weights", "=1", "expected TASK=WEIGHT"),
    ("--priority", "ee,nothing", "no task named 'nothing'"),
    ("--weights", "E=-1", "expected a positive finite number"),
])
def test_the_cli_refuses_bad_priorities_and_weights_naming_the_option(tmp_path, option, value,
                                                                       words):
    from click.testing import CliRunner

    from wmm.cli import main

    result = CliRunner().invoke(main, ["simulate", "--controller", "qp", "--duration", "0.01",
                                       "--no-progress", "--no-plots", "--out",
                                       str(tmp_path / "run"), option, value])
    assert result.exit_code == 2, result.output
    assert f"Invalid value for {option}:" in result.output and words in result.output
    assert not (tmp_path / "run").exists()


def test_the_cli_refuses_the_laws_dt_as_a_param(tmp_path):
    """The law's dt is the run's period (its viable bounds' horizon): --param dt would set
    the horizon apart from the period the run steps at."""
    from click.testing import CliRunner

    from wmm.cli import main

    result = CliRunner().invoke(main, ["simulate", "--controller", "qp", "--duration", "0.01",
                                       "--no-progress", "--out", str(tmp_path / "run"),
                                       "--param", "dt=0.01"])
    assert result.exit_code == 2 and "--param" in result.output and "--dt" in result.output


def test_the_kkt_check_sees_a_point_off_its_bound_that_the_residuals_miss():
    """QP-NOTES' warm-start stop: stationarity and feasibility exact, x 5e-6 inside the bound
    its multiplier says is active; only complementarity shows it."""
    n = 5
    problem = qs.Problem(2 * np.eye(n), np.full(n, -4.0), np.zeros((0, n)), np.zeros(0),
                         np.zeros((0, n)), np.zeros(0), np.zeros(0), -np.ones(n), np.ones(n))
    x = np.full(n, 0.999995)
    z = 4.0 - 2.0 * x  # stationarity: 2 x - 4 + z = 0
    residuals = qs.kkt_residuals(problem, x, np.zeros(0), z)
    assert residuals["stationarity"] < 1e-15 and residuals["inequality"] == 0.0
    assert residuals["complementarity"] > 1e-6
    assert not qs.kkt_satisfied(residuals)
    np.testing.assert_allclose(qs.solve(problem, None, x, "toy").x, 1.0, atol=1e-14)
