"""The native core against the Python path it mirrors: terms, laws, plant, loop, failures.

Every native function is compared with the Python function it mirrors: terms and torques at
random states to 1e-12, whole runs to 1e-10 over every sample, each perturbation, each
failure status with its partial record.
"""

from __future__ import annotations

import gc
import threading

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_paper_state, shared

import wmm
from controllers import TaskSpaceComputedTorque
from controllers.adaptive import AdaptivePayload
from wmm import paper
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.sim import native
from wmm.sim.disturbances import Wrench
from wmm.sim.mismatch import Mismatch, Payload
from wmm.sim.perturbations import Perturbations
from wmm.sim.plants import ModelPlant
from wmm.tasks import FrameOrientation, FramePosition, JointPosture, PlanarPoint, TaskStack

pytestmark = pytest.mark.skipif(not native.AVAILABLE, reason=native.REASON)
PAPER = wmm.scenarios.get("paper-line")


def close(a, b, atol):
    np.testing.assert_allclose(a, b, rtol=0, atol=atol)


@pytest.fixture(scope=shared("module"))
def tiago_level():
    scenario = wmm.scenarios.get("tiago-level")
    return scenario, scenario.setup()


def _paper_states(robot, rng, count):
    for _ in range(count):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp, wheel_angles=rng.uniform(-3, 3, 2))
        yield q, nu, rng.uniform(0, 40)


def _compare_terms_and_torques(controller, states, atol, torque_rtol=None):
    """Terms to ``atol``; torques to ``atol`` relative, or ``torque_rtol(H, J)`` relative."""
    fast = native.NativeController(controller)
    robot = controller.robot
    for q, nu, t in states:
        H, h, task = fast.control_terms(q, nu, t)
        state = State(robot, q, nu)
        reference = controller.tasks.compute(state, t)
        close(H, terms.mass_matrix(state), atol)
        close(h, terms.bias(state), atol)
        for a, b in zip(task, reference, strict=True):
            close(a, b, atol)
        scale = max(1.0, np.abs(controller(t, q, nu)).max())
        rtol = atol if torque_rtol is None else torque_rtol(H, reference.jacobian)
        close(fast.torque(q, nu, t), controller(t, q, nu), rtol * scale)


def test_terms_and_torques_at_100_random_states(robot, rng):
    _compare_terms_and_torques(PAPER.controller(setup=PAPER.setup(robot)),
                               list(_paper_states(robot, rng, 100)), 1e-12)


def test_the_redundant_law_and_eight_rows_on_tiago(tiago_level, rng):
    """TIAGo's 8-row stack (an orientation held level) and the null space with its posture."""
    scenario, setup = tiago_level
    controller = scenario.controller(setup=setup)
    robot = setup.robot
    states = []
    for _ in range(100):  # around the scenario's posture, where J is well conditioned
        q = pin.integrate(robot.model, setup.q0, rng.uniform(-0.4, 0.4, robot.nv))
        states.append((q, rng.uniform(-1, 1, robot.nu_size), rng.uniform(0, 20)))
    # The redundant law inverts Lambda^-1 = J Hbar^-1 J^T, whose condition number reaches
    # 1e8 here (Hbar's is 5e6: the wheels are light). Two inverses of it agree to about
    # eps cond(Lambda^-1); the torques are held to 1e-2 of that (observed up to 2.6e-3),
    # the terms to 1e-12.
    def torque_rtol(H, J):
        return 1e-2 * np.finfo(float).eps * np.linalg.cond(J @ np.linalg.solve(H, J.T), 1)

    _compare_terms_and_torques(controller, states, 1e-12, torque_rtol=torque_rtol)


def _compare_from_reset_laws(law, q0, rng, count: int) -> None:
    """At ``count`` random states near ``q0``: the core's stack terms equal the Python
    law's to 1e-12, its torques to 1e-11 (relative to the largest). Unlike
    :func:`_compare_terms_and_torques`, both laws are reset before each call: a held target
    (an orientation) is taken at the first call after a reset."""
    robot = law.robot
    fast = native.NativeController(law)
    for _ in range(count):
        q = pin.integrate(robot.model, q0, rng.uniform(-0.4, 0.4, robot.nv))
        nu, t = rng.uniform(-1, 1, robot.nu_size), rng.uniform(0, 20)
        law.reset()
        fast.reset()
        reference = law.tasks.compute(State(robot, q, nu), t)
        for a, b in zip(fast.control_terms(q, nu, t)[2], reference, strict=True):
            close(a, b, 1e-12)
        law.reset()
        fast.reset()
        scale = max(1.0, np.abs(law(t, q, nu)).max())
        law.reset()
        close(fast.torque(q, nu, t), law(t, q, nu), 1e-11 * scale)


def test_postures_and_held_orientations(tiago_level, rng):
    """TIAGo with every kind of task: position, an orientation held from the first call, C,
    and a joint posture (10 rows: square)."""
    from controllers import TaskSpaceComputedTorque

    _, setup = tiago_level
    robot = setup.robot
    stack = TaskStack([FramePosition(robot.ee_frame), FrameOrientation(robot.ee_frame),
                       PlanarPoint(robot.c_frame),
                       JointPosture(["arm_3_joint", "arm_7_joint"], [-1.0, 0.2])])
    law = TaskSpaceComputedTorque(robot, setup.trajectory, tasks=stack)
    _compare_from_reset_laws(law, setup.q0, rng, 30)
    moving = TaskStack([FramePosition(robot.ee_frame), PlanarPoint(robot.c_frame),
                        FrameOrientation(robot.ee_frame, lambda t: (np.eye(3), np.zeros(3),
                                                                    np.zeros(3)))])
    with pytest.raises(native.Unsupported, match="has no task FrameOrientation"):
        native.NativeController(TaskSpaceComputedTorque(robot, setup.trajectory, tasks=moving))


def test_a_stack_that_holds_its_own_targets_takes_no_trajectory(tiago_level, rng):
    """A stack of fixed targets only (an orientation held from the first call, a posture),
    bound with no trajectory: the same terms and torques as the Python law."""
    _, setup = tiago_level
    robot = setup.robot
    stack = TaskStack([FrameOrientation(robot.ee_frame),
                       JointPosture(["arm_3_joint", "arm_7_joint"], [-1.0, 0.2])])
    law = TaskSpaceComputedTorque(robot, None, tasks=stack)
    assert law.tasks.trajectory is None
    _compare_from_reset_laws(law, setup.q0, rng, 5)


def test_forward_dynamics_and_the_rk4_step(robot, rng):
    fast = native.NativeController(PAPER.controller(setup=PAPER.setup(robot)))
    python = ModelPlant(robot, [Wrench("ee", (1.0, -2.0, 3.0), (0.1, 0.0, 0.2), 0.0, 1.0)])
    for q, nu, _ in _paper_states(robot, rng, 20):
        tau = rng.uniform(-5, 5, 5)
        close(fast.forward_dynamics(q, nu, tau),
              terms.forward_dynamics(State(robot, q, nu), tau), 1e-12)
        python.reset(q, nu)
        python.t = 0.4
        python.step(tau, 1e-3)
        q1, nu1 = fast.rk4_step(q, nu, tau, 1e-3, 0.4, [w for w, _ in python.disturbances])
        close(q1, python.q, 1e-13)
        close(nu1, python.nu, 1e-12)


# --------------------------------------------------------------------------- whole runs
def _both(scenario, setup, controller="computed-torque", perturbations=None, duration=None,
          **options):
    runs = {backend: scenario.run(controller, perturbations, setup=setup, duration=duration,
                                  backend=backend, **options) for backend in ("python", "native")}
    assert runs["python"].meta["backend"] == "python"
    assert runs["native"].meta["backend"] == "native", runs["native"].meta.get(
        "backend_notice")
    return runs["python"], runs["native"]


def _same_run(python, fast, atol=1e-10):
    assert python.status == fast.status and python.t.size == fast.t.size
    for name in ("t", "q_pin", "nu", "x", "xd", "error"):
        close(getattr(fast, name), getattr(python, name), atol)
    scale = max(1.0, np.nanmax(np.abs(python.tau)))
    for name in ("tau", "tau_commanded"):
        close(getattr(fast, name)[:-1], getattr(python, name)[:-1], atol * scale)
    assert sorted(fast.series) == sorted(python.series)
    for name in fast.series:
        close(fast.series[name][:-1], python.series[name][:-1], atol * scale)


@pytest.mark.xdist_group("paper-line-40s")  # on the worker that computes it, not waiting
def test_the_40_s_paper_run(paper_line_40s):
    python, fast = paper_line_40s["python"], paper_line_40s["native"]
    assert python.meta["backend"] == "python" and fast.meta["backend"] == "native"
    _same_run(python, fast)  # observed 6e-13 over 40 001 samples
    assert fast.meta["max_lateral_velocity"] == pytest.approx(
        python.meta["max_lateral_velocity"], rel=1e-6)


@pytest.mark.parametrize("name, controller, perturbations, duration", [
    # a wrench that starts and ends between samples, on a plant heavier than the model
    ("paper-line", "computed-torque", Perturbations(
        mismatch=Mismatch(payload=Payload(0.5)),
        disturbances=(Wrench("ee", (0, 2.0, -5.0), (0, 0, 0), 0.3005, 0.6005),)), 1.0),
    ("tiago-line", "computed-torque", None, 0.5),
    ("paper-line", "qp", None, 0.5),  # a law that keeps each QP's last active set
])
def test_continuous_control_on_the_native_loop_is_the_python_run(name, controller,
                                                                 perturbations, duration):
    """The law in every RK4 stage, at the stage's time and state (mode "continuous"): the
    native loop evaluates it in C++ at the same points as the Python loop (observed 2e-15 in
    q on the paper's line over 3 s)."""
    scenario = wmm.scenarios.get(name)
    python, fast = _both(scenario, scenario.setup(), controller, perturbations,
                         duration=duration, mode="continuous")
    assert python.meta["mode"] == fast.meta["mode"] == "continuous"
    _same_run(python, fast)
    held = scenario.run(controller, perturbations, duration=duration, backend="native")
    assert np.abs(held.tau - fast.tau).max() > 1e-6  # not the held torque's run


def test_continuous_control_stops_at_a_stage_s_torque_as_the_python_loop():
    setup = PAPER.setup()
    python, fast = _both(PAPER, setup, duration=1.0, mode="continuous",
                         gains={"kp": 1e6, "kd": 2e3})
    assert python.status == fast.status == "diverged"
    assert fast.meta["cause"] == python.meta["cause"]
    _same_run(python, fast)


def test_a_law_written_in_python_runs_continuous_control_on_the_python_loop():
    setup = PAPER.setup()
    law = _impedance_class()(setup.robot, setup.trajectory)
    result = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.05, mode="continuous")
    assert result.meta["backend"] == "python" and result.completed
    assert result.meta["backend_notice"] == ("the native loop runs mode 'continuous' with the "
                                             "laws it implements only, not one written in "
                                             "Python")


def test_tiago_s_line():
    scenario = wmm.scenarios.get("tiago-line")
    _same_run(*_both(scenario, scenario.setup(), duration=10.0))


@pytest.mark.parametrize("name, perturbations, controller", [
    ("payload", Perturbations(Mismatch(payload=Payload(0.25, (0.0, 0.0, 0.05)))), "observer"),
    ("mass and wheels", Perturbations(Mismatch(mass_scale=1.1, wheel_radius_error=0.01)),
     "integral"),
    ("saturation", Perturbations(effort_limit=(3.0, 5.0, 2.0, 22.0, 6.0)), "integral"),
    ("rate and lag", Perturbations(rate_limit=500.0, motor_lag=0.01), "computed-torque"),
    ("delay", Perturbations(delay=7), "observer"),
    ("noise", Perturbations(position_noise=1e-4, rate_noise=1e-3, seed=5), "computed-torque"),
    ("push", Perturbations(disturbances=(Wrench("ee", (0, 0, -2.0), start=1.0, end=2.0),)),
     "observer"),
])
def test_each_perturbation_runs_the_same(name, perturbations, controller):
    setup = PAPER.setup()
    _same_run(*_both(PAPER, setup, controller, perturbations, duration=4.0))


def test_quantization_runs_the_same_up_to_one_encoder_count():
    """Quantization is discontinuous: where a true angle lies within 1e-13 of a rounding
    boundary the two loops may read one count apart. Until the first such sample they are
    the same run; there the measured angles differ by exactly one count. (Between counts
    the feedback does not see the rounding-level differences of the two integrations, so
    they grow instead of decaying, as in open loop: 1e-10 after 2.2 s, 1e-8 after 3 s. The
    state is compared over the first 1.5 s.)"""
    step = 1e-4
    python, fast = _both(PAPER, PAPER.setup(), "computed-torque",
                         Perturbations(quantization=step), duration=4.0)
    angles = np.abs(fast.q_measured - python.q_measured).max(axis=1) > 1e-9
    rates = np.abs(fast.nu_measured - python.nu_measured).max(axis=1) > 1e-9
    differs = angles | rates
    first = int(np.argmax(differs)) if differs.any() else python.t.size
    for name in ("q_measured", "nu_measured"):
        close(getattr(fast, name)[:first], getattr(python, name)[:first], 1e-9)
    for name in ("q_pin", "nu", "x"):
        close(getattr(fast, name)[:min(first, 1500)], getattr(python, name)[:min(first, 1500)],
              1e-10)
    if differs.any():  # one count of an angle, or of a rate (step / dt)
        counts = np.abs(fast.nu_measured[first] - python.nu_measured[first]) / (step / 1e-3)
        robot = wmm.paper_robot()
        arm = np.abs(robot.coordinates.paper_from_configurations(fast.q_measured[first:first + 1])
                     - robot.coordinates.paper_from_configurations(
                         python.q_measured[first:first + 1]))
        assert np.allclose(np.round(counts), counts, atol=1e-6) and counts.max() <= 1 + 1e-6
        assert arm[0, 3:].max() <= step + 1e-9
    assert first > 500  # observed a flip at 2.2 s


# --------------------------------------------------------------------------- failures
def test_a_singular_run_ends_the_same():
    """The arm stretched out of reach: singular, at the same sample, with the same cause."""
    strict = wmm.paper_robot(max_condition=1e4)
    setup = PAPER.setup(strict)
    far = wmm.trajectories.PaperLine(ee_z=2.0)
    from controllers import TaskSpaceComputedTorque

    results = {b: wmm.simulate(strict, TaskSpaceComputedTorque(strict, far), setup.q0,
                               setup.nu0, 10.0, backend=b, raise_on_failure=False)
               for b in ("python", "native")}
    assert results["native"].meta["backend"] == "native"
    assert {r.status for r in results.values()} == {"singular"}
    assert results["native"].meta["cause"] == results["python"].meta["cause"]
    _same_run(results["python"], results["native"])
    # raised, both loops give SimulationError from the same SingularJacobianError
    causes = {}
    for backend in ("python", "native"):
        with pytest.raises(wmm.SimulationError) as caught:
            wmm.simulate(strict, TaskSpaceComputedTorque(strict, far), setup.q0, setup.nu0,
                         10.0, backend=backend)
        causes[backend] = caught.value.__cause__
    assert {type(cause) for cause in causes.values()} == {wmm.SingularJacobianError}
    assert causes["native"].limit == causes["python"].limit == 1e4
    assert causes["native"].condition_number == pytest.approx(causes["python"].condition_number,
                                                              rel=1e-6)


def test_divergence_ends_the_same(robot):
    setup = PAPER.setup(robot)
    python, fast = _both(PAPER, setup, duration=2.0, gains={"kp": 1e6, "kd": 2e3})
    assert python.status == fast.status == "diverged"
    assert fast.meta["cause"] == python.meta["cause"]
    _same_run(python, fast)
    python, fast = _both(PAPER, setup, duration=2.0, dt=0.5)
    assert python.status == fast.status == "diverged" and python.t.size == fast.t.size
    assert fast.meta["cause"].split(";")[0] == python.meta["cause"].split(";")[0]


# --------------------------------------------------------------------------- the seams
def test_auto_takes_native_only_where_it_is_the_same(robot):
    setup = PAPER.setup(robot)
    law = PAPER.controller(setup=setup)
    assert wmm.simulate(robot, law, setup.q0, setup.nu0, 0.1).meta["backend"] == "native"
    continuous = wmm.simulate(robot, law, setup.q0, setup.nu0, 0.1, mode="continuous")
    assert continuous.meta["backend"] == "native"
    reference = wmm.simulate(robot, law, setup.q0, setup.nu0, 0.1, mode="solve_ivp")
    assert reference.meta["backend"] == "python"
    assert "modes 'zoh' and 'continuous' only, not 'solve_ivp'" in reference.meta[
        "backend_notice"]
    plain = wmm.simulate(robot, lambda t, q, nu: np.zeros(5), setup.q0, setup.nu0, 0.1)
    assert plain.meta["backend"] == "python"
    reference = setup.trajectory
    by_hand = PAPER.controller(setup=setup._replace(trajectory=lambda t: reference(t)))
    with pytest.warns(UserWarning, match="has no trajectory function"):
        result = wmm.simulate(robot, by_hand, setup.q0, setup.nu0, 0.1, backend="native")
    assert result.meta["backend"] == "python" and result.completed
    with pytest.raises(wmm.InvalidArgumentError, match="backend: expected one of"):
        wmm.simulate(robot, law, setup.q0, setup.nu0, 0.1, backend="fortran")


class OwnPlant(ModelPlant):
    """The model plant as a subclass (its step could be any): the core does not run it."""


def test_a_plant_of_one_s_own_keeps_the_python_loop_naming_it(robot):
    setup = PAPER.setup(robot)
    law = PAPER.controller(setup=setup)
    result = wmm.simulate(robot, law, setup.q0, setup.nu0, 0.01, plant=OwnPlant(robot))
    assert result.meta["backend"] == "python" and result.completed
    assert result.meta["backend_notice"] == ("the native loop has no plant OwnPlant (the model "
                                             "and MuJoCo plants only)")


def test_a_function_with_tasks_and_a_robot_is_still_a_plain_function(robot):
    """Attributes named like a law's do not make a function one: it runs on the Python loop
    as any function does (the native loop would call its missing ``compute``)."""
    setup = PAPER.setup(robot)
    law = PAPER.controller(setup=setup)

    def function(t, q, nu):
        return law(t, q, nu)

    function.tasks, function.robot = law.tasks, law.robot
    result = wmm.simulate(robot, function, setup.q0, setup.nu0, 0.01)
    assert result.meta["backend"] == "python" and result.completed
    assert result.meta["backend_notice"] == ("the native loop runs task-space laws only, not a "
                                             "plain function")
    close(result.q_pin, wmm.simulate(robot, law, setup.q0, setup.nu0, 0.01).q_pin, 1e-10)


def test_the_divergence_envelope_and_the_slip_check_are_the_python_loop_s(robot):
    """A run's own ``max_distance`` stops both loops alike; the largest lateral velocity of
    P in the metadata is the Python loop's."""
    setup = PAPER.setup(robot)
    law = PAPER.controller(setup=setup)
    q0 = setup.q0.copy()
    q0[1] = 0.0  # P on the line: it moves 3.5 mm away from the origin in 0.1 s
    near = wmm.DivergenceLimits(max_distance=1e-3)
    python, fast = (wmm.simulate(robot, law, q0, setup.nu0, 0.1, backend=backend,
                                 divergence=near, raise_on_failure=False)
                    for backend in ("python", "native"))
    assert fast.meta["backend"] == "native"
    assert python.status == fast.status == "diverged"
    assert fast.meta["cause"] == python.meta["cause"]
    assert "(max_distance 0.001)" in python.meta["cause"]
    _same_run(python, fast)
    python, fast = _both(PAPER, setup, duration=0.1)
    lateral = fast.meta["max_lateral_velocity"]
    assert isinstance(lateral, float)
    close(lateral, python.meta["max_lateral_velocity"], 1e-12)

def _in_two_threads(work) -> None:
    """Run ``work(0)`` and ``work(1)`` in two threads at once; return when both are done."""
    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()


def test_two_loops_in_two_threads(robot, monkeypatch):
    """The loop releases the interpreter's lock: two runs started together are inside their
    C++ loops at the same time (each loop's start and end on the steady clock, taken with
    the lock released: held, the intervals could not overlap), and both are right."""
    setup = PAPER.setup(robot)
    alone = PAPER.run(setup=setup, duration=20.0)
    results, spans = [None, None], []
    run = native.run

    def timed(*args, **kwargs):
        out, raised = run(*args, **kwargs)
        spans.append((out.started, out.started + out.elapsed))
        return out, raised

    monkeypatch.setattr(native, "run", timed)
    barrier = threading.Barrier(2)

    def work(i):
        own = PAPER.setup()
        barrier.wait()
        results[i] = PAPER.run(setup=own, duration=20.0)

    _in_two_threads(work)
    for result in results:
        assert result.meta["backend"] == "native"
        close(result.q_pin, alone.q_pin, 0.0)
    (start_a, end_a), (start_b, end_b) = spans
    assert start_a < end_b and start_b < end_a  # the two loops overlapped


@pytest.mark.parametrize("call, message", [
    (lambda f, q, nu: f.control_terms(q[:-1], nu, 0.0), r"q: expected shape \(11,\)"),
    (lambda f, q, nu: f.torque(q, nu[:3], 0.0), r"nu: expected shape \(5,\)"),
    (lambda f, q, nu: f.torque(np.full(11, np.nan), nu, 0.0), "q: expected finite"),
    (lambda f, q, nu: f.forward_dynamics(q, nu, np.zeros(4)), r"tau: expected shape \(5,\)"),
    (lambda f, q, nu: f.forward_dynamics(q, nu, "x"), "tau: expected 5 real numbers"),
    (lambda f, q, nu: f.rk4_step(q, nu, np.zeros((5, 1)), 1e-3), r"tau: expected shape"),
    (lambda f, q, nu: f.torque(np.asarray(q, order="F")[None].T[:, 0] * 2, nu, 0.0),
     "cos/sin pair"),
])
def test_bad_arrays_are_refused_as_in_python(robot, call, message):
    setup = PAPER.setup(robot)
    fast = native.NativeController(PAPER.controller(setup=setup))
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        call(fast, setup.q0, setup.nu0)


def test_any_layout_and_dtype_gives_the_same_numbers(robot):
    setup = PAPER.setup(robot)
    law = PAPER.controller(setup=setup)
    fast = native.NativeController(law)
    q, nu = setup.q0, np.arange(5.0)
    strided_q = np.repeat(q, 2)[::2]  # a view with a stride
    assert not strided_q.flags.c_contiguous
    close(fast.torque(strided_q, nu.astype(np.float32), 0.5), law(0.5, q, nu.astype(np.float32)),
          1e-9)
    close(fast.torque(q, [0, 1, 2, 3, 4], 0.5), law(0.5, q, nu), 1e-12)


def test_valid_arrays_go_straight_to_the_core(robot, monkeypatch):
    """The Python path's checks run only when the core refuses the arrays: a valid state is
    the core's alone (the checks would cost more than the call)."""
    setup = PAPER.setup(robot)
    fast = native.NativeController(PAPER.controller(setup=setup))
    q, nu, tau = setup.q0, np.arange(5.0), np.ones(5)
    expected = (fast.control_terms(q, nu, 0.5)[0], fast.forward_dynamics(q, nu, tau),
                fast.rk4_step(q, nu, tau, 1e-3, 0.5)[1])
    close(expected[1], terms.forward_dynamics(State(robot, q, nu), tau), 1e-12)

    def refused(*args):
        raise AssertionError("the Python path's checks ran on a valid state")

    monkeypatch.setattr(robot, "check_state", refused)
    close(fast.control_terms(q, nu, 0.5)[0], expected[0], 0.0)
    close(fast.forward_dynamics(q, nu, tau), expected[1], 0.0)
    close(fast.rk4_step(q, nu, tau, 1e-3, 0.5)[1], expected[2], 0.0)


@pytest.mark.parametrize("law, name", [
    (lambda setup: _impedance_class()(setup.robot, setup.trajectory), "'impedance'"),
    (lambda setup: (lambda t, q, nu: np.zeros(5)), "<function "),
])
def test_one_state_at_a_time_refuses_a_law_in_python_naming_it(robot, law, name):
    controller = law(PAPER.setup(robot))
    with pytest.raises(native.Unsupported) as caught:
        native.NativeController(controller)
    message = str(caught.value)
    assert message.startswith(f"has no law {name}")
    assert message.endswith(" one state at a time (it runs in Python)")

# --------------------------------------------------------------------------- kept engines
def _native_run(law, setup, duration):
    result = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, duration, backend="native",
                          raise_on_failure=False)
    assert result.meta["backend"] == "native", result.meta.get("backend_notice")
    return result


def _same_record(a, b):
    assert a.status == b.status
    for name in ("t", "q_pin", "nu", "tau", "tau_commanded", "x", "xd", "error", *a.series):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_a_run_takes_the_gains_the_controller_has_now():
    """The engines kept on a controller are built with its first run's description; a later
    run takes the gains it has now (reassigned or changed in place), as a fresh controller's
    run does, bit for bit."""
    setup = PAPER.setup()
    law = PAPER.controller("integral", setup)
    first = _native_run(law, setup, 0.5)
    law.kp = law.kp * 4.0  # reassigned
    law.ki[:] = 2.0  # in place
    law.kd = 3.0  # a scalar, as the Python law takes it
    again = _native_run(law, setup, 0.5)
    fresh = _native_run(PAPER.controller("integral", setup, kp=law.kp, ki=2.0, kd=3.0), setup,
                        0.5)
    _same_record(again, fresh)
    assert np.abs(again.tau - first.tau).max() > 1e-3  # the gains matter


def test_one_thread_reuses_one_engine_run_after_run(robot):
    """The engine a run gives back is the next run's (configured again, not rebuilt): one
    engine for any number of runs in one thread, each the same run as the first."""
    setup = PAPER.setup(robot)
    law = PAPER.controller("integral", setup)
    runs = [_native_run(law, setup, 0.02) for _ in range(3)]
    pool = native._engines(law, robot)
    assert pool.built == 1 and len(pool.idle) == 1
    for again in runs[1:]:
        _same_record(again, runs[0])

def test_a_run_takes_the_task_targets_the_controller_has_now(tiago_level):
    """A task's fixed target and the law's posture changed after a run: the next run takes
    them, as a controller built with them does."""
    from controllers import TaskSpaceComputedTorque

    scenario, setup = tiago_level
    law = scenario.controller(setup=setup)
    first = _native_run(law, setup, 0.3)
    orientation = law.tasks.tasks[1]
    turned = pin.exp3(np.array([0.0, 0.0, 0.2])) @ orientation.target
    orientation.target = turned
    law.posture[0] += 0.1
    again = _native_run(law, setup, 0.3)
    robot = setup.robot
    stack = TaskStack([FramePosition(robot.ee_frame), FrameOrientation(robot.ee_frame, turned),
                       PlanarPoint(robot.c_frame)])
    options = {**scenario.options_for("computed-torque", robot), "posture": law.posture}
    fresh = _native_run(TaskSpaceComputedTorque(robot, setup.trajectory, tasks=stack, **options),
                        setup, 0.3)
    _same_record(again, fresh)
    assert np.abs(again.error - first.error).max() > 1e-3


def test_a_run_takes_the_condition_limit_the_robot_has_now():
    """The law's limit on a task matrix's condition number is the robot's at each run."""
    robot = wmm.paper_robot()
    setup = PAPER.setup(robot)
    law = PAPER.controller(setup=setup)
    assert _native_run(law, setup, 0.1).completed
    robot.max_condition = 1.0
    python = wmm.simulate(robot, law, setup.q0, setup.nu0, 0.1, backend="python",
                          raise_on_failure=False)
    fast = _native_run(law, setup, 0.1)
    assert python.status == fast.status == "singular"
    assert fast.meta["cause"] == python.meta["cause"]


def test_a_law_that_no_longer_fits_its_stack_is_refused_naming_the_gain():
    setup = PAPER.setup()
    law = PAPER.controller(setup=setup)
    _native_run(law, setup, 0.01)
    law.kp = np.ones(3)
    with pytest.raises(wmm.SimulationError) as caught:
        wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.01, backend="native")
    assert isinstance(caught.value.__cause__, wmm.InvalidArgumentError)
    assert str(caught.value.__cause__) == "kp: expected 5 gains (one per task row), got 3"


# --------------------------------------------------------------------------- descriptions
def test_the_descriptions_are_typed_and_name_a_field_they_cannot_take():
    core = native._native
    law = core.LawSpec()
    law.kp = np.array([1, 2])
    np.testing.assert_array_equal(law.kp, [1.0, 2.0])
    law.kind = core.LawKind.observer
    assert law.kind is core.LawKind.observer and law["kind"] == 2  # wmm.loop reads it so
    for spec, field, value, expected in [
            (law, "kp", "fast", "a vector of real numbers"),
            (law, "kind", 1.5, "a LawKind"),
            (law, "null_damping", "x", "a real number"),
            (core.TaskSpec(), "rows", [0, 2**40], "a list of 32-bit integers"),
            (core.TaskSpec(), "target", np.eye(2), "a 3 x 3 matrix of real numbers"),
            (core.ModelSpec(), "joints", [core.FrameSpec()], "a list of JointSpec"),
            (core.DisturbanceSpec(), "wrench", np.zeros(5), "6 real numbers"),
            (core.RunSpec(), "exact_sensor", None, "True or False")]:
        with pytest.raises(ValueError, match=rf"^native spec: '{field}' cannot be taken as "
                                             rf"{expected}, got "):
            setattr(spec, field, value)


def test_the_engine_refuses_tasks_that_do_not_fit_its_robot(robot):
    core = native._native
    model = native.model_spec(robot)
    law = native.law_spec(PAPER.controller(setup=PAPER.setup(robot)))
    line = native.trajectory_spec(PAPER.setup(robot).trajectory)
    position = core.TaskSpec()
    position.kind, position.frame, position.rows = core.TaskKind.position, 10**6, [0, 1, 2]
    with pytest.raises(wmm.InvalidArgumentError,
                       match=r"^tasks\[0\]: expected a frame index in \[0, \d+\), got 1000000$"):
        core.Engine(model, model, [position], line, law)
    position.frame = robot.model.getFrameId(robot.ee_frame)
    with pytest.raises(wmm.InvalidArgumentError, match=r"^trajectory: the stack takes 3 rows from "
                                                       r"a trajectory, and its description gives "
                                                       r"none$"):
        core.Engine(model, model, [position], core.TrajectorySpec(), law)


def test_a_run_s_record_is_read_by_attribute_and_by_key(robot):
    setup = PAPER.setup(robot)
    law = PAPER.controller(setup=setup)
    out, raised = native.run(robot, law, ModelPlant(robot), wmm.sim.sensors.ExactSensor(),
                             wmm.sim.actuators.ExactActuator(), setup.q0, setup.nu0, 10, 1e-3,
                             wmm.DivergenceLimits(), True)
    assert raised is None
    assert out.status == out["status"] == "completed" and out.count == out["count"] == 11
    with pytest.raises(KeyError):
        out["nothing"]
    q = out["q"]
    assert q.shape == (11, robot.nq) and q.flags.writeable
    del out
    gc.collect()
    np.testing.assert_array_equal(q[0], setup.q0)  # the array keeps the record alive


# --------------------------------------------------------------------------- laws in Python
def _impedance_class():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "custom_controller.py"
    spec = importlib.util.spec_from_file_location("custom_controller", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.TaskImpedance


@pytest.fixture(scope=shared("module"))
def impedance_runs():
    """The example's law (written against the public API, no native description) over the
    paper's 40 s, on both loops."""
    setup = PAPER.setup()
    law = _impedance_class()(setup.robot, setup.trajectory)
    return tuple(wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 40.0, backend=backend)
                 for backend in ("python", "native"))


def test_a_law_written_in_python_runs_on_the_native_loop_as_on_the_python_one(impedance_runs):
    """The native loop calls the law once per period with terms computed in C++: the same
    run to 1e-10 over the whole 40 s (observed 2.5e-14 in q)."""
    python, fast = impedance_runs
    assert fast.meta["backend"] == "native" and fast.meta["law_in"] == "python"
    assert python.meta["backend"] == "python" and "law_in" not in python.meta
    _same_run(python, fast)


class AdaptiveInPython(AdaptivePayload):
    """The adaptive law as a subclass: no native description, its code runs in Python."""


@pytest.mark.parametrize("controller, perturbations", [
    ("pd-gravity", None), ("resolved-rate", None), ("test_native:AdaptiveInPython", None),
    ("test_native:AdaptiveInPython",
     Perturbations(Mismatch(payload=Payload(0.25)), effort_limit=60.0)),
    ("pd-gravity", Perturbations(position_noise=1e-4, rate_noise=1e-3, delay=3, seed=2)),
    ("resolved-rate", Perturbations(disturbances=(Wrench("ee", (0, 0, -3), (0, 0, 0), 0.2,
                                                         0.6),))),
])
def test_every_law_without_a_native_description_runs_the_same_on_both_loops(
        robot, controller, perturbations):
    """The built-in laws that have no native description (their code runs in Python, the
    terms in C++), with perturbations the core implements: the same runs, estimates
    included."""
    setup = PAPER.setup(robot)
    python, fast = _both(PAPER, setup, controller, perturbations, duration=1.0)
    assert fast.meta["law_in"] == "python"
    _same_run(python, fast)


@pytest.mark.parametrize("name, plant, perturbations, duration", [
    ("paper-line", "model", Perturbations(Mismatch(payload=Payload(0.5)), effort_limit=60.0),
     2.0),
    ("tiago-line", "model", Perturbations(Mismatch(payload=Payload(1.0))), 1.0),
    ("paper-line", "mujoco", None, 0.5),  # wheels the model lacks: the projection acts
])
def test_the_adaptive_law_runs_natively_as_in_python(name, plant, perturbations, duration):
    """The adaptive law in C++ (its payload regressor's four models, the filters, recursive
    least squares, the projection onto physical payloads): the same run as its Python code,
    the estimates included (observed 7e-15 in q on the paper's line)."""
    scenario = wmm.scenarios.get(name)
    setup = scenario.setup()
    runs = [scenario.run("adaptive", perturbations, plant, duration=duration, setup=setup,
                         backend=backend) for backend in ("python", "native")]
    python, fast = runs
    assert fast.meta["backend"] == "native" and "law_in" not in fast.meta
    _same_run(python, fast, atol=1e-9 if name == "tiago-line" else 1e-10)
    estimate = fast.series["payload_estimate"]
    assert np.abs(estimate).max() > 1e-3  # the estimates moved: the law adapted
    if name == "paper-line" and plant == "model":  # it learned the payload's mass
        assert estimate[-1, 0] == pytest.approx(perturbations.mismatch.payload.mass, rel=0.5)


def test_a_law_in_python_on_tiago_s_eight_rows(tiago_level):
    """TIAGo's 8-row stack (position, held orientation, C), redundant, with computed torque
    written again in Python (its null space and posture included): the same on both
    loops."""
    scenario, setup = tiago_level
    options = scenario.options_for("computed-torque", setup.robot)
    law = _Failing(setup.robot, setup.trajectory, lambda: None, tasks=setup.tasks, **options)
    runs = [wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 1.0, backend=backend)
            for backend in ("python", "native")]
    assert runs[1].meta["law_in"] == "python"
    _same_run(*runs)


def test_the_law_s_state_makes_no_pinocchio_call_for_what_the_core_computed(monkeypatch):
    """Pinocchio, as the state and the terms see it, refuses every call made while the law
    computes: the native loop's law in Python runs whole (its stack's terms, Hbar and
    Cbar nu + Gbar came from C++), while the Python loop fails at once (the check has
    teeth)."""
    setup = PAPER.setup()
    law = _impedance_class()(setup.robot, setup.trajectory)

    inside: list[bool] = []

    class NoPinocchio:  # refuses every call the law's code would make
        def __getattr__(self, name):
            if inside:
                raise AssertionError(f"pinocchio.{name} called from Python")
            return getattr(pin, name)

    compute = law.compute

    def watched(t, state):
        inside.append(True)
        try:
            return compute(t, state)
        finally:
            inside.clear()

    law.compute = watched

    from wmm.dynamics import state as state_mod
    from wmm.dynamics import terms as terms_mod

    for module in (state_mod, terms_mod):
        monkeypatch.setattr(module, "pin", NoPinocchio())
    fast = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.5, backend="native")
    assert fast.completed and fast.meta["law_in"] == "python"
    python = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.5, backend="python",
                          raise_on_failure=False)
    assert python.status == "controller-error" and "called from Python" in python.meta["cause"]


def _keeping_law(setup, every):
    """The example's law, keeping copies and views of what it reads at every ``every``-th
    call (and the frame quantities and Cbar it computes from the state, at every call)."""
    base = _impedance_class()

    class Keeping(base):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.calls, self.kept, self.seen = 0, [], []

        def compute(self, t, state):
            task = self.tasks.compute(state, t)
            inverse = terms.factor_task_jacobian(task.jacobian, self.robot.max_condition)
            self.seen.append(np.concatenate([  # computed on the state in Python, each call
                state.frame_position(self.robot.frame_ids[0]),
                terms.coriolis(state) @ state.nu, inverse.inverse.ravel()]))
            if self.calls % every == 0:  # kept as they are: views, a row, the terms
                self.kept.append((t, state.q, task.jacobian[1], terms.mass_matrix(state),
                                  task))
            self.calls += 1
            return super().compute(t, state)

    return Keeping(setup.robot, setup.trajectory)


@pytest.mark.parametrize("name", ["paper-line", "tiago-line"])  # J square, and 5 x 10
def test_a_law_in_python_that_keeps_nothing_gets_the_same_arrays_at_every_call(name):
    """The native loop refills one block in place while the law keeps no reference to it
    (a new block per call costs a copy and a dozen views): the state's arrays lie at the
    same address at every call, whether or not the stack's J is square."""
    setup = wmm.scenarios.get(name).setup()
    base = _impedance_class()

    class Watching(base):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.addresses: set[int] = set()

        def compute(self, t, state):
            self.addresses.add(state.q.__array_interface__["data"][0])
            return super().compute(t, state)

    law = Watching(setup.robot, setup.trajectory, tasks=setup.tasks)
    run = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.02, backend="native")
    assert run.completed and run.meta["law_in"] == "python"
    assert len(law.addresses) == 1


def test_a_law_in_python_that_keeps_what_it_read_keeps_its_values():
    """What a law keeps of one call (the state's arrays, a view of J's row, Hbar, the
    stack's terms) keeps that call's values while later calls run, on the native loop as on
    the Python one; and what a law computes on each state (a frame's position, Cbar nu,
    J^-1 from the core) is that state's."""
    setup = PAPER.setup()
    runs, laws = [], []
    for backend in ("python", "native"):
        law = _keeping_law(setup, every=3)  # calls that keep and calls that do not
        runs.append(wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.3, backend=backend))
        laws.append(law)
    assert runs[1].meta["law_in"] == "python"
    _same_run(*runs)
    python, fast = laws
    assert len(python.kept) == len(fast.kept) > 50 and len(python.seen) == len(fast.seen)
    for (t_a, *arrays_a, task_a), (t_b, *arrays_b, task_b) in zip(python.kept, fast.kept,
                                                                  strict=True):
        assert t_a == t_b
        for a, b in zip([*arrays_a, *task_a], [*arrays_b, *task_b], strict=True):
            close(b, a, 1e-10)
    close(np.array(fast.seen), np.array(python.seen), 1e-10)


def test_a_law_in_python_that_keeps_the_state_s_cache_keeps_its_values():
    """A law that keeps the state's cache (a public property) keeps that call's terms in
    it: the core refills new views at the next call, not the ones the kept cache holds."""
    setup = PAPER.setup()
    base = _impedance_class()

    class KeepingCache(base):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.kept: list = []

        def compute(self, t, state):
            self.kept.append((state.cache, terms.mass_matrix(state).copy()))
            return super().compute(t, state)

    law = KeepingCache(setup.robot, setup.trajectory, tasks=setup.tasks)
    run = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.05, backend="native")
    assert run.completed and run.meta["law_in"] == "python" and len(law.kept) == 51
    for cache, H in law.kept:
        np.testing.assert_array_equal(cache[terms.HBAR], H)


def test_a_model_plant_of_another_robot_runs_on_the_python_loop():
    """The core's plant is the run's robot: a model plant of another one (here 20 %
    heavier) is stepped by the Python loop, as ``backend="native"`` warns."""
    setup = PAPER.setup()
    heavier = Mismatch(mass_scale=1.2).apply(setup.robot)
    law = PAPER.controller("computed-torque", setup)
    runs = {backend: wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.5,
                                  plant=ModelPlant(heavier), backend=backend)
            for backend in ("auto", "python")}
    assert runs["auto"].meta["backend"] == "python"
    np.testing.assert_array_equal(runs["auto"].q_pin, runs["python"].q_pin)
    with pytest.warns(UserWarning, match="not of another robot"):
        wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.01, plant=ModelPlant(heavier),
                     backend="native")


def test_a_law_in_python_cannot_write_what_the_core_computed():
    """The state's arrays, the stack's terms and the terms the core computed are read-only
    to a law on the native loop: each write raises."""
    setup = PAPER.setup()
    base = _impedance_class()
    written = []

    class Writing(base):
        def compute(self, t, state):
            task = self.tasks.compute(state, t)
            for array in (state.q, state.nu, state.v, terms.mass_matrix(state),
                          terms.bias(state), terms.gravity(state), *task):
                try:
                    array.flat[0] = 0.0
                except ValueError:
                    continue
                written.append(array)
            return super().compute(t, state)

    fast = wmm.simulate(setup.robot, Writing(setup.robot, setup.trajectory), setup.q0,
                        setup.nu0, 0.05, backend="native")
    assert fast.completed and fast.meta["law_in"] == "python"
    assert written == []


def test_the_core_s_inverse_of_j_is_taken_for_that_very_array_only():
    """``factor_task_jacobian`` takes an entered factorization for the array entered with it
    (a writable copy of the inverse, the limit checked), and factors any other array."""
    J = np.array([[2.0, 1.0], [0.0, 4.0]])
    J.flags.writeable = False
    marker = np.full((2, 2), 7.0)
    terms.FACTORED[id(J)] = (J, marker, 3.0)
    try:
        taken = terms.factor_task_jacobian(J, 10.0)
        assert taken.condition_number == 3.0 and np.all(taken.inverse == 7.0)
        taken.inverse[0, 0] = 0.0  # a copy: the entry stays
        assert marker[0, 0] == 7.0
        with pytest.raises(wmm.SingularJacobianError):
            terms.factor_task_jacobian(J, 2.0)
        other = terms.factor_task_jacobian(J.copy(), 10.0)
        close(other.inverse, np.linalg.inv(J), 1e-15)
        terms.FACTORED[id(J)] = (J, marker, np.inf)  # the core found J singular
        with pytest.raises(wmm.SingularJacobianError, match="singular"):
            terms.factor_task_jacobian(J, 1e8)
    finally:
        del terms.FACTORED[id(J)]


def test_two_laws_in_python_in_two_threads():
    """Two runs of a law written in Python, on the native loop in two threads at once (each
    engine's array, state and J^-1 its own): each is its run alone."""
    setup = PAPER.setup()
    law = _impedance_class()(setup.robot, setup.trajectory)
    alone = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 2.0, backend="native")
    results = [None, None]
    barrier = threading.Barrier(2)

    def work(i):
        own = PAPER.setup()
        law = _impedance_class()(own.robot, own.trajectory)
        barrier.wait()
        results[i] = wmm.simulate(own.robot, law, own.q0, own.nu0, 2.0, backend="native")

    _in_two_threads(work)
    for result in results:
        assert result.meta["law_in"] == "python"
        close(result.q_pin, alone.q_pin, 0.0)
        close(result.tau, alone.tau, 0.0)


class _Failing(TaskSpaceComputedTorque):
    """Computed torque written again in Python (no native description), failing at 0.3 s."""

    name = "failing"

    def __init__(self, robot, trajectory, failure, **options):
        super().__init__(robot, trajectory, **options)
        self.failure = failure

    def native_spec(self):
        return None

    def compute(self, t, state):
        if t >= 0.3:
            result = self.failure()
            if result is not None:
                return result
        return super().compute(t, state)


class _Counting(_Failing):
    """The failing law with an estimate of its own: the number of calls so far; its
    ``observe`` raises from 0.3 s on when ``fail_observe``."""

    def __init__(self, robot, trajectory, failure, fail_observe=False):
        super().__init__(robot, trajectory, failure)
        self.fail_observe, self.calls, self.t = fail_observe, 0, 0.0

    def compute(self, t, state):
        self.calls, self.t = self.calls + 1, t
        return super().compute(t, state)

    def observe(self):
        if self.fail_observe and self.t >= 0.3:
            raise ValueError("no estimate at this time")
        return {"calls": np.array([float(self.calls)])}


@pytest.mark.parametrize("fail_observe", [False, True])
def test_a_law_in_python_with_estimates_that_fails_ends_both_loops_alike(robot, fail_observe):
    """A law written in Python that records estimates and fails (in compute, or in its
    observe) stops both loops with the same status and cause, and the sample it stopped in
    holds the estimates the law holds there, on the native loop as on the Python one."""
    setup = PAPER.setup(robot)
    failure = (lambda: None) if fail_observe else (lambda: 1 / 0)
    runs = [wmm.simulate(robot, _Counting(robot, setup.trajectory, failure, fail_observe),
                         setup.q0, setup.nu0, 1.0, backend=backend, raise_on_failure=False)
            for backend in ("python", "native")]
    assert runs[1].meta["law_in"] == "python"
    assert runs[0].status == runs[1].status == "controller-error"
    assert runs[0].meta["cause"] == runs[1].meta["cause"]
    assert runs[0].t.size == runs[1].t.size == 301
    np.testing.assert_array_equal(runs[1].series["calls"], runs[0].series["calls"])


def _interrupt():
    raise KeyboardInterrupt("Ctrl-C")


def _singular():
    raise wmm.SingularJacobianError(1e9, 1e8, "task Jacobian J")


@pytest.mark.parametrize("failure, status", [
    (lambda: 1 / 0, "controller-error"),
    (lambda: "fast", "controller-error"),
    (lambda: np.full(5, 1e9), "diverged"),
    (lambda: np.array([0.0, 0.0, 0.0, 0.0, np.nan]), "diverged"),  # the core's check sees it
    (lambda: np.zeros(3), "controller-error"),
    (_interrupt, "interrupted"),
    (_singular, "singular"),
])
def test_a_law_in_python_that_fails_ends_both_loops_alike(robot, failure, status):
    """Whatever stops the law (an exception, a string, a torque over the ceiling, a NaN
    among finite torques, a wrong shape, Ctrl-C inside it, a singular matrix) stops both
    loops at the same sample with the same status and cause, each keeping its whole
    samples."""
    setup = PAPER.setup(robot)
    law = _Failing(robot, setup.trajectory, failure)
    runs = [wmm.simulate(robot, law, setup.q0, setup.nu0, 1.0, backend=backend,
                         raise_on_failure=False) for backend in ("python", "native")]
    assert runs[1].meta["law_in"] == "python"
    assert runs[0].status == runs[1].status == status
    assert runs[0].meta["failed_at"] == runs[1].meta["failed_at"]
    assert runs[0].t.size == runs[1].t.size
    assert runs[0].meta["cause"] == runs[1].meta["cause"]
    _same_run(*runs)


# --------------------------------------------------------------------------- MuJoCo
mujoco = pytest.importorskip("mujoco")
needs_mujoco_core = pytest.mark.skipif(not native._native.mujoco_compiled(),
                                       reason="the core was built without MuJoCo's headers")


def _both_on_mujoco(scenario, controller="computed-torque", perturbations=None, duration=1.0,
                    plant_options=None, **options):
    runs = [scenario.run(controller, perturbations, "mujoco", plant_options, duration,
                         backend=backend, **options) for backend in ("python", "native")]
    assert runs[0].meta["backend"] == "python"
    assert runs[1].meta["backend"] == "native", runs[1].meta.get("backend_notice")
    return runs


@needs_mujoco_core
@pytest.mark.parametrize("name, controller, perturbations, duration", [
    ("paper-line", "computed-torque", None, 1.0),
    ("paper-line", "pd-gravity", None, 1.0),  # a law in Python, MuJoCo stepped in C++
    ("paper-line", "observer", Perturbations(
        effort_limit=80.0, position_noise=1e-5, delay=2, seed=3,
        disturbances=(Wrench("ee", (0, 0, -3), (0, 0, 0), 0.3, 0.7),)), 0.5),
    ("tiago-line", "computed-torque", None, 1.0),
])
def test_the_native_loop_steps_the_mujoco_plant_as_the_python_one(name, controller,
                                                                  perturbations, duration):
    """MuJoCo stepped from C++, through the library the mujoco module loaded: the same run
    as the Python loop's (states, torques, tasks, and the plant's truth: slip, contact
    normals, tilt, the end effector), with a law native or in Python, perturbed or not.

    The delayed, noisy observer on MuJoCo amplifies a difference of one rounding (the
    terms in C++ and in Python differ there) about tenfold every 0.1 s: 4e-16 at 0.1 s,
    7e-12 at 0.6 s, 4e-9 at 1 s, as it would amplify any perturbation; its run is 0.5 s."""
    python, fast = _both_on_mujoco(wmm.scenarios.get(name), controller, perturbations,
                                   duration)
    _same_run(python, fast, atol=1e-9)  # the normals carry MuJoCo's solver tolerance


@needs_mujoco_core
def test_a_bad_value_in_mujoco_ends_both_loops_alike(robot):
    """Torques MuJoCo calls huge (it would zero the controls and carry on) end both loops
    as diverged at the same sample, with the same message, MuJoCo's own text included."""
    setup = PAPER.setup(robot)

    class Huge(TaskSpaceComputedTorque):
        def native_spec(self):
            return None

        def compute(self, t, state):
            return super().compute(t, state) * (1e25 if t > 0.05 else 1.0)

    runs = []
    for backend in ("python", "native"):
        parts = Perturbations().parts(robot, "mujoco")
        runs.append(wmm.simulate(parts.truth, Huge(robot, setup.trajectory), setup.q0,
                                 setup.nu0, 0.2, plant=parts.plant, backend=backend,
                                 raise_on_failure=False,
                                 divergence=wmm.DivergenceLimits(1e300, 1e300, 1e300)))
    assert runs[1].meta["backend"] == "native"
    assert runs[0].status == runs[1].status == "diverged"
    assert runs[0].meta["cause"] == runs[1].meta["cause"]
    assert "Nan, Inf or huge value in CTRL" in runs[1].meta["cause"]
    assert runs[0].t.size == runs[1].t.size


@needs_mujoco_core
def test_a_mujoco_of_another_version_keeps_the_python_loop(robot, monkeypatch):
    """The core reads MuJoCo's structures as its headers lay them out: a library of another
    version is refused, and the run goes to the Python loop, saying why."""
    monkeypatch.setattr(mujoco, "mj_version", lambda: 1)
    result = PAPER.run(plant="mujoco", duration=0.05, setup=PAPER.setup(robot))
    assert result.meta["backend"] == "python" and result.completed
    assert "has no MuJoCo plant of version 1" in result.meta["backend_notice"]
