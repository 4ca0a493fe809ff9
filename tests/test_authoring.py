"""Authoring: the worked example task, the public checker and its messages, partial
orientations, splines through waypoints (Python and native), MuJoCo's XML, data frames."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from test_simulation import analytic_error

import wmm
from wmm.dynamics.state import State
from wmm.tasks import FramePosition, TaskStack, TaskTerms
from wmm.testing import TaskCheckError, check_task, random_states

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _example(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def custom_task():
    return _example("custom_task")


# --------------------------------------------------------------------------- the worked example
def test_the_worked_example_passes_the_checker_and_follows_the_error_ode(custom_task, capsys):
    """Every row of the example's stack, its own task included, follows
    eddot + 4 edot + 4 e = 0 from the recorded start (continuous control, RK4 at 1 kHz)."""
    result = custom_task.main(["--duration", "3"])
    out = capsys.readouterr().out
    assert "check_task: worst discrepancy" in out and "rows: z_E, reach, x_C, y_C" in out
    assert result.completed and result.meta["labels"] == ["z_E", "reach", "x_C", "y_C"]
    expected = analytic_error(result.t, result.error[0], _rate0(result), 4.0, 4.0)
    assert np.abs(result.error[0, 1]) > 0.1  # a real transient on the reach row
    assert np.abs(result.error - expected).max() < 1e-9  # observed 2e-13


def _rate0(result):
    robot = wmm.paper_robot()
    module = _example("custom_task")
    stack = TaskStack([FramePosition(robot.ee_frame, "z", name="E"),
                       module.FrameDistance(robot.ee_frame, robot.c_frame, 0.7),
                       wmm.tasks.PlanarPoint(robot.c_frame, name="C")]).bind(robot,
                                                                             module.reference)
    return stack.compute(State(robot, result.q_pin[0], result.nu[0]), 0.0).error_rate


def test_the_example_task_s_terms_are_its_closed_forms(custom_task, robot):
    """Against an independent computation: e from the frames' positions; J by pinocchio's
    own frame Jacobians times S."""
    import pinocchio as pin

    task = TaskStack([custom_task.FrameDistance(robot.ee_frame, robot.c_frame, 0.7)]).bind(robot)
    data = robot.model.createData()
    for q, nu in random_states(robot, 3, rng=4):
        terms = task.compute(State(robot, q, nu), 0.0)
        pin.framesForwardKinematics(robot.model, data, q)
        pin.computeJointJacobians(robot.model, data, q)
        ids = [robot.model.getFrameId(f) for f in (robot.ee_frame, robot.c_frame)]
        d = data.oMf[ids[0]].translation - data.oMf[ids[1]].translation
        J = [pin.getFrameJacobian(robot.model, data, i, pin.LOCAL_WORLD_ALIGNED)[:3] for i in ids]
        n = d / np.linalg.norm(d)
        np.testing.assert_allclose(terms.error, [np.linalg.norm(d) - 0.7], atol=1e-14)
        np.testing.assert_allclose(terms.jacobian[0], n @ (J[0] - J[1]) @ robot.S_matrix,
                                   atol=1e-14)


# --------------------------------------------------------------------------- the checker
def _broken(custom_task, fault: str):
    class Broken(custom_task.FrameDistance):
        def compute(self, state, t, reference):
            terms = super().compute(state, t, reference)
            if fault == "J":
                J = terms.jacobian.copy()
                J[0, 3] += 1e-3
                return terms._replace(jacobian=J)
            if fault == "edot":
                return terms._replace(error_rate=terms.error_rate * 1.01)
            if fault == "drift":
                return terms._replace(drift=terms.drift - 1e-5)
            if fault == "shape":
                return terms._replace(jacobian=terms.jacobian[:, :-1])
            if fault == "nan":
                return terms._replace(drift=terms.drift * np.nan)
            raise AssertionError(fault)
    return Broken


@pytest.mark.parametrize("fault, message", [
    ("J", r"^check_task: J: row 0 \('reach' of FrameDistance\('ee_link', 'C', 0\.7\)\): "
          r"J\[:, 3\] is .*, finite differences give .*, off by .* \(allowed 1e-07\) at state "
          r"0 \(t = .* s\)$"),
    ("edot", r"^check_task: edot: row 0 \('reach' .*\): edot is .*, finite differences give"),
    ("drift", r"^check_task: drift: row 0 .*: J nudot \+ drift is .* off by 1e-05"),
    ("shape", r"^check_task: jacobian has shape \(1, 4\), expected \(1, 5\) \(1 rows: "
              r"\['reach'\]\) at state 0"),
    ("nan", r"^check_task: row 0 \('reach' .*\): drift is not finite at state 0"),
])
def test_the_checker_names_the_check_the_row_and_the_discrepancy(custom_task, robot, fault,
                                                                 message):
    task = _broken(custom_task, fault)(robot.ee_frame, robot.c_frame, 0.7)
    with pytest.raises(TaskCheckError, match=message) as info:
        check_task(task, robot)
    assert isinstance(info.value, AssertionError) and isinstance(info.value, wmm.WmmError)


def test_the_checker_passes_the_built_in_tasks_and_reports_its_worst(custom_task, robot):
    report = check_task(custom_task.FrameDistance(robot.ee_frame, robot.c_frame, 0.7), robot,
                        rng=np.random.default_rng(3))
    assert report.states == 6 and set(report.worst) == {"edot", "J", "drift"}
    assert 0 < max(report.worst.values()) < 1e-8  # observed 7e-11


def test_the_checker_refuses_bad_arguments(robot):
    with pytest.raises(wmm.InvalidArgumentError, match=r"^check_task: expected h > 0"):
        check_task(FramePosition(robot.ee_frame), robot, wmm.trajectories.paper_line(), h=0.0)
    with pytest.raises(wmm.InvalidArgumentError, match="takes 3 rows from a trajectory"):
        check_task(FramePosition(robot.ee_frame), robot)
    stack, line = wmm.paper.paper_stack(robot), wmm.trajectories.paper_line()
    with pytest.raises(wmm.InvalidArgumentError, match=r"^check_task: states: expected at "
                       r"least one state"):  # nothing checked passed, states=0
        check_task(stack, robot, line, states=[])
    with pytest.raises(wmm.InvalidArgumentError, match=r"^check_task: expected h > 0 and "
                       r"finite.*h=inf"):  # it was q's NaN, after the first step
        check_task(stack, robot, line, h=float("inf"))
    for t_range in ((float("nan"), 1.0), (5.0, 1.0), 3.0):  # an OverflowError, or none
        with pytest.raises(wmm.InvalidArgumentError, match=r"^check_task: t_range: expected "
                           r"\(start, end\)"):
            check_task(stack, robot, line, t_range=t_range)  # type: ignore[arg-type]
    for rng in ("a", -1, 1.5, True):  # a TypeError or a ValueError from numpy, or a seed 1
        with pytest.raises(wmm.InvalidArgumentError, match=r"^check_task: rng: expected a "
                           r"numpy Generator, a seed"):
            check_task(stack, robot, line, rng=rng)  # type: ignore[arg-type]


def test_a_custom_task_term_class_is_the_contract():
    assert TaskTerms._fields == ("value", "target", "error", "error_rate", "jacobian", "drift")


# --------------------------------------------------------------------------- partial orientation
def _tiago_states(robot, setup, rng, count):
    import pinocchio as pin

    return [(pin.integrate(robot.model, setup.q0, rng.uniform(-0.4, 0.4, robot.nv)),
             rng.uniform(-1, 1, robot.nu_size)) for _ in range(count)]


@pytest.mark.parametrize("axes", ["xy", "yz", "zx", "z"])
def test_a_partial_orientation_is_those_rows_of_the_full_one(robot, rng, axes):
    """Each kept row equals the full task's row (value, target, e, edot, J, b), in order."""
    from wmm.tasks import FrameOrientation

    target = np.array(wmm.scenarios.builtin.level(np.eye(3)))
    full = TaskStack([FrameOrientation(robot.ee_frame, target)]).bind(robot)
    part = TaskStack([FrameOrientation(robot.ee_frame, target, axes=axes)]).bind(robot)
    rows = ["xyz".index(a) for a in axes]
    assert part.dim == len(axes) and part.labels == tuple(f"r{a}_ee_link" for a in axes)
    for q, nu in random_states(robot, 4, rng=rng):
        state = State(robot, q, nu)
        for a, b in zip(part.compute(state, 1.0), full.compute(state, 1.0), strict=True):
            np.testing.assert_allclose(a, b[rows], rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("axes", ["xy", "yz", "x"])
def test_a_partial_orientation_passes_the_checker(robot, axes):
    import pinocchio as pin

    from wmm.tasks import FrameOrientation

    for target in (None, pin.exp3(np.array([0.4, -1.0, 2.0]))):
        report = check_task(FrameOrientation(robot.ee_frame, target, axes=axes), robot)
        assert max(report.worst.values()) < 1e-8


def test_two_rows_zero_leave_a_rotation_about_the_third_axis(robot):
    """axes='xy' at zero error: R_d^T R is a rotation about z, so the frames' z axes agree."""
    import pinocchio as pin

    from wmm.tasks import FrameOrientation

    R_d = pin.exp3(np.array([0.3, -0.2, 0.5]))
    task = FrameOrientation(robot.ee_frame, R_d, axes="xy")
    for angle in (0.3, -1.2, 2.5):
        R = R_d @ pin.exp3(np.array([0.0, 0.0, angle]))
        e = pin.log3(R_d.T @ R)[task.rows]
        np.testing.assert_allclose(e, 0.0, atol=1e-15)
        np.testing.assert_allclose(R[:, 2], R_d[:, 2], atol=1e-15)


@pytest.mark.parametrize("axes", ["x", "yz", "zx"])
def test_a_partial_orientation_on_the_native_core_equals_python(axes, rng):
    """TIAGo: gripper position, its orientation's rows held level (from a target, and held
    from the first call), C: the native terms and torques equal Python's (1e-10)."""
    from controllers import TaskSpaceComputedTorque
    from wmm.sim import native
    from wmm.tasks import FrameOrientation, PlanarPoint

    if not native.AVAILABLE:
        pytest.skip(native.REASON)
    scenario = wmm.scenarios.get("tiago-level")
    setup = scenario.setup()
    robot = setup.robot
    target = setup.tasks.tasks[1].target
    for held in (target, None):
        stack = TaskStack([FramePosition(robot.ee_frame), FrameOrientation(
            robot.ee_frame, held, axes=axes), PlanarPoint(robot.c_frame)])
        law = TaskSpaceComputedTorque(robot, setup.trajectory, tasks=stack,
                                      **scenario.options_for("computed-torque", robot))
        fast = native.NativeController(law)
        assert fast.engine.dim == 5 + len(axes)
        for q, nu in _tiago_states(robot, setup, rng, 10):
            t = rng.uniform(0, 20)
            law.reset()
            fast.reset()
            reference = law.tasks.compute(State(robot, q, nu), t)
            for a, b in zip(fast.control_terms(q, nu, t)[2], reference, strict=True):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-10)
            law.reset()
            fast.reset()
            scale = max(1.0, np.abs(law(t, q, nu)).max())
            law.reset()
            np.testing.assert_allclose(fast.torque(q, nu, t), law(t, q, nu), rtol=0,
                                       atol=1e-10 * scale)


def test_bad_orientation_axes_are_named():
    from wmm.tasks import FrameOrientation

    for axes in ("xw", "xx", "", 3):
        with pytest.raises(wmm.InvalidArgumentError,
                           match=r"^FrameOrientation.axes: expected distinct letters of 'xyz', "
                                 f"got {axes!r}$"):
            FrameOrientation("ee_link", axes=axes)
    task = FrameOrientation("ee_link", axes="yz")
    assert repr(task) == "FrameOrientation('ee_link', axes='yz')"
    assert task.describe()["axes"] == "yz" and "axes" not in FrameOrientation("e").describe()


# --------------------------------------------------------------------------- splines
from wmm.trajectories import Spline  # noqa: E402

TIMES = np.array([0.0, 2.0, 5.0, 8.0, 12.0])
#: Near the paper's line: E ahead of C, bobbing; C weaving in y.
POINTS = np.array([[0.0, 1.0, 0.5, 0.0, 0.5], [0.4, 1.1, 0.55, 0.35, 0.6],
                   [1.0, 0.9, 0.45, 0.95, 0.45], [1.6, 1.05, 0.5, 1.55, 0.55],
                   [2.4, 1.0, 0.5, 2.35, 0.5]])


@pytest.mark.parametrize("ends", ["clamped", "natural"])
def test_a_spline_passes_its_waypoints_with_its_ends_conditions(ends):
    spline = Spline(TIMES, POINTS, ends)
    for t, point in zip(TIMES, POINTS, strict=True):
        np.testing.assert_allclose(spline(t)[0], point, rtol=0, atol=1e-14)
    start, end = spline(TIMES[0]), spline(TIMES[-1])
    if ends == "clamped":
        np.testing.assert_allclose(start[1], 0.0, atol=1e-15)
        np.testing.assert_allclose(end[1], 0.0, atol=1e-14)
    else:
        np.testing.assert_allclose(start[2], 0.0, atol=1e-14)
        np.testing.assert_allclose(end[2], 0.0, atol=1e-14)
    assert spline.dim == 5 and "ends=" + repr(ends) in repr(spline)


@pytest.mark.parametrize("ends", ["clamped", "natural"])
def test_a_spline_s_derivatives_against_finite_differences_and_scipy(ends):
    """Everywhere, the ends and outside them included: xd_dot and xd_ddot are central
    differences of xd and xd_dot (1e-8), and scipy's own evaluation (1e-12)."""
    from scipy.interpolate import CubicSpline

    spline, reference = Spline(TIMES, POINTS, ends), CubicSpline(TIMES, POINTS, bc_type=ends)
    h = 1e-6
    for t in np.concatenate([np.linspace(-2.0, 14.0, 41), TIMES + 3e-6, TIMES - 3e-6]):
        xd, xd_dot, xd_ddot = spline(t)
        if ends == "clamped" and min(abs(t - TIMES[0]), abs(t - TIMES[-1])) < 2 * h:
            continue  # the acceleration steps to zero there (below)
        plus, minus = spline(t + h), spline(t - h)
        np.testing.assert_allclose((plus[0] - minus[0]) / (2 * h), xd_dot, atol=1e-8)
        np.testing.assert_allclose((plus[1] - minus[1]) / (2 * h), xd_ddot, atol=1e-7)
        if TIMES[0] <= t <= TIMES[-1]:
            for order, value in enumerate((xd, xd_dot, xd_ddot)):
                np.testing.assert_allclose(value, reference(t, order), rtol=0, atol=1e-12)
    for end in TIMES[[0, -1]]:  # value and velocity continuous at the ends, either kind
        before, after = spline(end - 1e-9), spline(end + 1e-9)
        np.testing.assert_allclose(before[0], after[0], atol=1e-8)
        np.testing.assert_allclose(before[1], after[1], atol=1e-8)


def test_outside_its_times_a_spline_goes_straight_on():
    clamped, natural = Spline(TIMES, POINTS), Spline(TIMES, POINTS, "natural")
    np.testing.assert_array_equal(clamped(20.0)[0], POINTS[-1])  # at rest: holds
    np.testing.assert_allclose(clamped(-3.0)[0], POINTS[0], rtol=0, atol=1e-15)
    end = natural(TIMES[-1])
    np.testing.assert_allclose(natural(15.0)[0], end[0] + 3.0 * end[1], atol=1e-14)
    np.testing.assert_array_equal(natural(15.0)[2], 0.0)


def test_a_spline_from_a_csv_file(tmp_path):
    path = tmp_path / "waypoints.csv"
    path.write_text("# C on a weave\nt, x, y\n0, 0.0, 0.5\n\n2.5, 0.5, 0.7\n5, 1.0, 0.5\n")
    spline = Spline.from_csv(path, ends="natural")
    assert spline.columns == ("x", "y") and spline.dim == 2 and spline.ends == "natural"
    np.testing.assert_array_equal(spline.times, [0.0, 2.5, 5.0])
    np.testing.assert_allclose(spline(2.5)[0], [0.5, 0.7], atol=1e-15)


@pytest.mark.parametrize("text, message", [
    ("", r": is empty; expected a header"),
    ("x, y\n0, 1\n", r", line 1: expected a header 't, x, y\[, z\]' .* got 'x, y'"),
    ("t\n0\n1\n", r", line 1: expected a header"),
    ("t, x, x\n0, 1, 2\n1, 2, 3\n", r", line 1: expected distinct, non-empty column names"),
    ("t, x, y\n0, 1, 2\n1, 2\n", r", line 3: expected 3 values \(t, x, y\), got 2"),
    ("t, x, y\n0, 1, 2\n# note\n1, 2, abc\n", r", line 4, column 'y': expected a finite number, "
                                               r"got 'abc'"),
    ("t, x, y\n0, 1, 2\n1, nan, 2\n", r", line 3, column 'x': expected a finite number, got 'nan'"),
    ("t, x, y\n0, 1, 2\n1, 2, 3\n1, 4, 5\n", r", line 4, column 't': expected times that increase, "
                                           r"got 1.0 after 1.0"),
    ("t, x, y\n0, 1, 2\n", r": has 1 waypoint\(s\); a spline needs at least 2"),
])
def test_a_malformed_csv_file_is_named_with_its_line_and_column(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(wmm.InvalidArgumentError,
                       match=r"^Spline.from_csv: '" + str(path).replace("\\", "\\\\") + "'"
                       + message):
        Spline.from_csv(path)


def test_a_missing_csv_file_and_bad_arguments_are_named(tmp_path):
    with pytest.raises(wmm.InvalidArgumentError, match=r"nope.csv': cannot be read"):
        Spline.from_csv(tmp_path / "nope.csv")
    with pytest.raises(wmm.InvalidArgumentError, match=r"^Spline.ends: expected 'clamped' or "
                       r"'natural', got 'periodic'$"):
        Spline(TIMES, POINTS, "periodic")
    with pytest.raises(wmm.InvalidArgumentError, match=r"^Spline.times: expected strictly "
                       r"increasing times, got 2.0 after 5.0 \(index 2\)$"):
        Spline([0.0, 5.0, 2.0], POINTS[:3])
    with pytest.raises(wmm.InvalidArgumentError, match=r"^Spline.points: expected shape \(5, "
                       r"dim\), one row per time, got \(4, 5\)$"):
        Spline(TIMES, POINTS[:4])
    with pytest.raises(wmm.InvalidArgumentError, match="at least 2 times"):
        Spline([1.0], [[0.0]])
    for times, points in (([0.0, 1e-300, 1.0], [[0.0], [1.0], [0.0]]),  # slopes of 1e300
                          ([0.0, 1.0, 2.0], [[0.0], [1.7e308], [-1.7e308]])):
        with np.errstate(all="raise"), pytest.raises(  # and no warning on the way
                wmm.InvalidArgumentError, match=r"^Spline: its coefficients overflow float64"):
            Spline(times, points)


def _spline_scenario(ends="clamped"):
    from wmm.scenarios import Scenario, builtin

    return Scenario("spline-test", "the paper's robot through waypoints",
                    builtin._paper_robot, lambda robot: np.array(wmm.scenarios.PAPER_QP0),
                    lambda: Spline(TIMES, POINTS, ends), duration=14.0)


@pytest.mark.parametrize("ends", ["clamped", "natural"])
def test_a_spline_on_the_native_core_equals_python(robot, rng, ends):
    """The stack's terms (target, edot = J nu - xd_dot, drift = Jdot nu - xd_ddot) from the
    native spline equal Python's at times inside, at and beyond the waypoints (1e-10)."""
    from wmm.sim import native

    if not native.AVAILABLE:
        pytest.skip(native.REASON)
    scenario = _spline_scenario(ends)
    law = scenario.controller(setup=scenario.setup(robot))
    assert not native.runs_in_python(law)
    fast = native.NativeController(law)
    times = np.concatenate([TIMES, rng.uniform(-1.0, 14.0, 30)])
    for (q, nu), t in zip(random_states(robot, len(times), rng=rng), times, strict=True):
        reference = law.tasks.compute(State(robot, q, nu), t)
        for a, b in zip(fast.control_terms(q, nu, t)[2], reference, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-10)


def test_a_spline_scenario_runs_on_both_loops_alike(robot):
    from wmm.sim import native

    if not native.AVAILABLE:
        pytest.skip(native.REASON)
    scenario = _spline_scenario()
    runs = {backend: scenario.run(setup=scenario.setup(robot), duration=6.0, backend=backend)
            for backend in ("python", "native")}
    assert runs["native"].meta["backend"] == "native"
    for name in ("xd", "q", "tau"):
        np.testing.assert_allclose(getattr(runs["native"], name), getattr(runs["python"], name),
                                   rtol=0, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(runs["python"].xd[-1], Spline(TIMES, POINTS)(6.0)[0], atol=1e-15)
    assert np.abs(runs["python"].error[-1]).max() < 0.05  # tracking the waypoints


def test_the_native_core_refuses_a_misshapen_spline(robot):
    import dataclasses

    from wmm.sim import native

    if not native.AVAILABLE:
        pytest.skip(native.REASON)
    spec = Spline(TIMES, POINTS).native_spec()
    law = _spline_scenario().controller(setup=_spline_scenario().setup(robot))
    bad = dataclasses.replace(spec, coefficients=spec.coefficients[:-1])
    with pytest.raises(wmm.InvalidArgumentError, match="its description gives 5 or misshapen"):
        native._native.Engine(native.model_spec(robot), native.model_spec(robot),
                              native.task_specs(law.tasks), native._typed(
                                  bad, native._native.TrajectoryKind), native.law_spec(law))


# --------------------------------------------------------------------------- MuJoCo's XML
def _float_arrays(model):
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name, None)
        if isinstance(value, np.ndarray) and value.dtype == np.float64:
            out[name] = value
    return out


@pytest.mark.parametrize("robot_name", ["paper", "tiago"])
def test_the_saved_xml_is_the_plant_s_model_and_steps_as_it(tmp_path, robot_name):
    """Loaded with MjModel.from_xml_path: every float array of the model equal to the plant's
    (observed: bitwise), and 400 steps from the plant's state with equal controls give the
    plant's qpos to 1e-12 (observed: bitwise)."""
    mujoco = pytest.importorskip("mujoco")
    from wmm.sim.plants.mujoco import MuJoCoPlant

    scenario = wmm.scenarios.get(f"{robot_name}-line")
    setup = scenario.setup()
    plant = MuJoCoPlant(setup.robot)
    plant.reset(setup.q0, setup.nu0)
    plant.set_period(1e-3 / 3)  # a timestep the writer's 6 digits would round
    path = plant.save_xml(tmp_path / "plant.xml")
    assert path == tmp_path / "plant.xml"
    loaded = mujoco.MjModel.from_xml_path(str(path))
    assert (loaded.nq, loaded.nv, loaded.nu, loaded.ngeom) == (plant.model.nq, plant.model.nv,
                                                                plant.model.nu, plant.model.ngeom)
    ours, theirs = _float_arrays(plant.model), _float_arrays(loaded)
    differing = {name: float(np.abs(ours[name] - theirs[name]).max()) for name in ours
                 if ours[name].shape == theirs[name].shape and ours[name].size
                 and not np.array_equal(ours[name], theirs[name], equal_nan=True)}
    assert differing == {}
    data = mujoco.MjData(loaded)
    data.qpos[:], data.qvel[:] = plant.data.qpos, plant.data.qvel
    rng = np.random.default_rng(1)
    for _ in range(400):
        ctrl = rng.uniform(-2.0, 2.0, plant.model.nu)
        plant.data.ctrl[:] = data.ctrl[:] = ctrl
        mujoco.mj_step(plant.model, plant.data)
        mujoco.mj_step(loaded, data)
    assert np.abs(plant.data.qvel).max() > 0.01  # it moved
    np.testing.assert_allclose(data.qpos, plant.data.qpos, rtol=0, atol=1e-12)


def test_save_xml_writes_whole_files_only_where_it_may(tmp_path):
    pytest.importorskip("mujoco")
    from wmm.sim.plants.mujoco import MuJoCoPlant

    plant = MuJoCoPlant(wmm.paper_robot())
    old = tmp_path / "old.xml"
    old.write_text("old")
    plant.save_xml(old)
    assert old.read_text().startswith("<mujoco model=") and not list(tmp_path.glob(".*tmp"))
    (tmp_path / "real.xml").write_text("kept")
    link = tmp_path / "link.xml"
    link.symlink_to(tmp_path / "real.xml")
    with pytest.raises(wmm.InvalidArgumentError, match=r"^save_xml path '.*link.xml': is a "
                       r"symbolic link to .*, not a regular file"):
        plant.save_xml(link)
    assert (tmp_path / "real.xml").read_text() == "kept"
    with pytest.raises(wmm.InvalidArgumentError, match="is a directory"):
        plant.save_xml(tmp_path)
    with pytest.raises(wmm.InvalidArgumentError, match="does not exist; create it first"):
        plant.save_xml(tmp_path / "no" / "plant.xml")


# --------------------------------------------------------------------------- data frames
def test_a_result_as_a_data_frame_is_its_arrays_by_label(tmp_path):
    result = wmm.scenarios.get("paper-line").run(duration=0.05)
    result = wmm.Result.load(result.save(tmp_path / "run", plots=False))  # a saved one too
    df = result.to_dataframe()
    assert df.index.name == "t" and df.columns.names == ["array", "row"]
    np.testing.assert_array_equal(df.index.to_numpy(), result.t)
    assert list(df["error"].columns) == ["x_E", "y_E", "z_E", "x_C", "y_C"]
    assert list(df["q"].columns) == ["x_C", "y_C", "phi", "3", "4", "5"]
    assert list(df.columns.get_level_values(0).unique()) == [
        "q", "nu", "tau", "x", "xd", "q_pin", "error", "tau_commanded"]
    for name in ("q", "nu", "tau", "x", "xd", "q_pin", "error", "tau_commanded"):
        np.testing.assert_array_equal(df[name].to_numpy(), getattr(result, name), err_msg=name)
    np.testing.assert_array_equal(df["error", "y_C"], result.error[:, 4])
    df.iloc[0, 0] = 99.0  # a copy
    assert result.q[0, 0] != 99.0
    only = result.to_dataframe(arrays=("error",))
    assert only.shape == (result.t.size, 5)
    with pytest.raises(wmm.InvalidArgumentError, match=r"^arrays: the record has no array "
                       r"'torque'; it has \['q', 'nu'"):
        result.to_dataframe(arrays=("torque",))
    one = result.to_dataframe("tau")  # one name: not the arrays 't', 'a', 'u'
    assert list(one.columns.get_level_values(0).unique()) == ["tau"]
    with pytest.raises(wmm.InvalidArgumentError, match=r"^arrays: expected at least one"):
        result.to_dataframe(())  # was pandas' "No objects to concatenate"


def test_a_run_that_stopped_early_keeps_its_nan_rows_in_the_data_frame():
    from wmm.io.record import Record

    t = np.array([0.0, 0.1, np.nan])
    x = np.array([[1.0, 2.0], [1.5, 2.5], [np.nan, np.nan]])
    record = Record(t, np.zeros((3, 4)), np.zeros((3, 2)), np.zeros((3, 2)), x, np.zeros_like(x),
                    np.zeros((3, 5)), meta={"labels": ["a", "b"]}, series={"tilt": np.arange(3.0)})
    df = record.to_dataframe()
    assert df.shape[0] == 3 and np.isnan(df["x", "a"].iloc[2]) and np.isnan(df.index[2])
    assert list(df["tilt"].columns) == ["0"]
    np.testing.assert_array_equal(df["error"].to_numpy()[:2], x[:2])


def test_a_data_frame_is_indexed_by_float_seconds_even_for_integer_times():
    """A record built by hand with integer times still gets float seconds as its index."""
    from wmm.io.record import Record

    x = np.ones((3, 2))
    record = Record(np.arange(3), np.zeros((3, 4)), np.zeros((3, 2)), np.zeros((3, 2)), x,
                    np.zeros_like(x), np.zeros((3, 5)))
    index = record.to_dataframe("x").index
    assert index.dtype == np.float64 and index.name == "t"
    np.testing.assert_array_equal(index.to_numpy(), [0.0, 1.0, 2.0])
