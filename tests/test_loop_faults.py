"""How runs stop, on the Python and the native loop: threads, ranges, partial records.

Threads running one controller get the run a single thread gets; ranges a loop cannot take
are refused before either loop starts, naming the setting; a run that stops keeps whole
samples only (its last one completed), at least its initial state, and the two loops stop
each run at the same sample with the same status.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from click.testing import CliRunner

import wmm
from controllers import TaskSpaceComputedTorque
from wmm import paper
from wmm.cli import main
from wmm.sim import native
from wmm.sim.actuators import Actuator, Motors
from wmm.sim.plants import ModelPlant
from wmm.sim.sensors import RobotSensor

PAPER = wmm.scenarios.get("paper-line")
NATIVE = pytest.mark.skipif(not native.AVAILABLE, reason=native.REASON)
BACKENDS = ["python", pytest.param("native", marks=NATIVE)]
UNBOUNDED = wmm.DivergenceLimits(max_torque=1e300, max_rate=1e300, max_distance=1e300)


def _assert_whole(result: wmm.Result) -> None:
    """Every sample of ``result`` is whole, so its summary is finite."""
    n = result.meta["samples"]
    names = ["t", "q_pin", "nu", "tau", "tau_commanded", "x", "xd", "error"]
    names += [name for name in ("q_measured", "nu_measured") if name in result.series]
    for name in names:
        values = getattr(result, name)
        assert values.shape[0] == n >= 1 and np.all(np.isfinite(values)), name
    for row in result.summary(transient=0.0):
        assert np.all(np.isfinite([row.max, row.rms, row.final, row.max_after_transient])), row


# --------------------------------------------------------------------------- threads
def _together(run, threads: int) -> list:
    """``run()`` in ``threads`` threads started together (a barrier); their results."""
    barrier = threading.Barrier(threads)
    results: list = [None] * threads

    def work(i: int) -> None:
        barrier.wait()
        results[i] = run()

    workers = [threading.Thread(target=work, args=(i,)) for i in range(threads)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    return results


@NATIVE
@pytest.mark.parametrize("name", ["computed-torque", "observer"])
def test_threads_running_one_controller_get_its_serial_run(name):
    """Three threads start together (a barrier) on the same controller object: each gets,
    bit for bit, the run one thread alone gets, and a thread alone reuses one engine."""
    setup = PAPER.setup()
    law = PAPER.controller(name, setup)

    def run() -> wmm.Result:
        return wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 3.0, backend="native",
                            raise_on_failure=False)

    serial = run()
    assert serial.completed and serial.meta["backend"] == "native"
    threads = 3
    for _ in range(2):
        for result in _together(run, threads):
            assert result is not None and result.status == "completed", result.meta.get("cause")
            for array in ("t", "q_pin", "nu", "tau", "x", "error", *serial.series):
                np.testing.assert_array_equal(getattr(result, array), getattr(serial, array))
    pool = native._engines(law, setup.robot)
    assert 1 <= pool.built <= threads and len(pool.idle) == pool.built  # all given back
    built = pool.built
    for _ in range(3):
        run()
    assert pool.built == built


# --------------------------------------------------------------------------- ranges
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_delay_longer_than_the_run_is_refused_before_either_loop(robot, backend):
    """10 periods: a delay of 10 runs (the controller sees the initial state throughout),
    11 and 3e9 (past a C++ int) are refused naming the delay and the run's length."""
    setup = PAPER.setup(robot)
    law = PAPER.controller(setup=setup)
    for delay in (11, 3_000_000_000):
        with pytest.raises(wmm.InvalidArgumentError,
                           match=rf"^delay: {delay} control periods is longer than the run "
                                 r"\(10 periods of 0\.001 s\); expected at most 10$"):
            wmm.simulate(robot, law, setup.q0, setup.nu0, 0.01, backend=backend,
                         sensor=RobotSensor(robot, delay=delay), raise_on_failure=False)
    result = wmm.simulate(robot, law, setup.q0, setup.nu0, 0.01, backend=backend,
                          sensor=RobotSensor(robot, delay=10))
    assert result.completed and result.meta["backend"] == backend
    np.testing.assert_array_equal(result.q_measured, np.tile(setup.q0, (11, 1)))


@pytest.mark.parametrize("backend", ["python", "native"])
def test_the_cli_refuses_a_huge_delay_in_one_line_and_writes_nothing(tmp_path, backend):
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["simulate", "--delay", "3000000000", "--duration",
                                       "0.01", "--no-plots", "--no-progress", "--backend",
                                       backend, "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert "delay: 3000000000 control periods is longer than the run (10 periods" in \
        result.output
    assert "Traceback" not in result.output and not (out / "results.npz").exists()


@NATIVE
def test_the_native_core_names_a_spec_entry_past_a_cpp_int(robot):
    """Behind simulate's checks, the binding itself refuses a delay past a C++ int naming
    it (once a bare std::bad_cast)."""
    setup = PAPER.setup(robot)
    law = PAPER.controller(setup=setup)
    sensor = RobotSensor(robot, delay=3)
    sensor.delay = 3_000_000_000
    with pytest.raises(ValueError, match=r"^native spec: 'delay' cannot be taken as a 32-bit "
                                         r"integer, got 3000000000$"):
        native.run(robot, law, ModelPlant(robot), sensor, Motors(robot), setup.q0, setup.nu0,
                   10, 1e-3, wmm.DivergenceLimits(), False)


@pytest.mark.parametrize("make, message", [
    (lambda r: RobotSensor(r, position_noise=1e308),
     r"^position_noise: expected a finite number in \[0, 1e\+300\], got 1e\+308$"),
    (lambda r: RobotSensor(r, rate_noise=float("inf")), r"^rate_noise: expected a finite"),
    (lambda r: RobotSensor(r, quantization=1e-300),
     r"^quantization: expected 0 \(none\) or an encoder resolution in \[1e-12, 6\.28319\] "
     r"rad, got 1e-300$"),
    (lambda r: RobotSensor(r, quantization=10.0), r"^quantization: .*, got 10\.0$"),
])
def test_a_sensor_setting_out_of_its_range_is_refused_naming_it(robot, make, message):
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        make(robot)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("part, setting, value, message", [
    ("sensor", "delay", 2 ** 40, r"^delay: 1099511627776 control periods is longer"),
    ("sensor", "quantization", 1e-300, r"^quantization: expected 0 \(none\)"),
    ("sensor", "position_noise", 1e308, r"^position_noise: expected a finite number"),
    ("actuator", "rate_limit", float("inf"), r"^rate_limit: expected a positive finite"),
    ("actuator", "time_constant", -1.0, r"^time_constant: expected a positive finite"),
    ("actuator", "limits", np.full(5, np.nan), r"^effort_limit: expected 5 positive finite"),
])
def test_a_setting_changed_out_of_range_is_refused_before_either_loop(robot, backend, part,
                                                                     setting, value,
                                                                     message):
    setup = PAPER.setup(robot)
    sensor = RobotSensor(robot, position_noise=1e-6)
    motors = Motors(robot, 50.0, rate_limit=1e3, time_constant=0.01)
    setattr(sensor if part == "sensor" else motors, setting, value)
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        wmm.simulate(robot, PAPER.controller(setup=setup), setup.q0, setup.nu0, 0.01,
                     sensor=sensor, actuator=motors, backend=backend, raise_on_failure=False)


@pytest.mark.parametrize("duration, dt", [(1.0, 1e-320), (1e7, 1e-3)])
def test_more_steps_than_a_run_can_take_are_refused_naming_dt(robot, meminfo, duration, dt):
    """With the memory unknown (no /proc/meminfo), only the step count can stop them."""
    setup = PAPER.setup(robot)
    with pytest.raises(wmm.InvalidArgumentError, match=r"^dt: .* steps of duration .*, more "
                                                       r"than the 2147483646 a run can take$"):
        wmm.simulate(robot, PAPER.controller(setup=setup), setup.q0, setup.nu0, duration, dt)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_run_failing_before_its_first_sample_keeps_its_initial_state(robot, backend,
                                                                       monkeypatch, tmp_path):
    """The native loop raising before its loop (as a std::bad_cast did), or a plant refusing
    to reset: the run is an error with one sample, its initial state, and loads back."""
    setup = PAPER.setup(robot)
    plant = None
    if backend == "native":
        def broken(*args: object, **kwargs: object) -> None:
            raise RuntimeError("std::bad_cast")

        monkeypatch.setattr(native, "run", broken)
    else:
        class Broken(ModelPlant):
            def reset(self, q0: np.ndarray, nu0: np.ndarray) -> None:
                raise RuntimeError("std::bad_cast")

        plant = Broken(robot)
    result = wmm.simulate(robot, PAPER.controller(setup=setup), setup.q0, setup.nu0, 0.01,
                          plant=plant, backend=backend, raise_on_failure=False)
    assert result.meta["backend"] == backend
    assert (result.status, result.meta["cause"]) == ("error", "RuntimeError: std::bad_cast")
    assert result.meta["samples"] == 1 and result.meta["failed_at"] == 0.0
    np.testing.assert_array_equal(result.q_pin[0], setup.q0)
    np.testing.assert_allclose(result.x[0], paper.task(robot, setup.q0, setup.nu0).x, atol=1e-15)
    np.testing.assert_array_equal(result.tau, np.zeros((1, 5)))  # no command yet
    _assert_whole(result)
    result.save(tmp_path / "r", plots=False)
    assert wmm.Result.load(tmp_path / "r").t.size == 1


# --------------------------------------------------------------------------- partial runs
def _far_run(backend: str, strict: bool) -> wmm.Result:
    """E driven out of reach (2 m up): torques over the ceiling at 0.266 s, or, with
    max_condition 1e4, J singular at 0.266 s."""
    robot = wmm.paper_robot(max_condition=1e4) if strict else wmm.paper_robot()
    setup = PAPER.setup(robot)
    law = TaskSpaceComputedTorque(robot, wmm.trajectories.PaperLine(ee_z=2.0))
    return wmm.simulate(robot, law, setup.q0, setup.nu0, 1.0, backend=backend,
                        raise_on_failure=False)


class _Boom(ValueError):
    pass


def _progress_run(backend: str) -> wmm.Result:
    heard = []

    def callback(step: int, steps: int) -> None:
        heard.append(step)
        raise _Boom("the bar is gone")

    setup = PAPER.setup()
    result = wmm.simulate(setup.robot, PAPER.controller(setup=setup), setup.q0, setup.nu0,
                          0.2, backend=backend, raise_on_failure=False, progress=callback)
    assert len(heard) == 1  # not called again once it raised
    return result


def _envelope_run(backend: str) -> wmm.Result:
    setup = PAPER.setup()
    return wmm.simulate(setup.robot, PAPER.controller(setup=setup), setup.q0, setup.nu0, 0.01,
                        backend=backend, raise_on_failure=False,
                        divergence=wmm.DivergenceLimits(max_rate=0.2))


STOPS = {  # how a run of the native loop's parts stops: status, samples, failed_at [s]
    "torque over the ceiling": (lambda b: _far_run(b, strict=False), "diverged", 267, 0.266),
    "singular": (lambda b: _far_run(b, strict=True), "singular", 267, 0.266),
    "state out of its envelope": (_envelope_run, "diverged", 3, 0.002),
    "progress callback raising": (_progress_run, "error", 201, 0.2),
}


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("stop", STOPS)
def test_a_stopped_run_keeps_whole_samples_only(backend, stop):
    run, status, samples, failed_at = STOPS[stop]
    result = run(backend)
    assert result.meta["backend"] == backend
    assert (result.status, result.meta["samples"]) == (status, samples)
    assert result.meta["failed_at"] == pytest.approx(failed_at, abs=1e-12)
    assert result.t[-1] == pytest.approx(failed_at, abs=1e-12)
    _assert_whole(result)


@NATIVE
@pytest.mark.parametrize("stop", STOPS)
def test_both_loops_stop_a_run_at_the_same_sample_with_the_same_status(stop):
    run = STOPS[stop][0]
    python, fast = run("python"), run("native")
    assert (fast.status, fast.meta["samples"], fast.meta["failed_at"]) == (
        python.status, python.meta["samples"], python.meta["failed_at"])
    assert fast.meta["cause"].split(";")[0] == python.meta["cause"].split(";")[0]
    for name in ("t", "q_pin", "nu", "x", "xd", "error"):
        np.testing.assert_allclose(getattr(fast, name), getattr(python, name), rtol=0,
                                   atol=1e-10, err_msg=name)
    scale = max(1.0, np.abs(python.tau).max())
    np.testing.assert_allclose(fast.tau, python.tau, rtol=0, atol=1e-10 * scale)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("strict", [False, True])
def test_the_sample_a_run_stops_at_is_completed_from_its_state(backend, strict):
    """Against the same run with the ceiling lifted (the same up to the stop): the stopping
    sample is the first whose command exceeds 1e6 N m (or whose J is singular), with the
    state and the task values there, and the torques held from the sample before."""
    result = _far_run(backend, strict)
    robot = wmm.paper_robot(max_condition=1e4) if strict else wmm.paper_robot()
    setup = PAPER.setup(robot)
    free = wmm.simulate(robot, TaskSpaceComputedTorque(robot, wmm.trajectories.PaperLine(
        ee_z=2.0)), setup.q0, setup.nu0, 1.0, backend="python", raise_on_failure=False,
        divergence=UNBOUNDED)
    k = result.meta["samples"] - 1
    if not strict:
        assert k == int(np.argmax(np.abs(free.tau_commanded).max(axis=1) > 1e6))
    else:
        assert free.status == "singular" and free.meta["samples"] == k + 1
    for name in ("q_pin", "nu", "x", "xd", "error"):
        np.testing.assert_allclose(getattr(result, name), getattr(free, name)[:k + 1],
                                   rtol=0, atol=1e-9, err_msg=name)
    np.testing.assert_array_equal(result.tau[-1], result.tau[-2])
    np.testing.assert_array_equal(result.tau_commanded[-1], result.tau_commanded[-2])
    task = paper.task(robot, result.q_pin[-1], result.nu[-1])
    np.testing.assert_allclose(result.x[-1], task.x, rtol=0, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_raising_progress_callback_is_the_run_s_cause_on_both_loops(backend):
    """The run goes on to its end (the callback owes the run nothing) and ends as an error
    whose cause, raised, is the callback's exception."""
    result = _progress_run(backend)
    assert result.meta["cause"] == ("the progress callback raised _Boom: the bar is gone; the "
                                    "run went on to its end without progress reports")
    setup = PAPER.setup()
    boom = _Boom("no")

    def callback(step: int, steps: int) -> None:
        raise boom

    with pytest.raises(wmm.SimulationError, match=r"stopped at t = 0\.2 s \(error\)") as caught:
        wmm.simulate(setup.robot, PAPER.controller(setup=setup), setup.q0, setup.nu0, 0.2,
                     backend=backend, progress=callback)
    assert caught.value.__cause__ is boom and caught.value.result.meta["samples"] == 201


# --------------------------------------------------------------------------- Python-only parts
class _Interrupting:
    """Raises KeyboardInterrupt (a timed Ctrl-C) at sample 5, from the chosen part."""

    def __init__(self, robot, stage: str) -> None:
        self.stage, self.robot = stage, robot
        stop = self.stop

        class Sensor(RobotSensor):
            def measure(self, k, q, nu):
                stop("sensor", k)
                return super().measure(k, q, nu)

        class Plant(ModelPlant):
            def observe(self):
                stop("observe", self.steps)
                return super().observe()

            def step(self, tau, dt):
                stop("plant", self.steps)
                super().step(tau, dt)

        class Motor(Actuator):
            def apply(self, k, tau):
                stop("actuator", k)
                return tau

        self.sensor, self.plant, self.actuator = Sensor(robot), Plant(robot), Motor()

    def stop(self, stage: str, k: int) -> None:
        if stage == self.stage and k == 5:
            raise KeyboardInterrupt

    def law(self, t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        self.stop("controller", round(t / 1e-3))
        return np.array([1.0, 1.0, 0.5, -0.5, 0.2])


@pytest.mark.parametrize("stage, samples", [("sensor", 6), ("controller", 6), ("actuator", 6),
                                            ("plant", 6), ("observe", 5)])
def test_ctrl_c_anywhere_in_a_sample_leaves_whole_samples(robot, stage, samples):
    """Ctrl-C in the sensor, the law or the actuator of sample 5 completes it (torques held
    from sample 4); in the plant's step after it, sample 5 is whole already; before its
    state is recorded, the run ends with sample 4."""
    parts = _Interrupting(robot, stage)
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    result = wmm.simulate(robot, parts.law, q0, np.zeros(5), 0.02, plant=parts.plant,
                          sensor=parts.sensor, actuator=parts.actuator, raise_on_failure=False,
                          trajectory=wmm.trajectories.paper_line())
    assert (result.status, result.meta["samples"]) == ("interrupted", samples)
    _assert_whole(result)
    np.testing.assert_array_equal(result.tau, np.tile([1.0, 1.0, 0.5, -0.5, 0.2], (samples, 1)))
    np.testing.assert_allclose(result.x[-1], paper.task(robot, result.q_pin[-1], result.nu[-1]).x,
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("law, cause", [
    (lambda t, q, nu: "torques", "controller: returned 'torques' (a str) at t = 0 s, expected "
                                 "5 real torques"),
    (lambda t, q, nu: np.ones(5) + 1e-3j, "controller: returned complex torques (dtype "
                                          "complex128) at t = 0 s, expected real numbers"),
    (lambda t, q, nu: [1.0, 2.0, 3.0, 4.0, 5j], "controller: returned complex torques (dtype "
                                                "complex128) at t = 0 s, expected real numbers"),
    (lambda t, q, nu: [1.0, None, "x", 4.0, 5.0], "controller: returned [1.0, None, 'x', 4.0, "
                                                  "5.0] (a list) at t = 0 s, expected 5 real "
                                                  "torques"),
])
def test_a_law_returning_no_real_torques_is_a_controller_error_naming_them(robot, law, cause):
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    with pytest.raises(wmm.SimulationError, match=r"\(controller-error\)") as caught:
        wmm.simulate(robot, law, q0, np.zeros(5), 0.01, trajectory=wmm.trajectories.paper_line())
    result = caught.value.result
    assert result.status == "controller-error"
    assert result.meta["cause"] == f"InvalidArgumentError: {cause}"
    assert isinstance(caught.value.__cause__, wmm.InvalidArgumentError)
    assert result.meta["samples"] == 1  # the initial state
    _assert_whole(result)


def test_a_law_raising_mid_run_ends_with_its_last_sample_whole(robot):
    """A controller error at 5 ms: six samples, the last with the state and task values at
    5 ms and the torques of 4 ms."""
    def law(t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        if t >= 0.005:
            raise ValueError("bad gains")
        return np.full(5, t)

    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    result = wmm.simulate(robot, law, q0, np.zeros(5), 0.02, raise_on_failure=False,
                          trajectory=wmm.trajectories.paper_line())
    assert (result.status, result.meta["cause"]) == ("controller-error", "ValueError: bad gains")
    assert result.meta["samples"] == 6 and result.meta["failed_at"] == pytest.approx(0.005)
    _assert_whole(result)
    np.testing.assert_allclose(result.tau[:, 0], [0.0, 0.001, 0.002, 0.003, 0.004, 0.004])
