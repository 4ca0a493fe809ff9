"""Named scenarios: robot, initial state, trajectory, task stack, gains and duration.

``wmm.scenarios.get(name)`` returns one; the command line, the tests, the benchmarks and
the examples take them from here, so the paper's initial pose is written once.

====================== ================================================================
``paper-line``         section 4 of the paper: eq. (16) for 40 s from the paper's pose
``paper-line-limited`` the line with motors limited to 3 N m (wheels), 8, 17.5, 8 N m
``paper-line-tip``     the line at kp 81, kd 18: on MuJoCo CT lifts the robot, qp holds it
``paper-circle``       the paper's robot: C on a circle, E on a concentric one
``paper-figure-eight`` the paper's robot: both points on figure-eights
``tiago-line``         TIAGo: E 0.5 m ahead of C at table height while the base drives
``tiago-circle``       TIAGo: the same on a circle of 1.5 m
``tiago-level``        TIAGo's line with 8 rows: gripper position, gripper level, and C
``tiago-limits``       TIAGo at 0.5 m/s, arm_4 asked past its limit: CT leaves its limits
``tiago-tip``          TIAGo with 3 kg, E asked 0.5 m down and left: on MuJoCo CT tips it
====================== ================================================================

Besides these names: ``module:attr`` names a :class:`Scenario` in one's own module, and a
path ending in ``.toml`` a scenario file (:mod:`wmm.scenarios.file`).
"""

from __future__ import annotations

from wmm import registry
from wmm.paper import PAPER_BOUNDS, PAPER_QP0
from wmm.scenarios.scenario import (
    Scenario,
    Setup,
    check_law_parameters,
    controller_class,
    default_transient,
    law_parameters,
    uses_effort_limit,
)


def _scenario_check(value: object) -> str | None:
    return None if isinstance(value, Scenario) else (
        f"is {value!r}, not a wmm.scenarios.Scenario")


def get(name: str) -> Scenario:
    """Return the scenario registered as ``name``, named ``module:attr``, or in a file.

    A ``name`` ending in ``.toml`` is a scenario file's path (:mod:`wmm.scenarios.file`).

    Raises:
        wmm.registry.RegistryError: An unknown name (listing the known ones), or a
            ``module:attr`` that does not import or is no Scenario.
        wmm.scenarios.file.ScenarioFileError: A scenario file that cannot be read, naming
            its line and key.
    """
    from wmm.scenarios import file

    if file.is_scenario_file(name):
        return file.load(name)
    return registry.get("scenarios", name, _scenario_check)


def names() -> list[str]:
    """The registered scenarios' names."""
    return registry.names("scenarios")


__all__ = ["PAPER_BOUNDS", "PAPER_QP0", "Scenario", "Setup", "check_law_parameters",
           "controller_class", "default_transient", "get", "law_parameters", "names",
           "uses_effort_limit"]
