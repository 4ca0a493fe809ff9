"""A registry of benchmark cases, their timing, and the JSON report.

A case is a setup function returning a :class:`Prepared`: the timed call, the argument
tuples it cycles through (many random states), and a check of its result against the
reference path. Timing runs the call over all the states, after a warm-up, timing every
call on its own (``perf_counter_ns``, the clock's own cost measured and subtracted), and
reports the median and percentiles of those per-call times. A whole run (``repeat_once``)
is timed as one call per sample. A native case may instead time itself inside C++
(``inside``): the same statistics, of the samples its own clock took.

A case names its baselines, measured in the same run; the report gives its ratio to each.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

SCHEMA = "wmm-benchmark/3"


class Check(NamedTuple):
    """One comparison of a case's result with the reference path."""

    label: str
    value: Any
    reference: Any
    atol: float = 1e-9


@dataclass(frozen=True)
class Prepared:
    """What a case's setup returns.

    Attributes:
        call: The timed callable.
        args: Argument tuples, one call each per sample (the random states).
        check: Returns the comparisons of the case's results with the reference path.
        repeat_once: Time a single call per sample (a whole run), not the state loop.
        rounds: Timed rounds over the states (a default by mode when None).
        inside: ``inside(rounds) -> samples [us]``: calls timed by the native core's own
            clock, replacing the Python clock's (``call`` then only warms up).
    """

    call: Callable[..., Any]
    args: Sequence[tuple]
    check: Callable[[], list[Check]] = lambda: []
    repeat_once: bool = False
    rounds: int | None = None
    inside: Callable[[int], np.ndarray] | None = None


@dataclass(frozen=True)
class Case:
    """A named benchmark case.

    Attributes:
        name: ``group/name``.
        setup: ``setup(quick) -> Prepared``, not timed.
        baselines: Names of the cases this one is reported against (ratios).
        description: What is timed.
    """

    name: str
    setup: Callable[[bool], Prepared]
    baselines: tuple[str, ...] = ()
    description: str = ""


@dataclass
class Registry:
    """The benchmark cases, by name, in registration order."""

    cases: dict[str, Case] = field(default_factory=dict)

    def register(self, name: str, baseline: str | tuple[str, ...] | None = None) -> Callable:
        """Decorator: register ``setup(quick) -> Prepared`` as case ``name``."""
        baselines = (baseline,) if isinstance(baseline, str) else tuple(baseline or ())

        def decorate(setup: Callable[[bool], Prepared]) -> Callable[[bool], Prepared]:
            if name in self.cases:
                raise ValueError(f"benchmark case {name!r} registered twice")
            self.cases[name] = Case(name, setup, baselines, (setup.__doc__ or "").strip())
            return setup
        return decorate

    def select(self, pattern: str | None) -> list[Case]:
        """Return the cases whose name contains ``pattern`` (all when None)."""
        return [c for c in self.cases.values() if pattern is None or pattern in c.name]


REGISTRY = Registry()


class Timing(NamedTuple):
    """Timing of one case: statistics of individual calls [us].

    Attributes:
        median: Median time of one call.
        p5: 5th percentile of one call.
        p95: 95th percentile of one call.
        mean: Mean time of one call.
        calls: Number of timed calls.
    """

    median: float
    p5: float
    p95: float
    mean: float
    calls: int


def clock_overhead(repeat: int = 20000) -> float:
    """The median cost [ns] of reading ``perf_counter_ns`` twice with nothing between."""
    clock = time.perf_counter_ns
    times = np.empty(repeat)
    for i in range(repeat):
        start = clock()
        times[i] = clock() - start
    return float(np.median(times))


class _Timer:
    """One prepared case, timed a round at a time (a round: one call per state)."""

    def __init__(self, prepared: Prepared, quick: bool) -> None:
        self.prepared = prepared
        self.args = list(prepared.args)[:1] if prepared.repeat_once else list(prepared.args)
        warmup, rounds = (1, 3) if quick else (1 if prepared.repeat_once else 3,
                                               15 if prepared.repeat_once else 200)
        if prepared.rounds is not None:
            rounds = min(rounds, prepared.rounds) if quick else prepared.rounds
        self.rounds, self.samples = rounds, []
        for _ in range(warmup):
            for a in self.args:
                prepared.call(*a)
        self.overhead = 0.0 if prepared.inside else clock_overhead(2000 if quick else 20000)

    def round(self) -> None:
        """Time one more round."""
        if self.prepared.inside is not None:
            self.samples.append(np.asarray(self.prepared.inside(1), dtype=float))
            return
        call, clock = self.prepared.call, time.perf_counter_ns
        times = np.empty(len(self.args))
        for i, a in enumerate(self.args):
            start = clock()
            call(*a)
            times[i] = clock() - start
        self.samples.append(np.maximum(times - self.overhead, 0.0) * 1e-3)

    def timing(self) -> Timing:
        """The statistics of every round so far."""
        return _statistics(np.concatenate(self.samples))


def time_case(prepared: Prepared, quick: bool) -> Timing:
    """Time a prepared case on its own: warm-up, then every call timed on its own."""
    timer = _Timer(prepared, quick)
    for _ in range(timer.rounds):
        timer.round()
    return timer.timing()


def _statistics(us: np.ndarray) -> Timing:
    return Timing(float(np.median(us)), float(np.percentile(us, 5)), float(np.percentile(us, 95)),
                  float(us.mean()), int(us.size))


def run(cases: Sequence[Case], quick: bool = False, check: bool = True,
        echo: Callable[[str], None] = print) -> dict:
    """Run ``cases`` and return the JSON-ready report.

    numpy's BLAS is held to one thread meanwhile: its idle threads spin on the other core
    and slowed the native loop by up to 1.5 x.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _run(cases, quick, check, echo)


def _run(cases: Sequence[Case], quick: bool, check: bool, echo: Callable[[str], None]) -> dict:
    """Prepare and check every case, then time them round-robin, one round each in turn.

    Interleaved, a case and its baselines sample the machine's load alike: a burst of
    noise from a neighbour slows them all, not only whichever ran during it.
    """
    timers, results = {}, {}
    for case in cases:
        prepared = case.setup(quick)
        checks = prepared.check() if check else []
        mismatches = [c.label for c in checks
                      if not np.allclose(c.value, c.reference, rtol=0, atol=c.atol)]
        timers[case.name] = _Timer(prepared, quick)
        results[case.name] = {"baselines": list(case.baselines),
                              "timed": "inside" if prepared.inside else "python",
                              "description": case.description, "checks": len(checks),
                              "mismatches": mismatches}
    for r in range(max((t.rounds for t in timers.values()), default=0)):
        for timer in timers.values():
            if r < timer.rounds:
                timer.round()
    for name, timer in timers.items():
        timing = timer.timing()
        results[name].update(timing._asdict())
        mismatches = results[name]["mismatches"]
        echo(f"{name:<42} median {timing.median:10.2f} us  p5 {timing.p5:9.2f}  "
             f"p95 {timing.p95:9.2f}" + (f"  MISMATCH {mismatches}" if mismatches else ""))
    for result in results.values():
        result["ratios"] = {name: result["median"] / results[name]["median"]
                            for name in result["baselines"] if name in results}
    return {"schema": SCHEMA, "quick": quick, "machine": machine(), "cases": results}


def machine() -> dict:
    """Describe the machine and the versions that the timings depend on."""
    import pinocchio

    info = {"platform": platform.platform(), "processor": platform.processor(),
            "python": platform.python_version(), "numpy": np.__version__,
            "pinocchio": pinocchio.__version__, "time": time.strftime("%Y-%m-%d %H:%M:%S")}
    try:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        info["cpu"] = names[0] if names else ""
        info["cores"] = len(names)
    except OSError:
        pass
    return info


def save(report: dict, path: str | Path) -> None:
    """Write a report as JSON (through a temporary file)."""
    from wmm._files import atomic_write

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write(Path(path), lambda f: f.write(json.dumps(report, indent=2).encode()))


def compare(a: dict, b: dict) -> str:
    """Return a table of the medians of two reports and their ratios (b / a)."""
    lines = [f"{'case':<42}{'A [us]':>12}{'B [us]':>12}{'B / A':>9}"]
    for name, ra in a["cases"].items():
        rb = b["cases"].get(name)
        if rb is None:
            continue
        lines.append(f"{name:<42}{ra['median']:>12.2f}{rb['median']:>12.2f}"
                     f"{rb['median'] / ra['median']:>9.2f}")
    return "\n".join(lines)


def validate(report: dict) -> None:
    """Raise ``ValueError`` if ``report`` does not follow the schema."""
    if report.get("schema") != SCHEMA:
        raise ValueError(f"schema: expected {SCHEMA!r}, got {report.get('schema')!r}")
    for key in ("quick", "machine", "cases"):
        if key not in report:
            raise ValueError(f"report: missing {key!r}")
    for name, case in report["cases"].items():
        for key, kind in (("median", float), ("p5", float), ("p95", float), ("mean", float),
                          ("calls", int), ("checks", int), ("mismatches", list),
                          ("baselines", list), ("ratios", dict), ("timed", str)):
            if not isinstance(case.get(key), kind):
                raise ValueError(f"cases[{name!r}].{key}: expected {kind.__name__}")
        if not case["p5"] <= case["median"] <= case["p95"]:
            raise ValueError(f"cases[{name!r}]: percentiles out of order")
        if not set(case["ratios"]) <= set(case["baselines"]):
            raise ValueError(f"cases[{name!r}].ratios: a ratio to a case not among baselines")
