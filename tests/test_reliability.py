"""Nothing lost, every bad input refused clearly: the faults found, tried for real.

Signals go to real ``wmm`` processes; files are checked for completeness, temporary leftovers
and modes.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import default_signals

import wmm
from controllers import TaskSpaceComputedTorque
from wmm import paper
from wmm._signals import STAGE_VARIABLE
from wmm.cli import main

WMM = str(Path(sys.executable).with_name("wmm"))


def leftovers(directory: Path) -> list[str]:
    """Temporary files or directories a writer left in ``directory`` (the lock is not one)."""
    return [p.name for p in directory.iterdir()
            if p.name.endswith((".tmp", ".old", ".probe")) or ".tmp" in p.name]


def start(*args: str, stage: str | None = None, **kwargs) -> subprocess.Popen:
    """A ``wmm`` process; with ``stage``, one that stops at that stage of saving (it says so
    on stdout) until a signal or a line on its stdin."""
    env = {k: v for k, v in os.environ.items() if k != STAGE_VARIABLE}
    if stage is not None:
        env[STAGE_VARIABLE] = stage
    return subprocess.Popen([WMM, *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=default_signals,
                            env=env, **kwargs)


def wait_for(process: subprocess.Popen, text: str, timeout: float = 60.0) -> list[str]:
    """Read stdout lines until one contains ``text``."""
    lines, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            return lines
    raise AssertionError(f"{text!r} never appeared: {lines}")


def consistent(out: Path) -> wmm.Result:
    """The directory holds one complete result: arrays, summary and figures of one run."""
    result = wmm.Result.load(out)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["samples"] == result.t.size
    return result


@pytest.mark.process
# --------------------------------------------------------------------------- signals
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_mid_run_saves_the_partial_run(tmp_path, sig):
    out = tmp_path / "runB"
    process = start("simulate", "--duration", "400", "--no-plots", "--no-progress", "--out",
                    str(out))
    wait_for(process, "computed-torque:")
    time.sleep(2.0)
    process.send_signal(sig)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 1
    assert "Traceback" not in err and "Aborted" not in err
    message = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(message) == 1 and "(interrupted)" in message[0], err
    result = consistent(out)
    assert result.status == "interrupted" and 100 < result.t.size < 400_001
    assert np.all(np.isfinite(result.q_pin))
    assert leftovers(tmp_path) == []


def _ignore_hangups() -> None:
    default_signals()
    signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup


@pytest.mark.process
def test_under_nohup_a_hangup_does_not_stop_the_run(tmp_path):
    out = tmp_path / "run"
    process = subprocess.Popen([WMM, "simulate", "--duration", "400", "--no-plots",
                                "--no-progress", "--out", str(out)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, preexec_fn=_ignore_hangups)
    wait_for(process, "computed-torque:")
    time.sleep(0.5)
    process.send_signal(signal.SIGHUP)
    time.sleep(1.0)
    assert process.poll() is None  # still running
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 1 and "SIGTERM" in err and "SIGHUP" not in err, err
    assert consistent(out).status == "interrupted"


@pytest.mark.process
def test_sigterm_while_saving_never_leaves_a_half_result(tmp_path):
    """SIGTERM at each stage of saving a run with figures (before the files are written,
    inside the figures' import, after the rename), each stage announced by the process: the
    directory always holds one whole result (the earlier one or the new one), no temporary
    file survives, and the one line says which."""
    out = tmp_path / "run"
    assert CliRunner().invoke(main, ["simulate", "--duration", "1", "--no-progress", "--out",
                                     str(out)]).exit_code == 0
    first = consistent(out).t.size
    outcomes = set()
    for stage in ("before-write", "figures-import", "renamed"):
        process = start("simulate", "--duration", "2", "--no-progress", "--out", str(out),
                        stage=stage)
        wait_for(process, f"wmm-test-stage: {stage}")
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=60)  # its stdin stays open: the stage waits for the signal
        err = process.stderr.read()
        assert "Traceback" not in err and "Fatal Python error" not in err
        size = consistent(out).t.size
        assert size in (first, 2001) or 0 < size < 2001  # an old, a new, or a partial run
        names = {p.name for p in out.iterdir()}
        assert {"results.npz", "summary.json"} <= names
        if size == 2001 or size != first:
            assert {"paths.png", "errors_end_effector.png", "errors_platform.png",
                    "torques.png"} <= names
        if process.returncode == -signal.SIGTERM:  # during interpreter exit, after the save
            assert size == 2001
        else:
            assert process.returncode in (0, 1)
        outcomes.add(process.returncode)
        assert leftovers(tmp_path) == []
        (line,) = err.splitlines()
        replaced = stage == "renamed"
        assert size == (2001 if replaced else first)
        assert line == (f"error: interrupted by SIGTERM after writing {out}, which holds its "
                        "new result whole" if replaced else
                        f"error: interrupted by SIGTERM while writing a result under {out}; "
                        "that result directory was left as it was before")
    assert outcomes == {1}  # each signal landed mid-save


@pytest.mark.process
def test_two_writers_to_one_out_never_mix(tmp_path):
    """The first writer stops, holding the lock, at the point it starts saving: the second is
    refused at once; the first then finishes its result."""
    out = tmp_path / "shared"
    first = start("simulate", "--duration", "3", "--no-progress", "--out", str(out),
                  stage="before-write")
    wait_for(first, "wmm-test-stage: before-write")
    second = start("simulate", "--duration", "1", "--no-progress", "--out", str(out))
    _, err = second.communicate(timeout=60)
    assert second.returncode == 2 and "another wmm process is writing" in err
    first.communicate("go on\n", timeout=120)
    assert first.returncode == 0
    assert consistent(out).t.size == 3001


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry.name))
    return out


@pytest.mark.process
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_the_meshcat_server_ends_with_wmm_view(sig):
    process = start("view")
    wait_for(process, "viewer: http://")
    servers = _children(process.pid)
    assert servers, "the viewer started no server process"
    process.send_signal(sig)
    process.communicate(timeout=30)
    assert process.returncode in (0, 1)
    for pid in servers:  # each server ends (polled: on a loaded machine it may take a while)
        deadline = time.monotonic() + 60.0
        while _alive(pid):
            assert time.monotonic() < deadline, f"the meshcat server {pid} outlived wmm view"
            time.sleep(0.02)


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a process that has not ended (a zombie has)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


# --------------------------------------------------------------------------- saving
def _run(robot, duration=0.5):
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup(robot)
    return wmm.simulate(robot, scenario.controller(setup=setup), setup.q0, setup.nu0, duration)


def test_an_interrupted_save_keeps_the_old_result_whole(robot, tmp_path, monkeypatch):
    old = _run(robot, 0.5)
    old.save(tmp_path / "r")
    before = {p.name: p.read_bytes() for p in (tmp_path / "r").iterdir()}
    from wmm.io import figures as plots

    def interrupted(result, directory, transient):
        (Path(directory) / "paths.png").write_bytes(b"half")
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "save_figures", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _run(robot, 1.0).save(tmp_path / "r")
    assert {p.name: p.read_bytes() for p in (tmp_path / "r").iterdir()} == before
    assert leftovers(tmp_path) == []


def test_files_get_the_umask_s_modes(robot, tmp_path):
    previous = os.umask(0o027)
    try:
        _run(robot, 0.2).save(tmp_path / "m", plots=False)
    finally:
        os.umask(previous)
    assert (tmp_path / "m").stat().st_mode & 0o777 == 0o750
    for name in ("results.npz", "summary.json"):
        assert (tmp_path / "m" / name).stat().st_mode & 0o777 == 0o640


def test_single_files_get_the_umask_s_modes_too(tmp_path):
    """The shared writer (figures' HTML, benchmark reports, a study's table and report) gives
    the umask's mode, not its temporary file's 0600."""
    from wmm._files import atomic_write

    previous = os.umask(0o027)
    try:
        atomic_write(tmp_path / "a.txt", lambda f: f.write(b"x"))
        atomic_write(tmp_path / "a.txt", lambda f: f.write(b"y"))  # replacing one too
    finally:
        os.umask(previous)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "a.txt").read_bytes() == b"y" and leftovers(tmp_path) == []


def test_summary_json_is_strict(robot, tmp_path):
    """A run shorter than the transient has no after-transient errors: null, not NaN."""
    _run(robot, 0.2).save(tmp_path / "s", plots=False, transient=10.0)
    text = (tmp_path / "s" / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    summary = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in JSON"))
    assert summary["errors"][0]["max_after_transient"] is None


# --------------------------------------------------------------------------- failures in the run
def test_huge_torques_end_as_diverged_not_a_raw_error(robot):
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    result = wmm.simulate(robot, lambda t, q, nu: np.full(5, 1e200), q0, np.zeros(5), 1.0,
                          raise_on_failure=False)
    assert result.status == "diverged" and "over the ceiling" in result.meta["cause"]
    ceiling = wmm.DivergenceLimits(max_torque=1e300)
    result = wmm.simulate(robot, lambda t, q, nu: np.full(5, 1e200), q0, np.zeros(5), 1.0,
                          divergence=ceiling, raise_on_failure=False)
    assert result.status == "diverged" and result.t.size >= 1  # no ZeroDivisionError


def test_an_exception_in_a_user_controller_keeps_the_run(robot, tmp_path):
    calls = []

    def flaky(t, q, nu):
        calls.append(t)
        if t >= 0.25:
            raise RuntimeError("sensor cable unplugged")
        return np.zeros(5)

    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    with pytest.raises(wmm.SimulationError, match=r"\(controller-error\): RuntimeError: sensor "
                       "cable unplugged") as info:
        wmm.simulate(robot, flaky, q0, np.zeros(5), 1.0)
    partial = info.value.result
    assert partial.t.size == 251 and partial.status == "controller-error"
    partial.save(tmp_path / "p")
    assert consistent(tmp_path / "p").t.size == 251


def test_a_singular_start_in_solve_ivp_keeps_its_initial_state(robot, tmp_path):
    q0 = paper.q_from_paper(robot, [0.0, 0.0, 0.0, 0.3, 0.2, 1e-9])  # stretched: J singular
    ctrl = TaskSpaceComputedTorque(robot, wmm.trajectories.paper_line())
    result = wmm.simulate(robot, ctrl, q0, np.zeros(5), 1.0, mode="solve_ivp",
                          raise_on_failure=False)
    assert result.status == "singular" and result.t.size == 1
    np.testing.assert_array_equal(result.q_pin[0], q0)
    result.save(tmp_path / "z")
    assert consistent(tmp_path / "z").t.size == 1


@pytest.mark.parametrize("args", [["--kp", "1e6", "--kd", "2e3", "--duration", "2"],
                                  ["--dt", "0.5"]])
def test_numerical_divergence_is_not_blamed_on_the_jacobian(tmp_path, args):
    result = CliRunner().invoke(main, ["simulate", *args, "--no-plots", "--no-progress",
                                       "--out", str(tmp_path / "d")])
    assert result.exit_code == 1
    assert "(diverged)" in result.output and "singular" not in result.output
    assert consistent(tmp_path / "d").status == "diverged"


def test_a_near_singular_start_stops_before_absurd_torques(robot):
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup(robot)
    q0 = paper.q_from_paper(robot, [0.0, -1.0, np.pi / 2, np.pi / 4, np.pi / 4, 1e-5])
    result = wmm.simulate(robot, scenario.controller(setup=setup), q0, setup.nu0, 5.0,
                          raise_on_failure=False)
    assert result.status == "diverged" and result.t[-1] < 0.1
    assert np.nanmax(np.abs(result.tau)) <= 1e6
    assert "condition number" in result.meta["cause"]


# --------------------------------------------------------------------------- the command line
def test_an_out_that_cannot_be_written_is_refused_before_the_run(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = CliRunner().invoke(main, ["simulate", "--out", str(blocker / "run")])
    assert result.exit_code == 2 and "cannot write there" in result.output
    assert "run time" not in result.output and "peak torque" not in result.output  # no run
    result = CliRunner().invoke(main, ["simulate", "--out", str(blocker)])
    assert result.exit_code == 2 and "exists and is not a directory" in result.output


@pytest.mark.parametrize("args, message", [
    (["--kp", "abc"], "Invalid value for '--kp': expected positive numbers"),
    (["--kd", "-1"], "Invalid value for '--kd': expected positive finite"),
    (["--pd-kp", "nan"], "Invalid value for '--pd-kp'"),
    (["--dt", "0"], "Invalid value for '--dt'"),
    (["--duration", "-5"], "Invalid value for '--duration'"),
    (["--duration", "1e6"], "GiB, more than"),
    (["--dt", "0.0007"], "does not divide"),
    (["--kp", "1,2"], "kp: expected a scalar or shape (5,)"),
    (["--max-torque", "0"], "Invalid value for '--max-torque'"),
    (["--transient", "-1"], "Invalid value for '--transient'"),
])
def test_bad_options_are_refused_in_one_line(tmp_path, args, message):
    result = CliRunner().invoke(main, ["simulate", *args, "--no-progress", "--out",
                                       str(tmp_path / "x")])
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "x").exists()


def test_each_controller_gets_its_own_gains(tmp_path):
    result = CliRunner().invoke(main, ["simulate", "--controller", "all", "--kp", "9",
                                       "--duration", "0.2", "--no-plots", "--no-progress",
                                       "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    gains = {name: wmm.Result.load(tmp_path / name).meta["controller_parameters"]["kp"]
             for name in ("computed-torque", "pd-gravity", "resolved-rate")}
    assert gains == {"computed-torque": [9.0] * 5, "pd-gravity": [400.0] * 5,
                     "resolved-rate": [2.0] * 5}


def _broken_results(tmp_path: Path, robot) -> dict[str, Path]:
    good = _run(robot, 0.2)
    good.save(tmp_path / "good", plots=False)
    cases = {}

    def case(name: str) -> Path:
        path = tmp_path / name
        path.mkdir()
        return path

    (case("text") / "results.npz").write_text("not a result\n")
    data = (tmp_path / "good" / "results.npz").read_bytes()
    (case("truncated") / "results.npz").write_bytes(data[: len(data) // 2])
    for name, summary in (("bad-json", "{not json"), ("json-list", "[1, 2]")):
        path = case(name)
        (path / "results.npz").write_bytes(data)
        (path / "summary.json").write_text(summary)
    arrays = {n: getattr(good, n) for n in wmm.io.result.ARRAYS}
    for name, change in (("empty", lambda a: {k: v[:0] for k, v in a.items()}),
                         ("nan", lambda a: {**a, "q_pin": np.full_like(a["q_pin"], np.nan)}),
                         ("short", lambda a: {**a, "x": a["x"][:3]})):
        np.savez(case(name) / "results.npz", **change(arrays))
    for name in ("text", "truncated", "bad-json", "json-list", "empty", "nan", "short"):
        cases[name] = tmp_path / name
    return cases


def test_animate_refuses_what_is_not_a_whole_result(robot, tmp_path):
    expected = {"text": "not a readable wmm result", "truncated": "not a readable wmm result",
                "bad-json": "is not valid JSON", "json-list": "holds a JSON list",
                "empty": "holds no samples", "nan": "non-finite",
                "short": "is inconsistent: x has shape (3, 5)"}
    for name, path in _broken_results(tmp_path, robot).items():
        result = CliRunner().invoke(main, ["animate", str(path), "--html", str(tmp_path / "a")])
        assert result.exit_code == 2, (name, result.output)
        assert expected[name] in result.output, (name, result.output)
        assert "Traceback" not in result.output


# --------------------------------------------------------------------------- what a failure says
def test_solve_ivp_records_each_sample_s_time_state_and_torque(robot):
    """The adaptive integrator's samples at k dt: t, the state, and the law's torque there."""
    ctrl = TaskSpaceComputedTorque(robot, wmm.trajectories.paper_line())
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    result = wmm.simulate(robot, ctrl, q0, np.zeros(5), 0.05, 1e-2, mode="solve_ivp")
    np.testing.assert_allclose(result.t, np.arange(6) * 1e-2, rtol=0, atol=1e-15)
    for k in (0, 3, 5):
        tau = ctrl(result.t[k], result.q_pin[k], result.nu[k])
        np.testing.assert_array_equal(result.tau[k], tau)
        np.testing.assert_array_equal(result.tau_commanded[k], tau)
        np.testing.assert_allclose(result.x[k], paper.task(robot, result.q_pin[k], result.nu[k]).x,
                                   atol=1e-15)


def test_a_singular_solve_ivp_start_keeps_its_task_rows_at_t_0(robot):
    q0 = paper.q_from_paper(robot, [0.0, 0.0, 0.0, 0.3, 0.2, 1e-9])  # stretched: J singular
    line = wmm.trajectories.paper_line()
    result = wmm.simulate(robot, TaskSpaceComputedTorque(robot, line), q0, np.zeros(5), 1.0,
                          mode="solve_ivp", raise_on_failure=False)
    assert result.t.tolist() == [0.0]
    np.testing.assert_allclose(result.x[0], paper.task(robot, q0, np.zeros(5)).x, atol=1e-15)
    np.testing.assert_allclose(result.error[0], result.x[0] - line(0.0)[0], atol=1e-15)


def _stopping(exc):
    def law(t, q, nu):
        if t >= 0.01:
            raise exc
        return np.zeros(5)
    return law


@pytest.mark.parametrize("exc, status, cause", [
    (KeyboardInterrupt(), "interrupted", "interrupted (Ctrl-C)"),
    (wmm.exceptions.Terminated("SIGTERM"), "interrupted", "interrupted by SIGTERM"),
    (ValueError(), "controller-error", "ValueError: ValueError"),
    (ValueError("bad gains"), "controller-error", "ValueError: bad gains"),
])
def test_the_cause_names_what_stopped_the_run(robot, exc, status, cause):
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    result = wmm.simulate(robot, _stopping(exc), q0, np.zeros(5), 0.05, raise_on_failure=False)
    assert (result.status, result.meta["cause"]) == (status, cause)
    assert result.t[-1] == pytest.approx(0.01)


def test_a_failing_plant_is_an_error_named_by_its_type(robot):
    class Broken(wmm.sim.plants.ModelPlant):
        def step(self, tau, dt):
            raise RuntimeError("the floor gave way")

    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    result = wmm.simulate(robot, lambda t, q, nu: np.zeros(5), q0, np.zeros(5), 0.05,
                          plant=Broken(robot), raise_on_failure=False)
    assert (result.status, result.meta["cause"]) == ("error", "RuntimeError: the floor gave way")
    assert result.t.tolist() == [0.0]


def test_a_singular_stop_gives_the_configuration_it_stopped_at(tmp_path):
    robot = wmm.paper_robot(max_condition=1e4)
    xd_high = lambda t: (np.array([*wmm.trajectories.paper_line()(t)[0][:2], 2.0,  # noqa: E731
                                   *wmm.trajectories.paper_line()(t)[0][3:]]),
                         *wmm.trajectories.paper_line()(t)[1:])
    result = wmm.simulate(robot, TaskSpaceComputedTorque(robot, xd_high),
                          paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0), np.zeros(5), 10.0,
                          raise_on_failure=False)
    assert result.status == "singular"
    qp = np.array2string(result.q[-1], precision=5)
    assert result.meta["cause"].endswith(f" at qp = {qp}")


def test_a_divergence_states_the_condition_number_where_it_stopped(robot):
    """Divergence, not singularity, is blamed; the cause adds J's condition number at the last
    sample, flagged as near a singularity past 1e4."""
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    ctrl = TaskSpaceComputedTorque(robot, wmm.trajectories.paper_line(), kp=1e6, kd=2e3)
    result = wmm.simulate(robot, ctrl, q0, np.zeros(5), 2.0, raise_on_failure=False)
    assert result.status == "diverged"
    J = paper.task(robot, result.q_pin[-1], result.nu[-1]).J
    condition = np.linalg.cond(J)
    expected = f"; the task Jacobian's condition number there is {condition:.3g}"
    assert condition < 1e4 and result.meta["cause"].endswith(expected)
    setup = wmm.scenarios.get("paper-line").setup(robot)
    near = wmm.simulate(robot, wmm.scenarios.get("paper-line").controller(setup=setup),
                        paper.q_from_paper(robot, [0.0, -1.0, np.pi / 2, np.pi / 4, np.pi / 4,
                                                   1e-7]),
                        setup.nu0, 5.0, raise_on_failure=False)
    assert near.status == "diverged" and near.meta["cause"].endswith(" (near a singularity)")
    assert 1e4 < np.linalg.cond(paper.task(robot, near.q_pin[-1], near.nu[-1]).J) < 1e8


@pytest.mark.parametrize("backend", ["python", "native"])
@pytest.mark.parametrize("limits, reach, stop", [
    (dict(max_distance=1.5), lambda r: np.abs(r.q_pin[:, :2]).max(axis=1), 9.0),
    (dict(max_rate=0.2), lambda r: np.abs(r.nu).max(axis=1), 0.003)])
def test_the_state_leaving_its_envelope_ends_the_run_as_diverged(robot, limits, reach, stop,
                                                                 backend):
    """The paper's run drives P past 1.5 m from the origin (at 9 s) and its rates past 0.2 (at
    3 ms): each envelope stops the run at the first state outside it, on either loop; the
    samples before it are kept, all inside."""
    from wmm.sim import native

    if backend == "native" and not native.AVAILABLE:
        pytest.skip(native.REASON)
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup(robot)
    result = wmm.simulate(robot, scenario.controller(setup=setup), setup.q0, setup.nu0, 40.0,
                          divergence=wmm.DivergenceLimits(**limits), raise_on_failure=False,
                          backend=backend)
    (name, limit), = limits.items()
    assert result.status == "diverged"
    assert f"the state left its envelope at t = {stop:g} s" in result.meta["cause"]
    assert f"({name} {limit:.3g})" in result.meta["cause"]
    assert result.t[-1] == pytest.approx(stop - 1e-3) and reach(result).max() <= limit
    assert reach(result)[-1] == reach(result).max()  # on its way out


def test_a_solver_that_stops_early_keeps_its_samples_and_names_its_message(robot, monkeypatch):
    """DOP853 giving up (status -1) at t = 0.02 of 0.05: the samples it reached are the run,
    its status ``diverged`` and its cause the solver's message."""
    import scipy.integrate

    solve_ivp = scipy.integrate.solve_ivp  # the plant imports it when it runs

    def gives_up(fun, span, y0, t_eval, **options):
        solution = solve_ivp(fun, (span[0], 0.02), y0, t_eval=t_eval[t_eval <= 0.02 + 1e-12],
                             **options)
        solution.status, solution.message = -1, "Required step size is less than spacing."
        return solution

    monkeypatch.setattr(scipy.integrate, "solve_ivp", gives_up)
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    result = wmm.simulate(robot, lambda t, q, nu: np.zeros(5), q0, np.zeros(5), 0.05, 1e-2,
                          mode="solve_ivp", raise_on_failure=False)
    assert result.status == "diverged"
    assert result.meta["cause"].endswith("solve_ivp: Required step size is less than spacing.")
    np.testing.assert_allclose(result.t, [0.0, 0.01, 0.02], atol=1e-15)


@pytest.mark.parametrize("backend", ["python", "native"])
def test_the_envelope_bounds_y_as_it_bounds_x(robot, backend):
    """Heading +y at 0.5 m/s under the paper's law: P leaves |y| <= 0.01 m at 0.02 s while x
    stays near 0, and the run stops there."""
    from wmm.sim import native

    if backend == "native" and not native.AVAILABLE:
        pytest.skip(native.REASON)
    q0 = paper.q_from_paper(robot, [0.0, 0.3, np.pi / 2, 0.3, 0.2, 0.4])  # P at the origin
    nu0 = np.zeros(5)
    nu0[:2] = 0.5 / robot.wheel_radius[0]  # both wheels: straight ahead at 0.5 m/s
    law = TaskSpaceComputedTorque(robot, wmm.trajectories.paper_line())
    result = wmm.simulate(robot, law, q0, nu0, 0.05,
                          divergence=wmm.DivergenceLimits(max_distance=0.01),
                          raise_on_failure=False, backend=backend)
    assert result.status == "diverged" and "max_distance 0.01" in result.meta["cause"]
    assert 0.015 < result.t[-1] < 0.025 and np.abs(result.q_pin[:, 0]).max() < 1e-3


def test_available_memory_is_mem_available_of_proc_meminfo(meminfo):
    """2048 kB of MemAvailable are 2 MiB; without the file (not Linux) the memory is unknown."""
    from wmm.sim import recorder

    meminfo.write_text("MemTotal:       4096 kB\nMemFree:        1024 kB\n"
                       "MemAvailable:   2048 kB\n")
    assert recorder.available_memory() == 2048 * 1024
    meminfo.unlink()
    assert recorder.available_memory() == math.inf


@pytest.mark.parametrize("backend", ["python", "native"])
def test_a_progress_callback_hears_every_percent_and_the_end(robot, backend):
    """1005 steps: (10, 1005), (20, 1005), ... every 1 % (10 steps) and the last step from
    the Python loop; the last step only from the native loop (its run takes 10 ms)."""
    from wmm.sim import native

    if backend == "native" and not native.AVAILABLE:
        pytest.skip(native.REASON)
    heard = []
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    law = TaskSpaceComputedTorque(robot, wmm.trajectories.paper_line())
    wmm.simulate(robot, law, q0, np.zeros(5), 1.005, backend=backend,
                 progress=lambda step, total: heard.append((step, total)))
    expected = [(k, 1005) for k in range(10, 1001, 10)] + [(1005, 1005)]
    assert heard == (expected if backend == "python" else expected[-1:])


@pytest.mark.parametrize("backend", ["python", "native"])
@pytest.mark.parametrize("sig, kind, cause", [
    (signal.SIGINT, KeyboardInterrupt, "interrupted (Ctrl-C)"),
    (signal.SIGTERM, wmm.exceptions.Terminated, "interrupted by SIGTERM")])
def test_a_signal_in_process_ends_either_loop_as_interrupted(robot, backend, sig, kind, cause):
    """A signal mid-run (from the progress callback at 1 % of 40 s on the Python loop, 0.3 s
    into a 400 s run of 3 s on the native one): Ctrl-C's KeyboardInterrupt or the CLI's SIGTERM
    handler's Terminated stops it as SimulationInterrupted from that cause, with the samples
    kept."""
    import threading

    from wmm.cli.options import on_signal as _on_signal
    from wmm.sim import native

    if backend == "native" and not native.AVAILABLE:
        pytest.skip(native.REASON)
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup(robot)
    law = scenario.controller(setup=setup)

    def send(step, steps):
        if step == steps // 100:  # the first report, 1 % in
            os.kill(os.getpid(), sig)

    # Python's own Ctrl-C handler and the CLI's SIGTERM one (a test runner may have its own)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler), signal.signal(
        signal.SIGTERM, _on_signal)
    duration = 400.0 if backend == "native" else 40.0
    try:
        timer = threading.Timer(0.3, os.kill, (os.getpid(), sig))
        if backend == "native":
            timer.start()
        with pytest.raises(wmm.SimulationInterrupted) as caught:
            wmm.simulate(robot, law, setup.q0, setup.nu0, duration, backend=backend,
                         progress=send)
        if backend == "native":
            timer.join()
    finally:
        signal.signal(signal.SIGINT, previous[0])
        signal.signal(signal.SIGTERM, previous[1])
    result = caught.value.result
    assert type(caught.value.__cause__) is kind
    assert (result.status, result.meta["cause"]) == ("interrupted", cause)
    assert 100 < result.t.size < 1000 * duration and np.all(np.isfinite(result.q_pin))
