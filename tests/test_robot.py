"""Coordinates, construction from URDF, and the errors on bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_paper_state

import wmm
from wmm import paper
from wmm.model.robots import paper_urdf_path
from wmm.model.urdf import paper_urdf

URDF = Path(__file__).resolve().parent.parent / "urdf" / "wmm.urdf"


def test_paper_robot_sizes(robot):
    assert (robot.nq, robot.nv, robot.nu_size, robot.paper_size) == (11, 8, 5, 6)
    assert paper_urdf_path() is not None


def test_paper_coordinates_round_trip(robot, rng):
    for _ in range(20):
        qp, _ = random_paper_state(rng)
        wheels = rng.uniform(-3, 3, 2)
        q = paper.q_from_paper(robot, qp, wheel_angles=wheels)
        np.testing.assert_allclose(paper.paper_from_q(robot, q), qp, atol=1e-14)
        np.testing.assert_allclose(robot.wheel_angles(q), wheels, atol=1e-14)


def test_paper_coordinates_place_C_ahead_of_the_axle(robot, rng):
    """C is the frame at distance d ahead of the planar root P along the heading."""
    qp, _ = random_paper_state(rng)
    q = paper.q_from_paper(robot, qp)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    c = data.oMf[robot.model.getFrameId("C")].translation
    np.testing.assert_allclose(c, [qp[0], qp[1], 0.0], atol=1e-14)
    np.testing.assert_allclose(q[:2] + 0.3 * np.array([np.cos(qp[2]), np.sin(qp[2])]), qp[:2])


@pytest.mark.parametrize("bad, message", [
    (np.zeros(5), "shape"),
    (np.full(6, np.nan), "finite"),
    ([0, 0, np.inf, 0, 0, 0], "finite"),
    ("abc", "qp"),
])
def test_bad_paper_coordinates(robot, bad, message):
    with pytest.raises(wmm.InvalidArgumentError, match=message):
        paper.q_from_paper(robot, bad)


def test_bad_configurations_are_refused(robot):
    q = paper.q_from_paper(robot, np.zeros(6))
    with pytest.raises(wmm.InvalidArgumentError, match=r"q: expected shape \(11,\)"):
        paper.task(robot, q[:-1], np.zeros(5))
    not_unit = q.copy()
    not_unit[2:4] = 0.6, 0.6
    with pytest.raises(wmm.InvalidArgumentError, match=r"cos/sin pair q\[2:4\].*unit length"):
        paper.reduced_dynamics(robot, not_unit, np.zeros(5))
    wheel = q.copy()
    j = robot.model.joints[robot.model.getJointId("wheel_left_joint")]
    wheel[j.idx_q] = 2.0
    with pytest.raises(wmm.InvalidArgumentError, match="wheel_left_joint"):
        paper.paper_from_q(robot, wheel)
    with pytest.raises(wmm.InvalidArgumentError, match="nu: expected shape"):
        paper.task(robot, q, np.zeros(4))
    with pytest.raises(wmm.InvalidArgumentError, match="nu: expected finite"):
        paper.reduced_dynamics(robot, q, [0, 0, np.nan, 0, 0])
    with pytest.raises(wmm.InvalidArgumentError, match="tau"):
        paper.forward_dynamics(robot, q, np.zeros(5), np.zeros(6))


def _from_urdf(**overrides):
    kwargs = dict(ee_frame="ee_link", wheels=("wheel_left_joint", "wheel_right_joint"), d=0.3,
                  wheel_radius=0.1)
    kwargs.update(overrides)
    return wmm.MobileManipulator.from_urdf(URDF, **kwargs)


def test_from_urdf_gives_the_paper_robot(robot, rng):
    other = _from_urdf(half_track=0.3)
    qp, nu = random_paper_state(rng)
    q = paper.q_from_paper(robot, qp)
    np.testing.assert_array_equal(other.S(), robot.S())
    np.testing.assert_allclose(paper.reduced_dynamics(other, q, nu).H,
                               paper.reduced_dynamics(robot, q, nu).H)


@pytest.mark.parametrize("overrides, error, message", [
    (dict(ee_frame="hand"), wmm.RobotDescriptionError, "ee_frame: no frame named 'hand'"),
    (dict(wheels=("wheel_left_joint", "wheel_rear_joint")), wmm.RobotDescriptionError,
     "wheels: no joint named 'wheel_rear_joint'"),
    (dict(wheels=("wheel_left_joint", "joint1")), wmm.RobotDescriptionError,
     "wheels"),
    (dict(wheel_radius=0.0), wmm.InvalidArgumentError, "wheel_radius: expected a positive"),
    (dict(wheel_radius=-0.1), wmm.InvalidArgumentError, "wheel_radius"),
    (dict(wheel_radius=None), wmm.RobotDescriptionError,
     "wheel_radius: not given, and the wheel joint 'wheel_left_joint' has no collision"),
    (dict(half_track=0.0), wmm.InvalidArgumentError, "half_track: expected a positive"),
    (dict(half_track=0.25), wmm.RobotDescriptionError, "half_track: given 0.25"),
    (dict(wheels=("wheel_right_joint", "wheel_left_joint")), wmm.RobotDescriptionError,
     "left wheel must be at \\+y"),
    (dict(d=-0.1), wmm.InvalidArgumentError, "d: expected"),
    (dict(locked_joints={"neck": 0.0}), wmm.RobotDescriptionError, "locked_joints: no joint"),
])
def test_bad_robot_descriptions(overrides, error, message):
    with pytest.raises(error, match=message):
        _from_urdf(**overrides)


def test_missing_urdf_file(tmp_path):
    with pytest.raises(wmm.RobotDescriptionError, match="urdf_path: no such file"):
        wmm.MobileManipulator.from_urdf(tmp_path / "none.urdf", ee_frame="ee_link",
                                        wheels=("a", "b"))


def test_urdf_without_a_second_drive_wheel(tmp_path):
    text = paper_urdf().replace('name="wheel_right_joint" type="continuous"',
                                'name="wheel_right_joint" type="fixed"')
    path = tmp_path / "one_wheel.urdf"
    path.write_text(text)
    with pytest.raises(wmm.RobotDescriptionError, match="wheel_right_joint"):
        wmm.MobileManipulator.from_urdf(path, ee_frame="ee_link",
                                        wheels=("wheel_left_joint", "wheel_right_joint"),
                                        wheel_radius=0.1)


def test_locking_a_joint_removes_it(robot):
    locked = _from_urdf(locked_joints={"joint1": 0.5})
    assert locked.nu_size == 4 and locked.paper_size == 5
    qp = np.array([0.1, 0.2, 0.3, 0.4, 1.0])
    x_locked = paper.task(locked, paper.q_from_paper(locked, qp), np.zeros(4)).x
    full = paper.q_from_paper(robot, np.array([0.1, 0.2, 0.3, 0.5, 0.4, 1.0]))
    np.testing.assert_allclose(x_locked, paper.task(robot, full, np.zeros(5)).x, atol=1e-14)


@pytest.mark.parametrize("field, value", [("r", 0.0), ("b", -1.0), ("m0", 0.0),
                                          ("j1", -0.1), ("l2", np.nan), ("d", "x")])
def test_bad_parameters(field, value):
    with pytest.raises(wmm.InvalidArgumentError, match=f"PaperParameters.{field}"):
        wmm.PaperParameters(**{field: value})


# --------------------------------------------------------------------------- malformed models
def _edited(tmp_path, old, new, count=1):
    text = paper_urdf()
    assert old in text
    path = tmp_path / "edited.urdf"
    path.write_text(text.replace(old, new, count))
    return path


@pytest.mark.parametrize("old, new, count, message", [
    ('<axis xyz="0.0 1.0 0.0"/>', '<axis xyz="0.0 0.0 1.0"/>', 2,
     "axis of 'wheel_left_joint' is not horizontal"),
    ('<axis xyz="0.0 1.0 0.0"/>', '<axis xyz="1.0 0.0 0.0"/>', 2,
     "not perpendicular to the direction of travel"),
    ('<mass value="50.0"/>', '<mass value="-50.0"/>', 1, "mass -50.0 kg"),
    ('izz="0.036"/>', 'izz="1.0"/>', 1, "breaks the triangle inequality"),
    ('izz="0.036"/>', 'izz="-0.036"/>', 1, "not positive semi-definite"),
], ids=["vertical-wheels", "wheels-along-travel", "negative-mass", "impossible-inertia",
        "negative-moment"])
def test_malformed_urdfs_are_refused_at_load(tmp_path, old, new, count, message):
    path = _edited(tmp_path, old, new, count)
    with pytest.raises(wmm.RobotDescriptionError, match=message):
        wmm.MobileManipulator.from_urdf(path, ee_frame="ee_link",
                                        wheels=("wheel_left_joint", "wheel_right_joint"),
                                        d=0.3, wheel_radius=0.1)


def test_wheels_that_are_not_parallel_are_refused(tmp_path):
    path = _edited(tmp_path, '<axis xyz="0.0 1.0 0.0"/>', '<axis xyz="0.0 0.6 0.8"/>')
    with pytest.raises(wmm.RobotDescriptionError, match="wheel_left_joint' is not horizontal"):
        _from_urdf_path(path)


def _from_urdf_path(path, **overrides):
    kwargs = dict(ee_frame="ee_link", wheels=("wheel_left_joint", "wheel_right_joint"), d=0.3,
                  wheel_radius=0.1)
    kwargs.update(overrides)
    return wmm.MobileManipulator.from_urdf(path, **kwargs)


@pytest.mark.parametrize("frame", ["base_link", "wheel_left_link", "C_unknown"])
def test_an_end_effector_the_arm_does_not_move_is_refused(frame):
    message = "no frame named" if frame == "C_unknown" else "not moved by any arm joint"
    with pytest.raises(wmm.RobotDescriptionError, match=f"ee_frame: .*{message}"):
        _from_urdf(ee_frame=frame)


@pytest.mark.parametrize("value, message", [(np.nan, "expected a finite position"),
                                            (np.inf, "expected a finite position"),
                                            ("up", "expected a number")])
def test_locked_positions_must_be_finite_numbers(value, message):
    with pytest.raises(wmm.RobotDescriptionError, match=rf"locked_joints\['joint1'\]: {message}"):
        _from_urdf(locked_joints={"joint1": value})


def test_a_task_that_cannot_be_reached_from_the_start_is_refused():
    """With d = 0 the paper's J has rank 4 everywhere: refused before the run, named."""
    robot = wmm.paper_robot(wmm.PaperParameters(d=0.0))
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup(robot)
    with pytest.raises(wmm.InvalidArgumentError, match=r"q0: the task Jacobian has rank 4 < 5"):
        wmm.simulate(robot, scenario.controller(setup=setup), setup.q0, setup.nu0, 1.0)
