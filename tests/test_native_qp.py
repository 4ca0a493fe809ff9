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


def _records_at_random_states(robot, rng, law) -> list[dict]:
    """The law's torque in Python and natively at 200 random states, equal to 1e-8 (relative
    to the largest torque); the Python law's record at each."""
    fast = native.NativeController(law)
    records = []
    for i in range(200):
        qp, nu = random_paper_state(rng)
        state = State(robot, paper.q_from_paper(robot, qp), nu)
        t = 0.05 * i
        expected = law.compute(t, state)
        got = fast.torque(state.q, state.nu, t)
        np.testing.assert_allclose(got, expected, rtol=0,
                                   atol=1e-8 * (1 + np.abs(expected).max()))
        records.append(law.observe())
    return records


def test_the_native_torque_is_the_python_torque_at_random_states(robot, rng):
    scenario = scenarios.get("paper-line-limited")
    law = scenario.controller("qp", setup=scenario.setup(robot))
    records = _records_at_random_states(robot, rng, law)
    active = sum(int(record["qp_active_bounds"][0] > 0) for record in records)
    assert active > 50  # most states put a torque at its bound


# --------------------------------------------------------------------------- contact rows
CONTACT_SERIES = ("qp_contact_slack", "qp_traction_bound", "qp_normal_bound")


@pytest.mark.parametrize("options", [
    {},  # paper-line-tip's own rows: min_normal 30 N, traction_mu 0.8 (they bind)
    {"min_normal": 199.0, "effort_limit": 10.0, "traction_mu": None},  # given up (soft)
    {"traction_mu": 0.3, "min_normal": 150.0, "effort_limit": 20.0},  # some given up
])
def test_the_native_torque_with_contact_rows_is_the_python_torque(robot, rng, options):
    scenario = scenarios.get("paper-line-tip")
    setup = scenario.setup(robot)
    law = scenario.controller("qp", setup=setup, **options)
    assert law.native_spec() is not None and not native.runs_in_python(law)
    records = _records_at_random_states(robot, rng, law)
    bound = sum(int(record.get("qp_traction_bound", np.zeros(1)).any()
                    or record.get("qp_normal_bound", np.zeros(1)).any()) for record in records)
    given_up = sum(int(record["qp_contact_slack"] > 0) for record in records)
    assert bound > 50  # the rows bind at many of the states
    if options:
        assert given_up > 50  # and the torque bounds make them give at many
    else:
        assert given_up < 200


def _same_with_contacts(runs: dict) -> None:
    assert runs["native"].meta["backend"] == "native", runs["native"].meta.get("backend_notice")
    _same(runs)
    for name in CONTACT_SERIES:
        a, b = runs["python"].series.get(name), runs["native"].series.get(name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert b.shape == a.shape, name
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-8, err_msg=name)


def test_paper_line_tip_with_contact_rows_is_the_python_run():
    """2 s of paper-line-tip (kp 81, min_normal 30 N, traction_mu 0.8) on the model plant:
    the native law is the Python one, the rows' record included (they part nowhere in the
    whole 10 s run either: 3e-12 N m)."""
    scenario = scenarios.get("paper-line-tip")
    setup = scenario.setup()
    runs = _both(lambda backend: scenario.run("qp", setup=setup, duration=2.0, backend=backend))
    _same_with_contacts(runs)
    assert runs["native"].series["qp_normal_bound"].any()
    assert runs["native"].series["qp_traction_bound"].any()


def test_a_traction_run_on_mujoco_is_the_python_run():
    """The paper's line on MuJoCo (friction 1) with traction_mu 0.8, 1 s: the native loop
    steps MuJoCo and runs the law in C++; the Python loop and law give the same run."""
    pytest.importorskip("mujoco")
    if not native._native.mujoco_compiled():
        pytest.skip("the core was built without MuJoCo's headers")
    scenario = scenarios.get("paper-line")
    setup = scenario.setup()
    runs = _both(lambda backend: scenario.run(
        "qp", setup=setup, duration=1.0, backend=backend, plant="mujoco",
        plant_options={"friction": 1.0}, gains={"traction_mu": 0.8}))
    _same_with_contacts(runs)
    assert runs["native"].series["qp_traction_bound"].any()
    # traction_mu alone holds every contact's normal at 0 or above (the model's forces are
    # the floor's only while all are closed): the record has its floor's rows too
    assert "qp_normal_bound" in runs["native"].series


@pytest.mark.parametrize("field, value, expected", [
    ("contact_map", np.zeros((7, 5)), "contact_map: expected the ground contacts' finite"),
    ("contact_map", np.zeros((6, 6)), "contact_map: expected the ground contacts' finite"),
    ("contact_map", np.full((7, 6), np.nan), "contact_map: expected the ground contacts'"),
    ("contact_map", None, "contact_map: expected the ground contacts' finite"),
    ("traction_mu", 0.0, "traction_mu: expected a positive finite"),
    ("traction_mu", np.inf, "traction_mu: expected a positive finite"),
    ("min_normal", -1.0, "min_normal: expected a finite force >= 0"),
])
def test_the_core_refuses_a_bad_contact_description_naming_it(robot, field, value, expected):
    import dataclasses

    from wmm.exceptions import InvalidArgumentError

    scenario = scenarios.get("paper-line-tip")
    law = scenario.controller("qp", setup=scenario.setup(robot))
    spec = dataclasses.replace(law.native_spec(), **{field: value})
    with pytest.raises(InvalidArgumentError, match=expected):
        native._typed(spec, native._native.LawKind)  # the description alone is fine
        law.native_spec = lambda: spec  # type: ignore[method-assign]
        native.NativeController(law)


def test_a_subclass_of_the_law_runs_in_python(robot):
    class Changed(TaskSpaceQP):
        pass

    law = Changed(robot, trajectories.paper_line())
    assert law.native_spec() is None and native.runs_in_python(law)
