"""Studies that went wrong: damaged parts, studies too large to expand, runs that cannot run,
what a killed writer leaves, Ctrl-C while the cluster starts, and the runs' identity.

Every wait here is on an event (a line of the child's output, a file, a process), with a
generous deadline; nothing sleeps a fixed time and nothing is timed.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import default_signals
from test_sweep import DEADLINE, wait_until

import wmm
import wmm.studies
from wmm.cli import main
from wmm.studies import report
from wmm.studies.execute import blank_row, execute
from wmm.studies.spec import SpecError
from wmm.studies.store import Store, StudyCorruptError

distributed = pytest.importorskip("distributed")

TINY = ("[study]\nscenario='paper-line'\nduration=0.2\ntransient=0.1\n"
        "[grid]\nkp=[2.0, 3.0, 4.0, 5.0]\n")
WMM = str(Path(sys.executable).with_name("wmm"))


def _by_hand(out: Path, text: str, batches: list[list[int]], cause: str = "by hand") -> list:
    """A study directory holding rows written without running anything: one part per batch
    of run indices, each row status ``error`` with ``cause``."""
    spec = wmm.studies.load_spec(text)
    runs = spec.runs()
    store = Store(out, spec)
    parts = [store.append([blank_row(runs[i], "error", cause) for i in batch])
             for batch in batches]
    store.close()
    return parts


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


# --------------------------------------------------------------------------- damaged parts
def test_a_truncated_part_is_named_by_load_the_report_and_the_cli(tmp_path):
    out = tmp_path / "study"
    first, _ = _by_hand(out, TINY, [[0, 1], [2, 3]])
    _truncate(first)
    for read in (wmm.studies.load, report.write, report.text):
        with pytest.raises(StudyCorruptError) as info:
            read(out)
        message = str(info.value)
        assert f"{first} is not a readable part of the study (ArrowInvalid:" in message
        assert "rerun `wmm sweep` with the same spec" in message
        assert str(out / "quarantine") in message
        assert info.value.path == first
    result = CliRunner().invoke(main, ["sweep-report", str(out)])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert f"{first.name} is not a readable part" in result.output
    assert first.exists()  # a reader moves nothing


def test_a_rerun_moves_a_truncated_part_aside_and_runs_its_runs_again(tmp_path):
    out = tmp_path / "study"
    first, second = _by_hand(out, TINY, [[0, 1], [2, 3]])
    _truncate(first)
    lines: list[str] = []
    wmm.studies.run(TINY, out, workers=1, progress=False, echo=lines.append)
    moved = out / "quarantine" / first.name
    assert moved.exists() and not first.exists() and second.exists()
    assert any(line.startswith(f"wmm sweep: moved the unreadable {first.name} (ArrowInvalid:")
               and line.endswith("its runs run again") for line in lines), lines
    assert any("4 runs, 2 stored, 2 to run" in line for line in lines), lines
    rows = wmm.studies.load(out).set_index("index")
    assert list(rows.index) == [0, 1, 2, 3]
    assert (rows.loc[[0, 1], "status"] == "completed").all()  # run again
    assert (rows.loc[[2, 3], "cause"] == "by hand").all()  # kept, not rerun


def test_a_part_without_run_ids_is_refused_too(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = tmp_path / "study"
    _by_hand(out, TINY, [[0]])
    stray = out / "runs" / "part-000009-stray.parquet"
    pq.write_table(pa.table({"x": [1.0]}), stray)
    with pytest.raises(StudyCorruptError, match="it has no run_id column"):
        wmm.studies.load(out)


# --------------------------------------------------------------------------- too many runs
GRID_AXES = ("kp", "kd", "payload", "payload_x", "payload_y", "payload_z", "mass_scale",
             "inertia_scale", "rate_limit")


def _refused_lean(text: str) -> tuple[str, int]:
    """Load ``text``, expecting a refusal; return its message and the peak of the memory
    Python allocated meanwhile [bytes]."""
    wmm.studies.load_spec("[study]\nscenario='paper-line'\n")  # imports, caches: not counted
    tracemalloc.start()
    try:
        with pytest.raises(SpecError) as info:
            wmm.studies.load_spec(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return str(info.value), peak


def test_a_grid_of_a_billion_points_is_refused_by_counting(tmp_path):
    grid = "".join(f"{a} = [{', '.join(f'{0.1 * (i + 1):.1f}' for i in range(10))}]\n"
                   for a in GRID_AXES)
    text = "[study]\nscenario='paper-line'\n\n[grid]\n" + grid
    message, peak = _refused_lean(text)
    assert peak < 4 * 2**20, peak  # nothing expanded: a billion runs are > 100 GB
    assert message.startswith("spec, line 4: grid: 1,000,000,000 runs (1 controller x "
                              "grid.kp 10 x grid.kd 10 x grid.payload 10 x")
    assert "grid.rate_limit 10), more than max_runs = 100,000" in message
    assert "[study] max_runs" in message and "--max-runs" in message


def test_a_billion_draws_are_refused_by_counting():
    text = ("[study]\nscenario='paper-line'\ncontrollers=['computed-torque', 'integral']\n"
            "[random]\ncount = 1000000000\npayload = { uniform = [0.0, 0.2] }\n")
    message, peak = _refused_lean(text)
    assert peak < 4 * 2**20, peak
    assert message.startswith("spec, line 5: random.count: 2,000,000,000 runs (2 controllers "
                              "x random.count 1000000000)")


def test_the_cap_is_settable_in_the_spec_and_by_argument(tmp_path):
    text = "[study]\nscenario='paper-line'\nduration=0.1\n[grid]\nkp=[1.0, 2.0, 3.0]\n"
    with pytest.raises(SpecError, match=r"line 4: study\.max_runs: 3 runs .* max_runs = 2"):
        wmm.studies.load_spec(text.replace("duration=0.1", "duration=0.1\nmax_runs=2"))
    with pytest.raises(SpecError, match=r"3 runs \(1 controller x grid\.kp 3\), more than "
                                        r"max_runs = 2"):
        wmm.studies.load_spec(text, max_runs=2)
    assert len(wmm.studies.load_spec(text, max_runs=3).runs()) == 3
    spec = wmm.studies.load_spec(text.replace("duration=0.1", "duration=0.1\nmax_runs=2"),
                               max_runs=3)  # the argument over the spec
    assert spec.count() == 3 and spec == wmm.studies.load_spec(text)  # not its identity
    with pytest.raises(SpecError, match="max_runs = 2"):
        wmm.studies.run(wmm.studies.load_spec(text), tmp_path / "never", max_runs=2)
    assert not (tmp_path / "never").exists()
    for bad in (0, 2.5, True):
        with pytest.raises(wmm.InvalidArgumentError, match="max_runs: expected an integer"):
            wmm.studies.load_spec(text, max_runs=bad)
    with pytest.raises(SpecError, match=r"study\.max_runs: expected an integer >= 1"):
        wmm.studies.load_spec(text.replace("duration=0.1", "duration=0.1\nmax_runs=0"))
    result = CliRunner().invoke(main, ["sweep", "-", "--out", str(tmp_path / "x"),
                                               "--max-runs", "0"])
    assert result.exit_code == 2 and "--max-runs" in result.output


def test_the_count_is_the_number_of_runs():
    """Axes a controller ignores, draws it ignores, a seed axis: counted as runs() builds."""
    for text in (
        "[study]\nscenario='paper-line'\ncontrollers=['computed-torque','integral']\n"
        "[grid]\nki=[1.0, 2.0, 5.0]\npayload=[0.0, 0.1]\n",
        "[study]\nscenario='paper-line'\ncontrollers=['computed-torque','integral']\n"
        "[grid]\nseed=[1, 2]\n[random]\ncount=5\nki={uniform=[1.0, 2.0]}\n",
        "[study]\nscenario='paper-line'\ncontrollers=['computed-torque','integral']\n"
        "[random]\ncount=5\nki={uniform=[1.0, 2.0]}\n",
    ):
        spec = wmm.studies.load_spec(text)
        assert spec.count() == len(spec.runs()), text


# --------------------------------------------------------------------------- impossible runs
@pytest.mark.parametrize(("text", "message"), [
    ("[study]\nscenario='paper-line'\nduration=1.0\ndt=0.003\n",
     "line 4: study.dt: 0.003 s does not divide the duration 1.0 s (333.333 periods)"),
    ("[study]\nscenario='paper-line'\n[grid]\npayload=[0.1, 1e308]\n",
     "line 4: grid.payload: expected <= 10000, got 1e+308 [kg]"),
    ("[study]\nscenario='paper-line'\nduration=1.0\n[fixed]\ndelay=1000000000000\n",
     "line 5: fixed.delay: expected <= 1e+07, got 1000000000000 [periods]"),
    ("[study]\nscenario='paper-line'\nduration=1.0\n[grid]\ndelay=[0, 1000]\n",
     "line 5: grid.delay: a delay of 1000 periods is the whole run or longer (1000 periods"),
    ("[study]\nscenario='paper-line'\nduration=1.0\n[random]\ncount=3\n"
     "delay={integers=[0, 5000]}\n", "line 6: random.delay: a delay of 5000 periods"),
    ("[study]\nscenario='paper-line'\n[grid]\nhalf_track_error=[0.1, -0.3]\n",
     "line 4: grid.half_track_error: expected > -0.3 (the half-track of paper-line's robot "
     "is 0.3 m), got -0.3 [m]"),
    ("[study]\nscenario='paper-line'\n[random]\ncount=300\nee_force_x={normal=[0, 4e5]}\n",
     "line 5: random.ee_force_x: normal: draw "),
    ("[study]\nscenario='paper-line'\n[random]\ncount=3\nee_force_x={normal=[2e6, 1]}\n",
     "random.ee_force_x: normal: the mean: expected <= 1e+06"),
    ("[study]\nscenario='paper-line'\n[random]\ncount=3\npayload={uniform=[0, 1e5]}\n",
     "random.payload: uniform: expected <= 10000, got 100000.0 [kg]"),
    ("[study]\nscenario='paper-line'\n[fixed]\neffort_limit=1e300\n",
     "fixed.effort_limit: expected <= 1e+06"),
    ("[study]\nscenario='paper-line'\n[grid]\nkp=[1e300]\n", "grid.kp: expected <= 1e+09"),
    ("[study]\nscenario='paper-line'\n[grid]\nwheel_radius_error=[1e300]\n",
     "grid.wheel_radius_error: expected <= 10"),
], ids=["dt", "payload", "delay-huge", "delay-run", "delay-drawn", "half-track", "normal-draw",
        "normal-mean", "uniform-end", "effort", "gain", "wheel"])
def test_a_run_that_cannot_run_is_refused_before_the_study(tmp_path, text, message):
    out = tmp_path / "never"
    with pytest.raises(SpecError) as info:
        wmm.studies.run(text, out, progress=False)
    assert message in str(info.value)
    assert not out.exists()


def test_the_values_at_the_ends_of_the_ranges_run():
    """The largest payload, force, wheel error and delay the table allows still run (a
    result, not an error), as does the smallest half-track error it allows."""
    text = ("[study]\nscenario='paper-line'\nduration=0.01\ntransient=0.005\n"
            "[grid]\npayload=[10000.0]\nwheel_radius_error=[10.0]\ndelay=[9]\n"
            "half_track_error=[-0.29]\nee_force_z=[-1e6]\n")
    (run,) = wmm.studies.load_spec(text).runs()
    row = execute(run)
    assert row["status"] in ("completed", "diverged", "singular"), row["cause"]


def test_every_axis_s_range_is_in_the_module_s_table_and_checked():
    import wmm.studies.axes as axes

    rows = {line.split()[0]: line for line in axes.__doc__.splitlines()
            if line.split() and line.split()[0] in axes.AXES}
    assert list(rows) == list(axes.AXES)
    for name, axis in axes.AXES.items():
        assert rows[name].split(None, 1)[1].startswith(axis.range), name
        assert rows[name].endswith(axis.units), name
        inside = axis.upper if np.isfinite(axis.upper) else 1e300
        assert axis.check(int(inside) if axis.kind == "int" else inside) is None, name
        if np.isfinite(axis.upper):
            above = int(axis.upper) + 1 if axis.kind == "int" else axis.upper * 1.5
            assert axis.check(above).startswith("expected <="), name


# --------------------------------------------------------------------------- killed writers
WRITER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from types import SimpleNamespace

    import numpy as np

    from wmm.studies import execute

    def savez_compressed(f, **arrays):
        f.write(b"PK half an archive")
        f.flush()
        print("writing", flush=True)
        sys.stdin.read()  # until killed

    np.savez_compressed = savez_compressed
    zero = np.zeros((2, 2))
    result = SimpleNamespace(t=np.zeros(2), q=zero, nu=zero, tau=zero, x=zero, xd=zero,
                             error=zero, labels=["a", "b"])
    execute._save_series(Path(sys.argv[1]) / "series" / (sys.argv[2] + ".npz"), result)
""")


def _writer(out: Path, run_id: str) -> subprocess.Popen:
    """A child writing ``series/<run_id>.npz`` as a worker does, stopped halfway: it prints
    ``writing`` once its temporary file holds half an archive."""
    child = subprocess.Popen([sys.executable, "-c", WRITER, str(out), run_id],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "writing"
    return child


def test_a_rerun_removes_what_a_killed_writer_left_and_spares_a_live_one(tmp_path):
    text = TINY.replace("[grid]", "save_series=true\n[grid]")
    out = tmp_path / "study"
    runs = wmm.studies.load_spec(text).runs()
    _by_hand(out, text, [[0, 1, 2, 3]])
    (out / "series").mkdir()
    killed, live = _writer(out, runs[0].run_id), _writer(out, runs[1].run_id)
    killed.kill()  # kill -9, mid-write
    killed.wait(timeout=DEADLINE)
    left = sorted((out / "series").glob(".*.npz.*.tmp"))
    assert len(left) == 2  # what the fault leaves: the killed one's, and the live one's
    dead = next(p for p in left if p.name.startswith(f".{runs[0].run_id}.npz."))
    try:
        lines: list[str] = []
        wmm.studies.run(text, out, progress=False, echo=lines.append)  # all stored: no cluster
        assert not dead.exists()
        assert [p.name for p in (out / "series").glob(".*.tmp")] == [
            p.name for p in left if p != dead]  # the live writer's is still there
        assert f"wmm sweep: removed 1 temporary file a killed writer left: series/{dead.name}" \
            in lines
    finally:
        live.kill()
        live.wait(timeout=DEADLINE)
    store = Store(out, wmm.studies.load_spec(text))  # its writer is dead now: removed
    store.close()
    assert [p.name for p in store.removed] == [p.name for p in left if p != dead]
    assert not list((out / "series").iterdir())
    assert len(wmm.studies.load(out)) == 4


def test_a_writer_s_file_is_never_taken_for_a_killed_one(tmp_path):
    """The temporary file stays locked until it is renamed into place: a client opening the
    study meanwhile leaves it alone, and the writer finishes."""
    from wmm.studies.store import remove_stale, write_whole

    (tmp_path / "series").mkdir()
    target = tmp_path / "series" / "run.npz"
    seen = []

    def write(f):
        f.write(b"data")
        seen.extend(remove_stale(tmp_path))  # another client, mid-write

    write_whole(target, write)
    assert seen == [] and target.read_bytes() == b"data"
    assert not list((tmp_path / "series").glob(".*.tmp"))


def test_only_the_study_s_own_temporary_names_are_removed(tmp_path):
    from wmm.studies.store import remove_stale

    mine = [tmp_path / ".notes.txt.abc.tmp", tmp_path / "report" / ".draft.tmp"]
    (tmp_path / "report").mkdir()
    for path in mine:
        path.write_text("the user's")
    stale = tmp_path / ".study.json.x1.tmp"
    stale.write_text("{")
    assert remove_stale(tmp_path) == [stale]
    assert all(p.exists() for p in mine)


# --------------------------------------------------------------------------- interrupts
#: A log record of Dask's below ERROR, one line: not a traceback, not an error.
DASK_NOTE = re.compile(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3} - distributed(\.\w+)* - "
                       r"(DEBUG|INFO|WARNING) - [^\n]*\Z")


def _group_gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


def _worker_started(pid: int) -> bool:
    import psutil

    try:
        return any("spawn_main" in " ".join(c.cmdline())
                   for c in psutil.Process(pid).children(recursive=True))
    except psutil.Error:
        return False


@pytest.mark.process
@pytest.mark.parametrize("moment", ["cluster-starting", "workers-starting"])
def test_ctrl_c_while_the_local_cluster_starts_ends_in_one_line(tmp_path, moment):
    spec = tmp_path / "study.toml"
    spec.write_text(TINY)
    out = tmp_path / "study"
    process = subprocess.Popen([WMM, "sweep", str(spec), "--out", str(out), "--workers", "2",
                                "--no-progress"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, preexec_fn=default_signals,
                               start_new_session=True)
    try:
        first = process.stdout.readline()  # printed just before the cluster starts
        assert first.startswith("wmm sweep: 4 runs, 0 stored, 4 to run"), first
        if moment == "workers-starting":  # a worker process is up, the cluster not yet
            wait_until(lambda: _worker_started(process.pid), "a worker process")
        os.killpg(process.pid, signal.SIGINT)  # as Ctrl-C in a terminal: workers get it too
        _, err = process.communicate(timeout=DEADLINE)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130, err
    *before, last = err.splitlines()
    assert last == (f"error: interrupted (Ctrl-C); the finished runs are stored in {out}: "
                    "rerun the same command to go on"), err
    # nothing else but Dask's own notes (a loaded machine's "event loop was unresponsive")
    assert all(DASK_NOTE.match(line) for line in before), err
    wait_until(lambda: _group_gone(process.pid), "the workers to end")


# --------------------------------------------------------------------------- identity
def test_a_monte_carlo_over_noise_seeds_is_one_run_per_seed():
    """Draws whose only difference is the noise seed are distinct runs with distinct
    results; the same for a grid over seeds."""
    base = ("[study]\nscenario='paper-line'\nduration=0.2\ntransient=0.1\n"
            "[fixed]\nposition_noise=1e-3\n")
    for text in (base + "[random]\ncount=4\nseed=3\nrate_noise={choice=[1e-2]}\n",
                 base + "[grid]\nseed=[1, 2, 3, 4]\n"):
        runs = wmm.studies.load_spec(text).runs()
        assert len(runs) == 4 and len({r.run_id for r in runs}) == 4
        assert len({json.dumps(r.parameters, sort_keys=True) for r in runs}) == 1
        assert len({r.seed for r in runs}) == 4
        rows = [execute(r) for r in runs]
        assert all(row["status"] == "completed" for row in rows)
        assert len({row["ee_error_final"] for row in rows}) == 4  # the noise differs


def test_drawn_noise_seeds_never_repeat():
    """3000 seeds from 2^31 repeat once in a few hundred studies (random.seed = 10 is one):
    a repeat would make two equal runs, run once, and the study one run short."""
    text = ("[study]\nscenario='paper-line'\n[fixed]\nposition_noise=1e-3\n"
            "[random]\ncount=3000\nseed=10\nrate_noise={choice=[1e-2]}\n")
    spec = wmm.studies.load_spec(text)
    draws = spec.draws()
    rng = np.random.default_rng(10)  # the draws by hand: the choice, then the seeds
    rng.integers(0, 1, size=3000)
    first = [int(s) for s in rng.integers(0, 2**31 - 1, size=3000)]
    assert len(set(first)) < 3000  # a repeat among the first draws
    seeds = [d["seed"] for d in draws]
    assert len(set(seeds)) == 3000
    assert sum(a != b for a, b in zip(seeds, first, strict=True)) == 3000 - len(set(first))
    assert len(spec.runs()) == 3000


def test_a_drawn_value_has_the_id_of_the_same_grid_value():
    """payload = { integers = [0, 2] } draws 0.0, 1.0, 2.0 kg, as the grid spells them: the
    same run has one id however the study reached it."""
    drawn = wmm.studies.load_spec("[study]\nscenario='paper-line'\n[random]\ncount=6\nseed=1\n"
                                "payload={integers=[0, 2]}\n").runs()
    for run in drawn:
        assert isinstance(run.parameters["payload"], float)
        (same,) = wmm.studies.load_spec(
            f"[study]\nscenario='paper-line'\n[grid]\npayload=[{run.parameters['payload']}]\n"
            f"seed=[{run.seed}]\n").runs()
        assert same.run_id == run.run_id


def test_a_study_s_push_is_the_force_alone_on_the_end_effector_over_its_window():
    from wmm.sim.disturbances import Wrench
    from wmm.studies.run import arguments

    base = "[study]\nscenario='paper-line'\n[fixed]\nee_force_x=5.0\nee_force_z=-2.0\n"
    (windowed,) = wmm.studies.load_spec(base + "disturbance_start=1.0\n"
                                        "disturbance_end=2.0\n").runs()
    (always,) = wmm.studies.load_spec(base).runs()
    assert arguments(windowed)[0].disturbances == (
        Wrench("ee", (5.0, 0.0, -2.0), (0.0, 0.0, 0.0), 1.0, 2.0),)
    assert arguments(always)[0].disturbances == (
        Wrench("ee", (5.0, 0.0, -2.0), (0.0, 0.0, 0.0), 0.0, float("inf")),)
