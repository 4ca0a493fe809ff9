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
from wmm import native
from wmm.actuators import Motors
from wmm.cli import main
from wmm.plants import ModelPlant
from wmm.sensors import RobotSensor

PAPER = wmm.scenarios.get("paper-line")
NATIVE = pytest.mark.skipif(not native.AVAILABLE, reason=native.REASON)
BACKENDS = ["python", pytest.param("native", marks=NATIVE)]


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
