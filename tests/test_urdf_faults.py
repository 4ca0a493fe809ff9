"""URDFs that urdfdom loads wrong, and loader arguments of the wrong type: refused by name.

urdfdom (under Pinocchio) drops an ``<inertial>`` it cannot parse and loads the link without
mass; each case below first shows that on Pinocchio's own model (the independent
reference), then that wmm refuses the file naming the link and the attribute.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wmm
from wmm.model.urdf import paper_urdf

WHEELS = ("wheel_left_joint", "wheel_right_joint")
LINK1_ORIGIN = '<origin xyz="0.0 0.0 0.25" rpy="0 0 0"/>'
LINK1_MASS = '<mass value="4.0"/>'
LINK1_IZZ = 'izz="0.03"/>'


def _write(tmp_path, text: str, name: str = "edited.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _edited(tmp_path, old: str, new: str):
    text = paper_urdf()
    assert text.count(old) >= 1
    return _write(tmp_path, text.replace(old, new, 1))


def _load(path, **overrides):
    kwargs = dict(ee_frame="ee_link", wheels=WHEELS, d=0.3, wheel_radius=0.1)
    kwargs.update(overrides)
    return wmm.MobileManipulator.from_urdf(path, **kwargs)


def _link1(path) -> pin.Inertia:
    """link1's inertia as urdfdom loads it (link1 hangs on joint1)."""
    model = pin.buildModelFromUrdf(str(path), pin.JointModelPlanar())
    return model.inertias[model.getJointId("joint1")]


@pytest.mark.parametrize(("old", "new", "message"), [
    (LINK1_MASS, '<mass value="nan"/>', "<inertial><mass value='nan'>: expected a finite"),
    (LINK1_MASS, '<mass value="four"/>', "<inertial><mass value='four'>: expected a finite"),
    (LINK1_MASS, '<mass value="1e400"/>', "<inertial><mass value='1e400'>"),
    (LINK1_MASS, '<mass value="4.0 "/>', "<inertial><mass value='4.0 '>"),
    (LINK1_MASS, "<mass/>", "<mass> has no value= attribute"),
    (LINK1_MASS, "", "<inertial> has no <mass>"),
    (LINK1_ORIGIN, '<origin xyz="0.0 nan 0.25" rpy="0 0 0"/>',
     "<inertial><origin xyz='0.0 nan 0.25'>: expected 3 finite numbers [m]"),
    (LINK1_ORIGIN, '<origin xyz="0.0 0.0 0.25" rpy="0 0"/>',
     "<inertial><origin rpy='0 0'>: expected 3 finite numbers [rad]"),
    (LINK1_IZZ, 'izz="inf"/>', "<inertial><inertia izz='inf'>: expected a finite number"),
    (LINK1_IZZ, "/>", "<inertia> has no izz= attribute"),
], ids=["mass-nan", "mass-word", "mass-overflow", "mass-space", "no-value", "no-mass",
        "origin-nan", "origin-short", "izz-inf", "no-izz"])
def test_an_inertial_urdfdom_drops_is_refused_naming_link_and_attribute(tmp_path, old, new,
                                                                        message):
    path = _edited(tmp_path, old, new)
    reference = _link1(path)  # what urdfdom makes of it: no mass, or no inertia
    assert reference.mass == 0.0 or not np.any(reference.inertia)
    with pytest.raises(wmm.RobotDescriptionError) as info:
        _load(path)
    text = str(info.value)
    assert text.startswith("urdf_path: edited.urdf, line ") and "link 'link1'" in text
    assert message in text


def test_the_line_named_is_the_element_s(tmp_path):
    path = _edited(tmp_path, LINK1_IZZ, 'izz="inf"/>')
    line = next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if 'izz="inf"' in ln)
    with pytest.raises(wmm.RobotDescriptionError, match=f"edited.urdf, line {line}: link"):
        _load(path)


def test_numbers_urdfdom_reads_still_load(tmp_path):
    path = _edited(tmp_path, LINK1_MASS, '<mass value="+4."/>')
    path.write_text(path.read_text().replace(LINK1_ORIGIN,
                                             '<origin xyz=" 0  0 2.5e-1 " rpy="0 0 0"/>', 1))
    assert _link1(path).mass == 4.0 and _link1(path).lever[2] == 0.25
    robot = _load(path)
    assert robot.model.inertias[robot.model.getJointId("joint1")].mass == 4.0


@pytest.mark.parametrize("doctype", [
    '<!DOCTYPE robot [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">]>',
    '<!DOCTYPE robot [<!ENTITY secret SYSTEM "file:///etc/hostname">]>',
    '<!DOCTYPE robot SYSTEM "http://example.org/robot.dtd">',
], ids=["internal-entities", "external-entity", "external-dtd"])
def test_entities_are_refused_unexpanded(tmp_path, doctype):
    text = paper_urdf().replace('<?xml version="1.0"?>', f'<?xml version="1.0"?>\n{doctype}', 1)
    assert doctype in text
    if "SYSTEM \"http" in doctype:  # an external DTD is not read at all, and so harmless
        assert _load(_write(tmp_path, text)).nu_size == 5
        return
    with pytest.raises(wmm.RobotDescriptionError,
                       match="line 2: entity declarations and external entities are refused"):
        _load(_write(tmp_path, text))


def test_a_doctype_without_entities_loads(tmp_path):
    text = paper_urdf().replace('<?xml version="1.0"?>', '<?xml version="1.0"?>\n'
                                '<!DOCTYPE robot>', 1)
    assert _load(_write(tmp_path, text)).nu_size == 5


def test_malformed_xml_is_named(tmp_path):
    with pytest.raises(wmm.RobotDescriptionError, match=r"broken\.urdf is not well-formed XML"):
        _load(_write(tmp_path, paper_urdf()[:-20], "broken.urdf"))


# --------------------------------------------------------------------------- the wheels
RIGHT_ORIGIN = '<origin xyz="0.0 -0.3 0.1" rpy="0 0 0"/>'


def test_drive_wheels_at_two_heights_are_refused_naming_both(tmp_path):
    path = _edited(tmp_path, RIGHT_ORIGIN, '<origin xyz="0.0 -0.3 0.15" rpy="0 0 0"/>')
    with pytest.raises(wmm.RobotDescriptionError) as info:
        _load(path)
    text = str(info.value)
    assert "'wheel_left_joint' and 'wheel_right_joint' do not stand on one floor" in text
    assert "axles are 0.1 and 0.15 m" in text and "touch the ground at 0 and 0.05 m" in text


def test_radii_that_do_not_match_the_heights_are_refused(tmp_path):
    path = _write(tmp_path, paper_urdf())
    with pytest.raises(wmm.RobotDescriptionError, match=r"radii 0\.1 and 0\.12 m"):
        _load(path, wheel_radius=(0.1, 0.12))
    raised = _edited(tmp_path, RIGHT_ORIGIN, '<origin xyz="0.0 -0.3 0.12" rpy="0 0 0"/>')
    robot = _load(raised, wheel_radius=(0.1, 0.12))  # a bigger wheel, axle higher: one floor
    assert robot.wheel_radius == (0.1, 0.12)


# --------------------------------------------------------------------------- the arguments
@pytest.mark.parametrize(("overrides", "error", "message"), [
    (dict(wheels=None), wmm.RobotDescriptionError, "wheels: expected (left, right) joint"),
    (dict(wheels="wheel_left_joint"), wmm.RobotDescriptionError, "wheels: expected"),
    (dict(wheels=("wheel_left_joint",)), wmm.RobotDescriptionError, "wheels: expected"),
    (dict(wheels=(1, 2)), wmm.RobotDescriptionError, "wheels: expected"),
    (dict(package_dirs=5), wmm.InvalidArgumentError,
     "package_dirs: expected a list of directories, got 5"),
    (dict(package_dirs="abc"), wmm.InvalidArgumentError,
     "package_dirs: expected a list of directories, got 'abc' (put one directory in a list)"),
    (dict(package_dirs=[5]), wmm.InvalidArgumentError,
     "package_dirs[0]: expected a directory path, got 5"),
    (dict(package_dirs=["/no/such/place"]), wmm.InvalidArgumentError,
     "package_dirs[0]: no such directory '/no/such/place'"),
    (dict(locked_joints=["joint1"]), wmm.InvalidArgumentError,
     "locked_joints: expected a mapping"),
    (dict(wheel_radius="abc"), wmm.InvalidArgumentError, "wheel_radius: expected a radius"),
    (dict(wheel_radius=(0.1, 0.1, 0.1)), wmm.InvalidArgumentError,
     "wheel_radius: expected a radius [m] or (left, right) radii"),
], ids=["wheels-none", "wheels-str", "wheels-one", "wheels-ints", "dirs-int", "dirs-str",
        "dirs-entry", "dirs-missing", "locked-list", "radius-str", "radius-three"])
def test_loader_arguments_of_the_wrong_type_are_refused_by_name(tmp_path, overrides, error,
                                                                message):
    with pytest.raises(error) as info:
        _load(_write(tmp_path, paper_urdf()), **overrides)
    assert message in str(info.value)


def test_a_urdf_path_of_the_wrong_type_is_refused():
    with pytest.raises(wmm.InvalidArgumentError, match="urdf_path: expected a file path"):
        wmm.MobileManipulator.from_urdf(5, ee_frame="ee_link", wheels=WHEELS)


def test_package_dirs_as_a_list_of_paths_still_loads(tmp_path):
    assert _load(_write(tmp_path, paper_urdf()), package_dirs=[tmp_path, str(tmp_path)]).nq == 11
