"""Every benchmark case runs once in quick mode, its report follows the schema, and the
fast paths give the reference path's numbers."""

from __future__ import annotations

import json

import pytest

from benchmarks import batch, registry, scaling
from benchmarks.__main__ import load_cases, main


@pytest.fixture(scope="module")
def report():
    load_cases()
    return registry.run(registry.REGISTRY.select(None), quick=True, echo=lambda _: None)


def test_every_case_ran_and_matches_its_reference(report):
    names = set(report["cases"])
    for required in ("pinocchio/crba [H]", "pinocchio/coriolis [C]", "pinocchio/gravity [G]",
                     "pinocchio/nonLinearEffects", "wmm/reduced Hbar, Cbar, Gbar",
                     "wmm/operational space H~, C~, G~", "wmm/computed-torque step",
                     "wmm/forward dynamics (reduced)",
                     "wmm/RK4 step (4 evaluations, manifold chart)",
                     "floor/control step (Pinocchio calls only)",
                     "closed-form/control terms (one fused CSE function)",
                     "closed-form/computed-torque step", "mujoco/mass matrix + bias forces"):
        assert required in names
    from wmm.sim import native

    if native.AVAILABLE:  # the C++ cases and their floors, timed in C++, do not vanish
        for required in ("cpp-floor/control step (timed in C++)",
                         "native/computed-torque step (timed in C++)",
                         "native/computed-torque step (called from Python)",
                         "cpp-floor/forward dynamics (timed in C++)",
                         "native/forward dynamics (timed in C++)",
                         "cpp-floor/RK4 step (timed in C++)", "native/RK4 step (timed in C++)"):
            assert required in names
    checked = [name for name, case in report["cases"].items() if case["checks"]]
    assert len(checked) >= 10
    assert {name: case["mismatches"] for name, case in report["cases"].items()
            if case["mismatches"]} == {}


def test_report_schema_and_ratios(report, tmp_path):
    registry.validate(report)
    path = tmp_path / "bench.json"
    registry.save(report, path)
    loaded = json.loads(path.read_text())
    registry.validate(loaded)
    ratios = loaded["cases"]["wmm/computed-torque step"]["ratios"]
    assert list(ratios) == ["floor/control step (Pinocchio calls only)"]
    assert ratios["floor/control step (Pinocchio calls only)"] > 0
    table = registry.compare(loaded, loaded)
    assert "wmm/computed-torque step" in table and "1.00" in table
    with pytest.raises(ValueError, match="schema"):
        registry.validate({**loaded, "schema": "other"})


def test_command_line_save_and_compare(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["--quick", "--filter", "pinocchio/crba", "--save", str(a)]) == 0
    assert main(["--quick", "--filter", "pinocchio/crba", "--save", str(b)]) == 0
    assert main(["--compare", str(a), str(b)]) == 0
    assert "pinocchio/crba [H]" in capsys.readouterr().out


def test_scaling_quick_agrees_with_the_closed_form(tmp_path):
    assert scaling.main(["--quick", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "scaling.json").read_text())["rows"]
    assert [r["links"] for r in rows] == [3, 4]
    assert all(r["closed_form_max_difference"] < 1e-8 for r in rows)
    assert (tmp_path / "scaling.png").stat().st_size > 10_000


def test_batched_terms_equal_the_loop():
    assert batch.main(["--states", "300"]) == 0


@pytest.mark.parametrize("repeat_once", [False, True])
def test_the_timer_measures_a_known_duration(repeat_once, monkeypatch):
    """A call that lasts 300 us on the timer's clock times at 300 us per call (not per sample,
    not 2x). The clock is a counter each call advances, so a loaded machine changes nothing."""
    now = [0]
    monkeypatch.setattr(registry.time, "perf_counter_ns", lambda: now[0])

    def lasts(microseconds: float) -> None:
        now[0] += int(microseconds * 1000)

    prepared = registry.Prepared(lasts, [(300.0,)] * 8, repeat_once=repeat_once)
    timing = registry.time_case(prepared, quick=True)
    assert timing.median == 300.0
    assert timing.calls == (3 if repeat_once else 24)
    assert timing.p5 <= timing.median <= timing.p95
