"""Closed-loop runs: the error ODE, the integrator, the record, and failures."""

from __future__ import annotations

import json
import logging

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_paper_state, shared
from scipy.linalg import expm

import wmm
from controllers import CONTROLLERS, TaskSpaceComputedTorque, TorqueReplay
from wmm import paper as wmm_paper
from wmm import trajectories
from wmm.dynamics.state import State
from wmm.io.result import ARRAYS
from wmm.model.coordinates import planar_dexp_inv
from wmm.sim.loop import Integration

Q0 = np.array(wmm.scenarios.PAPER_QP0)  # the paper's initial pose, written once


def analytic_error(t: np.ndarray, e0: np.ndarray, edot0: np.ndarray, kp: float, kd: float):
    """Solution of eddot + kd edot + kp e = 0 by its exact transition matrix per sample."""
    dt = t[1] - t[0]
    step = expm(np.array([[0.0, 1.0], [-kp, -kd]]) * dt)
    state = np.vstack((e0, edot0))  # (2, 5)
    out = np.empty((t.size, e0.size))
    for k in range(t.size):
        out[k] = state[0]
        state = step @ state
    return out


def departure(robot, result, traj, kp=4.0, kd=4.0):
    e0 = result.error[0]
    edot0 = wmm_paper.task(robot, result.q_pin[0], result.nu[0]).J @ result.nu[0] - traj(0.0)[1]
    return np.abs(result.error - analytic_error(result.t, e0, edot0, kp, kd)).max(axis=1)


@pytest.fixture(scope=shared("module"))
def paper(robot):
    traj = trajectories.paper_line()
    ctrl = TaskSpaceComputedTorque(robot, traj, kp=4.0, kd=4.0)
    q0 = wmm_paper.q_from_paper(robot, Q0)
    runs = {
        "continuous": wmm.simulate(robot, ctrl, q0, np.zeros(5), 40.0, 1e-3, mode="continuous"),
        "zoh": wmm.simulate(robot, ctrl, q0, np.zeros(5), 40.0, 1e-3),
        # the Python loop: replayed open loop below, where only bitwise equal torques and
        # arithmetic reproduce a run (the arm falls away from any difference)
        "zoh_half": wmm.simulate(robot, ctrl, q0, np.zeros(5), 10.0, 5e-4, backend="python"),
    }
    return traj, runs


def test_continuous_control_error_follows_the_linear_ode(robot, paper):
    traj, runs = paper
    assert departure(robot, runs["continuous"], traj).max() < 1e-8


def test_zero_order_hold_departs_to_first_order_in_the_period(robot, paper):
    traj, runs = paper
    full = departure(robot, runs["zoh"], traj)[runs["zoh"].t <= 10.0].max()
    half = departure(robot, runs["zoh_half"], traj).max()
    assert 3e-4 < full < 3e-3
    assert full / half == pytest.approx(2.0, rel=0.1)


@pytest.mark.parametrize("mode", ["zoh", "continuous"])
def test_the_paper_bounds_hold_after_the_transient(paper, mode):
    _, runs = paper
    result = runs[mode]
    late = result.t >= 10.0
    error = np.abs(result.error)
    assert error[late, 3:].max() < 1e-3  # platform: the paper's 1 mm
    assert error[late, :3].max() < 2e-2  # end effector: the paper's 2 cm
    # what the runs reach at t = 10 s, the transient's tail: E 8.8e-8 m (ZOH), 8.2e-8 m
    # (continuous); C 2.1e-8 m (ZOH), 6.5e-8 m (continuous)
    assert error[late, :3].max() < 2e-7 and error[late, 3:].max() < 1.5e-7
    assert np.linalg.norm(result.error[-1, :3]) < 1e-6
    assert np.linalg.norm(result.error[-1, 3:]) < 1e-6
    assert result.t[-1] == 40.0


def test_recorded_task_is_forward_kinematics_of_the_recorded_q(paper):
    """x against eq. (4) evaluated on the recorded paper coordinates (C at d ahead of P)."""
    _, runs = paper
    result = runs["zoh"]
    p = wmm.PaperParameters()
    x, y, phi, t1, t2, t3 = result.q.T
    reach = p.l2 * np.cos(t2) + p.l3 * np.cos(t2 + t3)
    expected = np.column_stack((x + reach * np.cos(phi + t1), y + reach * np.sin(phi + t1),
                                p.l1 + p.l2 * np.sin(t2) + p.l3 * np.sin(t2 + t3), x, y))
    np.testing.assert_allclose(result.x, expected, atol=1e-12)
    np.testing.assert_allclose(result.q[:, :2] - result.q_pin[:, :2],
                               p.d * np.column_stack((np.cos(phi), np.sin(phi))), atol=1e-12)


def test_replaying_the_torques_reproduces_the_run(robot, paper):
    _, runs = paper
    result = runs["zoh_half"]
    replay = TorqueReplay(result.t, result.tau)
    again = wmm.simulate(robot, replay, result.q_pin[0], result.nu[0], 10.0, 5e-4,
                         trajectory=trajectories.paper_line())
    np.testing.assert_allclose(again.q_pin, result.q_pin, atol=1e-12)
    np.testing.assert_allclose(again.nu, result.nu, atol=1e-12)
    np.testing.assert_allclose(again.x, result.x, atol=1e-12)


def test_lateral_velocity_of_P_stays_at_zero(paper):
    _, runs = paper
    for result in runs.values():
        assert result.meta["max_lateral_velocity"] < 1e-6


def test_rk4_agrees_with_solve_ivp(robot):
    traj = trajectories.circle()
    ctrl = TaskSpaceComputedTorque(robot, traj)
    q0 = wmm_paper.q_from_paper(robot, Q0)
    rk4 = wmm.simulate(robot, ctrl, q0, np.zeros(5), 5.0, 1e-3, mode="continuous")
    ivp = wmm.simulate(robot, ctrl, q0, np.zeros(5), 5.0, 1e-3, mode="solve_ivp")
    assert ivp.t.size == rk4.t.size
    np.testing.assert_allclose(pin.difference(robot.model, rk4.q_pin[-1], ivp.q_pin[-1]), 0.0,
                               atol=1e-9)
    np.testing.assert_allclose(rk4.nu[-1], ivp.nu[-1], atol=1e-8)
    np.testing.assert_allclose(rk4.x, ivp.x, atol=1e-9)


def test_rk4_on_the_manifold_is_fourth_order(robot, rng):
    """Uncontrolled motion (gravity on, zero torque): halving dt divides the error by 16."""
    qp, nu0 = random_paper_state(rng)
    q0 = wmm_paper.q_from_paper(robot, qp)
    zero = lambda t, q, nu: np.zeros(5)  # noqa: E731
    reference = wmm.simulate(robot, zero, q0, nu0, 1.0, 1e-3,
                             mode=Integration("solve_ivp", rtol=1e-12, atol=1e-13))
    errors = []
    for dt in (0.01, 0.005, 0.0025):
        run = wmm.simulate(robot, zero, q0, nu0, 1.0, dt)
        errors.append(np.abs(pin.difference(robot.model, run.q_pin[-1],
                                            reference.q_pin[-1])).max())
    assert errors[0] / errors[1] == pytest.approx(16, rel=0.15)
    assert errors[1] / errors[2] == pytest.approx(16, rel=0.15)


def test_planar_chart_velocity_inverts_pinocchio_dintegrate(rng):
    model = pin.Model()
    model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "planar")
    for theta in (1e-7, 1e-3, 0.3, -2.0, 3.1):
        u = np.array([*rng.normal(size=2), theta])
        w = rng.normal(size=3)
        q = pin.randomConfiguration(model, -np.ones(4), np.ones(4))
        Jr = pin.dIntegrate(model, q, u, pin.ArgumentPosition.ARG1)
        np.testing.assert_allclose(planar_dexp_inv(u, w), np.linalg.solve(Jr, w), atol=1e-13)


def test_kinetic_energy_is_conserved_without_gravity_and_torque(rng):
    robot = wmm.paper_robot(wmm.PaperParameters(gravity=0.0))
    qp, nu0 = random_paper_state(rng)
    run = wmm.simulate(robot, lambda t, q, nu: np.zeros(5), wmm_paper.q_from_paper(robot, qp),
                       nu0, 5.0,
                       1e-3)
    energy = np.array([0.5 * nu @ wmm_paper.reduced_dynamics(robot, q, nu).H @ nu
                       for q, nu in zip(run.q_pin[::50], run.nu[::50], strict=True)])
    assert energy[0] > 0.1
    assert np.abs(energy / energy[0] - 1).max() < 1e-9
    assert np.abs(run.nu[-1] - nu0).max() > 0.1  # the motion is not trivial


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("traj_name", ["line", "circle"])
def test_every_controller_tracks_without_diverging(robot, name, traj_name):
    traj = trajectories.TRAJECTORIES[traj_name]()
    ctrl = CONTROLLERS[name](robot, traj)
    result = wmm.simulate(robot, ctrl, wmm_paper.q_from_paper(robot, Q0), np.zeros(5), 25.0, 1e-3)
    assert result.completed
    # Observed after 20 s (line, circle) [m]; bounds 10 x those: the model-based laws reach
    # 1e-10, the model-light ones (PD, resolved rate) lag on the circle.
    observed = {"computed-torque": (4.7e-10, 8.8e-11), "pd-gravity": (3.7e-8, 3.8e-3),
                "resolved-rate": (6.9e-9, 5.3e-4), "integral": (3.4e-10, 1.3e-11),
                "observer": (4.7e-10, 8.8e-11), "adaptive": (3.4e-9, 2.6e-9)}
    bound = 10 * observed[name][traj_name == "circle"]
    assert np.abs(result.error[result.t >= 20.0]).max() < bound
    deviation = departure(robot, result, traj).max()
    if name in ("computed-torque", "integral", "observer", "adaptive"):
        assert deviation < 3e-3  # only the sampling departure: the laws add nothing here
    else:
        assert deviation > 1e-2  # not the linear error dynamics


def test_results_npz_holds_the_arrays_and_the_series(tmp_path, paper):
    _, runs = paper
    result = runs["zoh_half"]
    result.save(tmp_path, plots=True)
    with np.load(tmp_path / "results.npz") as data:
        assert sorted(data.files) == sorted([*ARRAYS, "series_error", "series_tau_commanded"])
        n = result.t.size
        shapes = {name: data[name].shape for name in data.files}
    assert shapes == {"t": (n,), "q": (n, 6), "nu": (n, 5), "tau": (n, 5), "x": (n, 5),
                      "xd": (n, 5), "q_pin": (n, 11), "series_error": (n, 5),
                      "series_tau_commanded": (n, 5)}
    for name in ("paths.png", "errors_end_effector.png", "errors_platform.png", "torques.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "completed" and len(summary["errors"]) == 5
    assert summary["labels"] == ["x_E", "y_E", "z_E", "x_C", "y_C"]
    loaded = wmm.Result.load(tmp_path)
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(result, name))
    np.testing.assert_array_equal(loaded.error, result.error)
    np.testing.assert_array_equal(loaded.tau_commanded, result.tau)  # exact actuator


def test_tau_is_the_torque_held_over_each_period(robot, paper):
    """tau[k] is the controller's output at (t_k, q_k, nu_k), the last row included."""
    traj, runs = paper
    result = runs["zoh_half"]
    ctrl = TaskSpaceComputedTorque(robot, traj)
    for k in (0, 1234, result.t.size - 1):
        np.testing.assert_allclose(result.tau[k], ctrl(result.t[k], result.q_pin[k],
                                                        result.nu[k]), atol=1e-12)


def test_saving_never_leaves_a_half_written_file(tmp_path, paper, monkeypatch):
    _, runs = paper
    runs["zoh_half"].save(tmp_path, plots=False)
    before = (tmp_path / "results.npz").read_bytes()

    def broken(file, **arrays):
        file.write(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(OSError, match="disk full"):
        runs["zoh"].save(tmp_path, plots=False)
    assert (tmp_path / "results.npz").read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_dt_must_divide_the_duration(robot):
    ctrl = TaskSpaceComputedTorque(robot, trajectories.paper_line())
    with pytest.raises(wmm.InvalidArgumentError, match=r"dt: 0\.0007 s does not divide"):
        wmm.simulate(robot, ctrl, wmm_paper.q_from_paper(robot, Q0), np.zeros(5), 1.0, 7e-4)
    with pytest.raises(wmm.InvalidArgumentError, match="mode"):
        wmm.simulate(robot, ctrl, wmm_paper.q_from_paper(robot, Q0), np.zeros(5), 1.0, 1e-3,
                     mode="euler")
    with pytest.raises(wmm.InvalidArgumentError, match="duration"):
        wmm.simulate(robot, ctrl, wmm_paper.q_from_paper(robot, Q0), np.zeros(5), -1.0, 1e-3)


def _out_of_reach(t):
    """The paper's line with E commanded 2 m high, out of the arm's reach."""
    xd, xd_dot, xd_ddot = trajectories.paper_line()(t)
    xd = xd.copy()
    xd[2] = 2.0
    return xd, xd_dot, xd_ddot


def test_a_run_into_a_singularity_stops_with_its_time_and_keeps_the_samples(tmp_path):
    """The arm stretches towards E until J is too ill-conditioned to invert."""
    robot = wmm.paper_robot(max_condition=1e4)
    ctrl = TaskSpaceComputedTorque(robot, _out_of_reach)
    message = r"stopped at t = [0-9.]+ s \(singular\): .*singular.* at qp = \["
    with pytest.raises(wmm.SimulationError, match=message) as info:
        wmm.simulate(robot, ctrl, wmm_paper.q_from_paper(robot, Q0), np.zeros(5), 10.0, 1e-3)
    error = info.value
    assert error.status == "singular" and isinstance(error.cause, wmm.SingularJacobianError)
    assert error.cause.condition_number > 1e4
    assert 0.0 < error.time < 10.0
    partial = error.result
    assert partial.t[-1] == pytest.approx(error.time)
    assert partial.status == "singular" and not partial.completed
    assert partial.meta["failed_at"] == pytest.approx(error.time)
    # the sample it stopped at is whole: its task values at the state, the torques held
    for name in ("tau", "x", "xd", "error"):
        assert np.all(np.isfinite(getattr(partial, name))), name
    np.testing.assert_array_equal(partial.tau[-1], partial.tau[-2])
    assert all(np.isfinite(row.final) for row in partial.summary())
    assert abs(partial.q[-1, 5]) < 0.2  # theta3 near 0: stretched
    partial.save(tmp_path, plots=True)
    assert wmm.Result.load(tmp_path).t.size == partial.t.size


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_exploding_torques_end_as_diverged_before_any_singularity(robot):
    """With no ceiling the same run blows up to a non-finite state; the ceiling stops it
    first, as diverged, not as a singular Jacobian."""
    ctrl = TaskSpaceComputedTorque(robot, _out_of_reach)
    q0 = wmm_paper.q_from_paper(robot, Q0)
    with pytest.raises(wmm.SimulationError, match=r"\(diverged\): .*over the ceiling") as info:
        wmm.simulate(robot, ctrl, q0, np.zeros(5), 10.0, 1e-3)
    assert info.value.status == "diverged"
    assert np.all(np.isfinite(info.value.result.q_pin))
    unbounded = wmm.DivergenceLimits(max_torque=1e300, max_rate=1e300, max_distance=1e300)
    result = wmm.simulate(robot, ctrl, q0, np.zeros(5), 10.0, 1e-3, divergence=unbounded,
                          raise_on_failure=False)
    assert result.status == "diverged"
    assert result.t[-1] >= info.value.time
    assert np.all(np.isfinite(result.q_pin))


def test_a_trajectory_that_goes_bad_mid_run(robot):
    def bad_later(t):
        xd, xd_dot, xd_ddot = trajectories.paper_line()(t)
        return (xd, xd_dot, xd_ddot[:4]) if t > 0.5 else (xd, xd_dot, xd_ddot)

    ctrl = TaskSpaceComputedTorque(robot, bad_later)
    message = r"stopped at t = 0\.501 s \(controller-error\): .*xd_ddot has shape"
    with pytest.raises(wmm.SimulationError, match=message) as info:
        wmm.simulate(robot, ctrl, wmm_paper.q_from_paper(robot, Q0), np.zeros(5), 2.0, 1e-3)
    # the sample at 0.501 s has no task values (its reference is the broken one): the
    # partial run is the 501 whole samples before it, and says where it stopped
    partial = info.value.result
    assert partial.t.size == 501 and partial.t[-1] == pytest.approx(0.5)
    assert partial.status == "controller-error"
    assert partial.meta["failed_at"] == pytest.approx(0.501)
    assert np.all(np.isfinite(partial.error)) and np.all(np.isfinite(partial.tau))


def test_non_finite_torques_stop_the_run(robot):
    def nan_after(t, q, nu):
        return np.full(5, np.nan) if t >= 0.01 else np.zeros(5)

    with pytest.raises(wmm.SimulationError, match="non-finite torques") as info:
        wmm.simulate(robot, nan_after, wmm_paper.q_from_paper(robot, Q0), np.zeros(5), 1.0, 1e-3)
    assert info.value.time == pytest.approx(0.01)
    assert info.value.status == "diverged"


def test_without_the_native_core_the_python_loop_runs_with_one_notice(robot, monkeypatch,
                                                                     caplog):
    """What a build with ``-C cmake.define.WMM_NATIVE=OFF`` sees: the same run, the Python
    loop, and a single one-line notice (not one per run)."""

    from wmm.sim import loop, native

    monkeypatch.setattr(native, "AVAILABLE", False)
    monkeypatch.setattr(native, "REASON", "needs the native core, which is not built (test)")
    monkeypatch.setattr(loop, "_NOTICE_GIVEN", [])
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    ctrl = TaskSpaceComputedTorque(robot, trajectories.paper_line())
    with caplog.at_level(logging.INFO, logger="wmm"):
        first = wmm.simulate(robot, ctrl, q0, np.zeros(robot.nu_size), 0.05, 1e-3)
        again = wmm.simulate(robot, ctrl, q0, np.zeros(robot.nu_size), 0.05, 1e-3)
    notices = [r.getMessage() for r in caplog.records if "native" in r.getMessage()]
    assert notices == ["wmm: the native loop needs the native core, which is not built "
                       "(test); running the Python loop"]
    assert first.meta["backend"] == again.meta["backend"] == "python"
    assert first.completed and np.array_equal(first.q_pin, again.q_pin)


def test_the_loop_hands_the_actuator_each_period_s_index(robot):
    """An actuator of the user's own gets k = 0, 1, ..., steps with the command of sample k."""
    from wmm.sim.actuators import Actuator

    class Recording(Actuator):
        def __init__(self):
            self.calls = []

        def apply(self, k, tau):
            self.calls.append((k, tau.copy()))
            return 0.5 * tau

    actuator = Recording()
    law = TaskSpaceComputedTorque(robot, trajectories.paper_line())
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    result = wmm.simulate(robot, law, q0, np.zeros(5), 0.01, actuator=actuator,
                          backend="python")
    assert [k for k, _ in actuator.calls] == list(range(11))
    np.testing.assert_array_equal(np.array([tau for _, tau in actuator.calls]),
                                  result.tau_commanded)
    np.testing.assert_array_equal(result.tau, 0.5 * result.tau_commanded)


@pytest.mark.parametrize("noisy", [False, True])
def test_one_state_per_sample_serves_the_record_and_the_law(robot, monkeypatch, noisy):
    """With an exact sensor the law gets the recorded state, so each sample runs one
    kinematics pass (11 states for 10 steps); a sensor's measurement needs a second."""
    built = []
    for module in (wmm.sim.loop, wmm.sim.law):  # the record's states, and the law's
        monkeypatch.setattr(module, "State",
                            lambda owner, q, nu: built.append(1) or State(owner, q, nu))
    law = TaskSpaceComputedTorque(robot, trajectories.paper_line())
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    sensor = wmm.sim.sensors.RobotSensor(robot, position_noise=1e-6) if noisy else None
    wmm.simulate(robot, law, q0, np.zeros(5), 0.01, backend="python",
                 **({"sensor": sensor} if noisy else {}))
    assert len(built) == (22 if noisy else 11) + 1  # and one for the initial rank check


def test_a_law_may_return_a_list_but_not_a_wrong_shape(robot):
    """A plain function's list of torques is taken as the array; three torques for five
    velocities end the run as a controller error naming the shapes and the time."""
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    listed = wmm.simulate(robot, lambda t, q, nu: [0.0, 0.0, 1.0, 0.0, 0.0], q0, np.zeros(5),
                          0.01)
    assert listed.status == "completed"
    np.testing.assert_array_equal(listed.tau, np.tile([0.0, 0.0, 1.0, 0.0, 0.0], (11, 1)))
    short = wmm.simulate(robot, lambda t, q, nu: np.zeros(3), q0, np.zeros(5), 0.01,
                         raise_on_failure=False)
    assert short.status == "controller-error"
    assert short.meta["cause"].endswith("controller: returned torques of shape (3,) at t = 0 "
                                        "s, expected (5,)")


def test_a_result_names_each_task_row_s_label_and_unit(robot):
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    law = TaskSpaceComputedTorque(robot, trajectories.paper_line())
    result = wmm.simulate(robot, law, q0, np.zeros(5), 0.002)
    assert result.meta["units"] == ["m"] * 5 and len(result.meta["labels"]) == 5


def test_the_progress_bar_moves_every_percent_and_closes(robot, monkeypatch):
    """progress=True: a tqdm bar in steps, set to 10, 20, ... 1000 and 1005 of 1005 steps,
    then closed."""
    import tqdm

    bars = []

    class Bar:
        def __init__(self, **options):
            self.options, self.seen, self.closed, self.n = options, [], False, 0
            bars.append(self)

        def refresh(self):
            self.seen.append(self.n)

        def close(self):
            self.closed = True

    monkeypatch.setattr(tqdm, "tqdm", Bar)
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    law = TaskSpaceComputedTorque(robot, trajectories.paper_line())
    wmm.simulate(robot, law, q0, np.zeros(5), 1.005, progress=True, backend="python")
    (bar,) = bars
    assert bar.options["total"] == 1005 and bar.options["unit"] == "step"
    assert bar.seen == [*range(10, 1001, 10), 1005] and bar.closed


def test_the_record_follows_the_law_s_own_stack_given_its_own_trajectory(robot):
    """trajectory= the law's own: the record is the law's stack (here C's rows first), not
    the paper's."""
    from wmm.tasks import FramePosition, PlanarPoint

    line = trajectories.paper_line()

    def swapped(t):
        return tuple(np.roll(part, 2) for part in line(t))

    law = TaskSpaceComputedTorque(robot, swapped, tasks=[PlanarPoint(robot.c_frame),
                                                          FramePosition(robot.ee_frame)])
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    result = wmm.simulate(robot, law, q0, np.zeros(5), 0.002, trajectory=swapped)
    np.testing.assert_array_equal(result.x[0], np.roll(wmm_paper.task(robot, q0, np.zeros(5)).x, 2))
    assert result.meta["labels"][:2] == list(law.tasks.labels)[:2]


@pytest.mark.parametrize("backend", ["python", "auto"])
def test_a_run_outside_its_envelope_from_the_start_is_refused_before_it_starts(robot,
                                                                               backend):
    """It would keep no sample: the initial state is refused, naming the limit."""
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)  # P 1.3 m from the origin along y
    law = TaskSpaceComputedTorque(robot, trajectories.paper_line())
    with pytest.raises(wmm.InvalidArgumentError, match=r"^q0: P starts 1.3 m from the origin "
                       r"along x or y, outside the divergence envelope \(max_distance 0\.5 m\)"):
        wmm.simulate(robot, law, q0, np.zeros(5), 0.01, raise_on_failure=False,
                     backend=backend, divergence=wmm.DivergenceLimits(max_distance=0.5))
    with pytest.raises(wmm.InvalidArgumentError, match=r"^nu0: \|nu\| starts at 3, outside "
                       r"the divergence envelope \(max_rate 2\)"):
        wmm.simulate(robot, law, q0, np.full(5, 3.0), 0.01, raise_on_failure=False,
                     backend=backend, divergence=wmm.DivergenceLimits(max_rate=2.0))


def test_a_run_larger_than_the_memory_is_refused_with_both_sizes(robot, meminfo):
    """1e8 samples of 42 numbers need 31.29 GiB; MemAvailable says 2 GiB."""
    meminfo.write_text(f"MemAvailable:   {2 * 2 ** 20} kB\n")
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    with pytest.raises(wmm.InvalidArgumentError,
                       match=r"^duration: recording 100000001 samples needs 31\.29 GiB, more "
                             r"than the 2\.00 GiB of memory available"):
        wmm.simulate(robot, TaskSpaceComputedTorque(robot, trajectories.paper_line()), q0,
                     np.zeros(5), 1e5)


def test_each_bad_argument_of_simulate_is_named(robot):
    """One wrong argument at a time, and the start of the message each gets."""
    from wmm.sim.plants import ModelPlant

    chain = wmm.paper_robot(links=4)
    noisy = wmm.sim.sensors.RobotSensor(robot, position_noise=1e-6)
    cases = [
        (dict(dt=-1e-3), r"^dt: expected a positive finite number, got -0\.001"),
        (dict(duration=0.0), r"^duration: expected a positive finite number, got 0\.0"),
        (dict(duration=1e-9), r"^dt: 0\.001 s does not divide duration 1e-09 s"),
        (dict(mode="euler"), r"^mode: expected one of \('zoh', 'continuous', 'solve_ivp'\), "
                             r"got 'euler'"),
        (dict(plant="mujoco"), r"^plant: expected a wmm\.sim\.plants\.Plant, got 'mujoco'"),
        (dict(sensor="exact"), r"^sensor: expected a wmm\.sim\.sensors\.Sensor, got 'exact'"),
        (dict(actuator=1), r"^actuator: expected a wmm\.sim\.actuators\.Actuator, got 1"),
        (dict(plant=ModelPlant(chain)), rf"^plant: its robot {chain.name!r} does not have the "
                                        rf"coordinates of {robot.name!r}"),
        (dict(mode="continuous", sensor=noisy), r"^mode: 'continuous' runs the model plant "
                                                r"with an exact sensor and actuator; use "
                                                r"mode='zoh'"),
        (dict(mode="solve_ivp", controller="observer"),
         r"^mode: 'solve_ivp' evaluates the controller inside the integrator; observer keeps "
         r"state between calls and needs mode='zoh'"),
        (dict(backend="gpu"), r"^backend: expected one of"),
    ]
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    for arguments, message in cases:
        arguments = dict(arguments)
        law = CONTROLLERS[arguments.pop("controller", "computed-torque")](
            robot, trajectories.paper_line())
        with pytest.raises(wmm.InvalidArgumentError, match=message):
            wmm.simulate(robot, law, q0, np.zeros(5), **{"duration": 0.01, **arguments})


def test_a_result_s_metadata_names_the_run(robot):
    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    law = TaskSpaceComputedTorque(robot, trajectories.paper_line())
    meta = wmm.simulate(robot, law, q0, np.zeros(5), 0.004, 2e-3, backend="python").meta
    assert {key: meta[key] for key in ("robot", "mode", "dt", "duration", "controller",
                                        "plant", "sensor", "actuator", "backend", "status",
                                        "samples")} == {
        "robot": robot.name, "mode": "zoh", "dt": 2e-3, "duration": 0.004,
        "controller": "computed-torque", "plant": "ModelPlant", "sensor": "ExactSensor",
        "actuator": "ExactActuator", "backend": "python", "status": "completed", "samples": 3}
    plain = wmm.simulate(robot, lambda t, q, nu: np.zeros(5), q0, np.zeros(5), 0.002)
    assert plain.meta["controller"] == "function"


@pytest.mark.parametrize("backend", ["python", "auto"])
def test_the_motors_report_their_saturation_in_the_metadata(robot, backend):
    """Limits of 5 N m: the time in saturation is dt per sample whose command exceeds them."""
    from wmm.sim.actuators import Motors

    q0 = wmm_paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    law = TaskSpaceComputedTorque(robot, trajectories.paper_line())
    result = wmm.simulate(robot, law, q0, np.zeros(5), 0.01, actuator=Motors(robot, 5.0),
                          backend=backend)
    over = int((np.abs(result.series["tau_commanded"]) > 5.0).any(axis=1).sum())
    assert over > 0 and result.meta["motors"] == {"saturation_time": pytest.approx(over * 1e-3),
                                                  "effort_limits": [5.0] * 5}
