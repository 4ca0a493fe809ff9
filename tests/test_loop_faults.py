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

import wmm
from wmm import native

PAPER = wmm.scenarios.get("paper-line")
NATIVE = pytest.mark.skipif(not native.AVAILABLE, reason=native.REASON)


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
