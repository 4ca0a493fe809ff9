"""Generate the URDF of the paper's robot from :class:`~wmm.model.params.PaperParameters`.

The checked-in ``urdf/wmm.urdf`` is the output of :func:`paper_urdf` with the default
parameters; ``python -m wmm.model.urdf`` rewrites it and a test keeps the two equal.

Frames: the root link ``base_link`` is the platform with its origin at the wheel-axle
midpoint P on the ground, x along the heading, z up. The drive wheels turn about +y, so a
positive wheel rate drives forward. Joint 1 (yaw, +z) sits at C, a distance d ahead of P;
joints 2 and 3 turn about -y so that positive angles raise the links, as eq. (4) says.
The wheels, the caster and the end-effector link carry no mass.
"""

from __future__ import annotations

import math
from pathlib import Path

from wmm.exceptions import InvalidArgumentError
from wmm.model.params import PaperParameters

#: Name of the end-effector frame in the generated URDF.
EE_FRAME = "ee_link"
#: Left and right drive-wheel joints in the generated URDF.
WHEEL_JOINTS = ("wheel_left_joint", "wheel_right_joint")

_COLORS = {
    "platform": (0.12, 0.32, 0.85, 1.0),
    "wheel": (0.08, 0.08, 0.08, 1.0),
    "caster": (0.5, 0.5, 0.5, 1.0),
    "link": (0.95, 0.45, 0.05, 1.0),
    "effector": (0.85, 0.05, 0.1, 1.0),
}
_HALF_PI = math.pi / 2
_LINK_RADIUS = 0.03
_WHEEL_WIDTH = 0.04


def _num(value: float) -> str:
    """Format a number for URDF text, exactly and reproducibly."""
    return repr(float(value))


def _vec(*values: float) -> str:
    return " ".join(_num(v) for v in values)


def _inertial(mass: float, com: tuple[float, float, float], ixx: float, iyy: float,
              izz: float) -> str:
    return (
        "    <inertial>\n"
        f'      <origin xyz="{_vec(*com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_num(mass)}"/>\n'
        f'      <inertia ixx="{_num(ixx)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0" '
        f'izz="{_num(izz)}"/>\n'
        "    </inertial>\n"
    )


def _visual(geometry: str, material: str, xyz: tuple[float, float, float],
            rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    return (
        "    <visual>\n"
        f'      <origin xyz="{_vec(*xyz)}" rpy="{_vec(*rpy)}"/>\n'
        f"      <geometry>{geometry}</geometry>\n"
        f'      <material name="{material}"/>\n'
        "    </visual>\n"
    )


def _link(name: str, body: str = "") -> str:
    return f'  <link name="{name}">\n{body}  </link>\n'


def _joint(name: str, kind: str, parent: str, child: str, xyz: tuple[float, float, float],
           axis: tuple[float, float, float] | None = None,
           limits: tuple[float, float] | None = None) -> str:
    text = (
        f'  <joint name="{name}" type="{kind}">\n'
        f'    <parent link="{parent}"/>\n'
        f'    <child link="{child}"/>\n'
        f'    <origin xyz="{_vec(*xyz)}" rpy="0 0 0"/>\n'
    )
    if axis is not None:
        text += f'    <axis xyz="{_vec(*axis)}"/>\n'
    if limits is not None:
        text += (
            f'    <limit lower="{_num(limits[0])}" upper="{_num(limits[1])}" '
            'effort="1000.0" velocity="100.0"/>\n'
        )
    elif kind == "continuous":
        text += '    <limit effort="1000.0" velocity="100.0"/>\n'
    return text + "  </joint>\n"


def _cylinder(radius: float, length: float) -> str:
    return f'<cylinder radius="{_num(radius)}" length="{_num(length)}"/>'


def paper_urdf(params: PaperParameters | None = None, links: int = 3) -> str:
    """Return the URDF text of the paper's robot.

    Args:
        params: Physical parameters; the paper's section-4 values by default.
        links: Number of arm links: the yaw column and ``links - 1`` pitch links. The
            paper's arm has 3; longer chains (for scaling studies) repeat link 3.

    Returns:
        The URDF document as a string.
    """
    p = params if params is not None else PaperParameters()
    if not isinstance(links, int) or links < 2:
        raise InvalidArgumentError(f"links: expected an integer >= 2, got {links!r}")
    box_length = p.d + 0.35
    platform_height = 0.12
    parts = ['<?xml version="1.0"?>\n', '<robot name="wmm_paper">\n']
    for name, rgba in _COLORS.items():
        parts.append(f'  <material name="{name}"><color rgba="{_vec(*rgba)}"/></material>\n')

    # Platform: mass m0 at C, inertia j0 about the vertical (a thin plate: ixx + iyy = izz).
    parts.append(_link(
        "base_link",
        _inertial(p.m0, (p.d, 0.0, 0.0), p.j0 / 2, p.j0 / 2, p.j0)
        + _visual(
            f'<box size="{_vec(box_length, 2 * p.b - 2 * _WHEEL_WIDTH, platform_height)}"/>',
            "platform", (p.d / 2 + 0.05, 0.0, p.r),
        ),
    ))
    for side, y in (("left", p.b), ("right", -p.b)):
        parts.append(_joint(f"wheel_{side}_joint", "continuous", "base_link",
                            f"wheel_{side}_link", (0.0, y, p.r), axis=(0.0, 1.0, 0.0)))
        parts.append(_link(f"wheel_{side}_link", _visual(
            _cylinder(p.r, _WHEEL_WIDTH), "wheel", (0.0, 0.0, 0.0), (_HALF_PI, 0.0, 0.0))))
    caster_radius = p.r / 2
    parts.append(_joint("caster_joint", "fixed", "base_link", "caster_link",
                        (p.d + 0.3, 0.0, caster_radius)))
    parts.append(_link("caster_link", _visual(
        f'<sphere radius="{_num(caster_radius)}"/>', "caster", (0.0, 0.0, 0.0))))

    # Link 1: the yaw column at C, centre of mass r1 above C.
    parts.append(_joint("joint1", "revolute", "base_link", "link1", (p.d, 0.0, 0.0),
                        axis=(0.0, 0.0, 1.0), limits=(-2 * math.pi, 2 * math.pi)))
    column_bottom = p.r + platform_height / 2
    parts.append(_link(
        "link1",
        _inertial(p.m1, (0.0, 0.0, p.r1), p.j1 / 2, p.j1 / 2, p.j1)
        + _visual(_cylinder(1.5 * _LINK_RADIUS, p.l1 - column_bottom), "link",
                  (0.0, 0.0, (p.l1 + column_bottom) / 2)),
    ))
    # Links 2 and 3 (and further ones): slender rods along x, no inertia about that axis.
    pitch = [("link1", (0.0, 0.0, p.l1), p.l2, p.r2, p.m2, p.j2)]
    pitch += [(f"link{i - 1}", (pitch[-1][2] if i == 3 else p.l3, 0.0, 0.0), p.l3, p.r3, p.m3,
               p.j3) for i in range(3, links + 1)]
    for index, (parent, offset, length, com, mass, inertia) in enumerate(pitch, start=2):
        child = f"link{index}"
        parts.append(_joint(f"joint{index}", "revolute", parent, child, offset,
                            axis=(0.0, -1.0, 0.0), limits=(-math.pi, math.pi)))
        parts.append(_link(
            child,
            _inertial(mass, (com, 0.0, 0.0), 0.0, inertia, inertia)
            + _visual(_cylinder(_LINK_RADIUS, length), "link", (length / 2, 0.0, 0.0),
                      (0.0, _HALF_PI, 0.0)),
        ))
    parts.append(_joint("ee_joint", "fixed", f"link{links}", EE_FRAME, (pitch[-1][2], 0.0, 0.0)))
    parts.append(_link(EE_FRAME, _visual(
        f'<sphere radius="{_num(1.5 * _LINK_RADIUS)}"/>', "effector", (0.0, 0.0, 0.0))))
    parts.append("</robot>\n")
    return "".join(parts)


def default_urdf_path() -> Path:
    """Return the path of the checked-in ``urdf/wmm.urdf`` of a source checkout."""
    return Path(__file__).resolve().parent.parent / "urdf" / "wmm.urdf"


def main() -> None:
    """Rewrite ``urdf/wmm.urdf`` from the default parameters."""
    path = default_urdf_path()
    path.write_text(paper_urdf())
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
