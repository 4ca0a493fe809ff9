"""Ground contact forces from the reduced model, against statics, centroidal dynamics, the
wheels' own equations and MuJoCo's contacts.

The references are independent of the code under test: the weight and the centre of mass
(``pin.centerOfMass``) for the loads at rest, the rate of the centroidal momentum for the
total ground wrench in motion, the wheel rows of the full model for the longitudinal forces,
a least-squares or KKT solve for the shared loads, and MuJoCo's contact forces on its lines.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wmm
from wmm import paper
from wmm.dynamics import State, terms
from wmm.dynamics.contacts import (
    LATERAL,
    LONGITUDINAL,
    NORMAL,
    contact_force_map,
    contact_forces,
    ground_wrench_map,
)
from wmm.io.figures import cone_usage
from wmm.model.contacts import find_casters, ground_contacts
from wmm.model.robot import MobileManipulator
from wmm.model.robots import tiago


@pytest.fixture(scope="module")
def robots() -> dict[str, MobileManipulator]:
    return {"paper": wmm.paper_robot(), "tiago": tiago()}


def _random_state(robot: MobileManipulator, rng: np.random.Generator) -> State:
    lower = np.maximum(robot.model.lowerPositionLimit, -3.0)
    upper = np.minimum(robot.model.upperPositionLimit, 3.0)
    q = pin.randomConfiguration(robot.model, lower, upper)
    return State(robot, q, rng.uniform(-1.5, 1.5, robot.nu_size))


def _platform_point(state: State, point: np.ndarray) -> np.ndarray:
    """A world point in the platform frame at P."""
    placement = state.kinematics_data.oMi[1]
    return placement.rotation.T @ (point - placement.translation)


# --------------------------------------------------------------------------- the contacts
def test_the_contacts_are_the_wheels_and_the_casters_of_the_geometry(robots):
    contacts = ground_contacts(robots["paper"])
    assert contacts.names == ("right wheel", "left wheel", "caster_link_0")
    np.testing.assert_array_equal(contacts.points, [[0.0, -0.3], [0.0, 0.3], [0.6, 0.0]])
    contacts = ground_contacts(robots["tiago"])
    assert contacts.size == 6 and contacts.names[2].startswith("caster_back_left")
    np.testing.assert_allclose(contacts.points[2:], [[-0.1895, 0.102], [-0.1895, -0.102],
                                                     [0.1535, 0.102], [0.1535, -0.102]])
    np.testing.assert_allclose(contacts.points[:2], [[0.0, -0.2022], [0.0, 0.2022]])
    # one search for the plant and the model
    assert [c[:2] for c in find_casters(robots["tiago"])] == [tuple(p) for p in
                                                              contacts.points[2:]]
    assert ground_contacts(robots["tiago"]) is contacts  # once per robot


def _without_casters(robot: MobileManipulator, keep_geometry: bool) -> MobileManipulator:
    visual = None
    if keep_geometry:
        visual = robot.visual_model.copy()
        visual.removeGeometryObject("caster_link_0")
    return MobileManipulator(robot.source_model(), ee_frame=robot.ee_frame,
                             wheels=("wheel_left_joint", "wheel_right_joint"), d=robot.d,
                             wheel_radius=robot.wheel_radius, visual_model=visual)


@pytest.mark.parametrize("keep_geometry, searched", [
    (True, "searched the visual geometry of the links fixed to the platform: base_link"),
    (False, "the robot has no collision or visual geometry to search")])
def test_a_robot_without_casters_is_refused_naming_where_they_were_looked_for(
        robots, keep_geometry, searched):
    robot = _without_casters(robots["paper"], keep_geometry)
    with pytest.raises(wmm.RobotDescriptionError, match="all on one line") as raised:
        ground_contacts(robot)
    message = str(raised.value)
    assert searched in message and "<sphere radius=" in message and "casters=(" in message
    with pytest.raises(wmm.RobotDescriptionError, match="ground contacts"):
        contact_forces(State(robot, robot.q_neutral(), np.zeros(5)), np.zeros(5))
    # given casters serve instead
    contacts = ground_contacts(robot, casters=((0.6, 0.0, 0.05),))
    assert contacts.names[2] == "caster 0"


@pytest.mark.parametrize("kwargs, match", [
    ({"stiffness": (1.0, 1.0)}, "stiffness: expected 3 positive"),
    ({"stiffness": (1.0, 0.0, 1.0)}, "stiffness: expected 3 positive"),
    ({"stiffness": "stiff"}, "stiffness: expected 3 positive"),
    ({"casters": ((0.6, 0.0),)}, "casters: expected a sequence of"),
    ({"casters": ((0.6, 0.0, -0.05),)}, "casters: expected a sequence of"),
    ({"casters": "caster"}, "casters: expected a sequence of"),
])
def test_bad_contact_arguments_are_named(robots, kwargs, match):
    with pytest.raises(wmm.InvalidArgumentError, match=match):
        ground_contacts(robots["paper"], **kwargs)


def test_bad_force_arguments_are_named(robots):
    robot = robots["paper"]
    state = State(robot, robot.q_neutral(), np.zeros(5))
    for kwargs in ({}, {"nudot": np.zeros(5), "tau": np.zeros(5)}):
        with pytest.raises(wmm.InvalidArgumentError, match="nudot or the torque tau"):
            contact_forces(state, **kwargs)
    with pytest.raises(wmm.InvalidArgumentError, match=r"nudot: expected shape \(5,\)"):
        contact_forces(state, np.zeros(4))
    with pytest.raises(wmm.InvalidArgumentError, match="contacts: expected a GroundContacts"):
        contact_force_map(state, contacts="floor")


# --------------------------------------------------------------------------- statics
@pytest.mark.parametrize("name", ["paper", "tiago"])
def test_at_rest_the_normals_carry_the_weight_at_the_centre_of_mass(robots, rng, name):
    robot = robots[name]
    contacts = ground_contacts(robot)
    for _ in range(5):
        moving = _random_state(robot, rng)
        state = State(robot, moving.q, np.zeros(robot.nu_size))
        forces = contact_forces(state, np.zeros(robot.nu_size))
        data = robot.model.createData()
        com = _platform_point(state, pin.centerOfMass(robot.model, data, state.q))
        weight = -pin.computeTotalMass(robot.model) * robot.model.gravity.linear[2]
        N = forces.normal
        assert N.sum() == pytest.approx(weight, rel=1e-12)
        # moments about P: the loads' moment is the weight's, at the centre of mass
        assert (contacts.points[:, 0] @ N) == pytest.approx(weight * com[0], abs=1e-9)
        assert (contacts.points[:, 1] @ N) == pytest.approx(weight * com[1], abs=1e-9)
        np.testing.assert_allclose(forces.longitudinal, 0.0, atol=1e-9)
        np.testing.assert_allclose(forces.lateral, 0.0, atol=1e-9)
        if name == "paper":  # three contacts: by hand, caster at (x_c, 0), wheels at y = -+b
            x_c, b = contacts.points[2, 0], robot.half_track
            caster = weight * com[0] / x_c
            left = 0.5 * (weight - caster) + 0.5 * weight * com[1] / b
            np.testing.assert_allclose(N, [weight - caster - left, left, caster], rtol=1e-12)


def test_more_than_three_contacts_share_the_load_by_their_stiffness(robots, rng):
    robot = robots["tiago"]
    state = _random_state(robot, rng)
    nudot = rng.normal(size=robot.nu_size)
    uniform = contact_forces(state, nudot)
    W = uniform.wrench
    support = ground_contacts(robot).support
    least_norm = np.linalg.lstsq(support, W[[2, 3, 4]], rcond=None)[0]
    np.testing.assert_allclose(uniform.normal, least_norm, rtol=1e-10)
    kappa = np.array([1.0, 1.5, 2.0, 2.0, 3.0, 0.5]) * 1e8
    stiff = contact_forces(state, nudot, contacts=ground_contacts(robot, stiffness=kappa))
    # minimise sum N^2 / kappa with G N = w: the KKT system
    n = len(kappa)
    kkt = np.block([[np.diag(2.0 / kappa), support.T], [support, np.zeros((3, 3))]])
    expected = np.linalg.solve(kkt, np.concatenate((np.zeros(n), W[[2, 3, 4]])))[:n]
    np.testing.assert_allclose(stiff.normal, expected, rtol=1e-10)
    assert np.abs(stiff.normal - uniform.normal).max() > 1.0  # the choice matters...
    np.testing.assert_allclose(support @ stiff.normal, W[[2, 3, 4]], atol=1e-9)  # ...not here
    # three contacts: the stiffness does not matter
    paper_robot = robots["paper"]
    paper_state = _random_state(paper_robot, rng)
    loads = [contact_forces(paper_state, np.ones(5), contacts=ground_contacts(
        paper_robot, stiffness=k)).normal for k in ((1.0, 1.0, 1.0), (1.0, 5.0, 0.1))]
    np.testing.assert_allclose(loads[0], loads[1], rtol=1e-12)


# --------------------------------------------------------------------------- dynamics
def _centroidal_wrench(state: State, nudot: np.ndarray) -> np.ndarray:
    """The ground wrench at P, platform axes: the centroidal momentum's rate minus gravity."""
    model = state.robot.model
    data = model.createData()
    pin.computeCentroidalMomentumTimeVariation(model, data, state.q, state.v,
                                               state.robot.S_matrix @ nudot)
    force = data.dhg.linear - data.mass[0] * model.gravity.linear
    placement = data.oMi[1]
    moment = data.dhg.angular + np.cross(data.com[0] - placement.translation, force)
    return np.concatenate((placement.rotation.T @ force, placement.rotation.T @ moment))


@pytest.mark.parametrize("name", ["paper", "tiago"])
def test_the_ground_wrench_is_the_rate_of_the_centroidal_momentum(robots, rng, name):
    robot = robots[name]
    for _ in range(5):
        state = _random_state(robot, rng)
        nudot = rng.normal(size=robot.nu_size)
        forces = contact_forces(state, nudot)
        expected = _centroidal_wrench(state, nudot)
        np.testing.assert_allclose(forces.wrench, expected, atol=1e-9 * np.abs(expected).max())
        contacts = ground_contacts(robot)
        # the contact forces add up to the wrench (contacts at z = 0 in the platform frame)
        f, N, p = forces, forces.normal, contacts.points
        assert f.longitudinal.sum() == pytest.approx(expected[0], abs=1e-9)
        assert f.lateral.sum() == pytest.approx(expected[1], abs=1e-9) == f.lateral_sum
        assert f.lateral[0] == f.lateral[1]  # the equal split
        np.testing.assert_allclose(
            [N.sum(), p[:, 1] @ N, -p[:, 0] @ N,
             p[:2, 0] @ f.lateral - p[:2, 1] @ f.longitudinal], expected[[2, 3, 4, 5]],
            atol=1e-8)


@pytest.mark.parametrize("wheel_mass", [None, 1.0])
def test_the_longitudinal_forces_are_what_the_wheels_equations_leave_of_the_torque(
        robots, rng, wheel_mass):
    """From the wheel rows of the full model: I omegadot + ... = tau - r f_long."""
    robot = robots["paper"]
    if wheel_mass is not None:  # massive wheels: the MuJoCo plant's truth
        from wmm.sim.plants.mujoco import MuJoCoPlant
        robot = MuJoCoPlant(robot, wheel_mass=wheel_mass).truth_robot
    for _ in range(5):
        state = _random_state(robot, rng)
        tau = rng.normal(scale=5.0, size=5)
        forces = contact_forces(state, tau=tau)
        nudot = terms.forward_dynamics(state, tau)
        rows = pin.rnea(robot.model, robot.model.createData(), state.q, state.v,
                        robot.S_matrix @ nudot)
        wheels = [robot.model.joints[j].idx_v for j in robot.wheel_ids[::-1]]  # right, left
        expected = (tau[:2] - rows[wheels]) / np.array(robot.wheel_radius[::-1])
        np.testing.assert_allclose(forces.longitudinal, expected, atol=1e-9)
        if wheel_mass is None:  # massless wheels: the torque over the radius
            np.testing.assert_allclose(forces.longitudinal, tau[:2] / 0.1, atol=1e-9)
        else:
            assert np.abs(forces.longitudinal - tau[:2] / 0.1).max() > 1e-3


@pytest.mark.parametrize("name", ["paper", "tiago"])
def test_the_force_map_is_the_forces_affine_in_nudot(robots, rng, name):
    robot = robots[name]
    state = _random_state(robot, rng)
    F0, F1 = contact_force_map(state)
    assert F1.shape == (4 + ground_contacts(robot).size, robot.nu_size)
    assert not F0.flags.writeable and contact_force_map(state)[1] is F1  # cached
    for _ in range(3):
        nudot = rng.normal(size=robot.nu_size)
        vector = contact_forces(state, nudot).vector()
        np.testing.assert_allclose(F0 + F1 @ nudot, vector, atol=1e-9 * np.abs(vector).max())
    # finite differences of contact_forces, exact for an affine map
    base = contact_forces(state, np.zeros(robot.nu_size)).vector()
    for k in range(robot.nu_size):
        step = np.zeros(robot.nu_size)
        step[k] = 1.0
        np.testing.assert_allclose(contact_forces(state, step).vector() - base, F1[:, k],
                                   atol=1e-9 * max(1.0, np.abs(F1).max()))
    forces = contact_forces(state, np.ones(robot.nu_size))
    vector = forces.vector()
    np.testing.assert_array_equal(vector[LONGITUDINAL], forces.longitudinal)
    np.testing.assert_array_equal(vector[LATERAL], forces.lateral)
    np.testing.assert_array_equal(vector[NORMAL], forces.normal)
    # the passes fill the state's reduced terms, equal to terms' own
    fresh = State(robot, state.q, state.nu)
    np.testing.assert_allclose(state.cache[terms.HBAR], terms.mass_matrix(fresh), rtol=1e-14)
    np.testing.assert_allclose(state.cache[terms.BIAS], terms.bias(fresh), rtol=1e-14)
    # the planar rows of W1 are the base rows of H S
    _, W1 = ground_wrench_map(state)
    H = pin.crba(robot.model, robot.model.createData(), state.q)
    np.testing.assert_allclose(W1[[0, 1, 5]], (H @ robot.S_matrix)[:3], atol=1e-9)


def test_the_friction_cone_usage_is_the_tangential_force_over_mu_n():
    usage = cone_usage(np.array([[3.0, 0.0]]), np.array([[4.0, 1.0]]),
                       np.array([[10.0, 0.0, 5.0]]), 0.5)
    np.testing.assert_array_equal(usage, [[1.0, np.inf]])


# --------------------------------------------------------------------------- MuJoCo
pytest.importorskip("mujoco")


def _late(result, start: float = 0.05) -> np.ndarray:
    return result.t >= start


def _assert_within(model: np.ndarray, truth: np.ndarray, relative: float, floor: float) -> float:
    """|model - truth| <= relative * max(|truth|, floor) sample by sample; the worst ratio."""
    ratio = np.abs(model - truth) / np.maximum(np.abs(truth), floor)
    assert ratio.max() <= relative, f"worst {ratio.max():.3g} > {relative}"
    return float(ratio.max())


@pytest.fixture(scope="module")
def lines():
    """The paper's and TIAGo's lines, 3 s, on the MuJoCo plant's defaults."""
    return {name: wmm.scenarios.get(f"{name}-line").run(plant="mujoco", duration=3.0)
            for name in ("paper", "tiago")}


@pytest.mark.parametrize("name", ["paper", "tiago"])
def test_the_model_s_normals_are_mujoco_s_after_50_ms(lines, name):
    result = lines[name]
    late = _late(result)
    truth, model = result.contact_normal[late], result.contact_normal_model[late]
    assert result.completed and model.shape == truth.shape == (late.sum(), 3 if name ==
                                                               "paper" else 6)
    # within 2 % or 2 N; observed 0.47 % (0.96 N, paper) and 8e-3 N (TIAGo)
    ratio = np.abs(model - truth) / np.maximum(0.02 * np.abs(truth), 2.0)
    assert ratio.max() <= 1.0
    early = ~late
    gap = np.abs(result.contact_normal[early] - result.contact_normal_model[early]).max()
    if name == "paper":
        # before, computed torque asks more than the floor gives (the paper's pose starts
        # 1.98 m off): the wheels slide and hop, off the model
        assert gap > 10
    else:
        # TIAGo's law asks little: the plant starts settled on its contacts, and the model
        # holds from the first sample (observed 1.2 N at t = 0)
        assert np.all(np.abs(model - truth) <= np.maximum(0.02 * np.abs(truth), 2.0))
        assert gap <= 2.0


@pytest.mark.parametrize("name", ["paper", "tiago"])
def test_the_model_s_wheel_forces_are_mujoco_s_after_50_ms(lines, name):
    result = lines[name]
    late = _late(result)
    s = result.series
    # longitudinal, and the lateral sum (what the dynamics determine): within 5 %
    _assert_within(s["contact_longitudinal_model"][late], s["contact_longitudinal"][late],
                   0.05, 1.0)  # observed 5e-4 (paper), 5e-5 (TIAGo)
    _assert_within(s["contact_lateral_model"][late].sum(1), s["contact_lateral"][late].sum(1),
                   0.05, 1.0)  # observed 1.7e-3, 5e-4
    # each wheel's lateral force, the equal split: MuJoCo's pyramid splits unequally while a
    # wheel slides (the paper's, until 62 ms: 82 % off), and a little while one uses most
    # of its cone (observed 4.6 %, until 0.3 s, at 80-90 % of the cone)
    split = _late(result, 0.07)
    _assert_within(s["contact_lateral_model"][split], s["contact_lateral"][split], 0.05, 1.0)
    assert np.abs(s["contact_longitudinal"][late]).max() > (50.0 if name == "paper" else 1.0)


def test_with_the_elliptic_cone_the_lateral_split_is_mujoco_s_after_50_ms():
    result = wmm.scenarios.get("paper-line").run(plant="mujoco", duration=0.3,
                                                plant_options={"cone": "elliptic"})
    late = _late(result)
    s = result.series
    # observed 1.8e-3 (0.038 N of 21 N)
    _assert_within(s["contact_lateral_model"][late], s["contact_lateral"][late], 0.05, 1.0)
    ratio = np.abs(result.contact_normal_model[late] - result.contact_normal[late])
    assert ratio.max() < 0.5  # observed 0.084 N


@pytest.mark.parametrize("name", ["paper", "tiago"])
def test_the_wheels_inertia_and_the_floor_s_stiffness_are_needed(lines, robots, name):
    """The nominal model (the paper's massless wheels) and uniform stiffness (TIAGo) are off."""
    result = lines[name]
    robot = robots[name]
    late = np.flatnonzero(_late(result, 1.0))[::100]
    nominal = np.array([contact_forces(State(robot, result.q_pin[k], result.nu[k]),
                                       tau=result.tau[k - 1]).normal for k in late])
    error = np.abs(nominal - result.contact_normal[late]).max()
    if name == "paper":
        assert error > 5.0  # 1 kg wheels: 9.8 N each
    else:  # TIAGo's wheels have their masses; its six contacts need MuJoCo's stiffness
        assert error > 20.0  # observed 48 N
    assert np.abs(result.contact_normal_model[late] - result.contact_normal[late]).max() < 0.01


def test_the_plant_s_truth_robot_is_its_truth_model(robots):
    from wmm.sim.plants.mujoco import MuJoCoPlant

    plant = MuJoCoPlant(robots["paper"])
    for j in range(1, plant.truth.njoints):
        truth, robot = plant.truth.inertias[j], plant.truth_robot.model.inertias[j]
        assert truth.mass == robot.mass
        np.testing.assert_array_equal(truth.inertia, robot.inertia)
    assert plant.truth_robot.model.inertias[robots["paper"].wheel_ids[0]].mass == 1.0
    assert plant.contacts.stiffness[2] > plant.contacts.stiffness[0]  # the caster's body
    q = paper.q_from_paper(robots["paper"], wmm.scenarios.PAPER_QP0)
    plant.reset(q, np.zeros(5))
    hold = terms.gravity(State(plant.truth_robot, q, np.zeros(5)))
    plant.step(hold, 1e-3)  # held: the model's acceleration is about zero, its load the weight
    observed = plant.observe()
    assert observed["contact_normal_model"].sum() == pytest.approx(63 * 9.81, rel=1e-4)
    expected = contact_forces(State(plant.truth_robot, plant.q, plant.nu), tau=hold,
                              contacts=plant.contacts)
    np.testing.assert_array_equal(observed["contact_normal_model"], expected.normal)
    np.testing.assert_array_equal(observed["contact_lateral_model"], expected.lateral)
