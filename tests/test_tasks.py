"""Tasks as objects: one finite-difference checker on the manifold for every task, the
8-row TIAGo stack against the linear error ODE, and the errors on bad stacks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_paper_state, shared
from test_simulation import analytic_error

import wmm
from controllers import ResolvedRate, TaskSpaceComputedTorque, TaskSpacePDGravity
from wmm.tasks import (
    FrameOrientation,
    FramePosition,
    JointPosture,
    PlanarPoint,
    Task,
    TaskStack,
    TaskTerms,
    paper_stack,
)

H = 1e-5  # central differences: truncation ~ H^2, rounding ~ 1e-16 / H


def _flow(robot, q, nu, nudot, h):
    """The state at time h along nu(t) = nu + t nudot: q (+) (h S nu + h^2/2 S nudot), to
    O(h^3) on the manifold."""
    S = robot.S()
    return pin.integrate(robot.model, q, S @ (h * nu + 0.5 * h * h * nudot)), nu + h * nudot


def check_task_derivatives(robot, stack: TaskStack, trajectory, rng, states, t_range=(0, 20),
                           atol=1e-7):
    """The shared checker. For a bound stack at random states and times, with a random
    nudot, central differences along the motion (pin.integrate) must give

    - de/dt = edot                      (time and state flowing),
    - de/dt = J nu  - r, J alone        (state flowing along each column of J),
    - d(edot)/dt = J nudot + drift,     (state, velocity and time flowing),
    - d(value)/dt = J_value nu for position rows (value's own kinematics).
    """
    bound = stack.bind(robot, trajectory)
    worst = 0.0
    for q, nu in states:
        t = rng.uniform(*t_range)
        nudot = rng.uniform(-2, 2, robot.nu_size)
        bound.reset()
        terms = bound.compute(robot.state(q, nu), t)  # holds a None orientation target here
        plus = [robot.state(*_flow(robot, q, nu, nudot, +H)), t + H]
        minus = [robot.state(*_flow(robot, q, nu, nudot, -H)), t - H]
        tp, tm = bound.compute(*plus), bound.compute(*minus)
        rate = (tp.error - tm.error) / (2 * H)
        np.testing.assert_allclose(rate, terms.error_rate, atol=atol, err_msg="edot")
        acceleration = (tp.error_rate - tm.error_rate) / (2 * H)
        np.testing.assert_allclose(acceleration, terms.jacobian @ nudot + terms.drift, atol=atol,
                                   err_msg="J nudot + drift")
        for column in range(robot.nu_size):  # J column by column, time frozen
            e = np.zeros(robot.nu_size)
            e[column] = 1.0
            fp = bound.compute(robot.state(*_flow(robot, q, e, 0 * e, +H)), t)
            fm = bound.compute(robot.state(*_flow(robot, q, e, 0 * e, -H)), t)
            np.testing.assert_allclose((fp.error - fm.error) / (2 * H), terms.jacobian[:, column],
                                       atol=atol, err_msg=f"J column {column}")
        worst = max(worst, np.abs(acceleration - terms.jacobian @ nudot - terms.drift).max())
    return worst


def _paper_states(robot, rng, count=8):
    out = []
    for _ in range(count):
        qp, nu = random_paper_state(rng)
        out.append((robot.q_from_paper(qp, wheel_angles=rng.uniform(-3, 3, 2)), nu))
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
    with pytest.raises(AssertionError, match="J nudot \\+ drift"):
        check_task_derivatives(robot, stack, None, rng, _paper_states(robot, rng, 3))


def test_position_tasks_are_the_robot_s_kinematics(robot, rng):
    """The paper stack's rows are robot.task()'s x, J and Jdot nu (with xdd_d = 0)."""
    stack = paper_stack(robot).bind(robot, wmm.trajectories.paper_line())
    for q, nu in _paper_states(robot, rng, 5):
        terms = stack.compute(robot.state(q, nu), 3.0)
        kinematics = robot.task(q, nu)
        np.testing.assert_array_equal(terms.value, kinematics.x)
        np.testing.assert_array_equal(terms.jacobian, kinematics.J)
        np.testing.assert_array_equal(terms.drift, kinematics.Jdot_nu)
        np.testing.assert_array_equal(terms.target, wmm.trajectories.paper_line()(3.0)[0])


def departure_of(result, stack, kp, kd):
    """Largest distance of the recorded error from the analytic solution of
    eddot + Kd edot + Kp e = 0 started at the recorded e(0), edot(0), per sample."""
    state = stack.robot.state(result.q_pin[0], result.nu[0])
    stack.reset()
    start = stack.compute(state, 0.0)
    expected = analytic_error(result.t, start.error, start.error_rate, kp, kd)
    return np.abs(result.error - expected).max(axis=1)


@pytest.fixture(scope=shared("module"))
def tiago_level():
    scenario = wmm.scenarios.get("tiago-level")
    setup = scenario.setup()
    ctrl = scenario.controller(setup=setup)
    result = wmm.simulate(setup.robot, ctrl, setup.q0, setup.nu0, 12.0, 1e-3, mode="continuous")
    return setup, ctrl, result


def test_tiago_tracks_eight_rows_with_the_linear_error_ode(tiago_level):
    _, ctrl, result = tiago_level
    assert result.error.shape == (result.t.size, 8) and result.completed
    assert result.meta["labels"] == ["x_E", "y_E", "z_E", "rx_E", "ry_E", "rz_E", "x_C", "y_C"]
    assert result.meta["units"][3:6] == ["rad"] * 3
    # A real transient on every orientation row but the one already level.
    assert np.abs(result.error[0, 3:6]).max() > 0.1
    departure = departure_of(result, ctrl.tasks, 4.0, 4.0)
    assert departure.max() < 1e-11  # observed 1.7e-13: continuous control, RK4 at 1 kHz
    late = result.t >= 10.0
    assert np.abs(result.error[late, 3:6]).max() < 1e-6  # observed 7.1e-9 rad
    assert np.abs(result.error[late]).max() < 1e-7


def test_the_level_gripper_is_level(tiago_level):
    setup, _, result = tiago_level
    state = setup.robot.state(result.q_pin[-1], result.nu[-1])
    R = state.frame_placement(setup.robot.model.getFrameId(setup.robot.ee_frame))[0]
    assert abs(R[2, 0]) < 1e-6  # the tool's x axis is horizontal
    start = setup.robot.state(result.q_pin[0], result.nu[0]).frame_placement(
        setup.robot.model.getFrameId(setup.robot.ee_frame))[0]
    assert abs(start[2, 0]) > 0.1  # and it was not at the start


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
        state = robot.state(q, nu)
        terms = ctrl.tasks.compute(state, 1.5)
        r = terms.jacobian @ nu - terms.error_rate
        nu_ref = np.linalg.lstsq(terms.jacobian, r - 3.0 * terms.error, rcond=None)[0]
        expected = 15.0 * (nu_ref - nu) + robot.reduced_gravity(q)
        np.testing.assert_allclose(ctrl(1.5, q, nu), expected, atol=1e-9)


# --------------------------------------------------------------------------- the refactor
@pytest.mark.parametrize("name, duration, atol", [("paper", 40.0, 1e-12), ("tiago", 5.0, 1e-10)])
def test_numbers_unchanged_by_the_refactor(name, duration, atol):
    """Against samples saved from main before the architecture refactor (commit 9d23fcb).

    The paper's run is bitwise equal (xdd_d = 0 keeps the law's arithmetic in its old order);
    TIAGo's ramped start sums the reference acceleration in another order: observed 1e-12.
    """
    from pathlib import Path

    saved = np.load(Path(__file__).parent / "data" / f"{name}_line_before_refactor.npz")
    scenario = wmm.scenarios.get(f"{name}-line")
    setup = scenario.setup()
    result = wmm.simulate(setup.robot, scenario.controller(setup=setup), setup.q0, setup.nu0,
                          duration, 1e-3)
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
    with pytest.raises(wmm.InvalidArgumentError, match="holds its own targets"):
        TaskStack([FrameOrientation(robot.ee_frame)]).bind(robot, wmm.trajectories.paper_line())


def test_more_rows_than_velocities_is_refused(robot):
    stack = TaskStack([FramePosition(robot.ee_frame), FrameOrientation(robot.ee_frame)])
    with pytest.raises(wmm.InvalidArgumentError, match=r"6 task rows .* exceed the 5 "
                       "independent velocities"):
        TaskSpaceComputedTorque(robot, _line_rows(slice(0, 3)), tasks=stack)


@pytest.mark.parametrize("make, message", [
    (lambda: FramePosition("ee_link", axes="xw"), "FramePosition.axes"),
    (lambda: FramePosition("ee_link", axes="xx"), "FramePosition.axes"),
    (lambda: FrameOrientation("ee_link", np.eye(3) * 2), "rotation matrix"),
    (lambda: FrameOrientation("ee_link", np.eye(2)), r"\(3, 3\)"),
    (lambda: JointPosture("joint1", [0.0]), "list of joint names"),
    (lambda: JointPosture(["joint1"], [0.0, 1.0]), "JointPosture.target"),
    (lambda: TaskStack([]), "at least one task"),
    (lambda: TaskStack(["ee_link"]), "expected Task objects"),
    (lambda: TaskStack([FramePosition("ee_link"), FramePosition("ee_link")]), "labels repeat"),
])
def test_malformed_tasks(make, message):
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        make()


def test_an_unbound_stack_says_so(robot):
    with pytest.raises(wmm.InvalidArgumentError, match="bind it to a robot first"):
        paper_stack(robot).compute(robot.state(robot.q_neutral(), np.zeros(5)), 0.0)


# --------------------------------------------------------------------------- the state
def test_a_state_is_validated_once_and_read_only(robot):
    q = robot.q_from_paper(np.zeros(6))
    bad = q.copy()
    bad[2:4] = 0.6, 0.6
    with pytest.raises(wmm.InvalidArgumentError, match=r"q: the cos/sin pair q\[2:4\]"):
        robot.state(bad, np.zeros(5))
    with pytest.raises(wmm.InvalidArgumentError, match=r"nu: expected shape \(5,\)"):
        robot.state(q, np.zeros(4))
    nu = np.ones(5)
    state = robot.state(q, nu)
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
    first = robot.state(q1, nu1)
    robot.state(q2, nu2)  # overwrites the kinematics data
    ee = robot.frame_ids[0]
    np.testing.assert_array_equal(first.frame_jacobian(ee), robot.state(q1, nu1).frame_jacobian(
        ee))
    np.testing.assert_array_equal(first.frame_drift(ee), robot.state(q1, nu1).frame_drift(ee))


def test_task_terms_are_fresh_arrays(robot):
    stack = paper_stack(robot).bind(robot, wmm.trajectories.paper_line())
    state = robot.state(robot.q_from_paper(wmm.scenarios.PAPER_QP0), np.ones(5))
    first = stack.compute(state, 0.0)
    second = stack.compute(robot.state(robot.q_neutral(), np.zeros(5)), 0.0)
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
    terms = stack.compute(robot.state(robot.q_neutral(), np.ones(5)), 0.0)
    assert terms.error.shape == (4,) and terms.error[3] == 0.0
