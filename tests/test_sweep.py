"""Studies on Dask: the spec refused whole and early, parallel equal to serial, seeds, a
killed worker, an interrupted client resumed, the report.

The serial reference calls ``wmm.simulate`` itself and computes the metrics from the
result's arrays by hand, independently of :mod:`wmm.studies.metrics`.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import default_signals

import wmm
import wmm.studies
from wmm.sim.mismatch import Mismatch, Payload
from wmm.sim.perturbations import Perturbations
from wmm.studies import report
from wmm.studies.spec import SpecError

distributed = pytest.importorskip("distributed")

EXAMPLE = """\
[study]
scenario = "paper-line"
plant = "model"
controllers = ["computed-torque", "integral"]
duration = 10.0
dt = 0.001

[grid]
payload = [0.0, 0.1, 0.2]
"""

SMALL = """\
[study]
scenario = "paper-line"
controllers = ["computed-torque", "integral"]
duration = 2.0
transient = 1.0

[grid]
payload = [0.0, 0.1, 0.2]
kp = [4.0, 9.0]
"""

#: The longest wait for an event of a test [s]: generous, for a loaded machine.
DEADLINE = 120.0


def wait_until(condition, what: str, deadline: float = DEADLINE):
    """Poll ``condition`` until it returns something true, and return that; fail naming
    ``what`` after ``deadline`` seconds (a bound for a stuck test, not a timed assertion)."""
    end = time.monotonic() + deadline
    while True:
        value = condition()
        if value:
            return value
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.02)


METRIC_COLUMNS = ("ee_error_max_after_transient", "ee_error_rms_after_transient",
                  "ee_error_final", "platform_error_max_after_transient",
                  "platform_error_rms_after_transient", "platform_error_final", "torque_max",
                  "torque_rms")


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 worker processes, shared by the tests that do not kill workers."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as local, \
            distributed.Client(local) as client:
        yield client


# --------------------------------------------------------------------------- the spec
def test_the_issue_spec_means_six_runs_with_its_columns(tmp_path, cluster):
    spec = wmm.studies.load_spec(EXAMPLE)
    runs = spec.runs()
    assert len(runs) == 6
    assert {(r.controller, r.parameters["payload"]) for r in runs} == {
        (c, p) for c in ("computed-torque", "integral") for p in (0.0, 0.1, 0.2)}
    path = wmm.studies.run(EXAMPLE, tmp_path / "study", client=cluster, progress=False)
    rows = wmm.studies.load(tmp_path / "study")
    assert path == tmp_path / "study" / "runs" and len(rows) == 6
    for column in ("controller", "payload", "status", "ee_error_max_after_transient", "seed",
                   "wall_time", "wmm_version", "cause", "run_id"):
        assert column in rows.columns
    assert (rows["status"] == "completed").all()
    assert (rows["wmm_version"] == wmm.__version__).all()
    # the unknown payload sags computed torque; the integral law removes the offset
    late = rows.set_index(["controller", "payload"])["ee_error_max_after_transient"]
    assert late["computed-torque", 0.2] > 0.3 > 2e-3 > late["integral", 0.2]


@pytest.mark.parametrize(("text", "message"), [
    ("[study]\nscenario = 'paper-line'\nkp = 3\n", "line 3: study.kp: unknown key"),
    ("[study]\ncontrollers = ['integral']\n", "study: missing 'scenario'"),
    ("[study]\nscenario = 'nowhere'\n", "line 2: study.scenario: unknown 'nowhere'"),
    ("[study]\nscenario = 'paper-line'\ndt = -1\n", "line 3: study.dt: expected a positive"),
    ("[study]\nscenario = 'paper-line'\n[grid]\npayload = [0.1, -1]\n",
     "line 4: grid.payload: expected >= 0, got -1 [kg]"),
    ("[study]\nscenario = 'paper-line'\n[grid]\nstiffness = [1]\n",
     "line 4: grid.stiffness: unknown axis"),
    ("[study]\nscenario = 'paper-line'\n[grid]\nfriction = [0.5]\n",
     "grid.friction: applies to the mujoco plant, not 'model'"),
    ("[study]\nscenario = 'paper-line'\ncontrollers = ['pid']\n",
     "study.controllers: unknown 'pid'"),
    ("[study]\nscenario = 'paper-line'\ncontrollers = []\n",
     "line 3: study.controllers: expected a list of controller names, got []"),
    ("[study]\nscenario = 'paper-line'\ncontrollers = ['integral', 'integral']\n",
     "line 3: study.controllers: a controller listed twice: ['integral', 'integral']"),
    ("[study]\nscenario = 'paper-line'\n[random]\ncount = 3\npayload = { normal = [0, 1] }\n",
     "random.payload: normal: unbounded draws"),
    ("[study]\nscenario = 'paper-line'\n[random]\ncount = 0\npayload = { uniform = [0, 1] }\n",
     "line 4: random.count: expected an integer >= 1"),
    ("[study]\nscenario = 'paper-line'\n[random]\ncount = 3\n",
     "random: no axis to draw (e.g. payload = { uniform = [0.0, 0.2] })"),
    ("[study]\nscenario = 'paper-line'\n[zip]\npayload = [0.1, -1]\nkp = [1.0, 2.0]\n",
     "line 4: zip.payload: expected >= 0, got -1 [kg]"),
    ("[study]\nscenario = 'paper-line'\nduration = 1e5\ndt = 1e-3\n",
     "line 3: study.duration: 1e+08 periods per run; expected at most 1e7"),
    ("[study]\nscenario = 'paper-line'\n[grid]\ndelay = [1.5]\n",
     "grid.delay: expected an integer"),
    ("[study]\nscenario = 'paper-line'\nduration = 2\ntransient = 5\n",
     "study.transient: expected 0 <= transient < duration"),
    ("[study]\nscenario = 'paper-line'\n[grids]\nkp = [1]\n", "grids: unknown table"),
    ("grid = 3\n[study]\nscenario = 'paper-line'\n", "spec: grid: expected a table"),
    ("[study\n", "not valid TOML"),
])
def test_a_bad_spec_is_refused_naming_the_key_and_line(tmp_path, text, message):
    out = tmp_path / "never"
    with pytest.raises(SpecError, match=None) as info:
        wmm.studies.run(text, out, progress=False)
    assert message in str(info.value)
    assert not out.exists()  # refused before anything started


def test_bad_engine_arguments_are_refused_by_name(tmp_path):
    for kwargs, message in (({"workers": 0}, "workers: expected an integer >= 1"),
                            ({"scheduler": "head:8786"}, "scheduler: expected an address"),
                            ({"retries": -1}, "retries: expected an integer >= 0"),
                            ({"batch_size": 0}, "batch_size: expected an integer >= 1"),
                            ({"flush_seconds": 0}, "flush_seconds: expected a positive")):
        with pytest.raises(wmm.InvalidArgumentError, match=message):
            wmm.studies.run(EXAMPLE, tmp_path / "never", progress=False, **kwargs)
    with pytest.raises(wmm.InvalidArgumentError, match="out: expected a directory path"):
        wmm.studies.run(EXAMPLE, 42, progress=False)
    assert not (tmp_path / "never").exists()


def test_a_study_directory_is_written_with_the_umask_s_modes(tmp_path):
    from wmm.studies.execute import blank_row
    from wmm.studies.store import Store

    path = tmp_path / "study.toml"
    path.write_text(EXAMPLE)
    spec = wmm.studies.load_spec(path)
    previous = os.umask(0o027)
    try:
        store = Store(tmp_path / "study", spec)
        store.append([blank_row(spec.runs()[0], "error", "by hand")])
        store.close()
    finally:
        os.umask(previous)
    out = tmp_path / "study"
    assert (out / "spec.toml").read_text() == EXAMPLE  # the spec as written
    files = [out / "study.json", out / "spec.toml", *(out / "runs").glob("part-*.parquet")]
    assert len(files) == 3 and {p.stat().st_mode & 0o777 for p in files} == {0o640}
    row = wmm.studies.load(out).iloc[0]
    assert row["status"] == "error" and row["cause"] == "by hand" and np.isnan(row["t_end"])


def test_a_spec_file_error_names_the_file(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text("[study]\nscenario = 'paper-line'\n\n[grid]\nkp = [4, 0]\n")
    with pytest.raises(SpecError, match=rf"{path}, line 5: grid.kp: expected > 0"):
        wmm.studies.load_spec(path)


def test_an_axis_a_controller_ignores_is_null_and_runs_once():
    spec = wmm.studies.load_spec("[study]\nscenario='paper-line'\n"
                               "controllers=['computed-torque','integral']\n"
                               "[grid]\nki=[1.0, 2.0, 5.0]\n")
    runs = spec.runs()
    assert [r.controller for r in runs] == ["computed-torque", "integral", "integral",
                                            "integral"]
    assert runs[0].parameters == {} and [r.parameters["ki"] for r in runs[1:]] == [1, 2, 5]
    assert len({r.run_id for r in runs}) == 4


def test_run_ids_depend_on_what_determines_the_run_only():
    base = wmm.studies.load_spec(SMALL)
    renamed = wmm.studies.load_spec(SMALL.replace("[study]", "[study]\nname = 'other'"))
    longer = wmm.studies.load_spec(SMALL.replace("duration = 2.0", "duration = 3.0"))
    ids = [r.run_id for r in base.runs()]
    assert len(set(ids)) == 12
    assert ids == [r.run_id for r in renamed.runs()]
    assert not set(ids) & {r.run_id for r in longer.runs()}



@pytest.mark.parametrize(("duration", "transient"), [(30.0, 10.0), (20.0, 10.0), (4.0, 2.0),
                                                     (0.02, 0.01)])
def test_a_study_without_a_transient_takes_the_scenario_s_within_the_first_half(duration,
                                                                                 transient):
    from wmm.scenarios import default_transient

    spec = wmm.studies.load_spec(f"[study]\nscenario='paper-line'\nduration={duration}\n")
    assert spec.transient == transient  # the paper-line scenario's is 10 s
    assert default_transient(10.0, duration) == transient


def _documented_units(text: str, keyword: str) -> str | None:
    """The first ``[units]`` on the line of argument ``keyword`` in a docstring or help."""
    for line in text.splitlines():
        found = re.match(rf"\s*{re.escape(keyword)}: [^[]*\[([^\]]+)\]", line)
        if found:
            return found.group(1)
    return None


def test_each_gain_axis_has_the_units_its_laws_and_the_cli_document():
    """The axes table, each law's docstring (``ki: ... [1/s]``) and ``wmm simulate --help``
    give a gain one unit: a study's column means what the law's argument means."""
    import inspect

    from wmm.cli.commands import simulate
    from wmm.scenarios import controller_class
    from wmm.studies.axes import AXES

    gains = [axis for axis in AXES.values() if axis.target == "gain"]
    assert {a.name for a in gains} == {"kp", "kd", "ki", "observer_gain", "pd_kp", "pd_kd",
                                       "rate_gain", "velocity_gain"}
    helps = {p.name: p.help for p in simulate.params if getattr(p, "help", None)}
    checked = 0
    for axis in gains:
        for controller in axis.controllers:
            law = controller_class(controller)
            doc = f"{inspect.getdoc(law)}\n{inspect.getdoc(law.__init__) or ''}"
            assert _documented_units(doc, axis.keyword) == axis.units, (axis.name, controller)
            checked += 1
        if axis.name in helps:  # --kp, --ki, --pd-kp, --rate-gain...
            assert re.search(rf"\[{re.escape(axis.units)}\]", helps[axis.name]), axis.name
            checked += 1
    assert checked == 22


def test_the_docs_axes_table_gives_each_axis_its_units():
    from wmm.studies.axes import AXES

    text = (Path(__file__).resolve().parents[1] / "docs" / "sweeps.md").read_text()
    rows = {found.group(1): found.group(2) for found in
            re.finditer(r"^\| `(\w+)` \| [^|]* \| ([^|]*) \|", text, re.MULTILINE)}
    assert {name: rows.get(name) for name in AXES} == {n: a.units for n, a in AXES.items()}

# --------------------------------------------------------------------------- parallel = serial
def _by_hand(result, transient: float) -> dict:
    """The metrics from the result's arrays: the paper stack's rows are x_E, y_E, z_E, x_C, y_C."""
    late = result.t >= transient
    ee = np.linalg.norm(result.x[:, :3] - result.xd[:, :3], axis=1)
    c = np.linalg.norm(result.x[:, 3:5] - result.xd[:, 3:5], axis=1)
    return {"ee_error_max_after_transient": ee[late].max(),
            "ee_error_rms_after_transient": np.sqrt(np.mean(ee[late] ** 2)),
            "ee_error_final": ee[-1],
            "platform_error_max_after_transient": c[late].max(),
            "platform_error_rms_after_transient": np.sqrt(np.mean(c[late] ** 2)),
            "platform_error_final": c[-1],
            "torque_max": np.abs(result.tau).max(),
            "torque_rms": np.sqrt(np.mean(result.tau ** 2))}


def test_parallel_rows_equal_a_serial_loop_over_wmm_simulate(tmp_path, cluster):
    wmm.studies.run(SMALL, tmp_path / "study", client=cluster, progress=False)
    rows = wmm.studies.load(tmp_path / "study")
    assert len(rows) == 12 and (rows["status"] == "completed").all()
    assert rows["worker"].nunique() == 2  # both workers took runs
    scenario = wmm.scenarios.get("paper-line")
    for row in rows.itertuples():
        setup = scenario.setup()
        parts = Perturbations(Mismatch(payload=Payload(row.payload))).parts(setup.robot)
        law = scenario.controller(row.controller, setup, kp=row.kp)
        result = wmm.simulate(parts.truth, law, setup.q0, setup.nu0, 2.0, 1e-3,
                              plant=parts.plant, raise_on_failure=False)
        assert result.meta["backend"] == row.backend
        for name, value in _by_hand(result, 1.0).items():
            assert abs(getattr(row, name) - value) <= 1e-12 * max(1.0, abs(value)), name


def test_random_draws_repeat_across_reruns_and_worker_counts(tmp_path, cluster):
    text = ("[study]\nscenario='paper-line'\nduration=0.5\ntransient=0.2\n"
            "[random]\ncount=6\nseed=11\npayload={uniform=[0.0, 0.2]}\n"
            "position_noise={loguniform=[1e-5, 1e-3]}\ndelay={integers=[0, 2]}\n")
    spec = wmm.studies.load_spec(text)
    draws = spec.draws()
    assert draws == wmm.studies.load_spec(text).draws()
    assert len({d["seed"] for d in draws}) == 6 and {d["delay"] for d in draws} <= {0, 1, 2}
    assert all(0 <= d["payload"] <= 0.2 and 1e-5 <= d["position_noise"] <= 1e-3
               for d in draws)
    other = wmm.studies.load_spec(text.replace("seed=11", "seed=12")).draws()
    assert [d["payload"] for d in other] != [d["payload"] for d in draws]
    wmm.studies.run(text, tmp_path / "two", client=cluster, progress=False)
    wmm.studies.run(text, tmp_path / "one", workers=1, progress=False)
    two, one = wmm.studies.load(tmp_path / "two"), wmm.studies.load(tmp_path / "one")
    columns = ["run_id", "payload", "position_noise", "delay", "seed", "status",
               *METRIC_COLUMNS]
    assert two[columns].equals(one[columns])
    assert two["ee_error_final"].nunique() == 6  # the noise differs run to run


# --------------------------------------------------------------------------- nothing lost
def test_a_changed_spec_into_a_used_directory_is_refused(tmp_path, cluster):
    out = tmp_path / "study"
    small = (SMALL.replace("kp = [4.0, 9.0]", "kp = [4.0]")
             .replace("duration = 2.0", "duration = 0.5").replace("transient = 1.0",
                                                                  "transient = 0.2"))
    wmm.studies.run(small, out, client=cluster, progress=False)
    before = sorted(p.name for p in (out / "runs").iterdir())
    with pytest.raises(wmm.studies.StudyMismatchError, match="differs in grid"):
        wmm.studies.run(small.replace("0.2]", "0.3]"), out, client=cluster, progress=False)
    assert sorted(p.name for p in (out / "runs").iterdir()) == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(wmm.studies.StudyMismatchError, match="not empty"):
        wmm.studies.run(small, tmp_path / "other", client=cluster, progress=False)


def test_a_run_that_raises_is_a_row_with_its_cause(tmp_path, cluster):
    # a payload offset far outside the arm folds it: the run ends early, with its cause
    text = ("[study]\nscenario='paper-line'\nduration=3.0\ntransient=1.0\n"
            "[grid]\npayload=[0.0, 2.0]\n")
    wmm.studies.run(text, tmp_path / "study", client=cluster, progress=False)
    rows = wmm.studies.load(tmp_path / "study").set_index("payload")
    assert rows.loc[0.0, "status"] == "completed"
    assert rows.loc[2.0, "status"] in ("singular", "diverged")
    assert rows.loc[2.0, "cause"] and rows.loc[2.0, "t_end"] < 3.0


class _AnnounceRuns(distributed.WorkerPlugin):
    """On every worker: a run about to execute creates ``folder/<the worker's pid>``."""

    def __init__(self, folder: Path) -> None:
        self.folder = str(folder)

    def setup(self, worker) -> None:
        import wmm.studies.execute as execute_mod

        original, folder = execute_mod.execute, self.folder

        def execute(run, series_dir=None):
            Path(folder, str(os.getpid())).touch()
            return original(run, series_dir)

        execute_mod.execute = execute


class _KillOnRun(distributed.WorkerPlugin):
    """On every worker (restarted ones too): the run ``run_id`` kills its worker process."""

    def __init__(self, run_id: str) -> None:
        self.run_id = run_id

    def setup(self, worker) -> None:
        import wmm.studies.execute as execute_mod

        original, run_id = execute_mod.execute, self.run_id

        def execute(run, series_dir=None):
            if run.run_id == run_id:
                os.kill(os.getpid(), signal.SIGKILL)
            return original(run, series_dir)

        execute_mod.execute = execute


def test_a_killed_worker_loses_no_row_and_its_run_is_retried(tmp_path):
    text = ("[study]\nscenario='paper-line'\nbackend='python'\nduration=4.0\ntransient=1.0\n"
            "[grid]\nkp=[2.0, 3.0, 4.0, 5.0, 6.0, 7.0]\n")
    out = tmp_path / "study"
    started = tmp_path / "started"
    started.mkdir()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as local, \
            distributed.Client(local) as client:
        client.register_plugin(_AnnounceRuns(started))
        pids = set(client.run(os.getpid).values())
        thread = threading.Thread(target=wmm.studies.run, args=(text, out),
                                  kwargs={"client": client, "progress": False})
        thread.start()
        busy = wait_until(lambda: list(started.iterdir()), "a run to start")[0]
        os.kill(int(busy.name), signal.SIGKILL)  # mid-run: a run lasts seconds
        thread.join(timeout=DEADLINE)
        assert not thread.is_alive()
        after = set(client.run(os.getpid).values())
    assert after != pids  # a worker really died and the nanny replaced it
    rows = wmm.studies.load(out)
    assert len(rows) == 6 and rows["run_id"].is_unique
    assert (rows["status"] == "completed").all()


def test_a_run_that_always_kills_its_worker_is_failed_after_the_retries(tmp_path):
    text = ("[study]\nscenario='paper-line'\nduration=0.5\ntransient=0.1\n"
            "[grid]\nkp=[2.0, 3.0, 4.0]\n")
    doomed = wmm.studies.load_spec(text).runs()[1].run_id
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=":0") as local, \
            distributed.Client(local) as client:
        client.register_plugin(_KillOnRun(doomed))
        wmm.studies.run(text, tmp_path / "study", client=client, progress=False)
    rows = wmm.studies.load(tmp_path / "study").set_index("run_id")
    assert len(rows) == 3
    assert rows.loc[doomed, "status"] == "worker-lost"
    assert "KilledWorker" in rows.loc[doomed, "cause"]
    assert (rows.drop(doomed)["status"] == "completed").all()


@pytest.mark.process
def test_an_interrupted_study_resumes_without_recomputing(tmp_path):
    spec = tmp_path / "study.toml"
    # a part is written every two rows (--batch-size 2): six runs are still to go when the
    # first one is, and a run on the Python loop lasts a second or so: the signal lands in
    # a run, as a user's Ctrl-C mostly does
    spec.write_text("[study]\nscenario='paper-line'\nbackend='python'\nduration=2.0\n"
                    "transient=1.0\n[grid]\nkp=[2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]\n")
    out = tmp_path / "study"
    command = [str(Path(sys.executable).with_name("wmm")), "sweep", str(spec), "--out",
               str(out), "--workers", "1", "--batch-size", "2", "--no-progress"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, preexec_fn=default_signals, start_new_session=True)
    while "dashboard" not in process.stdout.readline():
        assert process.poll() is None
    wait_until(lambda: list((out / "runs").glob("part-*.parquet")), "a batch of rows stored")
    os.killpg(process.pid, signal.SIGINT)  # as Ctrl-C in a terminal: workers get it too
    _, err = process.communicate(timeout=DEADLINE)
    assert process.returncode == 130 and "Traceback" not in err, err
    assert "rerun the same command to go on" in err
    stored = wmm.studies.load(out)
    assert 0 < len(stored) < 8 and (stored["status"] == "completed").all()
    assert not [p for p in (out / "runs").iterdir() if p.name.startswith(".")]
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"8 runs, {len(stored)} stored, {8 - len(stored)} to run" in again.stdout
    rows = wmm.studies.load(out)
    assert len(rows) == 8 and rows["run_id"].is_unique
    kept = rows.set_index("run_id").loc[stored["run_id"], "wall_time"]
    assert np.array_equal(kept.to_numpy(), stored["wall_time"].to_numpy())  # not rerun


# --------------------------------------------------------------------------- report
def test_the_report_tables_and_figures(tmp_path, cluster):
    text = ("[study]\nscenario='paper-line'\nduration=1.0\ntransient=0.5\n"
            "controllers=['computed-torque','integral']\n"
            "[grid]\npayload=[0.0, 0.1]\nkp=[4.0, 9.0]\n")
    out = tmp_path / "study"
    wmm.studies.run(text, out, client=cluster, progress=False)
    written = {p.name for p in report.write(out)}
    assert {"by_controller.csv", "by_payload.csv", "by_kp.csv", "by_payload_kp.csv",
            "heatmap_payload_kp_computed-torque.png", "heatmap_payload_kp_integral.png"
            } <= written
    rows = wmm.studies.load(out)
    import pandas as pd

    table = pd.read_csv(out / "report" / "by_payload.csv")
    ct = rows[(rows.controller == "computed-torque") & (rows.payload == 0.1)]
    line = table[(table.controller == "computed-torque") & (table.payload == 0.1)].iloc[0]
    values = ct["ee_error_max_after_transient"].to_numpy()
    assert line.runs == 2 and line.failure_rate == 0
    assert line["median"] == pytest.approx(np.median(values), rel=1e-12)
    assert line["max"] == pytest.approx(values.max(), rel=1e-12)
    assert "computed-torque" in report.text(out)
    with pytest.raises(wmm.InvalidArgumentError, match="metric"):
        report.write(out, metric="nothing")


# --------------------------------------------------------------------------- review findings
@pytest.mark.parametrize(("text", "message"), [
    ("[study]\nscenario='paper-line'\nmetrics=['torque_max', 'torque_max']\n",
     "study.metrics: expected a list of distinct names"),
    ("[study]\nscenario='paper-line'\nmetrics=[['x']]\n", "study.metrics"),
    ("[study]\nscenario='paper-line'\n[grid]\nki=[1.0, 2.0]\n",
     "grid.ki: no controller of the study uses it"),
    ("[study]\nscenario='paper-line'\n[grid]\npayload=[1, 1.0]\n", "a value listed twice"),
    ("[study]\nscenario='paper-line'\n[fixed]\nee_force_x=3.0\ndisturbance_start=5.0\n"
     "disturbance_end=2.0\n", "run 0 (computed-torque"),
    ("[study]\nscenario='paper-line'\n[random]\ncount=2\n\n[random.payload]\nnormal=[0, 1]\n",
     "line 6: random.payload"),
])
def test_combinations_are_refused_before_the_study(text, message):
    with pytest.raises(SpecError) as info:
        wmm.studies.load_spec(text)
    assert message in str(info.value)


def test_the_fingerprint_follows_the_axis_order_and_one_spelling_per_value():
    a = ("[study]\nscenario='paper-line'\n[random]\ncount=3\n"
         "payload={uniform=[0.0, 0.2]}\ndelay={integers=[0, 2]}\n")
    b = ("[study]\nscenario='paper-line'\n[random]\ncount=3\n"
         "delay={integers=[0, 2]}\npayload={uniform=[0.0, 0.2]}\n")
    assert wmm.studies.load_spec(a).fingerprint != wmm.studies.load_spec(b).fingerprint
    zero = wmm.studies.load_spec("[study]\nscenario='paper-line'\n[grid]\nhalf_track_error=[0]\n")
    minus = wmm.studies.load_spec(
        "[study]\nscenario='paper-line'\n[grid]\nhalf_track_error=[-0.0]\n")
    assert zero.fingerprint == minus.fingerprint
    assert zero.runs()[0].run_id == minus.runs()[0].run_id


def test_urdf_limits_beside_numbers_are_stored_and_read_back(tmp_path, cluster):
    text = ("[study]\nscenario='paper-line'\nduration=0.3\ntransient=0.1\n"
            "[grid]\neffort_limit=[50, 'urdf']\n")
    wmm.studies.run(text, tmp_path / "study", client=cluster, progress=False)
    rows = wmm.studies.load(tmp_path / "study")
    assert sorted(rows["effort_limit"]) == ["50.0", "urdf"]
    assert (rows["status"] == "completed").all()
    assert report.write(tmp_path / "study")


def test_rows_are_written_on_time_while_runs_go_on(tmp_path, cluster):
    text = ("[study]\nscenario='paper-line'\nbackend='python'\nduration=2.0\ntransient=1.0\n"
            "[grid]\nkp=[2.0, 3.0, 4.0, 5.0]\n")
    wmm.studies.run(text, tmp_path / "study", client=cluster, progress=False, batch_size=100,
                  flush_seconds=0.1)
    parts = list((tmp_path / "study" / "runs").glob("part-*.parquet"))
    assert len(parts) >= 2  # not one batch at the end
    assert len(wmm.studies.load(tmp_path / "study")) == 4


def test_a_study_keeps_each_runs_arrays_when_asked(tmp_path, cluster):
    text = ("[study]\nscenario='paper-line'\nduration=0.5\ntransient=0.2\nsave_series=true\n"
            "[grid]\npayload=[0.0, 0.1]\n")
    wmm.studies.run(text, tmp_path / "study", client=cluster, progress=False)
    rows = wmm.studies.load(tmp_path / "study")
    for row in rows.itertuples():
        with np.load(tmp_path / "study" / "series" / f"{row.run_id}.npz") as arrays:
            assert arrays["t"].shape == (501,) and list(arrays["labels"])[:3] == [
                "x_E", "y_E", "z_E"]
            ee = np.linalg.norm(arrays["x"][:, :3] - arrays["xd"][:, :3], axis=1)
            assert ee[-1] == pytest.approx(row.ee_error_final, rel=1e-12)


def test_a_process_builds_each_plant_once_and_a_reused_plant_changes_nothing(monkeypatch):
    """Runs on one worker share its plants (one per true robot, options and disturbances);
    a plant reused from an earlier run gives the very row a fresh one gives."""
    from wmm.sim.plants.mujoco import MuJoCoPlant
    from wmm.studies import execute as execute_mod
    from wmm.studies.spec import load

    built = []
    original = MuJoCoPlant.__init__
    monkeypatch.setattr(MuJoCoPlant, "__init__",
                        lambda self, *a, **k: (built.append(1), original(self, *a, **k))[1])
    monkeypatch.setattr(execute_mod, "PLANTS", {})
    runs = load("[study]\nscenario='paper-line'\nplant='mujoco'\nduration=0.3\ntransient=0.1\n"
                "controllers=['computed-torque', 'observer']\n[grid]\npayload=[0.0, 0.1]\n"
                ).runs()
    rows = [execute_mod.execute(run) for run in runs + runs]
    assert len(built) == 2  # one plant per payload, for both laws and both passes
    for first, again in zip(rows[:4], rows[4:], strict=True):
        assert first["status"] == "completed"
        for name in runs[0].metrics:
            assert again[name] == first[name], name
    fresh = execute_mod.PLANTS.clear() or execute_mod.execute(runs[-1])
    assert fresh["ee_error_max_after_transient"] == rows[-1]["ee_error_max_after_transient"]


def test_an_exception_in_a_run_is_a_row_with_its_type_and_place(monkeypatch):
    from wmm.studies import execute as execute_mod
    from wmm.studies.spec import load

    (run,) = load("[study]\nscenario='paper-line'\nduration=0.1\n").runs()

    def broken(*args, **kwargs):
        raise RuntimeError("the floor gave way")

    monkeypatch.setattr(wmm.scenarios.Scenario, "run", broken)
    row = execute_mod.execute(run)
    assert row["status"] == "error" and row["run_id"] == run.run_id
    assert row["cause"].startswith("RuntimeError: the floor gave way (at test_sweep.py:")
    assert row["wall_time"] >= 0 and np.isnan(row["ee_error_max_after_transient"])


def test_the_progress_bar_counts_done_failed_and_remaining(tmp_path, cluster, capsys):
    text = ("[study]\nscenario='paper-line'\nduration=0.2\ntransient=0.1\n"
            "[grid]\npayload=[0.0, 0.1, 3.0]\n")
    lines: list[str] = []
    wmm.studies.run(text, tmp_path / "study", client=cluster, progress=True, echo=lines.append)
    bar = capsys.readouterr().err.replace("\r", "\n").splitlines()
    last = [line for line in bar if "3/3" in line][-1]
    assert "run/s" in last or "s/run" in last  # the rate
    assert "<00:00" in last  # the ETA, reached
    rows = wmm.studies.load(tmp_path / "study")
    failed = int((rows["status"] != "completed").sum())
    assert f"done={3 - failed}, failed={failed}, remaining=0" in last
    assert any(line.startswith("wmm sweep: Dask dashboard at http") for line in lines)


def test_a_spec_path_with_an_equals_sign_is_a_path(tmp_path):
    folder = tmp_path / "kp=4"
    folder.mkdir()
    (folder / "study.toml").write_text("[study]\nscenario = 'paper-line'\nduration = 0.1\n")
    spec = wmm.studies.load_spec(str(folder / "study.toml"))
    assert spec.runs()[0].duration == 0.1
    one_line = wmm.studies.load_spec("study.scenario = 'paper-line'")  # TOML text, one line
    assert one_line.runs()[0].scenario == "paper-line"
