"""The ``qp`` law on the native loop against the Python law (the reference): whole runs, the
record the law keeps, single torques at random states, and the bounds the native run keeps."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_paper_state, shared

import wmm
from controllers.qp import TaskSpaceQP
from wmm import paper, scenarios, trajectories
from wmm.dynamics.state import State
from wmm.io.limit_report import limit_usage
from wmm.model.robots import tiago
from wmm.scenarios.builtin import PAPER_LIMITS
from wmm.sim import native

pytestmark = pytest.mark.skipif(not native.AVAILABLE, reason=native.REASON)

#: The record's series of the law: the native loop records each of them too.
SERIES = ("qp_active_bounds", "qp_torque_bound", "qp_joint_bound", "qp_slack", "qp_solves",
          "qp_torque_clip")


def _both(run) -> dict:
    return {backend: run(backend) for backend in ("python", "native")}


def _same(runs: dict, atol: float = 1e-8) -> None:
    a, b = runs["python"], runs["native"]
    assert a.completed and b.completed, (a.meta.get("cause"), b.meta.get("cause"))
    assert "law_in" not in b.meta  # the law ran in C++, not through the callback
    np.testing.assert_allclose(b.q_pin, a.q_pin, rtol=0, atol=atol)
    np.testing.assert_allclose(b.nu, a.nu, rtol=0, atol=atol)
    np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=atol * (1 + np.abs(a.tau).max()))
    for name in SERIES:
        assert b.series[name].shape == a.series[name].shape, name
        np.testing.assert_allclose(b.series[name], a.series[name], rtol=0, atol=atol,
                                   err_msg=name)


@pytest.fixture(scope=shared("module"))
def limited():
    """paper-line-limited, 13 s, E at priority 0 and C at 1, on both loops."""
    scenario = scenarios.get("paper-line-limited")
    setup = scenario.setup()
    return _both(lambda backend: scenario.run("qp", setup=setup, duration=13.0, backend=backend,
                                              gains={"priorities": {"E": 0, "C": 1}}))


def test_the_limited_line_with_priorities_is_the_python_run(limited):
    _same(limited)
    # the torque bounds did act (so the cascade's levels and the record were exercised)
    assert limited["native"].series["qp_active_bounds"][:, 0].max() >= 1


def test_the_native_run_stays_within_its_torque_bounds(limited):
    run = limited["native"]
    assert np.all(np.abs(run.series["tau_commanded"]) <= np.array(PAPER_LIMITS))


def test_a_run_with_no_bound_active_is_the_python_run(robot):
    setup = scenarios.get("paper-line").setup(robot)
    law = TaskSpaceQP(robot, setup.trajectory, effort_limit=None, position_limits=None,
                      velocity_limits=None)
    runs = _both(lambda backend: wmm.simulate(robot, law, setup.q0, setup.nu0, 2.0, 1e-3,
                                              backend=backend))
    _same(runs)
    assert not runs["native"].series["qp_active_bounds"].any()


@pytest.fixture(scope=shared("module"))
def tiago_robot():
    return tiago()


def test_tiago_limits_is_the_python_run_and_keeps_its_urdf_limits(tiago_robot):
    scenario = scenarios.get("tiago-limits")
    setup = scenario.setup(tiago_robot)
    # 0.3 s: past it, a level blocked by a bound but for a sliver (its residual 7e-9) stops
    # its proximal steps on a cost change below the tolerance, and that answer moves with the
    # inputs' rounding (1e-16 in Hbar gives 1e-6 N m): the loops part there, both right
    _same(_both(lambda backend: scenario.run("qp", setup=setup, duration=0.3, backend=backend)))
    run = scenario.run("qp", setup=setup, duration=2.0, backend="native")
    assert run.completed, run.meta.get("cause")
    for row in limit_usage(tiago_robot, run):
        assert not row.position > 1.0 and not row.velocity > 1.0, row
    assert run.series["qp_active_bounds"][:, 1].max() >= 1  # the joint limits did act
    limits = scenario.controller("qp", setup=setup).torque_limits
    assert np.all(np.abs(run.series["tau_commanded"]) <= limits * (1 + 1e-12))


def test_the_native_torque_is_the_python_torque_at_random_states(robot, rng):
    scenario = scenarios.get("paper-line-limited")
    setup = scenario.setup(robot)
    law = scenario.controller("qp", setup=setup)
    fast = native.NativeController(law)
    active = 0
    for i in range(200):
        qp, nu = random_paper_state(rng)
        state = State(robot, paper.q_from_paper(robot, qp), nu)
        t = 0.05 * i
        expected = law.compute(t, state)
        got = fast.torque(state.q, state.nu, t)
        np.testing.assert_allclose(got, expected, rtol=0,
                                   atol=1e-8 * (1 + np.abs(expected).max()))
        active += int(law.observe()["qp_active_bounds"][0] > 0)
    assert active > 50  # most states put a torque at its bound


def test_a_subclass_of_the_law_runs_in_python(robot):
    class Changed(TaskSpaceQP):
        pass

    law = Changed(robot, trajectories.paper_line())
    assert law.native_spec() is None and native.runs_in_python(law)
