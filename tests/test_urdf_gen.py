from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

import wmm
from wmm.model.urdf import paper_urdf

URDF = Path(__file__).resolve().parent.parent / "urdf" / "wmm.urdf"


def test_checked_in_urdf_equals_generator_output():
    assert URDF.read_text() == paper_urdf()


def test_generated_urdf_carries_the_parameters():
    params = wmm.PaperParameters(m0=42.0, l2=0.4, j3=0.05)
    model = pin.buildModelFromXML(paper_urdf(params), pin.JointModelPlanar())
    total = sum(inertia.mass for inertia in model.inertias)
    assert np.isclose(total, 42.0 + 4.0 + 3.5 + 3.5)
    link3 = model.inertias[model.getJointId("joint3")]
    assert np.isclose(link3.inertia[1, 1], 0.05) and np.isclose(link3.inertia[0, 0], 0.0)
    assert np.isclose(model.jointPlacements[model.getJointId("joint3")].translation[0], 0.4)


def test_wheels_are_massless_continuous_joints(robot):
    for name in ("wheel_left_joint", "wheel_right_joint"):
        joint_id = robot.model.getJointId(name)
        assert robot.model.joints[joint_id].nq == 2  # continuous: a cos/sin pair
        assert robot.model.inertias[joint_id].mass == 0.0


def test_visual_geometry_is_present(robot):
    names = {g.name.rsplit("_", 1)[0] for g in robot.visual_model.geometryObjects}
    assert {"base_link", "wheel_left_link", "wheel_right_link", "caster_link",
            "link1", "link2", "link3", "ee_link"} <= names
