"""Scenarios written in TOML, without writing Python.

A robot from a URDF (or a built-in one), its initial state, a reference, a task stack,
gains and a duration:

.. code-block:: toml

    [scenario]
    name = "my-robot-circle"           # the file's name without .toml when absent
    description = "C on a circle of 1.5 m"
    duration = 20.0                    # [s]
    dt = 0.001                         # [s]
    transient = 5.0                    # [s], start of the after-transient window
    bounds = { E = 0.01 }              # [task units], error bounds after the transient

    [robot]                            # wmm.MobileManipulator.from_urdf's arguments
    urdf = "robot.urdf"                # relative to this file
    ee_frame = "ee_link"
    wheels = ["wheel_left_joint", "wheel_right_joint"]   # (left, right) drive joints
    d = 0.1                            # [m] C ahead of the axle
    wheel_radius = 0.1                 # [m], from the collision geometry when absent
    half_track = 0.2                   # [m], checked against the URDF when given
    locked_joints = { gripper = 0.0 }  # [rad or m]
    package_dirs = ["meshes"]          # for package:// paths, relative to this file
    # or: builtin = "paper" (or "tiago"): a robot wmm ships

    [initial]                          # paper coordinates, velocities zero
    platform = [0.0, 0.0, 0.0]         # x_C [m], y_C [m], phi [rad]
    joints = { joint1 = 0.0, joint2 = 0.8 }   # [rad or m], 0 when absent
    # or: qp = [x_C, y_C, phi, joint, ...]

    [trajectory]
    type = "circle"                    # "line" (eq. 16), "circle" or "figure-eight"
    radius = 1.5                       # the other keys: the reference's own fields
    speed = 0.2

    [[tasks]]                          # the paper's stack (E: xyz, C: xy) when absent
    type = "position"                  # position | planar | orientation | posture
    name = "E"                         # frame: the robot's ee_frame when absent
    [[tasks]]
    type = "planar"                    # frame: the robot's C when absent
    name = "C"

    [gains.computed-torque]            # keyword arguments of a law, by its name
    kp = 9.0
    kd = 6.0

Every key is checked when the file is read (the robot built, the stack bound to it, each
law of ``[gains]`` built with its gains): a bad one is one line naming the file, the line
and the key. ``wmm simulate --scenario path/to/file.toml``, a study's ``[study] scenario``
and :func:`wmm.scenarios.get` all take the file's path.
"""

from __future__ import annotations

import contextlib
import dataclasses
import re
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeGuard

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # the same parser, before it joined the standard library
    import tomli as tomllib

from wmm.exceptions import InvalidArgumentError, WmmError
from wmm.scenarios.scenario import Scenario, check_law_parameters, controller_class

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator
    from wmm.tasks import Task, TaskStack
    from wmm.trajectories import Trajectory

_TABLES = ("scenario", "robot", "initial", "trajectory", "tasks", "gains")
_SCENARIO_KEYS = ("name", "description", "duration", "dt", "transient", "bounds")
_ROBOT_KEYS = ("urdf", "builtin", "ee_frame", "wheels", "d", "wheel_radius", "half_track",
               "locked_joints", "package_dirs", "max_condition")
_BUILTIN_ROBOTS = ("paper", "tiago")
#: A scenario's name: no path separator, not "." or "..", no leading dot or dash.
_PLAIN_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]*")
_TASK_KEYS = {"position": ("frame", "axes", "name", "title"),
              "planar": ("frame", "name", "title"),
              "orientation": ("frame", "axes", "name", "title"),
              "posture": ("joints", "target", "name", "title")}


class ScenarioFileError(InvalidArgumentError):
    """A scenario file that cannot be read: names the file, the line and the key."""


def is_scenario_file(name: object) -> bool:
    """Whether ``name`` names a scenario file (it ends with ``.toml``)."""
    return isinstance(name, str) and name.lower().endswith(".toml")


#: A file's path: the stamps (path, modification time, size) of it and of the files it
#: names (its URDF), and its scenario, checked against them.
_cache: dict[str, tuple[tuple, Scenario]] = {}


def _stamps(paths: list[Path]) -> tuple:
    """``(path, modification time, size)`` of each file (raises OSError)."""
    return tuple((str(p), (st := p.stat()).st_mtime_ns, st.st_size) for p in paths)


def _unchanged(stamps: tuple) -> bool:
    """Whether every file of ``stamps`` is still there, as it was."""
    try:
        return _stamps([Path(p) for p, _, _ in stamps]) == stamps
    except OSError:  # gone: read the scenario again, which says what is missing
        return False


def load(path: str | Path) -> Scenario:
    """Read and check the scenario file ``path``; return its :class:`Scenario`.

    A file read before is not read again while it and the URDF it names are unchanged (the
    same size and modification time); a change to either checks the scenario again.

    Raises:
        ScenarioFileError: A file that cannot be read, is not TOML, or has an unknown table
            or key, a value of the wrong type or out of range, a robot that does not build,
            an initial state of the wrong size, a stack the reference does not fit, or gains
            a law does not take; one line naming the file, the line and the key.
    """
    path = Path(path).expanduser().absolute()
    known = _cache.get(str(path))
    if known is not None and _unchanged(known[0]):
        return known[1]
    try:
        stamp = _stamps([path])
        text = path.read_text()
    except OSError as exc:
        raise ScenarioFileError(f"scenario: cannot read {path}: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioFileError(f"{path}: not valid TOML: {exc}") from None
    reader = _Reader(data, text, path)
    scenario = reader.scenario()
    with contextlib.suppress(OSError):  # a file it read went away meanwhile: not kept
        _cache[str(path)] = (stamp + _stamps(reader.files), scenario)
    return scenario


def toml_line(text: str, table: str, key: str | None = None, index: int | None = None
              ) -> int | None:
    """The line (from 1) of ``key`` in ``[table]`` (or the ``index``-th ``[[table]]``).

    The table's header when ``key`` is None or not found; None without the table.
    """
    lines = text.splitlines()
    name = re.escape(table)
    header = re.compile(rf"^\s*\[\[\s*{name}\s*\]\]" if index is not None else
                        rf"^\s*\[\s*{name}\s*\]")
    starts = [i for i, ln in enumerate(lines) if header.match(ln)]
    if index is not None:
        starts = starts[index:index + 1]
    if key is not None and index is None:
        sub = re.compile(rf"^\s*\[\s*{name}\.\"?{re.escape(key)}\"?\s*\]")
        found = next((i for i, ln in enumerate(lines) if sub.match(ln)), None)
        if found is not None:
            return found + 1
    if not starts:
        return None
    start = starts[0]
    if key is not None:
        entry = re.compile(rf"^\s*\"?{re.escape(key)}\"?\s*[=.]")
        for i in range(start + 1, len(lines)):
            if re.match(r"^\s*\[", lines[i]):
                break
            if entry.match(lines[i]):
                return i + 1
    return start + 1


def _fields(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls) if f.init)


def _trajectories() -> dict[str, type]:
    from wmm import trajectories as tr

    return {"line": tr.PaperLine, "circle": tr.Circle, "figure-eight": tr.FigureEight}


class _Reader:
    """Checks a parsed scenario file, naming ``table.key`` and its line in every message."""

    def __init__(self, data: dict, text: str, path: Path) -> None:
        self.data, self.text, self.path = data, text, path
        self.files: list[Path] = []  # the files it names (their changes make it stale)

    def fail(self, table: str, key: str | None, message: str, index: int | None = None
             ) -> ScenarioFileError:
        name = table if index is None else f"{table}[{index}]"
        name = name if key is None else f"{name}.{key}"
        if index is None and isinstance(self.data.get(table), list):  # [[tasks]]: the first
            index = 0
        line = toml_line(self.text, table, key, index)
        at = f"{self.path}, line {line}" if line else str(self.path)
        return ScenarioFileError(f"{at}: {name}: {message}")

    def keys(self, table: str, data: object, known: tuple[str, ...],
             index: int | None = None) -> dict:
        if not isinstance(data, dict):
            raise self.fail(table, None, "expected a table", index)
        for key in data:
            if key not in known:
                raise self.fail(table, key, f"unknown key; expected one of {', '.join(known)}",
                                index)
        return data

    # ----------------------------------------------------------------- the whole file
    def scenario(self) -> Scenario:
        for table in self.data:
            if table not in _TABLES:
                raise self.fail(table, None, f"unknown table; expected {', '.join(_TABLES)}")
        head = self.keys("scenario", self.data.get("scenario", {}), _SCENARIO_KEYS)
        name = self.text_value("scenario", "name", head.get("name", self.path.stem))
        if not _PLAIN_NAME.fullmatch(name):
            raise self.fail("scenario", "name", f"expected a name of letters, digits and "
                                                f"'.', '_', '-' (not a path: it names the "
                                                f"default output folder), got {name!r}")
        description = self.text_value("scenario", "description",
                                      head.get("description", f"from {self.path.name}"))
        duration = self.positive("scenario", "duration", head.get("duration", 40.0))
        dt = self.positive("scenario", "dt", head.get("dt", 1e-3))
        if dt > duration:
            raise self.fail("scenario", "dt", f"expected dt <= duration ({duration:g} s), got "
                                              f"{dt:g} [s]")
        transient = head.get("transient", min(10.0, duration / 2))
        if not _number(transient) or not 0 <= transient < duration:
            raise self.fail("scenario", "transient", f"expected 0 <= transient < duration "
                                                     f"({duration:g} s), got {transient!r}")
        bounds = self.bounds(head.get("bounds", {}))

        build_robot = self.robot()
        robot = self.built("robot", None, build_robot)
        initial = self.initial(robot)
        make_trajectory = self.trajectory()
        make_tasks = self.tasks()
        trajectory = self.built("trajectory", None, make_trajectory)
        stack = self.built("tasks", None, lambda: make_tasks(robot))
        try:
            stack.bind(robot, trajectory if stack.reference_dim else None)
        except WmmError as exc:
            raise self.fail("tasks" if "tasks" in self.data else "trajectory", None,
                            str(exc)) from None
        names = [task.name for task in stack.tasks]
        unknown = sorted(set(bounds) - set(names))
        if unknown:
            raise self.fail("scenario", "bounds", f"no task is named {', '.join(unknown)}; "
                                                  f"the tasks are {', '.join(names)}")
        gains = self.gains(robot, trajectory, stack)
        return Scenario(name, description, build_robot, lambda _robot: initial.copy(),
                        make_trajectory, tasks=make_tasks,
                        controller_options=lambda _robot: {k: dict(v) for k, v in gains.items()},
                        duration=duration, dt=dt, transient=float(transient), bounds=bounds)

    def built(self, table: str, key: str | None, build: Callable[[], Any]) -> Any:
        try:
            return build()
        except WmmError as exc:
            raise self.fail(table, key, str(exc)) from None

    # ----------------------------------------------------------------- [scenario]
    def text_value(self, table: str, key: str, value: object) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(table, key, f"expected a non-empty string, got {value!r}")
        return value

    def positive(self, table: str, key: str, value: object) -> float:
        if not _number(value) or value <= 0:
            raise self.fail(table, key, f"expected a positive number [s], got {value!r}")
        return float(value)

    def bounds(self, value: object) -> dict[str, float]:
        if not isinstance(value, dict) or not all(
                _number(v) and v > 0 for v in value.values()):
            raise self.fail("scenario", "bounds", f"expected a table of task names to "
                                                  f"positive bounds, got {value!r}")
        return {str(k): float(v) for k, v in value.items()}

    # ----------------------------------------------------------------- [robot]
    def robot(self) -> Callable[[], MobileManipulator]:
        if "robot" not in self.data:
            raise self.fail("scenario", None, "missing the [robot] table (urdf = ..., or "
                                              "builtin = \"paper\")")
        table = self.keys("robot", self.data["robot"], _ROBOT_KEYS)
        if ("urdf" in table) == ("builtin" in table):
            raise self.fail("robot", None, "expected urdf = \"path\" or builtin = \"paper\" "
                                           "(or \"tiago\"), one of the two")
        if "builtin" in table:
            return self.builtin_robot(table)
        return self.urdf_robot(table)

    def builtin_robot(self, table: dict) -> Callable[[], MobileManipulator]:
        builtin = table["builtin"]
        if builtin not in _BUILTIN_ROBOTS:
            raise self.fail("robot", "builtin", f"expected one of {', '.join(_BUILTIN_ROBOTS)}, "
                                                f"got {builtin!r}")
        extra = sorted(set(table) - {"builtin"})
        if extra:
            raise self.fail("robot", extra[0], "sets a URDF robot's drive; a builtin robot has "
                                               "its own")
        from wmm.model import robots

        return robots.paper_robot if builtin == "paper" else robots.tiago

    def urdf_robot(self, table: dict) -> Callable[[], MobileManipulator]:
        urdf = self.path_value("urdf", table["urdf"])
        for key, what in (("ee_frame", "end-effector frame"),
                          ("wheels", "left and right wheel joints")):
            if key not in table:
                raise self.fail("robot", None, f"missing {key!r} (the URDF robot's {what})")
        ee_frame = self.text_value("robot", "ee_frame", table["ee_frame"])
        wheels = table["wheels"]
        if (not isinstance(wheels, list) or len(wheels) != 2
                or not all(isinstance(w, str) and w for w in wheels)):
            raise self.fail("robot", "wheels", f"expected the [left, right] wheel joints' "
                                               f"names, got {wheels!r}")
        options = self.drive(table)
        wheel_pair = (wheels[0], wheels[1])

        def build() -> MobileManipulator:
            from wmm.model.robot import MobileManipulator

            return MobileManipulator.from_urdf(urdf, ee_frame, wheel_pair, **options)

        return build

    def drive(self, table: dict) -> dict[str, Any]:
        """``from_urdf``'s optional arguments: d, half-track, radius, locks, mesh folders."""
        options: dict[str, Any] = {}
        for key, units, positive in (("d", "m", False), ("half_track", "m", True),
                                     ("wheel_radius", "m", True), ("max_condition", "-", True)):
            if key in table:
                options[key] = self.number("robot", key, table[key], units, positive=positive)
        if "locked_joints" in table:
            locked = table["locked_joints"]
            if not isinstance(locked, dict) or not all(_number(v) for v in locked.values()):
                raise self.fail("robot", "locked_joints", f"expected a table of joint names to "
                                                          f"positions [rad or m], got {locked!r}")
            options["locked_joints"] = {str(k): float(v) for k, v in locked.items()}
        if "package_dirs" in table:
            dirs = table["package_dirs"]
            if not isinstance(dirs, list) or not all(isinstance(d, str) for d in dirs):
                raise self.fail("robot", "package_dirs", f"expected a list of directories, "
                                                         f"got {dirs!r}")
            options["package_dirs"] = [str(self.path.parent / d) for d in dirs]
        return options

    def path_value(self, key: str, value: object) -> Path:
        if not isinstance(value, str) or not value:
            raise self.fail("robot", key, f"expected a file's path, got {value!r}")
        path = Path(value).expanduser()
        path = path if path.is_absolute() else self.path.parent / path
        if not path.is_file():
            raise self.fail("robot", key, f"no such file: {path}")
        self.files.append(path)
        return path

    def number(self, table: str, key: str, value: object, units: str,
               positive: bool = False, index: int | None = None) -> float:
        if not _number(value) or (positive and value <= 0):
            expected = "a positive number" if positive else "a finite number"
            raise self.fail(table, key, f"expected {expected} [{units}], got {value!r}", index)
        return float(value)

    # ----------------------------------------------------------------- [initial]
    def initial(self, robot: MobileManipulator) -> np.ndarray:
        table = self.keys("initial", self.data.get("initial", {}), ("qp", "platform", "joints"))
        size = robot.paper_size
        if "qp" in table:
            if "platform" in table or "joints" in table:
                raise self.fail("initial", "qp", "give qp, or platform and joints, not both")
            qp = table["qp"]
            if (not isinstance(qp, list) or len(qp) != size
                    or not all(_number(v) for v in qp)):
                raise self.fail("initial", "qp", f"expected {size} numbers (x_C [m], y_C [m], "
                                                 f"phi [rad], then {', '.join(robot.joint_names)} "
                                                 f"[rad or m]), got {qp!r}")
            return np.array(qp, dtype=float)
        qp0 = np.zeros(size)
        platform = table.get("platform", [0.0, 0.0, 0.0])
        if (not isinstance(platform, list) or len(platform) != 3
                or not all(_number(v) for v in platform)):
            raise self.fail("initial", "platform", f"expected [x_C, y_C, phi] [m, m, rad], got "
                                                   f"{platform!r}")
        qp0[:3] = platform
        joints = table.get("joints", {})
        if not isinstance(joints, dict):
            raise self.fail("initial", "joints", f"expected a table of joint names to positions "
                                                 f"[rad or m], got {joints!r}")
        names = robot.joint_names
        for joint, value in joints.items():
            if joint not in names:
                raise self.fail("initial", "joints", f"no arm joint {joint!r}; the robot's are "
                                                     f"{', '.join(names)}")
            qp0[3 + names.index(joint)] = self.number("initial", "joints", value, "rad or m")
        return qp0

    # ----------------------------------------------------------------- [trajectory]
    def trajectory(self) -> Callable[[], Trajectory]:
        kinds = _trajectories()
        if "trajectory" not in self.data:
            raise self.fail("scenario", None, f"missing the [trajectory] table (type = one of "
                                              f"{', '.join(kinds)})")
        table = dict(self.data["trajectory"]) if isinstance(self.data["trajectory"], dict) \
            else self.keys("trajectory", self.data["trajectory"], ())
        kind = table.pop("type", None)
        if kind not in kinds:
            raise self.fail("trajectory", "type" if kind is not None else None,
                            f"expected type = one of {', '.join(kinds)}, got {kind!r}")
        cls = kinds[kind]
        fields = _fields(cls)
        options: dict[str, Any] = {}
        for key, value in table.items():
            if key not in fields:
                raise self.fail("trajectory", key, f"unknown key of a {kind}; expected type or "
                                                   f"{', '.join(fields)}")
            if isinstance(value, list) and len(value) == 2 and all(_number(v) for v in value):
                options[key] = (float(value[0]), float(value[1]))
            elif _number(value):
                options[key] = float(value)
            else:
                raise self.fail("trajectory", key, f"expected a number (or [x, y]) [m, m/s, "
                                                   f"rad or s], got {value!r}")

        def build() -> Trajectory:
            return cls(**options)

        try:
            build()
        except (WmmError, TypeError) as exc:
            raise self.fail("trajectory", None, str(exc)) from None
        return build

    # ----------------------------------------------------------------- [[tasks]]
    def tasks(self) -> Callable[[MobileManipulator], TaskStack]:
        from wmm import paper

        if "tasks" not in self.data:
            return paper.paper_stack
        entries = self.data["tasks"]
        if not isinstance(entries, list) or not entries or not all(
                isinstance(e, dict) for e in entries):
            raise self.fail("tasks", None, "expected [[tasks]] tables, one per task")
        for i, entry in enumerate(entries):
            self.task(i, entry)
        checked = [dict(e) for e in entries]

        def build(robot: MobileManipulator) -> TaskStack:
            from wmm.tasks import TaskStack

            return TaskStack([_task(robot, entry) for entry in checked])

        return build

    def task(self, i: int, entry: dict) -> None:
        """Check the ``i``-th ``[[tasks]]``: its type, its keys and their values."""
        kind = entry.get("type")
        if kind not in _TASK_KEYS:
            raise self.fail("tasks", "type", f"expected one of {', '.join(_TASK_KEYS)}, got "
                                             f"{kind!r}", i)
        self.keys("tasks", entry, ("type", *_TASK_KEYS[kind]), i)
        for key in ("frame", "axes", "name", "title"):
            if key in entry and not isinstance(entry[key], str):
                raise self.fail("tasks", key, f"expected a string, got {entry[key]!r}", i)
        if kind != "posture":
            return
        joints = entry.get("joints")
        if not isinstance(joints, list) or not joints or not all(
                isinstance(j, str) for j in joints):
            raise self.fail("tasks", "joints", f"expected a list of joint names, got "
                                               f"{joints!r}", i)
        target = entry.get("target")
        if (not isinstance(target, list) or len(target) != len(joints)
                or not all(_number(v) for v in target)):
            raise self.fail("tasks", "target", f"expected {len(joints)} positions "
                                               f"[rad or m], got {target!r}", i)

    # ----------------------------------------------------------------- [gains]
    def gains(self, robot: MobileManipulator, trajectory: Trajectory,
              stack: TaskStack) -> dict[str, dict]:
        table = self.data.get("gains", {})
        if not isinstance(table, dict):
            raise self.fail("gains", None, "expected a table of laws, e.g. "
                                           "[gains.computed-torque]")
        out: dict[str, dict] = {}
        for law, options in table.items():
            if not isinstance(options, dict):
                raise self.fail("gains", law, f"expected a table of the law's keyword "
                                              f"arguments, got {options!r}")
            try:
                cls = controller_class(law)
                check_law_parameters(law, cls, options)
            except WmmError as exc:
                raise self.fail("gains", law, str(exc)) from None
            values = {k: self.array(law, k, v) if isinstance(v, list) else v
                      for k, v in options.items()}
            build: Callable[..., Any] = cls  # the laws' contract: law(robot, trajectory, ...)
            try:
                build(robot, trajectory, tasks=stack, **values)
            except (WmmError, TypeError, ValueError) as exc:
                raise self.fail("gains", law, f"the law refuses them: {type(exc).__name__}: "
                                              f"{exc}") from None
            out[law] = values
        return out

    def array(self, law: str, key: str, value: list) -> np.ndarray:
        """A list of a law's table as an array of numbers (per row, or a matrix's rows)."""
        try:
            return np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise self.fail("gains", law, f"{key}: expected numbers, or rows of numbers of one "
                                          f"length, got {value!r}") from None


def _task(robot: MobileManipulator, entry: Mapping[str, Any]) -> Task:
    from wmm.tasks import FrameOrientation, FramePosition, JointPosture, PlanarPoint

    kind = entry["type"]
    name, title = entry.get("name"), entry.get("title")
    if kind == "position":
        return FramePosition(entry.get("frame", robot.ee_frame), entry.get("axes", "xyz"),
                             name=name, title=title)
    if kind == "planar":
        return PlanarPoint(entry.get("frame", robot.c_frame), name=name, title=title)
    if kind == "orientation":
        return FrameOrientation(entry.get("frame", robot.ee_frame), name=name, title=title,
                                axes=entry.get("axes", "xyz"))
    return JointPosture(entry["joints"], np.array(entry["target"], dtype=float),
                        name=name or "posture", title=title)


def _number(value: object) -> TypeGuard[float]:
    import math

    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


__all__ = ["ScenarioFileError", "is_scenario_file", "load", "toml_line"]
