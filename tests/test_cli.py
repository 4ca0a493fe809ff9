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
        assert f"({'python' if backend == 'python' else 'native'} loop)" in result.output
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


@pytest.mark.parametrize("args, expected", [
    (["--noise", "1e-5, 1e-4", "--quantization", "1e-5", "--payload", "0.25, 0, 0, 0.05"],
     {"position_noise": 1e-5, "rate_noise": 1e-4, "quantization": 1e-5,
      "offset": [0.0, 0.0, 0.05]}),
    (["--noise", "1e-5", "--payload", "0.25"],  # one noise level: the rates' is zero
     {"position_noise": 1e-5, "rate_noise": 0.0, "quantization": 0.0, "offset": [0.0] * 3}),
])
def test_perturbation_options_are_the_run_s_perturbations(tmp_path, args, expected):
    result = CliRunner().invoke(main, ["simulate", "--duration", "0.01", "--no-plots",
                                       "--no-progress", "--out", str(tmp_path / "run"), *args])
    assert result.exit_code == 0, result.output
    perturbations = wmm.Result.load(tmp_path / "run").meta["perturbations"]
    assert {key: perturbations[key] for key in ("position_noise", "rate_noise",
                                                "quantization")} == {
        key: expected[key] for key in ("position_noise", "rate_noise", "quantization")}
    assert perturbations["mismatch"]["payload"]["mass"] == 0.25
    assert perturbations["mismatch"]["payload"]["offset"] == expected["offset"]


@pytest.mark.parametrize("args, message", [
    (["--priority", "ee,,platform"], "Invalid value for --priority: expected task names "
     "separated by commas (or +), highest first, got 'ee,,platform'"),
    (["--weights", "ee"], "Invalid value for --weights: expected TASK=WEIGHT pairs separated "
     "by commas, got 'ee'"),
    (["--weights", "ee=1,EE=2"], "Invalid value for --weights: the task 'EE' is named twice "
     "in 'ee=1,EE=2'"),
    (["--param", "dt=0.01"], "Invalid value for --param: dt: a law that takes dt is told the "
     "run's period; set it with --dt"),
])
def test_bad_law_options_are_refused_in_one_line_naming_the_option(tmp_path, args, message):
    result = CliRunner().invoke(main, ["simulate", "--controller", "qp", "--no-progress",
                                       "--out", str(tmp_path / "run"), *args])
    assert result.exit_code == 2, result.output
    assert message in " ".join(result.output.split()) and "Traceback" not in result.output
    assert not (tmp_path / "run").exists()


def _record(tau: np.ndarray, meta: dict):
    from wmm.io.record import Record

    n = tau.shape[0]
    x = np.zeros((n, 2))
    return Record(np.linspace(0.0, 1.0, n), np.zeros((n, 4)), np.zeros((n, 2)), tau, x,
                  x + 0.5, np.zeros((n, 5)), meta={"labels": ["a", "b"], **meta})


def test_the_comparison_table_reads_records_without_tasks_and_shows_saturation():
    from wmm.cli import comparison_table

    tau = np.array([[1.0, -2.0], [0.5, 0.5]])
    table = comparison_table({"first": _record(tau, {"motors": {"saturation_time": 0.25}}),
                              "second": _record(tau, {})}, 0.0)
    header, first, second = table.splitlines()
    assert header.split() == ["controller", "RMS", "all", "peak", "tau", "saturated", "status"]
    assert first.split() == ["first", "5.000e-01", "2", "0.25s", "completed"]
    assert second.split() == ["second", "5.000e-01", "2", "0s", "completed"]


def test_the_effort_line_of_a_run_without_one_finite_torque_and_without_motors():
    from wmm.cli.tables import effort_line

    assert effort_line(_record(np.array([[1.0, -2.0], [0.5, 0.5]]), {})) == (
        "peak torque [N m]: 1 2")
    assert effort_line(_record(np.full((2, 2), np.nan), {})) == "peak torque [N m]: nan nan"


@pytest.mark.parametrize("name, hand", [("tiago", True), ("tiago_hand", True),
                                        ("tiago_no_hand", False)])
def test_a_tiago_result_is_shown_on_the_tiago_it_ran_on(monkeypatch, name, hand):
    """A run records ``robot.name``: ``tiago`` with the hand, ``tiago_no_hand`` without (was:
    ``tiago`` shown without its hand). test_tiago loads both for real."""
    from wmm.cli.views import load_robot
    from wmm.model import robots

    monkeypatch.setattr(robots, "tiago", lambda hand: ("tiago", hand))
    assert load_robot(name) == ("tiago", hand)


def test_animate_refuses_configurations_of_another_robot(tmp_path):
    run = wmm.scenarios.get("paper-line").run(duration=0.01)
    wide = np.hstack([run.q_pin, np.zeros((run.t.size, 1))])
    wmm.Result(run.t, run.q, run.nu, run.tau, run.x, run.xd, wide, run.meta,
               run.series).save(tmp_path / "run", plots=False)
    result = CliRunner().invoke(main, ["animate", str(tmp_path / "run"), "--html",
                                       str(tmp_path / "a.html")])
    assert result.exit_code == 2, result.output
    assert (f"Invalid value for RESULTS: configurations have {wide.shape[1]} entries; "
            f"wmm_paper has nq = {run.q_pin.shape[1]}") in " ".join(result.output.split())
    assert not (tmp_path / "a.html").exists()


@pytest.mark.parametrize("signum, name", [(2, "Ctrl-C"), (15, "SIGTERM"), (1, "SIGHUP")])
def test_a_signal_while_the_commands_load_ends_the_entry_point_in_one_line(
        monkeypatch, capsys, signum, name):
    """In process, the console script's ``run``: a signal that lands while the commands'
    modules import is held, then ends it in one line naming it (exit 1); nothing runs, and
    the handlers before it are back."""
    import importlib
    import signal

    import wmm.cli as cli

    real = importlib.import_module

    def import_module(module: str, *args):
        if module == "wmm.cli.commands":
            signal.raise_signal(signum)  # held by run(): noted, not acted on yet
        return real(module, *args)

    before = {sig: signal.getsignal(sig) for sig in cli.SIGNALS}
    monkeypatch.setattr(cli.importlib, "import_module", import_module)
    monkeypatch.setattr("sys.argv", ["wmm", "info"])
    try:
        # as in a terminal: none of them ignored (a worker started in the background, or
        # under nohup, inherits SIGINT or SIGHUP ignored, which run() rightly leaves so)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
        with pytest.raises(SystemExit) as ended:
            cli.run()
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)
    assert ended.value.code == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (f"error: interrupted by {name} while wmm was starting; nothing "
                            "was run\n")
