"""The MuJoCo plant: a physics the law was not derived from, checked against the model.

MuJoCo's mass matrix and bias forces, projected onto the no-slip velocities, equal the
reduced model's with exactly the inertia the plant adds (wheels, padding); the paper's run
tracks on it; slip, scrub and divergence behave as the documentation says.
"""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner
from conftest import random_paper_state

import wmm
from wmm import paper
from wmm.cli import main
from wmm.sim.plants.mujoco import MuJoCoParameters, MuJoCoPlant

mujoco = pytest.importorskip("mujoco")


def _projection(plant: MuJoCoPlant, q: np.ndarray) -> np.ndarray:
    """T with qvel = T nu at q: the plant's own no-slip initial velocities, column by column."""
    n = plant.robot.nu_size
    columns = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        plant.reset(q, e)
        columns.append(plant.data.qvel.copy())
    return np.column_stack(columns)


def test_mujoco_s_terms_are_the_reduced_model_with_the_added_inertia(robot, rng):
    plant = MuJoCoPlant(robot)
    m, d = plant.model, plant.data
    S = robot.S_matrix
    truth_data = plant.truth.createData()
    added = []
    for _ in range(8):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp, wheel_angles=rng.uniform(-3, 3, 2))
        T = _projection(plant, q)
        plant.reset(q, nu)
        # the reduced model is planar: compare on the level platform (reset sinks and tilts
        # it by a few um and urad, to where its contacts hold it)
        d.qpos[2:7] = 0.0, *pin.Quaternion(pin.rpy.rpyToMatrix(0, 0, np.arctan2(
            q[3], q[2]))).coeffs()[[3, 0, 1, 2]]
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        H_truth = S.T @ pin.crba(plant.truth, truth_data, q) @ S
        np.testing.assert_allclose(T.T @ M @ T, H_truth, atol=1e-9)
        # Bias: T^T (qfrc_bias + M Tdot nu); Tdot nu turns the world velocity of P with omega.
        T_dot_nu = np.zeros(m.nv)
        T_dot_nu[:3] = np.cross([0.0, 0.0, d.qvel[5]], d.qvel[:3])
        h_truth = S.T @ pin.nonLinearEffects(plant.truth, truth_data, q, S @ nu)
        np.testing.assert_allclose(T.T @ (d.qfrc_bias + M @ T_dot_nu), h_truth, atol=1e-9)
        added.append(np.abs(H_truth - paper.reduced_dynamics(robot, q, nu).H).max())
    # What MuJoCo adds is the plant's 1 kg wheels and padding, nothing else: not zero...
    assert min(added) > 1e-3
    assert set(plant.mismatch) == {"wheel_left_joint", "wheel_right_joint", "joint2", "joint3"}
    # ...and exactly the model with those inertias (checked above to 1e-9).


@pytest.mark.parametrize("name, wheel_mass", [("paper", None), ("tiago", 2.5)])
def test_the_mismatch_lists_what_the_plant_s_inertias_add_to_the_model_s(name, wheel_mass):
    """``mismatch`` names, per body, the mass MuJoCo adds or takes away (the 1 kg wheels of
    the paper's massless ones, TIAGo's wheels made 2.5 kg) and the moment added to reach
    ``padding``: the difference of the two models."""
    robot = wmm.paper_robot() if name == "paper" else wmm.tiago()
    plant = MuJoCoPlant(robot, MuJoCoParameters(wheel_mass=wheel_mass))
    listed = {}
    for j in range(1, robot.model.njoints):
        mine, truth = robot.model.inertias[j], plant.truth.inertias[j]
        entry = {}
        if truth.mass != mine.mass:
            entry["mass"] = truth.mass - mine.mass
        if j not in robot.wheel_ids:  # a wheel is a new disc, not a padded body
            moved = np.linalg.eigvalsh(truth.inertia).min() - np.linalg.eigvalsh(
                mine.inertia).min()
            if moved > 0:
                entry["padding"] = pytest.approx(moved, rel=1e-9, abs=1e-15)
        if entry:
            listed[robot.model.names[j]] = entry
    assert {name: {k: v for k, v in values.items() if k != "inertia"}
            for name, values in plant.mismatch.items()} == listed
    wheels = {robot.model.names[j]: robot.model.inertias[j].mass for j in robot.wheel_ids}
    assert {body: values["mass"] for body, values in listed.items() if "mass" in values} == {
        body: (wheel_mass or 1.0) - mass for body, mass in wheels.items()}


@pytest.fixture(scope="module")
def paper_on_mujoco():
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup()
    runs = {}
    # the whole 40 s scenario on one-point wheels; 12 s are enough to see the scrub
    for name, options, duration in (("sphere", {}, 40.0), ("wide", {"wheel_width": 0.04}, 12.0)):
        runs[name] = wmm.simulate(setup.robot, scenario.controller(setup=setup), setup.q0,
                                  setup.nu0, duration, 1e-3, plant=MuJoCoPlant(setup.robot,
                                                                                **options))
    return runs


def test_the_paper_run_tracks_on_mujoco(paper_on_mujoco):
    result = paper_on_mujoco["sphere"]
    late = result.t >= 10.0
    assert result.completed
    assert np.abs(result.error[late, :3]).max() < 1e-4  # observed 2.1e-5 m
    assert np.abs(result.error[late, 3:]).max() < 1e-4  # observed 2.1e-5 m
    assert np.abs(result.slip_lateral[late]).max() < 1e-4  # observed 3.5e-6 m/s
    assert np.abs(result.slip_longitudinal[late]).max() < 1e-4
    # Slip there is, at the start (the caster carries half the weight; traction is short).
    assert np.abs(result.slip_longitudinal).max() > 1e-2
    # Contact forces carry the weight; the true end effector is where the record says.
    weight = sum(i.mass for i in result_model_inertias()) * 9.81
    np.testing.assert_allclose(result.contact_normal[-1].sum(), weight, rtol=1e-3)
    assert np.abs(result.ee_world[late] - result.x[late, :3]).max() < 1e-5  # sink, tilt
    assert result.tilt[late].max() < 1e-4


def result_model_inertias():
    return MuJoCoPlant(wmm.paper_robot()).truth.inertias


def test_a_wide_wheel_scrubs_and_the_platform_error_grows(paper_on_mujoco):
    """Two contact points 40 mm apart add yaw friction the model does not have."""
    narrow, wide = paper_on_mujoco["sphere"], paper_on_mujoco["wide"]
    window = lambda result: (result.t >= 10.0) & (result.t <= 12.0)  # noqa: E731 - the same
    c_narrow = np.abs(narrow.error[window(narrow), 3:]).max()
    c_wide = np.abs(wide.error[window(wide), 3:]).max()
    assert c_wide > 1e-2  # observed 5.7e-2 m: centimetres off the line
    assert c_wide > 300 * c_narrow


def test_an_unstable_setting_ends_as_diverged_not_as_a_silent_reset(robot, tmp_path,
                                                                   monkeypatch):
    monkeypatch.chdir(tmp_path)
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup(robot)
    plant = MuJoCoPlant(robot, friction=0.3, wheel_mass=0.1)
    result = wmm.simulate(robot, scenario.controller(setup=setup), setup.q0, setup.nu0, 5.0,
                          plant=plant, raise_on_failure=False)
    assert result.status == "diverged" and 1 < result.t.size < 5001
    assert np.all(np.isfinite(result.q_pin))
    result.save(tmp_path / "unstable", plots=False)
    assert wmm.Result.load(tmp_path / "unstable").t.size == result.t.size
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_mujoco_s_bad_acceleration_warning_ends_the_run(robot, tmp_path, monkeypatch):
    """Torques so large MuJoCo rejects the acceleration: diverged, named, not reset."""
    monkeypatch.chdir(tmp_path)
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    no_ceiling = wmm.DivergenceLimits(max_torque=1e300, max_rate=1e300, max_distance=1e300)
    result = wmm.simulate(robot, lambda t, q, nu: np.full(5, 1e13), q0, np.zeros(5), 1.0,
                          plant=MuJoCoPlant(robot), divergence=no_ceiling,
                          raise_on_failure=False)
    assert result.status == "diverged"
    assert "MuJoCo reported a bad value" in result.meta["cause"]
    assert "CTRL" in result.meta["cause"]
    assert result.t.size < 10
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_tiago_tracks_its_line_on_mujoco():
    scenario = wmm.scenarios.get("tiago-line")
    setup = scenario.setup()
    result = wmm.simulate(setup.robot, scenario.controller(setup=setup), setup.q0, setup.nu0,
                          12.0, plant=MuJoCoPlant(setup.robot))
    late = result.t >= 10.0
    assert result.completed
    assert np.abs(result.error[late]).max() < 1e-4  # observed 4.6e-6
    assert result.contact_normal.shape[1] == 6  # two wheels, four casters
    assert result.contact_normal_model.shape == result.contact_normal.shape
    assert result.contact_longitudinal.shape == result.contact_lateral_model.shape == (
        result.t.size, 2)
    assert np.abs(result.slip_lateral[late]).max() < 1e-4


@pytest.mark.parametrize("field, value", [
    ("friction", 0.0), ("friction", np.nan), ("wheel_mass", -1.0), ("substeps", 0),
    ("substeps", 1.5), ("padding", 0.0), ("integrator", "leapfrog"), ("wheel_width", -0.01),
    ("solref", (0.005, 0.0)), ("cone", "conical"), ("cone", None),
])
def test_bad_mujoco_parameters_are_named(field, value):
    with pytest.raises(wmm.InvalidArgumentError, match=f"MuJoCoParameters.{field}"):
        MuJoCoParameters(**{field: value})


def test_the_cli_runs_the_mujoco_plant(tmp_path):
    result = CliRunner().invoke(main, ["simulate", "--plant", "mujoco", "--duration", "1",
                                       "--no-progress", "--friction", "0.9",
                                       "--out", str(tmp_path / "m")])
    assert result.exit_code == 0, result.output
    assert "plant mujoco" in result.output and "lateral of P" in result.output
    assert (tmp_path / "m" / "slip.png").stat().st_size > 10_000
    assert (tmp_path / "m" / "contacts.png").stat().st_size > 10_000
    loaded = wmm.Result.load(tmp_path / "m")
    assert loaded.meta["plant"] == "MuJoCoPlant" and loaded.meta["mujoco"]["friction"] == 0.9
    assert loaded.slip_longitudinal.shape == (1001, 2)
    html = CliRunner().invoke(main, ["animate", str(tmp_path / "m"), "--html",
                                     str(tmp_path / "m.html"), "--fps", "5"])
    assert html.exit_code == 0, html.output
    wrong = CliRunner().invoke(main, ["simulate", "--friction", "0.5", "--out",
                                      str(tmp_path / "x")])
    assert wrong.exit_code == 2 and "add --plant mujoco" in wrong.output


def test_without_mujoco_the_cli_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    result = CliRunner().invoke(main, ["simulate", "--plant", "mujoco", "--duration", "0.1",
                                       "--out", str(tmp_path / "x")])
    assert result.exit_code == 2 and "pip install 'wmm[mujoco]'" in result.output


def test_the_cli_runs_tiago_on_mujoco_with_its_wheel_mass(tmp_path):
    result = CliRunner().invoke(main, ["simulate", "--robot", "tiago", "--plant", "mujoco",
                                       "--wheel-mass", "1.5", "--duration", "0.5", "--no-plots",
                                       "--no-progress", "--out", str(tmp_path / "t")])
    assert result.exit_code == 0, result.output
    assert "plant mujoco" in result.output and "lateral of P" in result.output
    loaded = wmm.Result.load(tmp_path / "t")
    assert loaded.meta["scenario"] == "tiago-line" and loaded.meta["mujoco"]["wheel_mass"] == 1.5
    assert loaded.contact_normal.shape == (501, 6) and loaded.status == "completed"


def test_a_wheel_without_a_radius_is_named(monkeypatch):
    """Loading refuses such a wheel first; the plant checks again, naming the joint."""
    robot = wmm.paper_robot()
    monkeypatch.setattr(robot, "wheel_radius", (0.1, float("nan")))
    with pytest.raises(wmm.RobotDescriptionError, match="'wheel_right_joint' has no radius"):
        MuJoCoPlant(robot)


def test_perturbations_act_on_the_mujoco_plant_as_on_the_model():
    """An unknown 0.25 kg payload, 20 N m motors and position noise, on MuJoCo: computed
    torque sags about 0.49 m as on the model plant, the observer holds E, and the motors
    never give more than their limit."""
    from wmm.sim.mismatch import Mismatch, Payload
    from wmm.sim.perturbations import Perturbations

    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup()
    perturbed = Perturbations(Mismatch(payload=Payload(0.25)), effort_limit=20.0,
                              position_noise=1e-5, seed=3)
    runs = {law: scenario.run(law, perturbed, "mujoco", None, 8.0, setup=setup)
            for law in ("computed-torque", "observer")}
    late = {law: np.abs(r.error[r.t >= 6.0, :3]).max() for law, r in runs.items()}
    assert 0.45 < late["computed-torque"] < 0.53  # observed 0.49 m, as on the model plant
    assert late["observer"] < 2e-4  # observed 4.3e-5 m
    for result in runs.values():
        assert result.completed and result.meta["plant"] == "MuJoCoPlant"
        assert np.abs(result.tau).max() <= 20.0 and result.meta["motors"]["saturation_time"] > 0
        assert result.meta["perturbations"]["mismatch"]["payload"]["mass"] == 0.25


def test_the_cone_is_mujoco_s(robot):
    assert MuJoCoPlant(robot).model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert MuJoCoPlant(robot, cone="elliptic").model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def _normals_of(plant: MuJoCoPlant, data) -> np.ndarray:
    """The floor's push on each of the plant's contact geoms, read from ``data``."""
    names = [plant.model.geom(i).name for i in range(plant.model.ngeom)]
    order = [f"wheel_{plant.robot.model.names[j]}" for j in plant.robot.wheel_ids[::-1]]
    order += sorted((n for n in names if n.startswith("caster_")), key=lambda n: int(n[7:]))
    normals = np.zeros(len(order))
    force = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        other = names[contact.geom[1]] if names[contact.geom[0]] == "floor" else \
            names[contact.geom[0]]
        mujoco.mj_contactForce(plant.model, data, i, force)
        normals[order.index(other)] += force[0]
    return normals


def test_observe_reads_the_contacts_at_the_state_it_reports(robot):
    """Not at the start of the last substep (half a millisecond before): MuJoCo's own forces
    at the reported state, under the torque it holds, and the simulation is unchanged."""
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    plants = MuJoCoPlant(robot), MuJoCoPlant(robot)
    tau = np.array([2.0, -1.0, 0.0, 30.0, 5.0])
    for plant in plants:
        plant.reset(q0, np.zeros(5))
    for _ in range(4):  # the contacts still settle: their forces change fast
        for plant in plants:
            plant.step(tau, 1e-3)
        observed = plants[0].observe()
        data = mujoco.MjData(plants[0].model)
        data.qpos[:], data.qvel[:], data.ctrl[:] = (plants[0].data.qpos, plants[0].data.qvel,
                                                    plants[0].data.ctrl)
        mujoco.mj_forward(plants[0].model, data)
        np.testing.assert_allclose(observed["contact_normal"], _normals_of(plants[0], data),
                                   rtol=1e-6)
    np.testing.assert_array_equal(plants[0].data.qpos, plants[1].data.qpos)
    np.testing.assert_array_equal(plants[0].data.qvel, plants[1].data.qvel)


def test_a_robot_without_casters_runs_without_the_model_s_contact_forces(robot):
    from wmm.model.robot import MobileManipulator

    bare = MobileManipulator(robot.source_model(), ee_frame=robot.ee_frame,
                             wheels=("wheel_left_joint", "wheel_right_joint"), d=robot.d,
                             wheel_radius=robot.wheel_radius)
    plant = MuJoCoPlant(bare)
    assert plant.contacts is None
    plant.reset(paper.q_from_paper(bare, wmm.scenarios.PAPER_QP0), np.zeros(5))
    observed = plant.observe()
    assert observed["contact_normal"].shape == (2,) and "contact_normal_model" not in observed


@pytest.mark.parametrize("name", ["paper", "tiago"])
def test_the_plant_starts_resting_on_its_contacts(robot, name):
    """Reset puts the platform as deep in the floor, and as tilted, as its weight sinks it:
    under the torques that hold the robot still (RNEA at rest on MuJoCo's inertias) MuJoCo's
    normals carry its weight from the first step and are the model's to 0.5 N, the platform
    neither sinks nor rises nor tilts further (from a few urad), and it reports the state it
    was given. Started touching but not sunk, the normals are 0 and the platform falls into
    the floor over the first steps."""
    from wmm.dynamics import State, terms
    from wmm.model.robots import tiago

    if name == "tiago":
        robot = tiago()
        scenario = wmm.scenarios.get("tiago-line")
        q0 = paper.q_from_paper(robot, scenario.initial(robot))
    else:
        q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    q0 = np.array(q0)
    q0[2:4] = np.cos(0.7), np.sin(0.7)  # any heading
    plant = MuJoCoPlant(robot)
    plant.reset(q0, np.zeros(robot.nu_size))
    np.testing.assert_allclose(plant.q, q0, rtol=0, atol=1e-12)
    hold = terms.bias(State(plant.truth_robot, plant.q, plant.nu))
    height, tilt = plant.data.qpos[2], float(plant.observe()["tilt"])  # a few urad
    weight = float(np.sum(plant.model.body_mass)) * 9.81
    for step in range(20):
        plant.step(hold, 1e-3)
        if step in (0, 19):  # the first step, and later
            observed = plant.observe()
            assert observed["contact_normal"].sum() == pytest.approx(weight, rel=1e-4)
            np.testing.assert_allclose(observed["contact_normal"],
                                       observed["contact_normal_model"], rtol=0, atol=0.5)
            assert abs(plant.data.qpos[2] - height) < 1e-8
            assert abs(float(observed["tilt"]) - tilt) < 1e-8
            assert np.abs(observed["slip_longitudinal"]).max() < 1e-5


def test_the_plant_s_clock_is_k_dt_after_k_steps_as_the_model_plant_s(robot):
    """The time a step hands the wrenches (and a caller reading ``plant.t``) is ``k dt``
    after ``k`` steps, not a running sum: the model plant's clock, sample for sample."""
    from wmm.sim.plants import ModelPlant

    q0 = paper.q_from_paper(robot, np.array(paper.PAPER_QP0))
    plants = [MuJoCoPlant(robot), ModelPlant(robot)]
    tau = np.zeros(robot.nu_size)
    for plant in plants:
        plant.reset(q0, np.zeros(robot.nu_size))
        for _ in range(7):
            plant.step(tau, 0.1)
    assert [(p.t, p.steps) for p in plants] == [(7 * 0.1, 7)] * 2
    assert plants[0].t != sum([0.1] * 7)  # 7 x 0.1 is 0.7000000000000001, the sum 0.7
