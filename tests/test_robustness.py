"""Robustness: model mismatch, saturation, noise, delay and disturbances, and the laws that
survive them (integral action, a disturbance observer, an adaptive payload law)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner
from conftest import random_paper_state, shared

import wmm
from wmm import paper
from wmm.cli import main
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.sim.actuators import Motors
from wmm.sim.disturbances import Wrench, parse
from wmm.sim.mismatch import Mismatch, Payload
from wmm.sim.perturbations import Perturbations
from wmm.sim.plants import ModelPlant
from wmm.sim.sensors import RobotSensor

NEW_LAWS = ("integral", "observer", "adaptive")
SCENARIO = wmm.scenarios.get("paper-line")


@pytest.fixture(scope=shared("module"))
def setup():
    return SCENARIO.setup()


def late_error(result, after=20.0, rows=slice(0, 3)):
    return float(np.abs(result.error[result.t >= after, rows]).max())


# --------------------------------------------------------------------------- no perturbation
@pytest.fixture(scope=shared("module"))
def unperturbed(setup):
    return {name: SCENARIO.run(name, setup=setup, duration=15.0)
            for name in ("computed-torque", *NEW_LAWS)}


def test_observer_and_adaptive_law_are_computed_torque_without_perturbation(unperturbed):
    ct = unperturbed["computed-torque"]
    for name, series, observed in (("observer", "disturbance_estimate", 9.1e-6),
                                   ("adaptive", "payload_estimate", 4.7e-6)):
        result = unperturbed[name]
        assert np.abs(result.series[series]).max() < 5 * observed  # the estimates stay at 0
        assert np.abs(result.x - ct.x).max() < 5e-6  # observed 3.5e-7 and 6.2e-7 m


def test_the_integral_law_departs_from_computed_torque_only_by_sampling(setup, unperturbed):
    """Its integrator sees the zero-order hold's O(dt) departure from the linear error ODE
    and nothing else: halving dt halves the difference to computed torque."""
    ct, integral = unperturbed["computed-torque"], unperturbed["integral"]
    full = np.abs(integral.x - ct.x).max()
    halves = [SCENARIO.run(name, setup=setup, duration=5.0, dt=5e-4)
              for name in ("computed-torque", "integral")]
    half = np.abs(halves[1].x - halves[0].x).max()
    assert 5e-4 < full < 3e-3  # observed 1.2e-3 m, in the first second
    assert full / half == pytest.approx(2.0, rel=0.15)
    assert late_error(integral, 10.0, slice(None)) < 5e-7  # observed 8.4e-8 m: the paper's


# --------------------------------------------------------------------------- payload
@pytest.fixture(scope=shared("module"))
def payload_runs(setup):
    perturbed = Perturbations(Mismatch(payload=Payload(0.25)))
    return {name: SCENARIO.run(name, perturbed, setup=setup, duration=22.0)
            for name in ("computed-torque", *NEW_LAWS)}


def test_an_unknown_payload_sags_computed_torque(payload_runs):
    sag = late_error(payload_runs["computed-torque"])
    assert 0.45 < sag < 0.53  # observed 0.49 m: Kp Lambda_zz is about 8 N/m


@pytest.mark.parametrize("name, observed", [("integral", 4.7e-10), ("observer", 4.3e-10),
                                            ("adaptive", 1.4e-4)])
def test_the_new_laws_hold_the_payload(payload_runs, name, observed):
    result = payload_runs[name]
    assert result.completed
    assert late_error(result) < 1e-3
    assert late_error(result) < 10 * observed


def test_the_adaptive_law_learns_the_payload_mass(payload_runs):
    estimate = payload_runs["adaptive"].series["payload_estimate"][-1]
    assert estimate[0] == pytest.approx(0.25, rel=0.05)  # observed 0.24999 kg
    # The first moment along link 3 (the payload 0.35 m out): m c_x = 0.0875 kg m.
    assert estimate[1] == pytest.approx(0.0875, rel=0.1)


def test_a_two_kilogram_payload_within_effort_limits(setup):
    """Computed torque folds the elbow and diverges (or, saturated, sags); the observer law
    carries it inside 50 N m limits."""
    payload = Mismatch(payload=Payload(2.0))
    ct = SCENARIO.run("computed-torque", Perturbations(payload), setup=setup, duration=22.0)
    assert ct.status in ("diverged", "singular") and ct.t[-1] < 2.0
    heavy = Perturbations(payload, effort_limit=50.0)
    sagging = SCENARIO.run("computed-torque", heavy, setup=setup, duration=22.0)
    assert sagging.status != "completed" or late_error(sagging) > 0.1
    result = SCENARIO.run("observer", heavy, setup=setup, duration=22.0)
    assert result.completed and late_error(result) < 1e-2  # the bound
    assert late_error(result) < 1e-8  # observed 6e-10 m: a margin of 16
    assert np.abs(result.tau).max() <= 50.0


# --------------------------------------------------------------------------- saturation
def test_saturation_clips_and_the_integral_law_does_not_wind_up(setup):
    free = SCENARIO.run("computed-torque", setup=setup, duration=20.0)
    peak = np.abs(free.tau[:-1]).max(axis=0)
    steady = np.abs(free.tau[free.t >= 10.0][:-1]).max(axis=0)
    limits = np.maximum(0.2 * peak, 1.3 * steady)  # the start needs 5 x what the wheels get
    assert np.sum(limits < peak) >= 3  # below the unconstrained peak on three joints
    unsaturated = SCENARIO.run("integral", setup=setup, duration=20.0)
    saturated = SCENARIO.run("integral", Perturbations(effort_limit=tuple(limits)),
                             setup=setup, duration=20.0)
    assert np.all(np.abs(saturated.tau) <= limits + 1e-12)
    assert np.abs(saturated.tau_commanded).max() > limits.min()  # the law did ask for more
    assert saturated.meta["motors"]["saturation_time"] > 0.5  # observed 1.0 s
    for after in (12.0, 15.0):  # observed 5.1e-9 against 3.3e-9, then equal
        assert late_error(saturated, after, slice(None)) < 2 * late_error(unsaturated, after,
                                                                           slice(None))
    # Not told the limits (no anti-windup), the same law winds up and loses the task: E
    # 3.1 m off before 12 s. (Whether it then trips the torque ceiling is chaos: the runs
    # double their roundoff every 0.5 s, and the Python loop trips it at 18.3 s while the
    # native loop, 1e-13 away at 5 s, does not.)
    unaware = SCENARIO.run("integral", Perturbations(effort_limit=tuple(limits)),
                           setup=setup, duration=20.0, gains={"effort_limit": None})
    lost = np.linalg.norm(unaware.error[:, :3], axis=1)[unaware.t < 12.0].max()
    assert lost > 2.5
    assert np.nanmax(np.abs(unaware.integral_state)) > 100 * np.abs(
        saturated.integral_state).max()


# --------------------------------------------------------------------------- delay and noise
@pytest.mark.parametrize("name", ["computed-torque", *NEW_LAWS])
@pytest.mark.parametrize(("axis", "levels"), [("delay", (0, 10, 30)),
                                              ("position_noise", (0.0, 1e-4, 1e-3))])
def test_degradation_is_monotone_in_delay_and_noise(setup, name, axis, levels):
    errors = []
    for level in levels:
        extra = {"rate_noise": 10 * level, "seed": 3} if axis == "position_noise" else {}
        result = SCENARIO.run(name, Perturbations(**{axis: level}, **extra), setup=setup,
                              duration=10.0)
        if result.status != "completed":
            assert result.status == "diverged" and result.meta["cause"]
            errors.append(np.inf)
        else:
            errors.append(late_error(result, 8.0, slice(None)))
    assert errors == sorted(errors), (axis, errors)
    assert errors[0] < errors[-1]


def test_a_long_delay_ends_as_diverged_with_its_cause(setup):
    result = SCENARIO.run("computed-torque", Perturbations(delay=100), setup=setup,
                          duration=15.0)
    assert result.status == "diverged" and "t =" in result.meta["cause"]
    assert 0 < result.t[-1] < 15.0


# --------------------------------------------------------------------------- the parts
def test_the_paper_robot_mismatch_is_generated_from_its_parameters(robot, rng):
    """Scaled PaperParameters (the paper's path) against the same change made to the
    pin.Model of a robot loaded from the URDF (the generic path)."""
    mismatch = Mismatch(mass_scale=1.2, inertia_scale=0.9, wheel_radius_error=0.02,
                        half_track_error=0.01)
    generated = mismatch.apply(robot)
    loaded = wmm.MobileManipulator.from_urdf(
        wmm.model.robots.paper_urdf_path(), ee_frame="ee_link", d=0.3, wheel_radius=0.1,
        wheels=("wheel_left_joint", "wheel_right_joint"))
    edited = mismatch.apply(loaded)
    assert generated.wheel_radius == pytest.approx((0.102, 0.102))
    assert generated.half_track == pytest.approx(0.31)
    assert edited.half_track == pytest.approx(0.31)
    for _ in range(5):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp)
        a, b = paper.reduced_dynamics(generated, q, nu), paper.reduced_dynamics(edited, q, nu)
        np.testing.assert_allclose(a.H, b.H, atol=1e-12)
        np.testing.assert_allclose(a.C @ nu + a.G, b.C @ nu + b.G, atol=1e-12)
        assert np.abs(a.H - paper.reduced_dynamics(robot, q, nu).H).max() > 1e-3


def test_a_payload_adds_its_point_mass(robot, rng):
    truth = Mismatch(payload=Payload(0.5, (0.0, 0.0, 0.1))).apply(robot)
    frame = robot.model.getFrameId(robot.ee_frame)
    for _ in range(5):
        qp, _ = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp)
        state = State(robot, q, np.zeros(5))
        R, p = state.frame_placement(frame)
        point = p + R @ np.array([0.0, 0.0, 0.1])
        # Gravity of a point mass at `point`: its world Jacobian's z row times m g.
        data = robot.model.createData()
        pin.computeJointJacobians(robot.model, data, q)
        J = pin.getFrameJacobian(robot.model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        J_point = J[:3] - pin.skew(R @ np.array([0.0, 0.0, 0.1])) @ J[3:]
        expected = robot.S_matrix.T @ (J_point.T @ np.array([0.0, 0.0, 0.5 * 9.81]))
        zero = np.zeros(robot.nu_size)
        gained = terms.gravity(State(truth, q, zero)) - terms.gravity(State(robot, q, zero))
        np.testing.assert_allclose(gained, expected, atol=1e-12)
        del point


def test_motors_by_hand(robot):
    motors = Motors(robot, effort_limit=[1.0, 2.0, 3.0, 4.0, 5.0], rate_limit=100.0,
                    time_constant=0.01)
    motors.reset(10, 1e-3)
    a = 1 - np.exp(-0.1)
    first = motors.apply(0, np.full(5, 10.0))
    np.testing.assert_allclose(first, np.minimum(a * 10.0, [1, 2, 3, 4, 5]))
    second = motors.apply(1, np.full(5, -10.0))  # the lag, then the rate limit: 0.1 per step
    np.testing.assert_allclose(second, first - 0.1)
    assert motors.saturated_steps == 0
    clipped = Motors(robot, effort_limit=2.0)
    clipped.reset(10, 1e-3)
    np.testing.assert_array_equal(clipped.apply(0, np.array([5.0, -5.0, 1.0, 0.0, 2.0])),
                                  [2.0, -2.0, 1.0, 0.0, 2.0])
    assert clipped.saturated_steps == 1 and clipped.checks()["saturation_time"] == 1e-3
    urdf = Motors(robot, effort_limit="urdf")
    np.testing.assert_array_equal(urdf.limits, 1000.0)


def test_motors_refuse_settings_changed_out_of_range_naming_each(robot):
    """validate refuses a zero or unset effort limit, a negative rate limit and a zero lag
    set after construction, each by its argument's name; new motors have saturated none."""
    fresh = Motors(robot, effort_limit=2.0, rate_limit=10.0, time_constant=0.01)
    fresh.validate(10, 1e-3)  # as built
    assert fresh.saturated_steps == 0 and fresh.checks()["saturation_time"] == 0.0
    for attribute, value, name in (("limits", np.zeros(5), "effort_limit"),
                                   ("limits", [None] * 5, "effort_limit"),
                                   ("rate_limit", -1.0, "rate_limit"),
                                   ("time_constant", 0.0, "time_constant")):
        motors = Motors(robot, effort_limit=2.0, rate_limit=10.0, time_constant=0.01)
        setattr(motors, attribute, value)
        with pytest.raises(wmm.InvalidArgumentError, match=f"^{name}: expected"):
            motors.validate(10, 1e-3)


def test_a_sensor_delay_of_the_whole_run_is_taken_and_one_more_is_refused(robot):
    RobotSensor(robot, delay=5).validate(5, 1e-3)
    with pytest.raises(wmm.InvalidArgumentError, match=r"^delay: 5 control periods .* at most 4"):
        RobotSensor(robot, delay=5).validate(4, 1e-3)


def test_a_sensor_records_its_settings_and_defaults_under_their_names(robot):
    sensor = RobotSensor(robot, position_noise=1e-3, rate_noise=2e-2, quantization=0.01,
                         delay=3, seed=9)
    assert sensor.checks() == {"position_noise": 1e-3, "rate_noise": 2e-2,
                               "quantization": 0.01, "delay": 3, "seed": 9}
    # the documented defaults: no noise, no quantization, no delay, seed 0
    assert RobotSensor(robot).checks() == {"position_noise": 0.0, "rate_noise": 0.0,
                                           "quantization": 0.0, "delay": 0, "seed": 0}


def test_the_sensor_delays_quantizes_and_draws_noise_from_its_seed(robot, rng):
    delayed = RobotSensor(robot, delay=3)
    delayed.reset(10, 1e-3)
    truths = [(paper.q_from_paper(robot, rng.uniform(-1, 1, 6)), rng.uniform(-1, 1, 5))
              for _ in range(8)]
    seen = [delayed.measure(k, q, nu) for k, (q, nu) in enumerate(truths)]
    for k, (q, nu) in enumerate(seen):
        np.testing.assert_array_equal(q, truths[max(0, k - 3)][0])
        np.testing.assert_array_equal(nu, truths[max(0, k - 3)][1])
    coarse = RobotSensor(robot, quantization=0.01)
    coarse.reset(1, 1e-3)
    q, nu = coarse.measure(0, *truths[0])
    theta = paper.paper_from_q(robot, q)[3:]
    np.testing.assert_allclose(theta / 0.01, np.round(theta / 0.01), atol=1e-9)
    np.testing.assert_allclose(nu / 10.0, np.round(nu / 10.0), atol=1e-9)
    noisy = [RobotSensor(robot, position_noise=1e-3, rate_noise=1e-2, seed=s) for s in (7, 7, 8)]
    for sensor in noisy:
        sensor.reset(5, 1e-3)
    draws = [sensor.measure(0, *truths[0]) for sensor in noisy]
    np.testing.assert_array_equal(draws[0][0], draws[1][0])
    assert np.abs(draws[0][0] - draws[2][0]).max() > 0
    robot.check_q(draws[0][0])  # noise on the manifold keeps q valid
    assert 1e-4 < np.abs(draws[0][1] - truths[0][1]).max() < 5e-2


@pytest.mark.parametrize("target", ["ee", "platform"])
def test_a_wrench_enters_the_model_plant_as_J_transpose_f(robot, rng, target):
    """On the end effector or on the platform (at C, world-aligned): the plant adds J^T w
    inside the window, nothing outside it."""
    wrench = Wrench(target, (1.0, -2.0, 3.0), (0.1, 0.2, -0.3), start=0.5, end=1.0)
    plant = ModelPlant(robot, [wrench])
    frame = robot.model.getFrameId(robot.ee_frame if target == "ee" else robot.c_frame)
    qp, nu = random_paper_state(rng)
    q = paper.q_from_paper(robot, qp)
    tau = rng.uniform(-1, 1, 5)
    v = robot.S_matrix @ nu
    J = State(robot, q, nu).frame_jacobian(frame)
    pushed = terms.forward_dynamics(State(robot, q, nu), tau + J.T @ wrench.wrench)
    np.testing.assert_allclose(plant.acceleration(q, nu, tau, v, 0.7), pushed, atol=1e-12)
    np.testing.assert_allclose(plant.acceleration(q, nu, tau, v, 1.0),
                               terms.forward_dynamics(State(robot, q, nu), tau), atol=1e-12)
    assert parse("platform:5,0@1,2") == Wrench("platform", (5.0, 0.0, 0.0), start=1.0, end=2.0)


def test_the_observer_sees_a_push(setup):
    """A 3 N push down on E for 4 s (computed torque folds under it): the observer's estimate
    is the push's generalized force J^T f once its filter settles, the error comes back
    while the push lasts, and the estimate returns to zero after it."""
    push = Perturbations(disturbances=(Wrench("ee", (0.0, 0.0, -3.0), start=10.0,
                                              end=14.0),))
    assert SCENARIO.run("computed-torque", push, setup=setup, duration=14.0).status != \
        "completed"
    result = SCENARIO.run("observer", push, setup=setup, duration=18.0)
    robot = setup.robot
    k = round(13.9 / 1e-3)
    J = State(robot, result.q_pin[k], result.nu[k]).frame_jacobian(
        robot.model.getFrameId(robot.ee_frame))
    np.testing.assert_allclose(result.disturbance_estimate[k], J[:3].T @ [0.0, 0.0, -3.0],
                               atol=1e-4)  # observed 5.5e-5 N m off
    error = np.abs(result.error[:, :3]).max(axis=1)
    assert error[(result.t >= 10.0) & (result.t < 14.0)].max() < 0.03  # observed 1.5e-2 m
    assert error[k] < 5e-4  # observed 5.3e-5 m
    assert np.abs(result.disturbance_estimate[-1]).max() < 1e-6


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("make, message", [
    (lambda: Payload(-1.0), "payload: expected a mass >= 0"),
    (lambda: Mismatch(mass_scale=0.0), "mass_scale: expected a positive"),
    (lambda: Mismatch(mass_scale={"joint2": -1.0}), "mass_scale"),
    (lambda: Mismatch(wheel_radius_error=-1.0), "wheel_radius_error"),
    (lambda: Perturbations(effort_limit=0.0), "effort_limit"),
    (lambda: Perturbations(effort_limit=-3.0), "effort_limit"),
])
def test_bad_perturbations_are_named(make, message):
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        make()


def test_bad_parts_are_named(robot):
    for make, message in (
        (lambda: RobotSensor(robot, position_noise=-1.0), "position_noise"),
        (lambda: RobotSensor(robot, delay=-2), "delay"),
        (lambda: RobotSensor(robot, delay=1.5), "delay"),
        (lambda: Motors(robot, effort_limit=[1.0, 2.0]), "effort_limit"),
        (lambda: Motors(robot, rate_limit=0.0), "rate_limit"),
        (lambda: Motors(robot, time_constant=-1.0), "time_constant"),
    ):
        with pytest.raises(wmm.InvalidArgumentError, match=message):
            make()
    with pytest.raises(wmm.RobotDescriptionError, match="payload: no frame named 'hand'"):
        Mismatch(payload=Payload(1.0, frame="hand")).apply(robot)
    with pytest.raises(wmm.RobotDescriptionError, match="mass_scale: no joints named"):
        Mismatch(mass_scale={"elbow": 1.1}).apply(robot)


@pytest.mark.parametrize("args, message", [
    (["--payload", "-1"], "payload: expected a mass >= 0"),
    (["--payload", "1,2"], "expected 1 or 4"),
    (["--mass-scale", "0"], "'--mass-scale'"),
    (["--noise", "-0.1"], "noise levels >= 0"),
    (["--delay", "-1"], "'--delay'"),
    (["--effort-limit", "0"], "positive limits"),
    (["--effort-limit", "abc"], "Invalid value for --effort-limit"),
    (["--disturbance", "ee:1,2@5"], "Invalid value for --disturbance"),
    (["--disturbance", "hand:1,2,3"], "no frame named 'hand'"),
    (["--noise", "0.01", "--mode", "continuous"], "need digital control"),
])
def test_bad_options_name_the_option(tmp_path, args, message):
    result = CliRunner().invoke(main, ["simulate", *args, "--out", str(tmp_path / "x")])
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output


def test_the_cli_runs_every_perturbation(tmp_path):
    result = CliRunner().invoke(main, [
        "simulate", "--controller", "observer", "--payload", "0.25,0,0,0.05",
        "--mass-scale", "1.1", "--wheel-radius-error", "0.01", "--effort-limit", "40",
        "--rate-limit", "1000", "--motor-lag", "0.005", "--noise", "1e-5,1e-4",
        "--quantization", "1e-5", "--delay", "2", "--disturbance", "ee:0,0,-5@0.5,1",
        "--duration", "2", "--no-plots", "--no-progress", "--out", str(tmp_path / "p")])
    assert result.exit_code == 0, result.output
    assert "in saturation" in result.output
    loaded = wmm.Result.load(tmp_path / "p")
    assert loaded.meta["perturbations"]["delay"] == 2
    assert loaded.meta["perturbations"]["mismatch"]["payload"]["mass"] == 0.25
    assert loaded.q_measured.shape == loaded.q_pin.shape
    assert np.abs(loaded.tau).max() <= 40.0
    assert np.abs(loaded.tau - loaded.tau_commanded).max() > 0  # lag and rate limit act


@pytest.mark.parametrize("law, series, told, untold", [
    ("observer", "disturbance_estimate", 5e-5, 1.0),  # observed 1.0e-5 and 1.49 N m
    ("adaptive", "payload_estimate", 2e-5, 1.0),  # observed 4.4e-6 and 1.29 kg
])
def test_laws_that_estimate_see_the_torque_the_motors_give(setup, law, series, told, untold):
    """Exact model, 20 N m motors, saturated for 43 ms at the start: a law told the limits
    feeds its estimator the clipped torque and estimates nothing; one not told them reads
    the saturation as a disturbance (or a payload)."""
    parts = Perturbations(effort_limit=20.0).parts(setup.robot)
    estimates = []
    for limits in (20.0, None):
        ctrl = SCENARIO.controller(law, setup, effort_limit=limits)
        result = wmm.simulate(parts.truth, ctrl, setup.q0, setup.nu0, 2.0, plant=parts.plant,
                              actuator=parts.actuator, raise_on_failure=False,
                              backend="python")  # the reference (tests/test_native: the same)
        assert result.completed and result.meta["motors"]["saturation_time"] > 0.02
        estimates.append(np.abs(getattr(result, series)).max())
    assert estimates[0] < told and estimates[1] > untold
