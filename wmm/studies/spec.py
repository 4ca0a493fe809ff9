"""A study, read from TOML and checked whole before any run starts.

.. code-block:: toml

    [study]
    scenario = "paper-line"              # wmm.scenarios
    plant = "model"                      # "mujoco", a registered plant or module:attr
    controllers = ["computed-torque", "integral"]
    duration = 10.0                      # [s], the scenario's when absent
    dt = 0.001                           # [s], the scenario's when absent

    [grid]                               # every combination of these values
    payload = [0.0, 0.1, 0.2]            # [kg]

    [random]                             # count draws, from a seed, for every grid point
    count = 20
    seed = 7
    position_noise = { uniform = [0.0, 1e-3] }

    [fixed]                              # one value for every run
    effort_limit = "urdf"

    [zip]                                # lists of one length that advance together
    kp = [4.0, 9.0, 16.0]                # 3 runs, not 9, for every grid point
    kd = [4.0, 6.0, 8.0]

``scenario`` is a registered name, ``module:attr``, or the path of a scenario file
(:mod:`wmm.scenarios.file`, relative to the spec's file); ``controllers`` are registered
names or ``module:attr``. Besides the axes of :mod:`wmm.studies.axes`, every keyword
parameter of a study's law is an axis of its own (checked against the law's signature;
units and range where the law declares them).

The runs are the product of the controllers, the grid points, the zipped rows and the
random draws. An
axis (:mod:`wmm.studies.axes`) that a controller does not use is null in its runs, and equal
runs are run once. Each run has an id from its parameters and its noise seed alone, so the
same study gives the same ids on any machine and any number of workers, and the draws of a
Monte Carlo over noise seeds are distinct runs even where every other value is equal.

The runs are counted before any is built: a study of more than ``max_runs`` runs
(:data:`DEFAULT_MAX_RUNS` unless ``[study] max_runs`` or the ``max_runs=`` argument says
otherwise) is refused, naming the sizes of its axes, before anything is expanded.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, TypeGuard

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # the same parser, before it joined the standard library
    import tomli as tomllib

from wmm.exceptions import InvalidArgumentError
from wmm.registry import RegistryError
from wmm.scenarios import controller_class, default_transient
from wmm.scenarios.file import toml_line
from wmm.studies.axes import (
    AXES,
    BUILTIN_LAWS,
    Axis,
    LawParameterError,
    extend,
    law_axis,
)
from wmm.studies.metrics import METRICS
from wmm.studies.run import Run, arguments, setup

if TYPE_CHECKING:
    from wmm.scenarios import Scenario

PLANTS = ("model", "mujoco")
BACKENDS = ("auto", "python", "native")
#: Distributions of ``[random]`` axes: name -> number of parameters.
DISTRIBUTIONS = MappingProxyType({"uniform": 2, "loguniform": 2, "normal": 2,
                                  "integers": 2, "choice": 0})
_TABLES = ("study", "grid", "zip", "random", "fixed")
_STUDY_KEYS = ("name", "scenario", "plant", "controllers", "duration", "dt", "transient",
               "backend", "metrics", "seed", "save_series", "max_runs")
#: The most runs a study may have unless its spec or the caller allows more.
DEFAULT_MAX_RUNS = 100_000
#: The noise seeds drawn for the runs are in ``[0, SEED_RANGE)``.
SEED_RANGE = 2**31 - 1


class SpecError(InvalidArgumentError):
    """A study spec that cannot run: names the key and, from a file, its line."""


@dataclass(frozen=True)
class Spec:
    """A validated study.

    Attributes:
        name: A name for the study.
        scenario: The scenario: a registered name, ``module:attr``, or a scenario file's
            absolute path (:func:`wmm.scenarios.get` takes each).
        plant: ``"model"``, ``"mujoco"``, a registered plant or ``module:attr``.
        controllers: The controllers' names.
        duration: Length of every run [s].
        dt: Control period [s].
        transient: Start of the after-transient window [s].
        backend: ``"auto"``, ``"python"`` or ``"native"``.
        metrics: The metrics recorded (:data:`wmm.studies.metrics.METRICS`).
        seed: Noise seed of the runs without a drawn or gridded one.
        save_series: Keep every run's arrays as compressed npz beside the table.
        grid: Axis name -> values.
        zip: Axis name -> values, all of one length: row ``i`` takes the ``i``-th value of
            each, and the rows are crossed with the grid.
        random: ``{"count": n, "seed": s, "axes": {name: (distribution, parameters)}}``.
        fixed: Axis name -> one value.
        max_runs: The most runs it may have (:meth:`runs` refuses more); not part of its
            identity, so a study resumed with a higher cap is the same study.
        source: The TOML text it was read from (None from a dict); not part of its identity.
        scenario_digest: The digest of a scenario file's text ("" for a registered
            scenario): part of the identity in place of the file's path.
    """

    scenario: str
    controllers: tuple[str, ...]
    duration: float
    dt: float
    transient: float
    name: str = ""
    plant: str = "model"
    backend: str = "auto"
    metrics: tuple[str, ...] = tuple(METRICS)
    seed: int = 0
    save_series: bool = False
    grid: dict = field(default_factory=dict)
    random: dict = field(default_factory=dict)
    fixed: dict = field(default_factory=dict)
    max_runs: int = field(default=DEFAULT_MAX_RUNS, compare=False)
    source: str | None = field(default=None, compare=False, repr=False)
    zip: dict = field(default_factory=dict)
    scenario_digest: str = ""

    # ----------------------------------------------------------------- identity
    @property
    def scenario_key(self) -> str:
        """The scenario in the study's identity: its name, or a file's name and digest.

        A file's path is not part of it (the same file elsewhere is the same study); its
        text is (an edited file is another study).
        """
        if not self.scenario_digest:
            return self.scenario
        return f"{Path(self.scenario).name}#{self.scenario_digest[:16]}"

    def normalized(self) -> dict:
        """The spec as plain JSON-ready data (what its fingerprint hashes)."""
        extra = {"zip": [[k, list(v)] for k, v in self.zip.items()]} if self.zip else {}
        return {"scenario": self.scenario_key, "plant": self.plant,
                "controllers": list(self.controllers), "duration": self.duration,
                "dt": self.dt, "transient": self.transient, "backend": self.backend,
                "metrics": list(self.metrics), "seed": self.seed,
                "save_series": self.save_series,
                # in the spec's order: it sets the runs' order and the draws
                "grid": [[k, list(v)] for k, v in self.grid.items()],
                "random": {"count": self.random.get("count", 0),
                           "seed": self.random.get("seed", 0),
                           "axes": [[k, d, list(p)] for k, (d, p) in
                                    self.random.get("axes", {}).items()]},
                "fixed": dict(self.fixed), **extra}

    @property
    def fingerprint(self) -> str:
        """A digest of the normalized spec: two specs with the same one are the same study."""
        return _digest(self.normalized())

    @property
    def axes(self) -> tuple[str, ...]:
        """The axes the study sets.

        In the order of :data:`~wmm.studies.axes.AXES`, then the laws' own parameters in the
        spec's order.
        """
        named = [*self.grid, *self.zip, *self.random.get("axes", {}), *self.fixed]
        return (tuple(name for name in AXES if name in named)
                + tuple(dict.fromkeys(name for name in named if name not in AXES)))

    def axis(self, name: str) -> Axis:
        """The study's axis ``name``.

        A built-in one (applying also to the laws whose signature has its name, for a gain)
        or a law's own parameter.

        Raises:
            SpecError: No axis of that name for the study's controllers.
        """
        axis = self._axes.get(name)
        if axis is None:
            axis = study_axis(name, self.controllers)
            if axis is None:
                raise SpecError(f"{name}: no axis of that name, nor a parameter of "
                                f"{', '.join(self.controllers)}")
            self._axes[name] = axis
        return axis

    @functools.cached_property
    def _axes(self) -> dict[str, Axis]:
        return {}

    def applies(self, name: str, controller: str) -> bool:
        """Whether axis ``name`` applies to the runs of ``controller``."""
        return self.axis(name).applies(controller)

    # ----------------------------------------------------------------- runs
    @property
    def drawn_seeds(self) -> bool:
        """Whether each draw gets its own noise seed (``seed`` is no axis of the study)."""
        return bool(self.random.get("count")) and not (
            "seed" in self.grid or "seed" in self.fixed or "seed" in self.random["axes"])

    def count(self) -> int:
        """The number of runs, counted without building them.

        Exact up to draws that happen to repeat (a ``choice`` or ``integers`` draw equal to
        an earlier one, where nothing else differs): those are run once, so the study may
        have fewer.
        """
        total = 0
        draws = self.random.get("count", 0)
        drawn = self.random.get("axes", {})
        for controller in self.controllers:
            points = math.prod(len(values) for name, values in self.grid.items()
                               if self.applies(name, controller))
            if any(self.applies(name, controller) for name in self.zip):
                points *= self.zip_length
            varies = draws and (self.drawn_seeds
                                or any(self.applies(name, controller) for name in drawn))
            total += points * (draws if varies else 1)
        return total

    def sizes(self) -> str:
        """The factors of :meth:`count` in words: controllers, grid axes, draws."""
        parts = [f"{len(self.controllers)} controller{'s' * (len(self.controllers) > 1)}"]
        parts += [f"grid.{name} {len(values)}" for name, values in self.grid.items()]
        if self.zip:
            parts.append(f"zip {self.zip_length}")
        if self.random.get("count"):
            parts.append(f"random.count {self.random['count']}")
        return " x ".join(parts)

    @property
    def zip_length(self) -> int:
        """The number of rows of ``[zip]`` (1 without one)."""
        return len(next(iter(self.zip.values()))) if self.zip else 1

    def check_count(self) -> int:
        """Return :meth:`count`, or raise if it exceeds ``max_runs``.

        Raises:
            SpecError: Naming the count, the axes' sizes and how to allow more.
        """
        count = self.count()
        if count > self.max_runs:
            raise SpecError(f"{count:,} runs ({self.sizes()}), more than max_runs = "
                            f"{self.max_runs:,}; shrink the grid or the draws, or raise "
                            "[study] max_runs (wmm sweep --max-runs)")
        return count

    def draws(self) -> list[dict]:
        """The random draws (with their noise seeds); one empty draw when there are none.

        The draws come from ``numpy.random.default_rng(seed)``, axis by axis in the order
        of the spec, so they are the same on every machine and for any worker count. The
        noise seeds drawn for the runs (when ``seed`` is no axis) are distinct: a seed equal
        to an earlier draw's is drawn again, after every other draw.

        Raises:
            SpecError: More draws than ``max_runs``.
        """
        count = self.random.get("count", 0)
        if not count:
            return [{}]
        if count > self.max_runs:
            self.check_count()
        rng = np.random.default_rng(self.random.get("seed", 0))
        columns = {name: _draw(rng, self.axis(name), distribution, parameters, count)
                   for name, (distribution, parameters) in self.random["axes"].items()}
        if self.drawn_seeds:
            columns["seed"] = _distinct_seeds(rng, count)
        return [{name: values[i] for name, values in columns.items()} for i in range(count)]

    def runs(self) -> list[Run]:
        """Every run of the study, in order, each once.

        Raises:
            SpecError: More runs than ``max_runs`` (counted before any is built).
        """
        self.check_count()
        names = list(self.grid)
        rows = [dict(zip(self.zip, values, strict=True))
                for values in zip(*self.zip.values(), strict=True)] or [{}]
        points = [{**dict(zip(names, values, strict=True)), **row}
                  for values in itertools.product(*(self.grid[n] for n in names))
                  for row in rows]
        draws = self.draws()
        order = self.axes
        runs: list[Run] = []
        seen: set[str] = set()
        for controller in self.controllers:
            for point in points:
                for draw in draws:
                    values = {**self.fixed, **point, **draw}
                    seed = int(values.pop("seed", self.seed))
                    parameters = {name: values[name] for name in order
                                  if name in values and self.applies(name, controller)}
                    identity = {"scenario": self.scenario_key, "plant": self.plant,
                                "controller": controller, "duration": self.duration,
                                "dt": self.dt, "transient": self.transient,
                                "parameters": parameters, "seed": seed}
                    run_id = _digest(identity)[:20]
                    if run_id in seen:
                        continue
                    seen.add(run_id)
                    runs.append(Run(run_id, len(runs), self.scenario, self.plant, controller,
                                    self.duration, self.dt, self.transient, self.backend,
                                    parameters, seed, self.metrics, self.save_series))
        return runs


def study_axis(name: str, controllers: tuple[str, ...]) -> Axis | None:
    """Axis ``name`` of a study of ``controllers``, or None when there is none.

    A built-in axis (:data:`~wmm.studies.axes.AXES`); a gain among them also applies to a
    law of one's own whose signature has a parameter of its name. Any other name is a
    keyword parameter of some of the laws (:func:`wmm.scenarios.law_parameters`), an axis
    of the laws that take it.

    Raises:
        RegistryError: A controller that does not load.
        LawParameterError: A law's declared range that cannot be read.
    """
    from wmm.scenarios import law_parameters

    laws = {c: controller_class(c) for c in controllers}
    parameters = {c: law_parameters(law) for c, law in laws.items()}
    builtin = AXES.get(name)
    if builtin is not None:
        if builtin.target != "gain":
            return builtin
        users = tuple(c for c in controllers if c not in BUILTIN_LAWS and name in parameters[c])
        return extend(builtin, users) if users else builtin
    users = tuple(c for c in controllers if name in parameters[c])
    if not users:
        return None
    return law_axis(name, laws[users[0]], parameters[users[0]][name], users)


def _digest(data: object) -> str:
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _distinct_seeds(rng: np.random.Generator, count: int) -> list[int]:
    """``count`` distinct seeds in ``[0, SEED_RANGE)``: a repeat is drawn again."""
    seeds = [int(s) for s in rng.integers(0, SEED_RANGE, size=count)]
    seen: set[int] = set()
    for i, seed in enumerate(seeds):
        while seed in seen:
            seed = int(rng.integers(0, SEED_RANGE))
        seen.add(seed)
        seeds[i] = seed
    return seeds


def _draw(rng: np.random.Generator, axis: Axis, distribution: str, parameters: list,
          count: int) -> list:
    """``count`` draws, each spelled as :func:`_canonical` spells a grid value."""
    if distribution == "choice":
        return [parameters[i] for i in rng.integers(0, len(parameters), size=count)]
    a, b = parameters
    values: np.ndarray
    if distribution == "uniform":
        values = rng.uniform(a, b, size=count)
    elif distribution == "loguniform":
        values = np.exp(rng.uniform(math.log(a), math.log(b), size=count))
    elif distribution == "normal":
        values = rng.normal(a, b, size=count)
    else:  # integers, both ends included
        values = rng.integers(a, b + 1, size=count)
        return [int(v) if axis.kind == "int" else float(v) + 0.0 for v in values]
    return [round(v) if axis.kind == "int" else float(v) + 0.0 for v in values]


# --------------------------------------------------------------------------- reading
def load(source: str | Path | dict, *, max_runs: int | None = None) -> Spec:
    """Read and validate a study: a TOML file's path, TOML text, or its parsed dict.

    Args:
        source: The spec.
        max_runs: The most runs the study may have; ``[study] max_runs`` when None, and
            :data:`DEFAULT_MAX_RUNS` when that is absent too.

    Raises:
        SpecError: For an unknown key, a bad value, a missing scenario, a run no value of
            which can run, or more runs than ``max_runs``, naming the key and, from TOML,
            its line.
        InvalidArgumentError: A ``max_runs`` that is not an integer >= 1.
    """
    if max_runs is not None:
        check_max_runs(max_runs)
    text, where = read(source)
    if text is not None:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"{where}: not valid TOML: {exc}") from None
    else:
        data = source
    base = Path(where).parent if text is not None and where != "spec" else None
    return _Reader(data, text, where, base).spec(max_runs)


def check_max_runs(max_runs: object) -> int:
    """Return ``max_runs`` when it is an integer >= 1.

    Raises:
        InvalidArgumentError: Otherwise, naming it.
    """
    if isinstance(max_runs, bool) or not isinstance(max_runs, int) or max_runs < 1:
        raise InvalidArgumentError(f"max_runs: expected an integer >= 1, got {max_runs!r}")
    return max_runs


def read(source: str | Path | dict) -> tuple[str | None, str]:
    """Return ``(TOML text or None for a dict, where it came from)`` of a spec source.

    A one-line string that names a file, or has no ``=``, is a path; any other string is
    TOML text.
    """
    if isinstance(source, Path) or (isinstance(source, str) and "\n" not in source and (
            "=" not in source or Path(source).is_file())):
        path = Path(source)
        try:
            return path.read_text(), str(path)
        except OSError as exc:
            raise SpecError(f"spec: cannot read {path}: {exc.strerror or exc}") from None
    if isinstance(source, str):
        return source, "spec"
    if isinstance(source, dict):
        return None, "spec"
    raise SpecError(f"spec: expected a TOML path, TOML text or a dict, got "
                    f"{type(source).__name__}")


class _Reader:
    """Validates parsed TOML, naming ``table.key`` and its line in every message."""

    def __init__(self, data: dict, text: str | None, where: str,
                 base: Path | None = None) -> None:
        self.data, self.text, self.where = data, text, where
        self.base = base  # where a relative scenario file is (the spec's folder)
        self.controller_names: tuple[str, ...] = ()

    def fail(self, table: str, key: str | None, message: str) -> SpecError:
        name = table if key is None else f"{table}.{key}"
        line = self.line(table, key)
        at = f"{self.where}, line {line}" if line else self.where
        return SpecError(f"{at}: {name}: {message}")

    def line(self, table: str, key: str | None) -> int | None:
        """The line of ``key`` in ``[table]`` (of the header when key is None)."""
        return None if self.text is None else toml_line(self.text, table, key)

    def spec(self, max_runs: int | None = None) -> Spec:
        """The validated study: its keys, its values, its size and its runs, in that order."""
        study = self.study()
        name, scenario, digest = self.scenario(study)
        plant = self.plant(study.get("plant", "model"))
        backend = self.choice("backend", study.get("backend", "auto"), BACKENDS)
        controllers = self.controllers(study.get("controllers", ["computed-torque"]))
        self.controller_names = controllers
        duration, dt, periods = self.timing(study, scenario)
        transient = self.transient(
            study.get("transient", default_transient(scenario.transient, duration)), duration)
        metrics = self.metrics(study.get("metrics", list(METRICS)))
        seed = self.integer("study", "seed", study.get("seed", 0), 0)
        save_series = self.boolean("save_series", study.get("save_series", False))
        cap = self.integer("study", "max_runs", study.get("max_runs", DEFAULT_MAX_RUNS), 1)
        grid, zipped, random, fixed = self.axis_tables(plant)
        self.check_set_once(grid, zipped, random, fixed)
        spec = Spec(scenario=name, controllers=controllers, duration=float(duration),
                    dt=float(dt), transient=transient,
                    name=str(study.get("name", "")), plant=plant, backend=backend,
                    metrics=metrics, seed=seed, save_series=save_series, grid=grid,
                    random=random, fixed=fixed, max_runs=max_runs or cap, source=self.text,
                    zip=zipped, scenario_digest=digest)
        self.check_size(spec, study)
        self.check_ranges(spec, periods)
        self.check_runs(spec)
        self.check_laws(spec)
        return spec

    # ----------------------------------------------------------------- the [study] table
    def study(self) -> dict:
        """The ``[study]`` table, once every table's name and every key of it is known."""
        for table in self.data:
            if table not in _TABLES:
                raise self.fail(table, None, "unknown table; expected [study], [grid], "
                                             "[zip], [random] or [fixed]")
            if not isinstance(self.data[table], dict):
                raise self.fail(table, None, "expected a table")
        study = self.data.get("study")
        if study is None:
            raise SpecError(f"{self.where}: study: missing the [study] table")
        for key in study:
            if key not in _STUDY_KEYS:
                raise self.fail("study", key, f"unknown key; expected one of "
                                              f"{', '.join(_STUDY_KEYS)}")
        return study

    def scenario(self, study: dict) -> tuple[str, Scenario, str]:
        """The scenario as runs name it, the scenario, and a file's digest ("" if none).

        A registered name, ``module:attr``, or a scenario file (relative to the spec's
        folder), which the runs name by its absolute path.
        """
        from wmm import registry, scenarios
        from wmm.exceptions import WmmError
        from wmm.scenarios.file import is_scenario_file

        if "scenario" not in study:
            raise self.fail("study", None, "missing 'scenario' (one of "
                                           f"{', '.join(scenarios.names())}, module:attr, or "
                                           "a scenario file's path)")
        name = study["scenario"]
        if not isinstance(name, str):
            raise self.fail("study", "scenario", f"expected a scenario's name, module:attr "
                                                 f"or a file's path, got {name!r}")
        digest = ""
        if is_scenario_file(name):
            path = Path(name).expanduser()
            if not path.is_absolute() and self.base is not None:
                path = self.base / path
            name = str(path.absolute())
            try:
                digest = hashlib.sha256(path.read_bytes()).hexdigest()
            except OSError as exc:
                raise self.fail("study", "scenario", f"cannot read the scenario file {path}: "
                                                     f"{exc.strerror or exc}") from None
        elif name not in scenarios.names() and not registry.is_reference(name):
            raise self.fail("study", "scenario", f"unknown {name!r}; expected one of "
                                                 f"{', '.join(scenarios.names())}, "
                                                 "module:attr, or a scenario file's path")
        try:
            return name, scenarios.get(name), digest
        except WmmError as exc:
            raise self.fail("study", "scenario", str(exc)) from None

    def timing(self, study: dict, scenario: Scenario) -> tuple[float, float, int]:
        """``(duration [s], dt [s], periods)``: the scenario's where the study sets none."""
        duration = self.positive("duration", study.get("duration", scenario.duration))
        dt = self.positive("dt", study.get("dt", scenario.dt))
        if dt > duration:
            raise self.fail("study", "dt", f"expected dt <= duration ({duration:g} s), got "
                                           f"{dt:g}")
        if duration / dt > 10_000_000:
            raise self.fail("study", "duration", f"{duration / dt:.3g} periods per run; "
                                                 f"expected at most 1e7")
        return duration, dt, self.periods(duration, dt)

    def transient(self, value: object, duration: float) -> float:
        """The start of the after-transient window [s], inside the run."""
        if not _number(value) or not 0 <= value < duration:
            raise self.fail("study", "transient", f"expected 0 <= transient < duration "
                                                  f"({duration:g} s), got {value!r}")
        return float(value)

    def metrics(self, value: object) -> tuple[str, ...]:
        """Distinct names of :data:`~wmm.studies.metrics.METRICS`."""
        if (not isinstance(value, list) or not value
                or any(not isinstance(m, str) or m not in METRICS for m in value)
                or len(set(value)) != len(value)):
            raise self.fail("study", "metrics", f"expected a list of distinct names among "
                                                f"{', '.join(METRICS)}; got {value!r}")
        return tuple(value)

    def integer(self, table: str, key: str, value: object, least: int) -> int:
        """An integer ``>= least`` (a bool is none)."""
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise self.fail(table, key, f"expected an integer >= {least}, got {value!r}")
        return value

    def boolean(self, key: str, value: object) -> bool:
        """``true`` or ``false``."""
        if not isinstance(value, bool):
            raise self.fail("study", key, f"expected true or false, got {value!r}")
        return value

    # ----------------------------------------------------------------- the axes' tables
    def axis_tables(self, plant: str) -> tuple[dict, dict, dict, dict]:
        """``(grid, zip, random, fixed)``, each value checked against its axis."""
        grid = {key: self.values("grid", key, values, plant)
                for key, values in self.data.get("grid", {}).items()}
        zipped = self.zipped(self.data.get("zip"), plant)
        fixed = {key: self.values("fixed", key, [value], plant)[0]
                 for key, value in self.data.get("fixed", {}).items()}
        random = self.random(self.data.get("random"), plant)
        return grid, zipped, random, fixed

    def zipped(self, table: dict | None, plant: str) -> dict:
        """The ``[zip]`` lists: each checked as a grid's, all of one length."""
        if table is None:
            return {}
        if not table:
            raise self.fail("zip", None, "no axis to zip (e.g. kp = [4.0, 9.0] and "
                                         "kd = [4.0, 6.0])")
        zipped: dict[str, list] = {}
        for key, values in table.items():
            zipped[key] = self.values("zip", key, values, plant, distinct=False)
            first, length = next(iter(zipped.items()))
            if len(zipped[key]) != len(length):
                raise self.fail("zip", key, f"{len(zipped[key])} values, but zip.{first} has "
                                            f"{len(length)}: the lists of [zip] advance "
                                            "together and need one length")
        rows = [json.dumps(row) for row in zip(*zipped.values(), strict=True)]
        if len(set(rows)) != len(rows):
            raise self.fail("zip", None, "a row listed twice (the same value of every "
                                         "axis at two places)")
        return zipped

    def check_set_once(self, grid: dict, zipped: dict, random: dict, fixed: dict) -> None:
        """Refuse an axis in more than one of [grid], [zip], [random] and [fixed]."""
        seen: set[str] = set()
        for table, keys in (("grid", grid), ("zip", zipped), ("random", random.get("axes", {})),
                            ("fixed", fixed)):
            for key in keys:
                if key in seen:
                    raise self.fail(table, key, "set twice (in [grid], [zip], [random] or "
                                                "[fixed])")
                seen.add(key)

    def check_size(self, spec: Spec, study: dict) -> None:
        """Refuse more runs than ``max_runs``, counted before anything is expanded."""
        try:
            spec.check_count()
        except SpecError as exc:
            table, key = (("study", "max_runs") if "max_runs" in study else
                          ("grid", None) if spec.grid else ("random", "count"))
            raise self.fail(table, key, str(exc)) from None

    def periods(self, duration: float, dt: float) -> int:
        """The run's number of control periods; dt must divide the duration."""
        from wmm.sim.loop import step_count

        try:
            return step_count(duration, dt)
        except InvalidArgumentError:
            raise self.fail("study", "dt", f"{dt!r} s does not divide the duration "
                                           f"{duration!r} s ({duration / dt:.6g} periods); "
                                           "choose dt = duration / N") from None

    def check_ranges(self, spec: Spec, periods: int) -> None:
        """Refuse the values that depend on the run.

        A delay of the whole run or longer, a half-track error that leaves no half-track, a
        normal draw outside its axis's range.
        """
        normal = self.check_normal_draws(spec)
        self.check_delay(spec, normal, periods)
        if "half_track_error" in spec.axes:
            self.check_half_track(spec, normal)

    def check_normal_draws(self, spec: Spec) -> dict[str, list]:
        """Refuse a normal draw outside its axis's range; return the normal draws by axis."""
        drawn = spec.random.get("axes", {})
        if not any(d == "normal" for d, _ in drawn.values()):
            return {}
        rows = spec.draws()
        columns = {name: [row[name] for row in rows] for name, (d, _) in drawn.items()
                   if d == "normal"}
        for name, values in columns.items():
            for i, value in enumerate(values):
                problem = spec.axis(name).check(value)
                if problem:
                    raise self.fail("random", name, f"normal: draw {i}: {problem}"
                                                    f"{_units(spec.axis(name))}")
        return columns

    def check_delay(self, spec: Spec, normal: dict[str, list], periods: int) -> None:
        """Refuse a delay of the whole run or longer."""
        for table, value in _extremes(spec, normal, "delay"):
            if value >= periods:
                raise self.fail(table, "delay", f"a delay of {value} periods is the whole run "
                                                f"or longer ({periods} periods of "
                                                f"{spec.dt:g} s); expected < {periods}")

    def check_half_track(self, spec: Spec, normal: dict[str, list]) -> None:
        """Refuse a half-track error that leaves the scenario's robot no half-track."""
        half_track = setup(spec.scenario).robot.half_track
        for table, value in _extremes(spec, normal, "half_track_error"):
            if value <= -half_track:
                raise self.fail(table, "half_track_error", f"expected > {-half_track:g} "
                                f"(the half-track of {spec.scenario}'s robot is "
                                f"{half_track:g} m), got {value!r} [m]")

    def check_runs(self, spec: Spec) -> None:
        """Build every run's perturbations: combinations refused here, not mid-study.

        The axes of one target (the payload's, the disturbance's...) are built together, once
        per distinct combination of their values.
        """
        from dataclasses import replace

        from wmm.exceptions import WmmError

        seen = set()
        for run in spec.runs():
            groups: dict[str, dict] = {}
            for name, value in run.parameters.items():
                groups.setdefault(spec.axis(name).target, {})[name] = value
            for target, parameters in groups.items():
                key = (target, tuple(sorted(parameters.items())))
                if key in seen:
                    continue
                seen.add(key)
                try:
                    arguments(replace(run, parameters=parameters))
                except WmmError as exc:
                    raise SpecError(f"{self.where}: run {run.index} ({run.controller}, "
                                    f"{run.parameters}): {exc}") from None

    def check_laws(self, spec: Spec) -> None:
        """Build each law with each distinct value of its own parameters.

        Those of no built-in axis: a value its constructor refuses is refused here, not
        mid-study.
        """
        from wmm.exceptions import WmmError

        own = [name for name in spec.axes if name not in AXES]
        if not own:
            return
        scenario = setup(spec.scenario)
        from wmm import scenarios

        recipe = scenarios.get(spec.scenario)
        seen: set[tuple] = set()
        for run in spec.runs():
            gains = {name: run.parameters[name] for name in own if name in run.parameters}
            key = (run.controller, json.dumps(gains, sort_keys=True))
            if not gains or key in seen:
                continue
            seen.add(key)
            try:
                recipe.controller(run.controller, scenario, **gains)
            except (WmmError, TypeError, ValueError) as exc:
                raise SpecError(f"{self.where}: run {run.index} ({run.controller}, {gains}): "
                                f"the law refuses it: {type(exc).__name__}: {exc}") from None

    # ----------------------------------------------------------------- values
    def choice(self, key: str, value: object, options: tuple[str, ...]) -> str:
        if value not in options:
            raise self.fail("study", key, f"expected one of {', '.join(options)}, got "
                                          f"{value!r}")
        return value

    def plant(self, value: object) -> str:
        """A plant's name, checked by importing it.

        ``model``, ``mujoco``, one an installed package registers, or ``module:attr``.
        """
        from wmm.sim.perturbations import plant_class

        if not isinstance(value, str) or not value:
            raise self.fail("study", "plant", f"expected a plant's name (one of "
                                              f"{', '.join(PLANTS)}, a registered one or "
                                              f"module:attr), got {value!r}")
        try:
            plant_class(value)
        except RegistryError as exc:
            raise self.fail("study", "plant", str(exc)) from None
        return value

    def positive(self, key: str, value: object) -> float:
        if not _number(value) or value <= 0:
            raise self.fail("study", key, f"expected a positive number [s], got {value!r}")
        return float(value)

    def controllers(self, value: object) -> tuple[str, ...]:
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not value:
            raise self.fail("study", "controllers", f"expected a list of controller names, "
                                                    f"got {value!r}")
        for name in value:
            try:
                controller_class(name)
            except RegistryError as exc:
                raise self.fail("study", "controllers", str(exc)) from None
        if len(set(value)) != len(value):
            raise self.fail("study", "controllers", f"a controller listed twice: {value!r}")
        return tuple(value)

    def axis(self, table: str, key: str, plant: str) -> Axis:
        from wmm.scenarios import law_parameters

        if key == "dt":  # a law's dt is told the run's period: an axis would set it apart
            raise self.fail(table, key, "the run's period is [study] dt, and a law that takes "
                                        "dt is told it; one study has one dt")
        try:
            axis = study_axis(key, self.controller_names)
        except LawParameterError as exc:
            raise self.fail(table, key, str(exc)) from None
        if axis is None:
            own = "; ".join(f"{c} takes {', '.join(law_parameters(controller_class(c))) or 'none'}"
                            for c in self.controller_names)
            raise self.fail(table, key, f"unknown axis: neither a parameter of the study's "
                                        f"laws ({own}) nor one of {', '.join(AXES)}")
        if not any(axis.applies(c) for c in self.controller_names):
            raise self.fail(table, key, f"no controller of the study uses it (it applies to "
                                        f"{', '.join(axis.controllers)})")
        if axis.plants and plant not in axis.plants:
            raise self.fail(table, key, f"applies to the {', '.join(axis.plants)} plant, "
                                        f"not {plant!r}")
        return axis

    def values(self, table: str, key: str, values: object, plant: str,
               distinct: bool = True) -> list:
        axis = self.axis(table, key, plant)
        if not isinstance(values, list) or not values:
            raise self.fail(table, key, f"expected a non-empty list of values, got {values!r}")
        for value in values:
            problem = axis.check(value)
            if problem:
                raise self.fail(table, key, f"{problem}{_units(axis)}")
        values = [_canonical(axis, v) for v in values]
        if distinct and len({json.dumps(v) for v in values}) != len(values):
            raise self.fail(table, key, f"a value listed twice: {values!r}")
        return values

    def random(self, table: dict | None, plant: str) -> dict:
        if table is None:
            return {}
        count, seed = table.get("count"), table.get("seed", 0)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise self.fail("random", "count", f"expected an integer >= 1, got {count!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise self.fail("random", "seed", f"expected an integer >= 0, got {seed!r}")
        axes = {}
        for key, draw in table.items():
            if key in ("count", "seed"):
                continue
            axis = self.axis("random", key, plant)
            if not isinstance(draw, dict) or len(draw) != 1:
                raise self.fail("random", key, f"expected one distribution, e.g. "
                                               f"{{ uniform = [0.0, 1.0] }}; got {draw!r}")
            (distribution, parameters), = draw.items()
            if distribution not in DISTRIBUTIONS:
                raise self.fail("random", key, f"unknown distribution {distribution!r}; "
                                               f"expected {', '.join(DISTRIBUTIONS)}")
            if axis.kind in ("bool", "str", "any") and distribution != "choice":
                raise self.fail("random", key, f"{distribution}: {key} is no number axis; "
                                               "draw it with choice = [...]")
            axes[key] = (distribution, self.distribution(key, axis, distribution, parameters))
        if not axes:
            raise self.fail("random", None, "no axis to draw (e.g. payload = "
                                            "{ uniform = [0.0, 0.2] })")
        return {"count": count, "seed": seed, "axes": axes}

    def distribution(self, key: str, axis: Axis, distribution: str, parameters: object
                     ) -> list:
        """The checked parameters of a ``[random]`` axis's distribution."""
        self.check_parameter_count(key, distribution, parameters)
        assert isinstance(parameters, list)  # check_parameter_count refuses the rest
        if distribution == "choice":
            return self.choices(key, axis, parameters)
        if not all(_number(p) for p in parameters):
            raise self.fail("random", key, f"{distribution}: expected numbers, got "
                                           f"{parameters!r}")
        if distribution == "normal":
            return self.normal(key, axis, parameters)
        return self.interval(key, axis, distribution, parameters)

    def check_parameter_count(self, key: str, distribution: str, parameters: object) -> None:
        """Refuse parameters that are no list of the distribution's size."""
        size = DISTRIBUTIONS[distribution]
        if not isinstance(parameters, list) or not parameters or (
                size and len(parameters) != size):
            shape = "a non-empty list" if not size else f"{size} numbers"
            raise self.fail("random", key, f"{distribution}: expected {shape}, got "
                                           f"{parameters!r}")

    def choices(self, key: str, axis: Axis, parameters: list) -> list:
        """The values of a ``choice``, each admissible, in one spelling."""
        for value in parameters:
            problem = axis.check(value)
            if problem:
                raise self.fail("random", key, f"choice: {problem}{_units(axis)}")
        return [_canonical(axis, v) for v in parameters]

    def normal(self, key: str, axis: Axis, parameters: list) -> list:
        """``[mean, sigma]`` of a ``normal``, for a real axis of range ``[-a, a]``."""
        a, b = parameters
        if b < 0:
            raise self.fail("random", key, f"normal: expected a sigma >= 0, got {b!r}")
        if not axis.symmetric or axis.kind == "int":
            raise self.fail("random", key, f"normal: unbounded draws for an axis that "
                                           f"must be {'>' if axis.strict else '>='} "
                                           f"{axis.lower:g}; use uniform or loguniform")
        problem = axis.check(float(a))
        if problem:
            raise self.fail("random", key, f"normal: the mean: {problem}{_units(axis)}")
        return [float(a), float(b)]

    def interval(self, key: str, axis: Axis, distribution: str, parameters: list) -> list:
        """``[low, high]`` of a ``uniform``, ``loguniform`` or ``integers``, both admissible."""
        a, b = parameters
        if b < a:
            raise self.fail("random", key, f"{distribution}: expected low <= high, got "
                                           f"{parameters!r}")
        self.check_interval_kind(key, axis, distribution, parameters)
        for end in (a, b):
            problem = axis.check(int(end) if axis.kind == "int" else float(end))
            if problem:
                raise self.fail("random", key, f"{distribution}: {problem}{_units(axis)}")
        return [a, b] if distribution == "integers" else [float(a), float(b)]

    def check_interval_kind(self, key: str, axis: Axis, distribution: str,
                            parameters: list) -> None:
        """Refuse ends of the wrong kind for the distribution.

        Integers' ends that are not integers, loguniform's ``low <= 0``, and a real
        distribution over an integer axis.
        """
        if distribution == "integers" and not all(isinstance(p, int) for p in parameters):
            raise self.fail("random", key, f"integers: expected integers, got {parameters!r}")
        if distribution == "loguniform" and parameters[0] <= 0:
            raise self.fail("random", key, f"loguniform: expected 0 < low, got "
                                           f"{parameters[0]!r}")
        if distribution in ("uniform", "loguniform") and axis.kind == "int":
            raise self.fail("random", key, f"{distribution}: {key} takes integers; use "
                                           f"integers = [low, high]")


def _extremes(spec: Spec, normal: dict[str, list], name: str) -> list[tuple[str, Any]]:
    """``(table, value)`` pairs that bound the values of axis ``name`` in ``spec``.

    Each grid value, the fixed value, or the normal draws (else the distribution's
    parameters: a uniform's ends, a choice's values).
    """
    if name in spec.grid:
        return [("grid", v) for v in spec.grid[name]]
    if name in spec.zip:
        return [("zip", v) for v in spec.zip[name]]
    if name in spec.fixed:
        return [("fixed", spec.fixed[name])]
    drawn = spec.random.get("axes", {})
    if name in drawn:
        return [("random", v) for v in normal.get(name, drawn[name][1])]
    return []


def _canonical(axis: Axis, value: float | str) -> object:
    """One spelling per value: floats for real axes and numeric limits, no ``-0.0``."""
    if axis.kind in ("int", "bool", "str") or value == "urdf" or (
            axis.kind == "any" and not _number(value)):
        return value
    return float(value) + 0.0


def _units(axis: Axis) -> str:
    return f" [{axis.units}]" if axis.units else ""


def _number(value: object) -> TypeGuard[float]:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))
