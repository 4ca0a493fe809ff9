"""Every example runs, with a short duration, and shows what its docstring says."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import wmm.studies

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.__doc__ and len(module.__doc__.splitlines()) > 3  # it says what it shows
    return module


def test_every_example_is_tested():
    tested = {"paper_reproduction", "tiago_level_gripper", "custom_controller", "live_viewer",
              "compare_plants", "robustness", "monte_carlo_study",
              "custom_task"}  # tests/test_authoring.py
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested
    assert [p.name for p in EXAMPLES.glob("*.ipynb")] == ["viewer.ipynb"]  # run by nbmake


def test_paper_reproduction(tmp_path, capsys):
    result = load("paper_reproduction").main(["--duration", "12", "--out", str(tmp_path)])
    assert result.completed and (tmp_path / "errors_platform.png").is_file()
    out = capsys.readouterr().out
    assert "x_C: max |e| after 10 s" in out and "(paper: < 0.001)" in out
    late = result.t >= 10.0
    assert np.abs(result.error[late, :3]).max() < 0.02
    assert np.abs(result.error[late, 3:]).max() < 0.001


def test_tiago_level_gripper(capsys):
    result = load("tiago_level_gripper").main(["--duration", "2"])
    assert result.completed and result.error.shape[1] == 7
    out = capsys.readouterr().out
    assert "ry_arm_tool_link, rz_arm_tool_link, x_C" in out and "rx_arm" not in out
    assert "approach axis's height component at the end" in out
    # The orientation rows start away from zero and come down.
    assert np.abs(result.error[-1, 3:5]).max() < 0.5 * np.abs(result.error[0, 3:5]).max()


def test_custom_controller_equals_the_built_in_law(capsys):
    results = load("custom_controller").main(["--duration", "2"])
    difference = np.abs(results["impedance"].tau - results["computed-torque"].tau).max()
    assert difference < 1e-10  # the same law written twice; observed 1e-14
    assert "largest torque difference" in capsys.readouterr().out


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_live_viewer(capsys):
    url = load("live_viewer").main(["--duration", "0.5", "--no-wait"])
    assert url.startswith("http://127.0.0.1:")
    assert "frames at 2 x real time" in capsys.readouterr().out


def test_compare_plants(tmp_path):
    rows = load("compare_plants").main(["--duration", "2", "--scenario", "paper-line",
                                        "--controller", "computed-torque", "--out",
                                        str(tmp_path)])
    assert [(r["plant"], r["status"]) for r in rows] == [("model", "completed"),
                                                         ("mujoco", "completed")]
    assert rows[0]["lateral_slip_after_transient"] == 0.0  # the model cannot slip
    assert rows[1]["lateral_slip_after_transient"] > 0.0
    assert (tmp_path / "compare_plants.csv").read_text().count("\n") == 3
    assert (tmp_path / "compare_plants.png").stat().st_size > 10_000


def test_robustness_report(tmp_path):
    rows = load("robustness").main(["--quick", "--duration", "8", "--laws", "computed-torque",
                                    "observer", "--out", str(tmp_path)])
    assert len(rows) == 2 * (3 + 2 + 2 + 2)
    by = {(r["axis"], r["level"], r["controller"]): r for r in rows}
    wrong = by[("mass scale [-]", 0.8, "computed-torque")]["ee_error_after_transient"]
    held = by[("mass scale [-]", 0.8, "observer")]["ee_error_after_transient"]
    assert held < 0.1 * wrong  # observed 8.4e-3 against 0.39 m
    heavy = by[("payload [kg]", 2.0, "computed-torque")]
    assert heavy["status"] == "diverged" and heavy["cause"]  # marked with its cause
    assert by[("payload [kg]", 2.0, "observer")]["status"] == "completed"
    assert (tmp_path / "robustness.png").stat().st_size > 10_000
    assert (tmp_path / "robustness.csv").read_text().count("\n") == len(rows) + 1


def test_monte_carlo_study(tmp_path, capsys):
    out = load("monte_carlo_study").main(["--quick", "--workers", "2",
                                          "--out", str(tmp_path / "study")])
    rows = wmm.studies.load(out)
    assert len(rows) == 12 and rows["seed"].nunique() == 4  # 4 draws x 3 laws
    assert (rows["status"] == "completed").all()
    text = capsys.readouterr().out
    assert "integral" in text and (out / "report" / "distribution.png").is_file()
    late = rows.set_index("controller")["ee_error_max_after_transient"]
    assert late["integral"].max() < late["computed-torque"].max()  # the payload sag removed
