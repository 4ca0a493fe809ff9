"""Tasks as objects: one finite-difference checker on the manifold for every task, the
8-row TIAGo stack against the linear error ODE, and the errors on bad stacks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_paper_state
from test_simulation import analytic_error

import wmm
from controllers import ResolvedRate, TaskSpaceComputedTorque, TaskSpacePDGravity
from wmm import paper
from wmm.dynamics import terms as wmm_terms
from wmm.dynamics.state import State
from wmm.paper import paper_stack
from wmm.tasks import (
    FrameOrientation,
    FramePosition,
    JointPosture,
    PlanarPoint,
    Task,
    TaskStack,
    TaskTerms,
)
from wmm.testing import TaskCheckError, check_task

H = 1e-5  # central differences: truncation ~ H^2, rounding ~ 1e-16 / H


def check_task_derivatives(robot, stack: TaskStack, trajectory, rng, states, t_range=(0, 20),
                           atol=1e-7):
    """The shared checker, :func:`wmm.testing.check_task`: its worst discrepancy of the drift
    (it raises on any check that fails)."""
    report = check_task(stack, robot, trajectory, states=states, rng=rng, t_range=t_range,
                        h=H, atol=atol)
    assert report.states == len(states)
    return report.worst["drift"]


def _paper_states(robot, rng, count=8):
    out = []
    for _ in range(count):
        qp, nu = random_paper_state(rng)
        out.append((paper.q_from_paper(robot, qp, wheel_angles=rng.uniform(-3, 3, 2)), nu))
    return out


def _moving_rotation(t):
    """R_d = Rz(0.3 t) Rx(0.5 sin t), its world angular velocity and acceleration."""
    a, b = 0.3, 0.5
    Rz = pin.exp3(np.array([0, 0, a * t]))
    R = Rz @ pin.exp3(np.array([b * np.sin(t), 0, 0]))
    ex = Rz @ np.array([1.0, 0, 0])
    omega = np.array([0, 0, a]) + ex * b * np.cos(t)
    omegadot = np.cross([0, 0, a], ex) * b * np.cos(t) - ex * b * np.sin(t)
    return R, omega, omegadot


def _moving_posture(t):
    return (np.array([0.3 * np.sin(t), 0.2 * np.cos(t)]), np.array([0.3 * np.cos(t),
            -0.2 * np.sin(t)]), np.array([-0.3 * np.sin(t), -0.2 * np.cos(t)]))


def test_the_moving_rotation_reference_is_consistent():
    """The checker's own reference: omega and omegadot against finite differences of R_d."""
    for t in (0.3, 2.0, 5.5):
        _, omega, omegadot = _moving_rotation(t)
        Rp, Rm = _moving_rotation(t + H)[0], _moving_rotation(t - H)[0]
        np.testing.assert_allclose(pin.log3(Rp @ Rm.T) / (2 * H), omega, atol=1e-9)
        np.testing.assert_allclose((_moving_rotation(t + H)[1] - _moving_rotation(t - H)[1])
                                   / (2 * H), omegadot, atol=1e-9)


PAPER_TASKS = {
    "FramePosition xyz": (lambda r: TaskStack([FramePosition(r.ee_frame)]), 3),
    "FramePosition xz": (lambda r: TaskStack([FramePosition(r.ee_frame, "xz")]), 2),
    "PlanarPoint": (lambda r: TaskStack([PlanarPoint(r.c_frame)]), 2),
    "paper stack": (paper_stack, 5),
    "FrameOrientation held": (lambda r: TaskStack([FrameOrientation(r.ee_frame)]), 0),
    "FrameOrientation fixed": (lambda r: TaskStack([FrameOrientation(
        r.ee_frame, pin.exp3(np.array([0.4, -1.0, 2.0])))]), 0),
    "FrameOrientation moving": (lambda r: TaskStack([FrameOrientation(r.ee_frame,
                                                                      _moving_rotation)]), 0),
    "JointPosture fixed": (lambda r: TaskStack([JointPosture(["joint2", "joint3"],
                                                             [0.2, -0.4])]), 0),
    "JointPosture moving": (lambda r: TaskStack([JointPosture(["joint1", "joint3"],
                                                              _moving_posture)]), 0),
}


def _line_rows(rows):
    def trajectory(t):
        base = np.array([0.2 * t, 1.0, 0.5 + 0.1 * np.sin(t), 0.2 * t, 0.5])
        rate = np.array([0.2, 0.0, 0.1 * np.cos(t), 0.2, 0.0])
        acceleration = np.array([0.0, 0.0, -0.1 * np.sin(t), 0.0, 0.0])
        return base[rows], rate[rows], acceleration[rows]
    return trajectory


@pytest.mark.parametrize("name", list(PAPER_TASKS))
def test_every_task_against_finite_differences_on_the_manifold(robot, rng, name):
    make, reference_dim = PAPER_TASKS[name]
    trajectory = _line_rows(slice(0, reference_dim)) if reference_dim else None
    worst = check_task_derivatives(robot, make(robot), trajectory, rng, _paper_states(robot, rng))
    assert worst < 1e-7


def test_the_eight_row_tiago_stack_against_finite_differences(rng):
    robot = wmm.tiago()
    setup = wmm.scenarios.get("tiago-level").setup(robot)
    states = []
    for _ in range(4):
        q = pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq))
        states.append((q, rng.uniform(-1, 1, robot.nu_size)))
    worst = check_task_derivatives(robot, setup.tasks, setup.trajectory, rng, states)
    assert worst < 1e-7


def test_the_checker_catches_a_wrong_drift(robot, rng):
    """Plant a bug: an orientation drift without the Jlog3 rate term."""
    class MissingTerm(FrameOrientation):
        def compute(self, state, t, reference):
            terms = super().compute(state, t, reference)
            R = state.frame_placement(self._frame_index)[0]
            R_e = self._reference(t, R)[0].T @ R
            rest = R.T @ state.frame_drift(self._frame_index)[3:]
            return terms._replace(drift=pin.Jlog3(R_e) @ rest)

    stack = TaskStack([MissingTerm(robot.ee_frame, pin.exp3(np.array([0.4, -1.0, 2.0])))])
    with pytest.raises(TaskCheckError, match=r"^check_task: drift: row \d \('r[xyz]_ee_link' "
                       r"of FrameOrientation\('ee_link'\)\): J nudot \+ drift is .*, finite "
                       r"differences give .*, off by .* \(allowed 1e-07\) at state 0 "
                       r"\(t = .* s\)$"):
        check_task_derivatives(robot, stack, None, rng, _paper_states(robot, rng, 3))


def test_position_tasks_are_the_robot_s_kinematics(robot, rng):
    """The paper stack's rows are paper.task(robot, )'s x, J and Jdot nu (with xdd_d = 0)."""
    stack = paper_stack(robot).bind(robot, wmm.trajectories.paper_line())
    for q, nu in _paper_states(robot, rng, 5):
        terms = stack.compute(State(robot, q, nu), 3.0)
        kinematics = paper.task(robot, q, nu)
        np.testing.assert_array_equal(terms.value, kinematics.x)
        np.testing.assert_array_equal(terms.jacobian, kinematics.J)
        np.testing.assert_array_equal(terms.drift, kinematics.Jdot_nu)
        np.testing.assert_array_equal(terms.target, wmm.trajectories.paper_line()(3.0)[0])


def departure_of(result, stack, kp, kd):
    """Largest distance of the recorded error from the analytic solution of
    eddot + Kd edot + Kp e = 0 started at the recorded e(0), edot(0), per sample."""
    state = State(stack.robot, result.q_pin[0], result.nu[0])
    stack.reset()
    start = stack.compute(state, 0.0)
    expected = analytic_error(result.t, start.error, start.error_rate, kp, kd)
    return np.abs(result.error - expected).max(axis=1)


def test_tiago_tracks_eight_rows_with_the_linear_error_ode():
    """The 8-row stack (gripper position, gripper held level, C) on TIAGo, continuous control:
    every row's error follows eddot + Kd edot + Kp e = 0, and the gripper ends level (Kp = 16,
    Kd = 8: critically damped at 4 rad/s, so 6 s reach what the default gains reach in 12)."""
    scenario = wmm.scenarios.get("tiago-level")
    setup = scenario.setup()
    ctrl = scenario.controller(setup=setup, kp=16.0, kd=8.0)
    result = wmm.simulate(setup.robot, ctrl, setup.q0, setup.nu0, 6.0, 1e-3, mode="continuous")
    assert result.error.shape == (result.t.size, 8) and result.completed
    assert result.meta["labels"] == ["x_E", "y_E", "z_E", "rx_E", "ry_E", "rz_E", "x_C", "y_C"]
    assert result.meta["units"][3:6] == ["rad"] * 3
    # A real transient on every orientation row but the one already level.
    assert np.abs(result.error[0, 3:6]).max() > 0.1
    departure = departure_of(result, ctrl.tasks, 16.0, 8.0)
    assert departure.max() < 1e-11  # observed 4.1e-13: continuous control, RK4 at 1 kHz
    late = result.t >= 5.0
    assert np.abs(result.error[late, 3:6]).max() < 1e-6  # observed 7.1e-9 rad
    assert np.abs(result.error[late]).max() < 1e-7
    # The level gripper is level: the tool's x axis ends horizontal, and was not at the start.
    ee = setup.robot.model.getFrameId(setup.robot.ee_frame)
    end = State(setup.robot, result.q_pin[-1], result.nu[-1]).frame_placement(ee)[0]
    start = State(setup.robot, result.q_pin[0], result.nu[0]).frame_placement(ee)[0]
    assert abs(end[2, 0]) < 1e-6 and abs(start[2, 0]) > 0.1


@pytest.mark.parametrize("cls", [TaskSpacePDGravity, ResolvedRate])
def test_other_laws_take_a_stack(robot, cls):
    stack = TaskStack([FramePosition(robot.ee_frame), JointPosture(["joint1"], [1.0])])
    trajectory = _line_rows(slice(0, 3))
    ctrl = cls(robot, trajectory, tasks=stack)
    assert ctrl.dim == 4
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup(robot)
    result = wmm.simulate(robot, ctrl, setup.q0, setup.nu0, 1.0, 1e-3)
    assert result.completed and result.error.shape == (1001, 4)


def test_the_redundant_resolved_rate_branch_is_the_least_norm_solution(robot, rng):
    """4 rows, 5 velocities: nu_ref = J^T (J J^T)^-1 (r - K e), checked against lstsq."""
    stack = TaskStack([FramePosition(robot.ee_frame), JointPosture(["joint1"], [1.0])])
    trajectory = _line_rows(slice(0, 3))
    ctrl = ResolvedRate(robot, trajectory, kp=3.0, kd=15.0, tasks=stack)
    for q, nu in _paper_states(robot, rng, 5):
        state = State(robot, q, nu)
        terms = ctrl.tasks.compute(state, 1.5)
        r = terms.jacobian @ nu - terms.error_rate
        nu_ref = np.linalg.lstsq(terms.jacobian, r - 3.0 * terms.error, rcond=None)[0]
        expected = wmm_terms.mass_matrix(state) @ (15.0 * (nu_ref - nu)) + wmm_terms.gravity(
            State(robot, q, np.zeros(robot.nu_size)))
        np.testing.assert_allclose(ctrl(1.5, q, nu), expected, atol=1e-9)


# --------------------------------------------------------------------------- the refactor
@pytest.mark.xdist_group("paper-line-40s")  # beside the other test of the shared 40 s run
@pytest.mark.parametrize("backend", ["python", "native"])
@pytest.mark.parametrize("name, duration, atol", [("paper", 40.0, 1e-12), ("tiago", 5.0, 1e-10)])
def test_numbers_unchanged_by_the_refactor(name, duration, atol, backend, request):
    """Against samples saved from main before the architecture refactor (commit 9d23fcb), on
    the Python loop and on the native one.

    The paper's run is bitwise equal (xdd_d = 0 keeps the law's arithmetic in its old order);
    TIAGo's ramped start sums the reference acceleration in another order: observed 1e-12.
    """
    from wmm.sim import native

    if backend == "native" and not native.AVAILABLE:
        pytest.skip(native.REASON)
    from pathlib import Path

    saved = np.load(Path(__file__).parent / "data" / f"{name}_line_before_refactor.npz")
    scenario = wmm.scenarios.get(f"{name}-line")
    if name == "paper":  # the suite's one 40 s paper run (conftest), the same run
        result = request.getfixturevalue("paper_line_40s")[backend]
    else:
        setup = scenario.setup()
        result = wmm.simulate(setup.robot, scenario.controller(setup=setup), setup.q0,
                              setup.nu0, duration, 1e-3, backend=backend)
    assert result.meta["backend"] == backend
    index = saved["index"]
    for array in ("t", "q", "nu", "tau", "x", "xd", "q_pin"):
        np.testing.assert_allclose(getattr(result, array)[index], saved[array], rtol=0,
                                   atol=atol, err_msg=array)


# --------------------------------------------------------------------------- bad input
def test_an_unknown_frame_or_joint_is_named_at_construction(robot):
    traj = wmm.trajectories.paper_line()
    with pytest.raises(wmm.RobotDescriptionError, match=r"FramePosition\('hand'.*no frame"):
        TaskSpaceComputedTorque(robot, traj, tasks=TaskStack([FramePosition("hand"),
                                                              PlanarPoint("C")]))
    with pytest.raises(wmm.RobotDescriptionError, match=r"JointPosture\(\['elbow'\]\).*no joint"):
        TaskSpaceComputedTorque(robot, _line_rows(slice(0, 3)), tasks=TaskStack(
            [FramePosition("ee_link"), JointPosture(["elbow"], [0.0])]))
    with pytest.raises(wmm.RobotDescriptionError, match="not an arm joint"):
        TaskStack([JointPosture(["wheel_left_joint"], [0.0])]).bind(robot)
    with pytest.raises(wmm.RobotDescriptionError, match=r"FrameOrientation\('gripper'\)"):
        TaskStack([FrameOrientation("gripper")]).bind(robot)


def test_a_stack_and_trajectory_that_do_not_match(robot):
    stack = TaskStack([FramePosition(robot.ee_frame, "xz"), FrameOrientation(robot.ee_frame)])
    with pytest.raises(wmm.InvalidArgumentError, match=r"xd has shape \(5,\), expected \(2,\)"
                       r".*take 2 rows from the trajectory"):
        TaskSpaceComputedTorque(robot, wmm.trajectories.paper_line(), tasks=stack)
    with pytest.raises(wmm.InvalidArgumentError, match="takes 2 rows from a trajectory"):
        stack.bind(robot)
    with pytest.raises(wmm.InvalidArgumentError, match=r"^trajectory: the stack holds its own "
                       r"targets and takes no trajectory rows; pass trajectory=None$"):
        TaskStack([FrameOrientation(robot.ee_frame)]).bind(robot, wmm.trajectories.paper_line())


def test_more_rows_than_velocities_is_refused(robot):
    stack = TaskStack([FramePosition(robot.ee_frame), FrameOrientation(robot.ee_frame)])
    with pytest.raises(wmm.InvalidArgumentError, match=r"^tasks: 6 task rows \(FramePosition"
                       r"\('ee_link', axes='xyz'\), FrameOrientation\('ee_link'\)\) exceed the 5 "
                       "independent velocities of wmm_paper$"):
        TaskSpaceComputedTorque(robot, _line_rows(slice(0, 3)), tasks=stack)


@pytest.mark.parametrize("make, message", [
    (lambda: FramePosition("ee_link", axes="xw"),
     "^FramePosition.axes: expected distinct letters of 'xyz', got 'xw'$"),
    (lambda: FramePosition("ee_link", axes="xx"), "^FramePosition.axes: .* got 'xx'$"),
    (lambda: FramePosition("ee_link", axes=3), "^FramePosition.axes: .* got 3$"),
    (lambda: FramePosition("ee_link", name=""),
     "^FramePosition.name: expected a non-empty string, got ''$"),
    (lambda: FramePosition("ee_link", name=3), "^FramePosition.name: .* got 3$"),
    (lambda: FrameOrientation("ee_link", np.eye(3) * 2), "rotation matrix"),
    (lambda: FrameOrientation("ee_link", np.eye(2)),
     r"^FrameOrientation.target: expected a finite \(3, 3\) rotation matrix, got shape "
     r"\(2, 2\)$"),
    (lambda: FrameOrientation("ee_link", "level"),
     "^FrameOrientation.target: expected a rotation matrix, got 'level'$"),
    (lambda: FrameOrientation("ee_link", np.eye(3) * (1 + 1e-6)),
     r"^FrameOrientation.target: expected a rotation matrix \(R\^T R = I, det 1\)$"),
    (lambda: FrameOrientation("ee_link", np.diag([1.0, 1.0, -1.0])), "det 1"),
    (lambda: JointPosture("joint1", [0.0]),
     "^JointPosture.joints: expected a list of joint names, got 'joint1'$"),
    (lambda: JointPosture(["joint1"], [0.0, 1.0]),
     r"^JointPosture.target: expected shape \(1,\), got shape \(2,\)$"),
    (lambda: TaskStack([]), "^TaskStack.tasks: expected at least one task$"),
    (lambda: TaskStack(["ee_link"]), "^TaskStack.tasks: expected Task objects, got 'ee_link'$"),
    (lambda: TaskStack([FramePosition("ee_link"), FramePosition("ee_link")]),
     r"^TaskStack: row labels repeat \(\['x_ee_link', .*\]\); give the tasks distinct names$"),
])
def test_malformed_tasks(make, message):
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        make()


def test_an_unbound_stack_says_so(robot):
    with pytest.raises(wmm.InvalidArgumentError, match=r"^TaskStack: bind it to a robot first, "
                       r"stack\.bind\(robot, trajectory\)$"):
        paper_stack(robot).compute(State(robot, robot.q_neutral(), np.zeros(5)), 0.0)


# --------------------------------------------------------------------------- the state
def test_a_state_is_validated_once_and_read_only(robot):
    q = paper.q_from_paper(robot, np.zeros(6))
    bad = q.copy()
    bad[2:4] = 0.6, 0.6
    with pytest.raises(wmm.InvalidArgumentError, match=r"q: the cos/sin pair q\[2:4\]"):
        State(robot, bad, np.zeros(5))
    with pytest.raises(wmm.InvalidArgumentError, match=r"nu: expected shape \(5,\)"):
        State(robot, q, np.zeros(4))
    nu = np.ones(5)
    state = State(robot, q, nu)
    q[0] = 5.0
    nu[0] = 7.0  # the caller's arrays are not aliased
    assert state.q[0] != 5.0 and state.nu[0] == 1.0
    for array in (state.q, state.nu, state.v, state.frame_jacobian(robot.frame_ids[0]),
                  state.frame_position(robot.frame_ids[0]), state.frame_drift(
                      robot.frame_ids[0])):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0


def test_a_state_recomputes_its_pass_when_another_state_ran(robot, rng):
    (q1, nu1), (q2, nu2) = _paper_states(robot, rng, 2)
    first = State(robot, q1, nu1)
    State(robot, q2, nu2)  # overwrites the kinematics data
    ee = robot.frame_ids[0]
    np.testing.assert_array_equal(first.frame_jacobian(ee), State(robot, q1, nu1).frame_jacobian(
        ee))
    np.testing.assert_array_equal(first.frame_drift(ee), State(robot, q1, nu1).frame_drift(ee))


def test_task_terms_are_fresh_arrays(robot):
    stack = paper_stack(robot).bind(robot, wmm.trajectories.paper_line())
    state = State(robot, paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0), np.ones(5))
    first = stack.compute(state, 0.0)
    second = stack.compute(State(robot, robot.q_neutral(), np.zeros(5)), 0.0)
    assert isinstance(first, TaskTerms)
    for a, b in zip(first, second, strict=True):
        assert not np.shares_memory(a, b)


def test_a_custom_task_is_a_small_subclass(robot):
    """A user's task: the height of C above the floor, held at 0 (always true)."""
    class Height(Task):
        dim, labels = 1, ("z_C",)

        def compute(self, state, t, reference):
            fid = state.robot.frame_ids[1]
            z = state.frame_position(fid)[2:]
            J = state.frame_jacobian(fid)[2:3]
            return TaskTerms(z, np.zeros(1), z, J @ state.nu, J, state.frame_drift(fid)[2:3])

    stack = TaskStack([FramePosition(robot.ee_frame), Height("height")]).bind(
        robot, _line_rows(slice(0, 3)))
    terms = stack.compute(State(robot, robot.q_neutral(), np.ones(5)), 0.0)
    assert terms.error.shape == (4,) and terms.error[3] == 0.0


# --------------------------------------------------------------------------- names and rows
def test_the_paper_stack_s_names_rows_and_description(robot):
    stack = paper_stack(robot)
    assert [(task.name, task.title) for task in stack] == [("E", "end effector"),
                                                          ("C", "platform")]
    assert stack.labels == ("x_E", "y_E", "z_E", "x_C", "y_C")
    assert stack.describe() == [
        {"kind": "FramePosition", "name": "E", "title": "end effector",
         "labels": ["x_E", "y_E", "z_E"], "units": "m", "weight": 1.0, "priority": 0,
         "frame": robot.ee_frame, "axes": "xyz", "rows": [0, 1, 2], "slug": "end_effector"},
        {"kind": "PlanarPoint", "name": "C", "title": "platform", "labels": ["x_C", "y_C"],
         "units": "m", "weight": 1.0, "priority": 0, "frame": robot.c_frame, "axes": "xy",
         "rows": [3, 4], "slug": "platform"}]
    assert repr(stack) == f"TaskStack([FramePosition({robot.ee_frame!r}, axes='xyz'), " \
                          f"PlanarPoint({robot.c_frame!r})])"
    assert len(stack) == 2 and list(stack) == list(stack.tasks)


@pytest.mark.parametrize("title, slug", [("Gripper (tool) #1", "Gripper_tool_1"),
                                         ("--arm--", "arm"), ("ÉÉ", "task"),
                                         ("X-ray _", "X_ray")])
def test_a_task_s_figure_name_is_a_slug_of_its_title(title, slug):
    """The slug names the task's figure files (``errors_<slug>.png``): letters and digits
    kept, each run of anything else one ``_``, none at the ends, ``task`` when empty."""
    (entry,) = TaskStack([FramePosition("ee_link", title=title)]).describe()
    assert entry["slug"] == slug


def test_a_posture_task_s_names(robot):
    posture = JointPosture(["joint2", "joint3"], [0.1, 0.2])
    assert (posture.name, posture.title, posture.labels) == ("posture", "posture",
                                                             ("joint2", "joint3"))
    titled = JointPosture(["joint2"], [0.1], name="hold", title="elbow held")
    assert (titled.name, titled.title) == ("hold", "elbow held")
    assert titled.describe() == {"kind": "JointPosture", "name": "hold", "title": "elbow held",
                                 "labels": ["joint2"], "units": "rad", "weight": 1.0,
                                 "priority": 0, "joints": ["joint2"]}


def test_a_continuous_joint_s_posture_error_is_wrapped(tmp_path):
    """``e = theta - theta_d`` is wrapped to (-pi, pi] on a continuous joint (cos/sin in q),
    not on a revolute one: targets of pi - 0.1 at positions -pi + 0.1 give +0.2 rad and
    -2 pi + 0.2 rad."""
    from test_robot import URDF
    path = tmp_path / "continuous.urdf"
    path.write_text(URDF.read_text().replace('name="joint1" type="revolute"',
                                             'name="joint1" type="continuous"'))
    robot = wmm.MobileManipulator.from_urdf(path, ee_frame="ee_link", d=0.3, wheel_radius=0.1,
                                            wheels=("wheel_left_joint", "wheel_right_joint"))
    assert robot.model.joints[robot.model.getJointId("joint1")].nq == 2
    stack = TaskStack([JointPosture(["joint1", "joint2"], [np.pi - 0.1, np.pi - 0.1])]).bind(
        robot)
    qp = np.array([0.0, 0.0, 0.0, -np.pi + 0.1, -np.pi + 0.1, 0.0])
    terms = stack.compute(State(robot, paper.q_from_paper(robot, qp), np.zeros(robot.nu_size)), 0.0)
    np.testing.assert_allclose(terms.error, [0.2, -2 * np.pi + 0.2], atol=1e-12)


def test_an_orientation_task_s_names_and_description():
    task = FrameOrientation("ee_link", np.eye(3))
    assert task.labels == ("rx_ee_link", "ry_ee_link", "rz_ee_link") and task.units == "rad"
    assert repr(task) == "FrameOrientation('ee_link')"
    assert FrameOrientation("ee_link", title="gripper").title == "gripper"
    assert PlanarPoint("C", name="P", title="base").labels == ("x_P", "y_P")
    assert PlanarPoint("C", name="P", title="base").title == "base"
    assert FramePosition("ee_link", "yz").rows == slice(1, 3)  # a view of the position
    np.testing.assert_array_equal(FramePosition("ee_link", "zx").rows, [2, 0])
    three = TaskStack([FramePosition("ee_link", "z"), PlanarPoint("C"), JointPosture(
        ["joint2"], [0.0])]).describe()
    assert [entry["rows"] for entry in three] == [[0], [1, 2], [3]]
    assert TaskStack([FramePosition("ee_link", "z"), task]).describe()[1] == {
        "kind": "FrameOrientation", "name": "ee_link", "title": "ee_link",
        "labels": ["rx_ee_link", "ry_ee_link", "rz_ee_link"], "units": "rad", "weight": 1.0,
        "priority": 0,
        "frame": "ee_link", "rows": [1, 2, 3], "slug": "ee_link"}


def test_the_public_api_block_of_the_architecture_issue():
    """As the README writes it: TIAGo, the gripper's position and held orientation
    and C (8 rows), the trajectory feeding 3 + 2 rows, 10 s at 1 kHz.

    With the torque held over each 1 ms period (the default), the held orientation departs by
    O(dt): 4.6e-4 rad at 10 s, 2.4e-4 rad at dt = 0.5 ms (measured); with continuous control
    the rows follow the linear error ODE and the orientation stays held to 2e-15 rad (the
    8-row test above checks that on TIAGo's level-gripper stack).
    """
    robot = wmm.tiago()
    setup = wmm.scenarios.get("tiago-line").setup(robot)
    stack = TaskStack([FramePosition("arm_tool_link"), FrameOrientation("arm_tool_link"),
                       PlanarPoint(robot.c_frame)])
    ctrl = TaskSpaceComputedTorque(robot, setup.trajectory, kp=4.0, kd=4.0, tasks=stack)
    res = wmm.simulate(robot, ctrl, setup.q0, setup.nu0, duration=10.0, dt=1e-3)
    assert res.completed and res.error.shape == (10001, 8)
    assert res.meta["labels"] == [f"{axis}_{frame}" for frame, axes in (
        ("arm_tool_link", ("x", "y", "z", "rx", "ry", "rz")), (robot.c_frame, ("x", "y")))
        for axis in axes]
    assert np.abs(res.error[-1, 3:6]).max() < 1e-3  # observed 4.6e-4 rad: the hold's O(dt)
    assert np.abs(res.error[-1, [0, 1, 2, 6, 7]]).max() < 1e-3  # positions [m]


def test_jlog3_s_coefficients_against_their_closed_forms_in_high_precision():
    """``beta = 1/theta^2 - cot(theta/2) / (2 theta)`` and ``gamma = beta' / theta``, evaluated
    with 50 digits, against the series (theta < 0.5) and the closed forms (theta >= 0.5).
    Observed: beta within 3.9e-14 relative (the series' truncation just below 0.5), gamma within
    1.5e-12 (the closed form's cancellation just above); bounds 2.5 and 3 times that."""
    import mpmath

    from wmm.tasks.orientation import _beta_gamma

    mpmath.mp.dps = 50
    beta = lambda x: 1 / x ** 2 - mpmath.cot(x / 2) / (2 * x)  # noqa: E731
    for theta in (1e-6, 1e-3, 0.1, 0.3, 0.45, 0.4999, 0.5, 0.7, 1.5, 2.5, 3.1):
        x = mpmath.mpf(theta)
        got_beta, got_gamma = _beta_gamma(theta)
        assert got_beta == pytest.approx(float(beta(x)), rel=1e-13, abs=0), theta
        assert got_gamma == pytest.approx(float(mpmath.diff(beta, x) / x), rel=5e-12, abs=0), \
            theta


@pytest.mark.parametrize("target, message", [
    (lambda t: (np.eye(3) * 2, np.zeros(3), np.zeros(3)),
     r"\.target\(t=0\.5\): expected a rotation matrix"),
    (lambda t: (np.eye(3), np.zeros(2), np.zeros(3)), r"\.target omega_d"),
    (lambda t: None,  # not a triple
     r"\.target: expected t -> \(R_d, omega_d, omegadot_d\), got an error at t = 0.5"),
    (lambda t: (np.eye(3), np.zeros(3), np.zeros(2)), r"\.target omegadot_d"),
], ids=["not-a-rotation", "bad-omega", "not-a-triple", "bad-omegadot"])
def test_a_moving_orientation_target_that_goes_bad_is_named(robot, target, message):
    task = TaskStack([FrameOrientation("ee_link", target)]).bind(robot)
    with pytest.raises(wmm.InvalidArgumentError, match=r"FrameOrientation\('ee_link'\)" + message):
        task.compute(State(robot, robot.q_neutral(), np.zeros(5)), 0.5)


def test_a_stack_s_terms_are_cached_per_state_and_time(robot):
    """One kinematics pass per state: the same (stack, t) on a state returns the same terms;
    another time or another stack computes its own."""
    stack = paper_stack(robot).bind(robot, wmm.trajectories.paper_line())
    other = paper_stack(robot).bind(robot, wmm.trajectories.circle())
    state = State(robot, paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0), np.ones(5))
    first = stack.compute(state, 1.0)
    assert stack.compute(state, 1.0) is first
    later = stack.compute(state, 2.0)
    np.testing.assert_array_equal(later.value, first.value)  # the same state
    assert np.abs(later.target - first.target).max() > 1e-3  # its own reference
    circle = other.compute(state, 1.0)
    assert np.abs(circle.target - first.target).max() > 1e-3


def test_targets_given_as_arrays_are_copied(robot):
    target, posture = np.array([0.1, 0.2]), np.array([0.3, 0.4, 0.5])
    task = JointPosture(["joint2", "joint3"], target)
    ctrl = TaskSpaceComputedTorque(robot, wmm.trajectories.paper_line(), posture=posture)
    target[:] = posture[:] = 9.0  # the caller reuses its arrays
    np.testing.assert_array_equal(task.target, [0.1, 0.2])
    np.testing.assert_array_equal(ctrl.posture, [0.3, 0.4, 0.5])


def test_a_trajectory_is_checked_at_t_0_when_a_stack_is_bound(robot):
    good = wmm.trajectories.paper_line()
    bad_at_start = lambda t: good(t) if t > 0 else (np.zeros(4), *good(t)[1:])  # noqa: E731
    with pytest.raises(wmm.InvalidArgumentError, match=r"xd has shape \(4,\), expected \(5,\)"):
        paper_stack(robot).bind(robot, bad_at_start)


def test_an_unknown_frame_s_message_lists_the_robot_s_frames(robot):
    with pytest.raises(wmm.RobotDescriptionError, match=r"FramePosition\('hand', axes='xyz'\): no "
                       r"frame named 'hand' in wmm_paper; frames include \[.*'ee_link'.*\]"):
        TaskStack([FramePosition("hand")]).bind(robot, _line_rows(slice(0, 3)))
    tiago = wmm.tiago()
    frames = [frame.name for frame in tiago.model.frames]
    assert len(frames) > 40
    with pytest.raises(wmm.RobotDescriptionError) as info:
        TaskStack([FrameOrientation("hand")]).bind(tiago)
    assert repr(frames[:40])[1:-1] in str(info.value) and repr(frames[40]) not in str(info.value)
