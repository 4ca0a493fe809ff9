"""The control laws at single states: their formulas and the closed-loop acceleration."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import random_paper_state

import wmm
from controllers import (
    CONTROLLERS,
    ResolvedRate,
    TaskSpaceComputedTorque,
    TaskSpacePDGravity,
    TorqueReplay,
)
from wmm import paper, trajectories
from wmm.dynamics.state import State

TRAJ = trajectories.circle()


def test_computed_torque_imposes_the_linear_error_acceleration(robot, rng):
    """With the torque of the law, the plant's task acceleration is xdd_d - Kd edot - Kp e."""
    kp, kd = np.array([4.0, 9.0, 1.0, 16.0, 2.5]), np.array([4.0, 6.0, 2.0, 8.0, 3.0])
    ctrl = TaskSpaceComputedTorque(robot, TRAJ, kp=kp, kd=kd)
    for _ in range(20):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp)
        t = rng.uniform(0, 40)
        tau = ctrl(t, q, nu)
        task = paper.task(robot, q, nu)
        xddot = task.J @ paper.forward_dynamics(robot, q, nu, tau) + task.Jdot_nu
        xd, xd_dot, xd_ddot = TRAJ(t)
        e, e_dot = task.x - xd, task.J @ nu - xd_dot
        np.testing.assert_allclose(xddot - xd_ddot, -kd * e_dot - kp * e, atol=1e-9)


def test_computed_torque_is_eq_10_in_operational_space(robot, rng):
    """tau = J^T (H~ (xdd_d - Kd edot - Kp e) + C~ xdot + G~), from the eq.-(9) terms."""
    ctrl = TaskSpaceComputedTorque(robot, TRAJ)
    for _ in range(10):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp)
        t = rng.uniform(0, 40)
        ops = paper.operational_space(robot, q, nu)
        task = paper.task(robot, q, nu)
        xd, xd_dot, xd_ddot = TRAJ(t)
        xdot = task.J @ nu
        command = xd_ddot - 4.0 * (xdot - xd_dot) - 4.0 * (task.x - xd)
        expected = task.J.T @ (ops.H @ command + ops.C @ xdot + ops.G)
        np.testing.assert_allclose(ctrl(t, q, nu), expected, rtol=1e-9, atol=1e-9)


def test_pd_gravity_and_resolved_rate_formulas(robot, rng):
    pd = TaskSpacePDGravity(robot, TRAJ, kp=300.0, kd=50.0)
    rr = ResolvedRate(robot, TRAJ, kp=3.0, kd=15.0)
    for _ in range(10):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp)
        t = rng.uniform(0, 40)
        task = paper.task(robot, q, nu)
        reduced = paper.reduced_dynamics(robot, q, np.zeros(5))
        G = reduced.G
        xd, xd_dot, _ = TRAJ(t)
        e, e_dot = task.x - xd, task.J @ nu - xd_dot
        np.testing.assert_allclose(pd(t, q, nu), task.J.T @ (-300 * e - 50 * e_dot) + G,
                                   atol=1e-10)
        nu_ref = np.linalg.solve(task.J, xd_dot - 3.0 * e)
        np.testing.assert_allclose(rr(t, q, nu), reduced.H @ (15.0 * (nu_ref - nu)) + G,
                                   rtol=1e-9, atol=1e-9)


def test_gravity_compensation_holds_the_arm_still(robot):
    """At rest on target, PD + gravity gives exactly Gbar: the arm does not accelerate."""
    q = paper.q_from_paper(robot, [0.0, 0.5, 0.0, 1.2, 0.3, 0.8])
    x = paper.task(robot, q, np.zeros(5)).x
    hold = TaskSpacePDGravity(robot, lambda t: (x, np.zeros(5), np.zeros(5)))
    np.testing.assert_allclose(
        paper.forward_dynamics(robot, q, np.zeros(5), hold(0.0, q, np.zeros(5))),
                               0.0, atol=1e-12)


@pytest.mark.parametrize("cls", list(CONTROLLERS.values()))
@pytest.mark.parametrize("gains, message", [
    (dict(kp=-1.0), "kp: expected positive"),
    (dict(kd=0.0), "kd: expected positive"),
    (dict(kp=np.nan), "kp: expected positive"),
    (dict(kp=[1.0, 2.0]), r"kp: expected a scalar or shape \(5,\)"),
    (dict(kd="fast"), "kd: expected a positive number"),
])
def test_invalid_gains(robot, cls, gains, message):
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        cls(robot, TRAJ, **gains)


def test_a_malformed_trajectory_is_refused_at_construction(robot):
    with pytest.raises(wmm.InvalidArgumentError, match=r"xd has shape \(3,\)"):
        TaskSpaceComputedTorque(robot, lambda t: (np.zeros(3), np.zeros(5), np.zeros(5)))


def test_singular_jacobian_raises_with_the_condition_number(robot):
    ctrl = TaskSpaceComputedTorque(robot, TRAJ)
    q = paper.q_from_paper(robot, [0.0, 0.0, 0.0, 0.3, 0.2, 0.0])  # arm stretched
    with pytest.raises(wmm.SingularJacobianError) as info:
        ctrl(0.0, q, np.zeros(5))
    assert info.value.condition_number > robot.max_condition


def test_torque_replay_holds_each_sample():
    t = np.array([0.0, 0.1, 0.2])
    tau = np.arange(15.0).reshape(3, 5)
    replay = TorqueReplay(t, tau)
    np.testing.assert_array_equal(replay(0.05, None, None), tau[0])
    np.testing.assert_array_equal(replay(0.1, None, None), tau[1])
    np.testing.assert_array_equal(replay(0.3, None, None), tau[2])
    with pytest.raises(wmm.InvalidArgumentError, match="tau: expected shape"):
        TorqueReplay(t, tau[:2])


def test_redundant_chain_keeps_the_linear_error_acceleration(rng):
    """6 links (8 independent velocities, 5 task rows): the null-space torque stays out of
    the task, so the error acceleration is still -Kd edot - Kp e."""
    chain = wmm.paper_robot(links=6)
    ctrl = TaskSpaceComputedTorque(chain, TRAJ, kp=9.0, kd=6.0, null_damping=3.0)
    assert ctrl.redundant
    for _ in range(10):
        qp = np.concatenate((rng.uniform(-1, 1, 3), rng.uniform(-1.0, 1.0, chain.paper_size - 3)))
        nu = rng.uniform(-1, 1, chain.nu_size)
        q = paper.q_from_paper(chain, qp)
        t = rng.uniform(0, 40)
        tau = ctrl(t, q, nu)
        task = paper.task(chain, q, nu)
        xddot = task.J @ paper.forward_dynamics(chain, q, nu, tau) + task.Jdot_nu
        xd, xd_dot, xd_ddot = TRAJ(t)
        np.testing.assert_allclose(xddot - xd_ddot,
                                   -6.0 * (task.J @ nu - xd_dot) - 9.0 * (task.x - xd),
                                   atol=1e-8)
        # The null-space part is really there: a different damping changes the torque.
        other = TaskSpaceComputedTorque(chain, TRAJ, kp=9.0, kd=6.0, null_damping=0.5)
        assert np.abs(other(t, q, nu) - tau).max() > 1e-6


def test_torque_replay_holds_each_sample_and_refuses_bad_recordings():
    from controllers import TorqueReplay
    from wmm.exceptions import InvalidArgumentError

    t = np.array([0.0, 0.1, 0.2])
    tau = np.arange(6, dtype=np.int64).reshape(3, 2)  # integers: replayed as floats
    replay = TorqueReplay(t, tau)
    assert replay.tau.dtype == float and replay.t.dtype == float
    np.testing.assert_array_equal(replay(0.0, None, None), [0.0, 1.0])
    np.testing.assert_array_equal(replay(0.1 - 1e-12, None, None), [2.0, 3.0])  # jitter
    np.testing.assert_array_equal(replay(0.15, None, None), [2.0, 3.0])
    np.testing.assert_array_equal(replay(5.0, None, None), [4.0, 5.0])  # the last, held
    with pytest.raises(InvalidArgumentError, match=r"t: -0.5 is before the recording "
                                                   r"starts \(0.0\)"):
        replay(-0.5, None, None)
    late = TorqueReplay(np.array([1e6, 1e6 + 0.1]), np.array([[0.0, 0.0], [1.0, 1.0]]))
    np.testing.assert_array_equal(late(1e6 + 0.1 - 1e-5, None, None), [1.0, 1.0])  # scaled
    assert late._tolerance == pytest.approx(1e-3)
    one = TorqueReplay(np.array([0.0]), np.ones((1, 2)))  # a single sample is a recording
    np.testing.assert_array_equal(one(3.0, None, None), [1.0, 1.0])
    for times, torques in ((t, np.zeros((2, 2))), (t[:, None], np.zeros((3, 2))),
                           (t, np.zeros(3))):
        with pytest.raises(InvalidArgumentError, match=r"tau: expected shape \(\d+, nu_size\)"):
            TorqueReplay(times, torques)
    for times in (np.array([0.0, 0.1, 0.1]), np.array([0.0, 0.2, 0.1]), np.array([])):
        with pytest.raises(InvalidArgumentError, match=r"^t: expected increasing sample "
                                                       r"times$"):
            TorqueReplay(times, np.zeros((times.size, 2)))


def test_the_redundant_resolved_rate_limits_the_condition_of_j_j_t(rng):
    """With more velocities than rows, resolved rate inverts ``J J^T``, whose condition is
    about the square of J's: it is accepted up to ``max_condition ** 2`` and refused past it,
    by that name."""
    robot = wmm.paper_robot()
    stack = wmm.tasks.TaskStack([wmm.tasks.FramePosition(robot.ee_frame)])
    position = lambda t: tuple(row[:3] for row in TRAJ(t))  # noqa: E731
    q = paper.q_from_paper(robot, [0.0, 0.0, 0.0, 0.3, 0.05, 0.0])  # near the stretched arm
    J = stack.bind(robot, position).compute(State(robot, q, np.zeros(5)), 0.0).jacobian
    JJt = J @ J.T
    condition = np.linalg.norm(JJt, 1) * np.linalg.norm(np.linalg.inv(JJt), 1)
    assert condition > 100.0  # ill-conditioned enough that a square and a double differ
    robot.max_condition = 1.01 * np.sqrt(condition)
    ResolvedRate(robot, position, tasks=stack)(0.0, q, np.zeros(5))  # accepted
    robot.max_condition = 0.99 * np.sqrt(condition)
    with pytest.raises(wmm.SingularJacobianError, match=r"^J J\^T is singular") as info:
        ResolvedRate(robot, position, tasks=stack)(0.0, q, np.zeros(5))
    assert info.value.condition_number == pytest.approx(condition, rel=1e-9)


def test_a_law_s_reference_is_its_trajectory_checked(robot):
    ctrl = TaskSpaceComputedTorque(robot, TRAJ)
    for got, expected in zip(ctrl.reference(3.0), TRAJ(3.0), strict=True):
        np.testing.assert_array_equal(got, expected)
    bad = TaskSpaceComputedTorque(robot, TRAJ)
    bad.trajectory = lambda t: (np.zeros(4), np.zeros(5), np.zeros(5))
    with pytest.raises(wmm.InvalidArgumentError, match=r"xd has shape \(4,\), expected \(5,\)"):
        bad.reference(0.0)


@pytest.mark.parametrize("links, limit", [(3, 40.0), (6, 80.0)])
def test_the_integral_law_holds_its_integrator_in_a_saturated_period(links, limit):
    """Conditional integration, by hand: two calls within the limits build a non-zero
    integrator; at a third whose torque would exceed them, the law gives the torque of the
    integrator held at its last value, which an unlimited law gives when asked again at the
    same time (its integrator holds then too). On the paper's robot and on the redundant
    6-link chain."""
    from controllers import ComputedTorqueIntegral

    robot = wmm.paper_robot(links=links)
    near = paper.q_from_paper(robot, [*wmm.scenarios.PAPER_QP0, *[0.3] * (links - 3)])
    x, n = paper.task(robot, near, np.zeros(robot.nu_size)).x, robot.nu_size
    hold = lambda t: (x, np.zeros(5), np.zeros(5))  # noqa: E731 - a fixed target
    states = [(near, np.full(n, 0.01)), (near, np.full(n, 0.02)), (near, np.full(n, 10.0))]
    limited = ComputedTorqueIntegral(robot, hold, ki=5.0, effort_limit=limit)
    free = ComputedTorqueIntegral(robot, hold, ki=5.0)
    for t, (q, nu) in zip((0.0, 1e-3), states[:2], strict=True):
        np.testing.assert_array_equal(limited(t, q, nu), free(t, q, nu))
    held = free.xi.copy()
    assert np.abs(held).max() > 1e-6 and np.abs(free(1e-3, *states[1])).max() < limit
    tau = limited(2e-3, *states[2])
    assert limited.held_steps == 1
    np.testing.assert_array_equal(limited.xi, held)
    np.testing.assert_allclose(tau, free(1e-3, *states[2]), rtol=1e-12, atol=1e-12)
    integrating = ComputedTorqueIntegral(robot, hold, ki=5.0)  # no limits: it integrates
    for t, (q, nu) in zip((0.0, 1e-3, 2e-3), states, strict=True):
        unsaturated = integrating(t, q, nu)
    assert np.abs(unsaturated - tau).max() > 1e-3


@pytest.mark.parametrize("posture", [None, "random"])
def test_the_redundant_law_is_its_formula(rng, posture):
    """tau = J^T Lambda (a - J Hbar^-1 tau0) + h + tau0, tau0 = -Hbar (K_null nu + K_posture
    (theta - theta_ref)) on the joints, written again with explicit inverses."""
    chain = wmm.paper_robot(links=6)
    reference = None if posture is None else rng.uniform(-1, 1, chain.paper_size - 3)
    ctrl = TaskSpaceComputedTorque(chain, TRAJ, kp=9.0, kd=6.0, null_damping=3.0,
                                   posture=reference, posture_gain=2.5)
    for _ in range(5):
        qp = np.concatenate((rng.uniform(-1, 1, 3), rng.uniform(-1.0, 1.0, chain.paper_size - 3)))
        nu = rng.uniform(-1, 1, chain.nu_size)
        q, t = paper.q_from_paper(chain, qp), rng.uniform(0, 40)
        reduced, task = paper.reduced_dynamics(chain, q, nu), paper.task(chain, q, nu)
        H, h = reduced.H, reduced.C @ nu + reduced.G
        xd, xd_dot, xd_ddot = TRAJ(t)
        a = xd_ddot - 6.0 * (task.J @ nu - xd_dot) - 9.0 * (task.x - xd) - task.Jdot_nu
        acceleration0 = -3.0 * nu
        if reference is not None:
            acceleration0[2:] -= 2.5 * (qp[3:] - reference)
        tau0 = H @ acceleration0
        H_inv = np.linalg.inv(H)
        Lambda = np.linalg.inv(task.J @ H_inv @ task.J.T)
        expected = task.J.T @ Lambda @ (a - task.J @ H_inv @ tau0) + h + tau0
        np.testing.assert_allclose(ctrl(t, q, nu), expected, rtol=1e-10, atol=1e-10)


def test_the_payload_regressor_is_the_difference_of_two_models(rng):
    """sum theta_i (Hbar_i, Cbar_i, Gbar_i) equals the terms of the robot with a payload of
    parameters theta (mass, first moment, no inertia about the joint) minus the robot's own:
    Pinocchio's inertia from dynamic parameters, an independent construction."""
    import pinocchio as pin

    from controllers.adaptive import PayloadRegressor

    robot = wmm.paper_robot()
    joint = robot.model.frames[robot.model.getFrameId(robot.ee_frame)].parentJoint
    regressor = PayloadRegressor(robot, joint)
    loaded = robot.model.copy()
    theta = np.array([0.7, 0.21, -0.14, 0.35])  # [kg, kg m]
    loaded.inertias[joint] = loaded.inertias[joint] + pin.Inertia.FromDynamicParameters(
        np.concatenate((theta, np.zeros(6))))
    data = loaded.createData()
    S, ST = robot.S_matrix, robot.ST_matrix
    for _ in range(5):
        qp, nu = random_paper_state(rng)
        state = State(robot, paper.q_from_paper(robot, qp), nu)
        H_i, C_i, G_i = regressor.terms(state)
        reduced = paper.reduced_dynamics(robot, state.q, nu)
        np.testing.assert_allclose(np.tensordot(theta, H_i, 1),
                                   ST @ pin.crba(loaded, data, state.q) @ S - reduced.H,
                                   atol=1e-12)
        np.testing.assert_allclose(
            np.tensordot(theta, C_i, 1),
            ST @ pin.computeCoriolisMatrix(loaded, data, state.q, state.v) @ S - reduced.C,
            atol=1e-12)
        np.testing.assert_allclose(
            np.tensordot(theta, G_i, 1),
            ST @ pin.computeGeneralizedGravity(loaded, data, state.q) - reduced.G, atol=1e-12)


def test_recursive_least_squares_with_forgetting_is_weighted_batch_least_squares(rng):
    """After samples (W_k, r_k) with forgetting lambda, the estimate minimizes
    sum_k lambda^(n-k) |r_k - W_k theta|^2 + lambda^n theta^T P_0^-1 theta."""
    from controllers.adaptive import AdaptivePayload

    ctrl = AdaptivePayload(wmm.paper_robot(), TRAJ, initial_covariance=0.5)
    forgetting, samples = 0.9, [(rng.normal(size=(7, 4)), rng.normal(size=7)) for _ in range(6)]
    normal, right = forgetting ** len(samples) * np.eye(4) / 0.5, np.zeros(4)
    for k, (W, r) in enumerate(samples):
        ctrl._least_squares(W, r, forgetting)
        weight = forgetting ** (len(samples) - 1 - k)
        normal, right = normal + weight * W.T @ W, right + weight * W.T @ r
    assert np.trace(ctrl.covariance) < 4 * 0.5  # the cap did not act
    np.testing.assert_allclose(ctrl.theta, np.linalg.solve(normal, right), rtol=1e-10)
    np.testing.assert_allclose(ctrl.covariance, np.linalg.inv(normal), rtol=1e-9, atol=1e-12)


def test_the_adaptive_law_forgets_at_exp_of_minus_dt_over_t_f(robot, monkeypatch):
    from controllers.adaptive import AdaptivePayload

    ctrl = AdaptivePayload(robot, TRAJ, forgetting_time=5.0)
    factors = []
    monkeypatch.setattr(ctrl, "_least_squares", lambda W, r, forgetting: factors.append(
        forgetting))
    q, nu = paper.q_from_paper(robot, np.array([0.0, 0.0, 0.0, 0.3, 0.5, 0.4])), np.full(
        robot.nu_size, 0.1)
    for t in (0.0, 0.002, 0.002, 0.005):
        ctrl(t, q, nu)
    assert factors == pytest.approx([np.exp(-0.002 / 5.0), np.exp(-0.003 / 5.0)], rel=1e-14)


#: The default gains docs/laws.md states, per law (the baselines' and the null space's from
#: their docstrings).
DOCUMENTED_DEFAULTS = {
    "computed-torque": dict(kp=4.0, kd=4.0, null_damping=2.0, posture_gain=1.0),
    "integral": dict(kp=4.0, kd=4.0, ki=5.0),
    "observer": dict(kp=4.0, kd=4.0, observer_gain=20.0),
    "adaptive": dict(kp=4.0, kd=4.0, forgetting_time=5.0, initial_covariance=1.0,
                     observer_gain=20.0, max_offset=0.5),
    "pd-gravity": dict(kp=400.0, kd=200.0),
    "resolved-rate": dict(kp=2.0, kd=20.0),
}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_each_law_s_defaults_are_the_documented_ones(robot, name):
    ctrl = CONTROLLERS[name](robot, TRAJ)
    for parameter, value in DOCUMENTED_DEFAULTS[name].items():
        np.testing.assert_array_equal(getattr(ctrl, parameter), value, err_msg=parameter)
    text = (Path(__file__).parent.parent / "docs" / "laws.md").read_text()
    assert "Defaults `Kp = 4 [1/s^2]`, `Kd = 4 [1/s]`" in text
    assert "Default `Ki = 5 [1/s]`" in text and "Default `K_O = 20 [1/s]`" in text
    assert "Defaults `T_f = 5 s`, `p_0 = 1 kg^2`, `K_O = 20 1/s`, `r_max = 0.5 m`" in text


@pytest.mark.parametrize("name", ["integral", "observer", "adaptive"])
def test_the_stateful_laws_take_a_task_stack_and_a_redundant_robot(name, rng):
    """Given a stack (the paper's rows in the other order), they use it; on the 6-link chain
    (redundant) their first torque, before any estimate moves, is computed torque's on it."""
    from wmm.tasks import FramePosition, PlanarPoint, TaskStack

    chain = wmm.paper_robot(links=6)

    def swapped():
        return TaskStack([PlanarPoint(chain.c_frame), FramePosition(chain.ee_frame)])

    def trajectory(t):
        return tuple(np.roll(part, 2) for part in TRAJ(t))

    ctrl = CONTROLLERS[name](chain, trajectory, tasks=swapped(), null_damping=3.0)
    reference = TaskSpaceComputedTorque(chain, trajectory, tasks=swapped(), null_damping=3.0)
    assert ctrl.redundant
    qp = np.concatenate((rng.uniform(-1, 1, 3), rng.uniform(-1.0, 1.0, chain.paper_size - 3)))
    q, nu = paper.q_from_paper(chain, qp), rng.uniform(-1, 1, chain.nu_size)
    np.testing.assert_allclose(ctrl(0.5, q, nu), reference(0.5, q, nu), rtol=1e-12, atol=1e-12)


def test_an_invalid_integral_gain_is_named(robot):
    from controllers import ComputedTorqueIntegral

    with pytest.raises(wmm.InvalidArgumentError, match=r"^ki: expected positive"):
        ComputedTorqueIntegral(robot, TRAJ, ki=-1.0)


def test_the_observer_s_estimate_is_zero_before_its_first_sample(robot):
    from controllers import DisturbanceObserver

    observed = DisturbanceObserver(robot, TRAJ).observe()["disturbance_estimate"]
    np.testing.assert_array_equal(observed, np.zeros(robot.nu_size))


def test_the_covariance_s_trace_is_capped_at_its_initial_value(rng):
    """With no excitation (W = 0) forgetting inflates P by 1 / lambda per sample; the cap
    scales it back to trace 4 p_0, so P stays p_0 I. An excited P keeps its shape when capped."""
    from controllers.adaptive import AdaptivePayload

    ctrl = AdaptivePayload(wmm.paper_robot(), TRAJ, initial_covariance=0.5)
    for _ in range(10):
        ctrl._least_squares(np.zeros((7, 4)), rng.normal(size=7), 0.9)
    np.testing.assert_allclose(ctrl.covariance, 0.5 * np.eye(4), rtol=1e-14)
    np.testing.assert_array_equal(ctrl.theta, np.zeros(4))
    W = np.zeros((7, 4))
    W[0, 0] = 3.0  # only the mass is excited: its variance falls, the others' grow
    ctrl._least_squares(W, rng.normal(size=7), 0.5)
    P = ctrl.covariance
    assert np.trace(P) == pytest.approx(2.0, rel=1e-14)
    assert P[1, 1] == P[2, 2] == P[3, 3] and P[0, 0] < 0.1 * P[1, 1]


@pytest.mark.parametrize("name, parameter", [
    ("computed-torque", "null_damping"), ("computed-torque", "posture_gain"),
    ("observer", "observer_gain"), ("adaptive", "observer_gain"),
    ("adaptive", "forgetting_time"), ("adaptive", "initial_covariance")])
def test_a_law_s_invalid_parameter_is_named(robot, name, parameter):
    with pytest.raises(wmm.InvalidArgumentError,
                       match=rf"^{parameter}: expected a positive finite number, got -1.0"):
        CONTROLLERS[name](robot, TRAJ, **{parameter: -1.0})


def test_a_list_of_tasks_is_a_stack(robot, rng):
    from wmm.tasks import FramePosition, PlanarPoint

    listed = TaskSpaceComputedTorque(robot, TRAJ, tasks=[FramePosition(robot.ee_frame),
                                                         PlanarPoint(robot.c_frame)])
    default = TaskSpaceComputedTorque(robot, TRAJ)
    qp, nu = random_paper_state(rng)
    q = paper.q_from_paper(robot, qp)
    assert listed.dim == 5
    np.testing.assert_array_equal(listed(1.0, q, nu), default(1.0, q, nu))


def test_the_redundant_law_refuses_j_hbar_inv_j_t_beyond_max_condition_squared(rng):
    """At a state where cond_1(J Hbar^-1 J^T) = c: a robot with max_condition = 1.05 sqrt(c)
    accepts it, one with 0.95 sqrt(c) refuses it, naming the matrix."""
    chain = wmm.paper_robot(links=6)
    qp = np.concatenate((rng.uniform(-1, 1, 3), rng.uniform(-1.0, 1.0, 6)))
    q, nu = paper.q_from_paper(chain, qp), rng.uniform(-1, 1, chain.nu_size)
    J, H = paper.task(chain, q, nu).J, paper.reduced_dynamics(chain, q, nu).H
    c = np.linalg.cond(J @ np.linalg.solve(H, J.T), 1)
    assert c > 20  # far from 1: the square of the limit, not twice it, is what matters
    for factor, refused in ((1.05, False), (0.95, True)):
        robot = wmm.paper_robot(links=6, max_condition=factor * np.sqrt(c))
        ctrl = TaskSpaceComputedTorque(robot, TRAJ)
        if refused:
            with pytest.raises(wmm.SingularJacobianError,
                               match=r"^J Hbar\^-1 J\^T is singular: condition number"):
                ctrl(1.0, q, nu)
        else:
            ctrl(1.0, q, nu)
