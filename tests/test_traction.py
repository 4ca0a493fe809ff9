"""The ``qp`` law's contact rows (``traction_mu``, ``min_normal``), each claim against an
independent reference: the unconstrained law, scipy's SLSQP on the forces RNEA gives
(:func:`wmm.dynamics.contacts.contact_forces`, not the law's linear map), and MuJoCo's slip,
normal forces and tilt."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import random_paper_state
from scipy.optimize import minimize

import wmm
from controllers.qp import TaskSpaceQP
from wmm import paper, scenarios, trajectories
from wmm.dynamics import terms
from wmm.dynamics.contacts import contact_forces
from wmm.dynamics.state import State
from wmm.exceptions import InvalidArgumentError
from wmm.model.robot import MobileManipulator

UNBOUNDED = dict(effort_limit=None, position_limits=None, velocity_limits=None)


# --------------------------------------------------------------------------- inactive rows
def test_with_the_contact_rows_inactive_the_law_is_the_unconstrained_qp_law():
    """TIAGo's line (a slow reference from rest): the rows never bind, the torques are the
    unconstrained law's to 1e-8 and the record says nothing was active."""
    scenario = scenarios.get("tiago-line")
    plain = scenario.run("qp", duration=0.5)
    held = scenario.run("qp", duration=0.5, gains={"traction_mu": 0.5, "min_normal": 5.0})
    assert plain.completed and held.completed
    scale = np.abs(plain.tau).max()
    np.testing.assert_allclose(held.tau, plain.tau, rtol=0, atol=1e-8 * scale)
    assert not held.series["qp_traction_bound"].any()
    assert not held.series["qp_normal_bound"].any()
    assert np.all(held.series["qp_contact_slack"] == 0.0)
    assert "qp_traction_bound" not in plain.series
    # The native qp law has the rows too: where the native loop runs, the law runs in C++
    assert held.meta["backend"] == "python" or "law_in" not in held.meta


# --------------------------------------------------------------------------- against SLSQP
def _forces(state: State, x: np.ndarray) -> np.ndarray:
    f = contact_forces(state, x)  # one RNEA pass at (q, S nu, S x): not the law's map
    return np.concatenate((f.longitudinal, f.lateral, f.normal))


@pytest.mark.parametrize("seed", range(6))
def test_the_constrained_step_is_scipy_slsqp_on_the_rnea_forces(robot, seed):
    """One level (E and C, square): the law's x minimizes |J x - r|^2 under the pyramids and
    the normal floors; SLSQP solves the same problem with the forces from RNEA."""
    rng = np.random.default_rng(seed)
    mu, floor = 0.4, 60.0
    for _ in range(200):
        qp0, nu = random_paper_state(rng)
        nu *= 0.2
        q = paper.q_from_paper(robot, qp0)
        state = State(robot, q, nu)
        law = TaskSpaceQP(robot, trajectories.paper_line(), kp=100.0, kd=20.0,
                          traction_mu=mu, min_normal=floor, **UNBOUNDED)
        t = float(rng.uniform(0.0, 10.0))
        tau = law.compute(t, state)
        outcome = law._outcome
        if outcome.active_contact.any() and not outcome.contact_slack.any():
            break  # a state where the rows bind and can be met
    else:
        pytest.fail("no state with a binding, feasible contact row")
    (level,) = law.task_levels(t, State(robot, q, nu))
    J, r = level.jacobian, level.target
    face = mu / math.sqrt(2.0)

    def rows(x: np.ndarray) -> np.ndarray:
        f = _forces(State(robot, q, nu), x)  # [long R, long L, lat R, lat L, N R, N L, N c]
        cone = face * np.tile(f[4:6], 4) - np.concatenate((f[:4], -f[:4]))
        return np.concatenate((cone, f[4:] - floor))

    scale = 1.0 + float(r @ r)  # a well-scaled problem for SLSQP: cost O(1), rows O(1)
    best = minimize(lambda x: 0.5 * float(np.sum((J @ x - r) ** 2)) / scale,
                    np.zeros(robot.nu_size), jac=lambda x: J.T @ (J @ x - r) / scale,
                    method="SLSQP", constraints=[{"type": "ineq",
                                                  "fun": lambda x: rows(x) / floor}],
                    options={"ftol": 1e-15, "maxiter": 1000})
    assert best.success, best.message
    assert rows(best.x).min() > -1e-6
    np.testing.assert_allclose(outcome.nudot, best.x, rtol=0,
                               atol=1e-5 * (1.0 + np.abs(best.x).max()))
    assert rows(outcome.nudot).min() > -1e-7 * floor  # the law's x meets the RNEA forces
    assert np.isfinite(tau).all()


def test_rows_no_torque_can_meet_are_given_up_by_the_least_amount_without_raising(robot):
    """Motors of 10 N m and a floor of 199 N per contact (598 N of weight on three contacts): the
    law answers, records the slack and the normals it gave up; the violation is the least:
    SLSQP on |min(N - floor, 0)|^2 under the torque bounds finds no less."""
    qp0 = np.array(paper.PAPER_QP0)
    state = State(robot, paper.q_from_paper(robot, qp0), np.zeros(robot.nu_size))
    law = TaskSpaceQP(robot, trajectories.paper_line(), min_normal=199.0, effort_limit=10.0,
                      position_limits=None, velocity_limits=None)
    tau = law.compute(0.0, state)
    record = law.observe()
    assert np.isfinite(tau).all() and np.abs(tau).max() <= 10.0 + 1e-9
    assert record["qp_normal_bound"].any()
    slack = float(record["qp_contact_slack"])
    fresh = State(robot, state.q, state.nu)
    H, h = terms.mass_matrix(fresh), terms.bias(fresh)

    def shortfall(x: np.ndarray) -> float:
        return float(np.sum(np.minimum(_forces(fresh, x)[4:] - 199.0, 0.0) ** 2)) / 1e4

    least = minimize(shortfall, np.zeros(robot.nu_size), method="SLSQP",
                     constraints=[{"type": "ineq", "fun": lambda x: 10.0 - (H @ x + h)},
                                  {"type": "ineq", "fun": lambda x: 10.0 + (H @ x + h)}],
                     options={"ftol": 1e-15, "maxiter": 1000})
    assert least.success, least.message
    assert slack > 1.0
    assert slack == pytest.approx(math.sqrt(least.fun * 1e4), rel=1e-4)


# --------------------------------------------------------------------------- on MuJoCo
pytest.importorskip("mujoco")


def test_traction_keeps_the_wheels_from_slipping_and_the_end_effector_converges():
    """The paper's line on MuJoCo at friction 1, 10 s: computed torque slips at 0.53 m/s in
    its first 20 ms; qp with traction_mu 0.8 stays below 0.03 m/s over the whole run, its
    first step included (observed 5e-4 m/s; 0.095 m/s in the first 1 ms when the plant
    started touching the floor but not sunk into it, carrying nothing), and tracks E to
    1e-4 m after 10 s."""
    scenario = scenarios.get("paper-line")
    options = {"friction": 1.0}
    computed = scenario.run("computed-torque", plant="mujoco", plant_options=options,
                            duration=0.1)
    held = scenario.run("qp", plant="mujoco", plant_options=options, duration=10.0,
                        gains={"traction_mu": 0.8})
    assert computed.completed and held.completed
    assert np.abs(computed.series["slip_longitudinal"]).max() > 0.4
    assert np.abs(held.series["slip_longitudinal"]).max() < 0.03
    assert held.series["qp_traction_bound"].any()  # it was the rows that held them
    assert np.linalg.norm(held.error[-1, :3]) < 1e-4


def test_traction_on_a_slippery_floor_keeps_every_contact_closed_and_the_wheels_rolling():
    """Friction 0.3, traction_mu 0.24, 1 s: the traction rows bind from the start, and near
    0.6 s the law would load its wheels by swinging the arm back, asking the caster to pull
    the floor (a negative normal); MuJoCo's caster lifts instead, the platform pitches onto
    its wheels, the model's wheel loads are no longer MuJoCo's and the left wheel slips
    (0.21 m/s at 0.93 s). With the casters' N >= 0 (the traction rows' own normal floor),
    the model's wheel forces are MuJoCo's to 1 N over the whole run and the wheels roll."""
    held = scenarios.get("paper-line").run("qp", plant="mujoco", duration=1.0,
                                           plant_options={"friction": 0.3},
                                           gains={"traction_mu": 0.24})
    assert held.completed
    s = held.series
    assert s["qp_traction_bound"].all(axis=1)[:500].all()  # both wheels at a face to 0.5 s
    gap = np.abs(s["contact_longitudinal_model"] - s["contact_longitudinal"]).max()
    assert gap < 1.0  # observed 0.06 N (41 N without the caster's floor)
    assert np.abs(s["slip_longitudinal"]).max() < 0.03  # observed 1.5e-4 m/s
    assert "qp_normal_bound" in s  # the record shows the floor the rows hold, 0 N here


@pytest.mark.parametrize("name, duration, lowest", [
    # paper-line-tip (kp 81, kd 18): computed torque lifts the robot off its contacts (a
    # normal at 0 from 1 ms, tilt past 1 degree at 46 ms); qp with min_normal 30 N keeps
    # every MuJoCo normal above 25 N from t = 0 (observed 29.2 N: the floor, less the drift
    # of the held torque inside a period); slip observed 1e-4 m/s
    ("paper-line-tip", 0.2, 25.0),
    # tiago-tip (3 kg known payload, the gripper asked 0.5 m down and left, kp 256, kd 32):
    # computed torque lifts a contact (a normal at 0 from 1 ms) and tips the robot (past 1
    # degree at 0.143 s, 10.9 degrees at 0.5 s); qp with min_normal 20 N, traction_mu 0.8
    # and the floor's contact stiffness keeps every MuJoCo normal above 12 N (observed
    # 16.7 N at 0.22 s: the floor less what the model misses); slip observed 1.4e-4 m/s.
    # With uniform stiffness a normal reaches 0 at 0.42 s.
    ("tiago-tip", 0.5, 12.0),
])
def test_min_normal_keeps_the_contacts_that_computed_torque_lifts(name, duration, lowest):
    """On MuJoCo: computed torque lifts a contact and tilts the robot past 1 degree; qp's
    contact rows keep every normal above ``lowest`` [N] and the tilt below 0.01 degree
    (observed 2e-4), on the native loop."""
    scenario = scenarios.get(name)
    computed = scenario.run("computed-torque", plant="mujoco", duration=duration)
    held = scenario.run("qp", plant="mujoco", duration=duration)
    assert computed.completed and held.completed
    assert computed.series["contact_normal"].min() == 0.0
    assert math.degrees(np.nanmax(computed.series["tilt"])) > 1.0
    assert held.series["contact_normal"].min() > lowest
    assert math.degrees(np.nanmax(held.series["tilt"])) < 0.01
    assert held.series["qp_normal_bound"].any()  # it was the floor that held them
    assert np.abs(held.series["slip_longitudinal"]).max() < 0.03
    assert held.meta["backend"] == "native"


def test_tiago_tips_contact_stiffness_is_the_mujoco_floors():
    """The scenario's stiffness ratios are the MuJoCo plant's, read from its soft contacts."""
    from wmm.scenarios.builtin import TIAGO_CONTACT_STIFFNESS
    from wmm.sim.plants.mujoco import MuJoCoPlant

    robot = scenarios.get("tiago-tip").setup().robot
    kappa = MuJoCoPlant(robot).contacts.stiffness
    np.testing.assert_allclose(TIAGO_CONTACT_STIFFNESS, kappa / kappa.max(), rtol=2e-3)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("name, value, expected", [
    ("traction_mu", 0.0, "traction_mu: expected a positive finite"),
    ("traction_mu", -0.5, "traction_mu: expected a positive finite"),
    ("traction_mu", math.inf, "traction_mu: expected a positive finite"),
    ("traction_mu", math.nan, "traction_mu: expected a positive finite"),
    ("traction_mu", "0.8", "traction_mu: expected a positive finite"),
    ("traction_mu", True, "traction_mu: expected a positive finite"),
    ("min_normal", -1.0, "min_normal: expected a finite force >= 0"),
    ("min_normal", math.inf, "min_normal: expected a finite force >= 0"),
])
def test_bad_contact_parameters_are_refused_naming_them(robot, name, value, expected):
    with pytest.raises(InvalidArgumentError, match=expected):
        TaskSpaceQP(robot, trajectories.paper_line(), **{name: value})


@pytest.mark.parametrize("value", [(1.0, 1.0), (1.0, 1.0, -1.0), (1.0, math.nan, 1.0), "soft"])
def test_a_bad_contact_stiffness_is_refused_naming_it(robot, value):
    with pytest.raises(InvalidArgumentError, match=r"contact_stiffness: expected 3 positive"):
        TaskSpaceQP(robot, trajectories.paper_line(), min_normal=10.0, contact_stiffness=value)
    with pytest.raises(InvalidArgumentError, match=r"contact_stiffness: .*give traction_mu"):
        TaskSpaceQP(robot, trajectories.paper_line(), contact_stiffness=(1.0, 1.0, 1.0))


def test_a_robot_without_casters_is_refused_naming_the_links_searched(robot):
    bare = MobileManipulator(robot.source_model(), ee_frame=robot.ee_frame,
                             wheels=("wheel_left_joint", "wheel_right_joint"), d=robot.d,
                             wheel_radius=robot.wheel_radius)
    TaskSpaceQP(bare, trajectories.paper_line())  # without the rows it needs none
    with pytest.raises(InvalidArgumentError, match=r"min_normal: the law needs the robot's "
                       r"ground contacts.*no collision or visual geometry.*<sphere"):
        TaskSpaceQP(bare, trajectories.paper_line(), min_normal=10.0)


def test_the_cli_and_the_study_axes_take_the_contact_rows(tmp_path):
    from click.testing import CliRunner

    from wmm.cli import main
    from wmm.studies.spec import study_axis

    args = ["simulate", "--controller", "qp", "--duration", "0.05", "--no-progress",
            "--no-plots", "--out", str(tmp_path / "run"), "--traction-mu", "0.3",
            "--min-normal", "5"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "qp: time at a contact bound [s]: traction right wheel" in result.output
    stored = wmm.Result.load(tmp_path / "run")
    assert stored.meta["controller_parameters"]["traction_mu"] == 0.3
    assert stored.meta["controller_parameters"]["min_normal"] == 5.0
    bad = CliRunner().invoke(main, [*args[:-4], "--traction-mu", "0"])
    assert bad.exit_code == 2 and "--traction-mu" in bad.output
    axis = study_axis("traction_mu", ("computed-torque", "qp"))
    assert axis is not None and axis.controllers == ("qp",) and axis.units == "-"
    assert axis.check(0.0) is not None and axis.check(0.8) is None
    axis = study_axis("min_normal", ("qp",))
    assert axis is not None and axis.check(-1.0) is not None and axis.units == "N"
