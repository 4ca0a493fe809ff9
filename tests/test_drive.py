"""The no-slip kinematics: S derived from the rolling constraints against docs/model.md."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from closed_form import S_paper as model_md_S_paper
from conftest import random_paper_state

import wmm
from wmm import paper


def test_native_S_is_model_md(robot):
    p = wmm.PaperParameters()
    k = p.r / (2 * p.b)
    nu = np.array([1.3, -0.4, 0.2, -0.7, 0.5])
    v = robot.S() @ nu
    model = robot.model
    expected = np.zeros(robot.nv)
    expected[:3] = (p.r / 2) * (nu[0] + nu[1]), 0.0, k * (nu[0] - nu[1])
    expected[model.joints[model.getJointId("wheel_right_joint")].idx_v] = nu[0]
    expected[model.joints[model.getJointId("wheel_left_joint")].idx_v] = nu[1]
    for i, name in enumerate(("joint1", "joint2", "joint3")):
        expected[model.joints[model.getJointId(name)].idx_v] = nu[2 + i]
    np.testing.assert_allclose(v, expected, atol=1e-15)


def test_A_S_is_zero_at_random_states(robot, rng):
    for _ in range(20):
        q = pin.randomConfiguration(robot.model, -5 * np.ones(robot.nq), 5 * np.ones(robot.nq))
        A = robot.A(q)
        assert A.shape == (3, robot.nv)
        assert np.linalg.matrix_rank(A) == 3
        np.testing.assert_allclose(A @ robot.S(q), 0.0, atol=1e-14)


def test_contact_points_do_not_slip(robot, rng):
    """Independent of A: the wheel material points at the ground have zero velocity."""
    model, data = robot.model, robot.model.createData()
    for _ in range(10):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp, wheel_angles=rng.uniform(-3, 3, 2))
        v = robot.S() @ nu
        pin.forwardKinematics(model, data, q, v)
        for name in ("wheel_left_joint", "wheel_right_joint"):
            j = model.getJointId(name)
            rotation = data.oMi[j].rotation  # wheel frame -> world
            linear, angular = rotation @ data.v[j].linear, rotation @ data.v[j].angular
            point_velocity = linear + np.cross(angular, [0.0, 0.0, -0.1])
            np.testing.assert_allclose(point_velocity[:2], 0.0, atol=1e-13)


def test_S_paper_and_A_paper_are_model_md(robot, rng):
    p = wmm.PaperParameters()
    for _ in range(20):
        qp, _ = random_paper_state(rng)
        np.testing.assert_allclose(paper.S_paper(robot, qp), model_md_S_paper(p, qp), atol=1e-15)
        expected_A = np.array([[np.sin(qp[2]), -np.cos(qp[2]), p.d, 0, 0, 0]])
        np.testing.assert_allclose(paper.A_paper(robot, qp), expected_A, atol=1e-15)
        np.testing.assert_allclose(paper.A_paper(robot, qp) @ paper.S_paper(robot, qp), 0.0,
                                   atol=1e-15)


def test_S_paper_maps_nu_to_the_derivative_of_the_paper_coordinates(robot, rng):
    """Finite differences on the manifold: qp(q + eps S nu) - qp(q - eps S nu)."""
    eps = 1e-6
    for _ in range(10):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp)
        v = robot.S() @ nu
        forward = paper.paper_from_q(robot, pin.integrate(robot.model, q, eps * v))
        backward = paper.paper_from_q(robot, pin.integrate(robot.model, q, -eps * v))
        np.testing.assert_allclose((forward - backward) / (2 * eps), paper.S_paper(robot, qp) @ nu,
                                   atol=1e-8)


def test_contact_jacobians_give_the_contact_points_velocity_for_any_v(robot, rng):
    """Any v, not only S nu: each wheel's rows are the horizontal velocity, in the platform
    frame, of its material point at the ground (from forwardKinematics, independently)."""
    from wmm.model import drive

    model, data = robot.model, robot.model.createData()
    wheels = [drive.Wheel(model.getJointId(name), 0.1)
              for name in ("wheel_left_joint", "wheel_right_joint")]
    for _ in range(10):
        q = pin.randomConfiguration(model, -3 * np.ones(robot.nq), 3 * np.ones(robot.nq))
        v = rng.uniform(-2, 2, robot.nv)
        rows = drive.contact_jacobians(model, model.createData(), q, tuple(wheels))
        assert rows.shape == (4, robot.nv)
        pin.forwardKinematics(model, data, q, v)
        platform = data.oMi[1].rotation
        for k, wheel in enumerate(wheels):
            rotation = data.oMi[wheel.joint_id].rotation
            point = rotation @ data.v[wheel.joint_id].linear + np.cross(
                rotation @ data.v[wheel.joint_id].angular, [0.0, 0.0, -wheel.radius])
            np.testing.assert_allclose(rows[2 * k:2 * k + 2] @ v, (platform.T @ point)[:2],
                                       atol=1e-12)


def test_A_is_constant_in_the_platform_frame(robot, rng):
    """The rows do not depend on q: A at random states (wheels turned) equals A at neutral."""
    A0 = robot.A(robot.q_neutral())
    for _ in range(10):
        q = pin.randomConfiguration(robot.model, -3 * np.ones(robot.nq), 3 * np.ones(robot.nq))
        np.testing.assert_allclose(robot.A(q), A0, atol=1e-13)
    p = wmm.PaperParameters()
    lateral = np.zeros(robot.nv)
    lateral[1] = 1.0  # v_y: the no-sideslip row, whatever the wheel rates
    assert any(np.allclose(row, -lateral) or np.allclose(row, lateral) for row in A0)
    assert np.abs(A0[:, 2]).max() == pytest.approx(p.b)  # the yaw rate moves a wheel by b


def test_wheels_off_one_axle_are_refused(tmp_path):
    from wmm.model.urdf import paper_urdf

    text = paper_urdf().replace('<origin xyz="0.0 0.3 0.1" rpy="0 0 0"/>',
                                '<origin xyz="0.1 0.3 0.1" rpy="0 0 0"/>', 1)
    assert text != paper_urdf()
    path = tmp_path / "skewed.urdf"
    path.write_text(text)
    with pytest.raises(wmm.RobotDescriptionError,
                       match=r"do not fix the platform's velocity from the wheel rates \(4 "
                             r"independent constraints, 3 on the platform.*one horizontal axle"):
        wmm.MobileManipulator.from_urdf(path, ee_frame="ee_link", d=0.3, wheel_radius=0.1,
                                        wheels=("wheel_left_joint", "wheel_right_joint"))


def test_the_drive_names_its_velocities_and_its_lateral_rows(robot):
    """nu's entries are [wheel_right, wheel_left, joint1..3] in v; the one constraint row
    without a wheel rate is the platform's no-sideslip row (v_y = 0 at P)."""
    model, drive = robot.model, robot.drive
    names = ["wheel_right_joint", "wheel_left_joint", "joint1", "joint2", "joint3"]
    assert list(drive.independent_v) == [model.joints[model.getJointId(n)].idx_v for n in names]
    assert list(drive.lateral_rows) == [r for r in range(3)
                                        if np.all(drive.A[r, drive.independent_v[:2]] == 0)]
    assert drive.lateral_rows.size == 1
    lateral = drive.A[drive.lateral_rows[0]]
    np.testing.assert_allclose(lateral[:3] / np.abs(lateral[:3]).max(), [0, 1, 0], atol=1e-12)


def test_a_tighter_rank_tolerance_keeps_the_same_drive(robot):
    """The rank tests do not hinge on numpy's default tolerance: S is the same at 1e-10 and
    1e-6, and a tolerance above the rows' scale refuses the drive."""
    from wmm.exceptions import RobotDescriptionError
    from wmm.model.drive import derive_drive

    wheels = robot._wheels
    q = robot.q_neutral()
    tight = derive_drive(robot.model, robot.model.createData(), q, wheels, 1e-10)
    loose = derive_drive(robot.model, robot.model.createData(), q, wheels, 1e-6)
    np.testing.assert_array_equal(tight.S, loose.S)
    with pytest.raises(RobotDescriptionError, match="3 and 3"):
        derive_drive(robot.model, robot.model.createData(), q, wheels, 10.0)
