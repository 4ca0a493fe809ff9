from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

import wmm
from wmm.cli import main


def test_simulate_compares_every_controller(tmp_path):
    result = CliRunner().invoke(main, ["simulate", "--duration", "2", "--no-plots",
                                       "--no-progress", "--controller", "all",
                                       "--out", str(tmp_path), "--transient", "1"])
    assert result.exit_code == 0, result.output
    table = result.output[result.output.index("comparison"):]
    for name in ("computed-torque", "pd-gravity", "resolved-rate"):
        assert name in table
        with np.load(tmp_path / name / "results.npz") as data:
            assert data["t"].shape == (2001,)
    assert "completed" in table


def test_simulate_writes_results_and_figures_with_given_gains(tmp_path):
    result = CliRunner().invoke(main, ["simulate", "--duration", "1", "--dt", "0.002",
                                       "--kp", "9", "--kd", "6,6,6,6,6", "--no-progress",
                                       "--trajectory", "circle", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "x_E [m]" in result.output and "bound" in result.output
    for name in ("results.npz", "summary.json", "paths.png", "torques.png",
                 "errors_end_effector.png", "errors_platform.png"):
        assert (tmp_path / name).is_file()


def test_simulate_reports_bad_arguments(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["simulate", "--duration", "1", "--dt", "0.0007",
                                  "--out", str(tmp_path)])
    assert result.exit_code == 2 and "does not divide" in result.output
    result = runner.invoke(main, ["simulate", "--kp", "-3", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "'--kp': expected positive" in result.output
    assert not (tmp_path / "results.npz").exists()


def test_info_prints_the_terms():
    result = CliRunner().invoke(main, ["info"])
    assert result.exit_code == 0 and "Hbar" in result.output and "det J" in result.output


def test_simulate_runs_the_backend_asked_for(tmp_path):
    runs = {}
    for backend in ("python", "native", "auto"):
        out = tmp_path / backend
        result = CliRunner().invoke(main, ["simulate", "--duration", "1", "--no-plots",
                                           "--no-progress", "--backend", backend, "--out",
                                           str(out)])
        assert result.exit_code == 0, result.output
        runs[backend] = wmm.Result.load(out)
    assert runs["python"].meta["backend"] == "python"
    assert runs["native"].meta["backend"] == runs["auto"].meta["backend"] == "native"
    assert np.abs(runs["python"].q_pin - runs["native"].q_pin).max() < 1e-12
    result = CliRunner().invoke(main, ["simulate", "--duration", "0.05", "--no-plots",
                                       "--no-progress", "--backend", "native", "--mode",
                                       "solve_ivp", "--out", str(tmp_path / "continuous")])
    assert result.exit_code == 0, result.output
    assert ("note: wmm: the native loop runs modes 'zoh' and 'continuous' only, not "
            "'solve_ivp'; running the Python loop") in result.output
    assert "(python loop)" in result.output


@pytest.mark.parametrize("args, message", [
    (["--controller", "pd-gravity", "--kp", "9"],
     "--kp: no law of this run (pd-gravity) takes it; they take --pd-kd, --pd-kp"),
    (["--controller", "resolved-rate", "--ki", "3"],
     "--ki: no law of this run (resolved-rate) takes it; they take --rate-gain, "
     "--velocity-gain"),
])
def test_a_gain_no_law_of_the_run_takes_is_refused_not_dropped(tmp_path, args, message):
    result = CliRunner().invoke(main, ["simulate", "--duration", "0.05", "--no-plots",
                                       "--no-progress", "--out", str(tmp_path / "run"), *args])
    assert result.exit_code == 2 and message in " ".join(result.output.split())
    assert not (tmp_path / "run").exists()
