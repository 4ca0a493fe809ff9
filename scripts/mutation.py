"""Mutation testing of the core modules with mutmut: which deliberate bugs the tests catch.

    python scripts/mutation.py [GROUP ...] [--workdir DIR] [--report FILE]
                               [--sample N] [--seed S] [--again] [--max-children N]

Each group mutates some core modules and runs the tests that cover them (mutmut picks, for
every mutant, the tests that executed the mutated function). A group runs in its own copy of
the repository under ``--workdir`` (default ``/tmp/wmm-mutation``), so the checkout is never
touched, and a rerun resumes where it stopped. The copy holds the installed native core, so
the tests run as the suite does (native where ``backend="auto"`` takes it). Each mutant's
tests run cheapest first, by their cost with fixtures of their own (measured while mutmut
collects its stats), and stop at the first failure. The report gives,
per group, the mutants killed (a test failed), timed out (the tests ran past a CPU limit of
three times their measured time plus a margin for fixtures), survived, not covered by any test,
and the score ``caught / mutants``. A timeout is not counted as caught: mutmut's limit leaves
out fixtures' setup and counts every thread, so long tests look like hangs (``--timeouts``
classifies them). A test that waits without using CPU (a mutant that leaves a study waiting
for a worker) is ended as a timeout after 60 s plus ten times its cost, with the processes
it started. Each mutant forks from mutmut's fork server, a process that has only collected
the tests: a fork of a process that ran a Dask cluster's test waits forever for the
cluster's offload thread, which a fork does not have.

``--sample N`` tests a random sample of N mutants per group (drawn with ``--seed``, the same
sample on every rerun) instead of all: the report then gives the sample's score with its 95 %
Wilson interval, an estimate of the whole group's. ``--again`` tests only the mutants that
survived, had no test or were not checked (after tests were added), keeping the others';
``--timeouts`` those that timed out, under a limit ten times longer.

Groups: drive, terms, tasks, controllers, loop, limits, studies, sensors, mujoco, files, cli,
native. Requires ``pip install mutmut``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GROUPS: dict[str, tuple[list[str], list[str]]] = {
    "drive": (["wmm/model/drive.py"], ["tests/test_drive.py", "tests/test_robot.py"]),
    "terms": (["wmm/dynamics/terms.py"], ["tests/test_dynamics.py",
                                          "tests/test_controllers.py", "tests/test_native.py"]),
    "tasks": (["wmm/tasks/*"], ["tests/test_tasks.py", "tests/test_authoring.py"]),
    "controllers": (["controllers/*"], ["tests/test_controllers.py", "tests/test_tasks.py",
                                        "tests/test_laws.py", "tests/test_robustness.py",
                                        "tests/test_native.py", "tests/test_law_matrix.py"]),
    "loop": (["wmm/sim/loop.py", "wmm/sim/recorder.py", "wmm/sim/law.py",
              "wmm/sim/plants/model.py"],
             ["tests/test_simulation.py", "tests/test_reliability.py", "tests/test_views.py",
              "tests/test_native.py", "tests/test_robot.py", "tests/test_loop_faults.py"]),
    "limits": (["wmm/io/limit_report.py"], ["tests/test_views.py"]),
    "studies": (["wmm/studies/spec.py", "wmm/studies/axes.py", "wmm/studies/store.py",
                 "wmm/studies/run.py", "wmm/studies/metrics.py"],
                ["tests/test_sweep.py", "tests/test_platform.py", "tests/test_study_faults.py"]),
    "sensors": (["wmm/sim/sensors.py", "wmm/sim/actuators.py"],
                ["tests/test_robustness.py", "tests/test_native.py"]),
    "mujoco": (["wmm/sim/plants/mujoco.py"], ["tests/test_mujoco.py", "tests/test_contacts.py",
                                              "tests/test_authoring.py", "tests/test_traction.py",
                                              "tests/test_native.py"]),
    "files": (["wmm/io/result.py", "wmm/io/record.py", "wmm/io/storage.py", "wmm/_files.py"],
              ["tests/test_files.py", "tests/test_simulation.py", "tests/test_reliability.py",
               "tests/test_authoring.py"]),
    "cli": (["wmm/cli/*"], ["tests/test_cli.py", "tests/test_files.py", "tests/test_platform.py",
                            "tests/test_robustness.py", "tests/test_reliability.py",
                            "tests/test_visualization.py", "tests/test_viewer_security.py",
                            "tests/test_mujoco.py", "tests/test_tiago.py", "tests/test_qp.py",
                            "tests/test_traction.py", "tests/test_loop_faults.py",
                            "tests/test_study_faults.py"]),
    "native": (["wmm/sim/native.py", "wmm/specs.py"], ["tests/test_native.py"]),
}


#: A pytest plugin loaded first in the mutation runs. An editable install by scikit-build-core
#: puts a finder on ``sys.meta_path`` that sends ``import wmm`` to the checkout, ahead of
#: ``sys.path``: the tests would then run the checkout's code, never the mutants. The plugin
#: takes that finder out, so ``wmm`` and ``controllers`` come from the mutants (with the native
#: core copied beside them by :func:`prepare`).
ISOLATION = '''"""Import wmm and controllers from the mutants, not from the editable install; run
the cheapest tests first (mutmut stops at the first failure, so a mutant a quick test kills
costs that test only); end a mutant's hung test as a timeout.

A test's cost is its setup, call and teardown with fixtures of its own, as measured while
mutmut collects its stats (``MUTANT_UNDER_TEST=stats``, when the suite's fixtures are per
test): a test that needs a long closed-loop run in a fixture is expensive, however short its
call, which is all mutmut times.
"""
import json
import math
import os
import sys
import threading
import time
from pathlib import Path

import pytest

sys.meta_path[:] = [f for f in sys.meta_path
                    if type(f).__name__ != "ScikitBuildRedirectingFinder"]
for _name in [m for m in sys.modules if m.split(".")[0] in ("wmm", "controllers")]:
    del sys.modules[_name]

COSTS = Path("mutation-costs.json")
#: The values of MUTANT_UNDER_TEST in mutmut's runs that test no mutant.
NOT_A_MUTANT = ("", "stats", "fail", "list_all_tests", "mutant_generation")
_measured = {}
_deadline = []
_lock = threading.Lock()
_cache = []


def pytest_collection_modifyitems(session, config, items):
    stats = Path("mutmut-stats.json")
    durations = json.loads(stats.read_text()).get("duration_by_test", {}) \\
        if stats.exists() else {}
    costs = json.loads(COSTS.read_text()) if COSTS.exists() else {}
    items.sort(key=lambda item: costs.get(item.nodeid, durations.get(item.nodeid, 0.0)))


def _watch(deadline, lock):
    """Wait for the test under way to end by ``deadline[0]``; past it, end its processes and
    exit with mutmut's code of a timeout (a hung test that uses no CPU)."""
    while True:
        with lock:
            left = deadline[0] - time.monotonic()
        if left <= 0:
            import psutil

            for child in psutil.Process().children(recursive=True):
                try:
                    child.kill()
                except psutil.Error:
                    pass
            os._exit(36)
        time.sleep(min(left, 1.0))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """In a mutant's run, give each test 60 s plus ten times its cost (with fixtures).

    mutmut ends a mutant's tests at a CPU-time limit, or by wall time at three times the sum
    of their measured calls plus 45 s: a mutant whose test waits forever on a cluster or a
    worker, using no CPU, holds the group up for that long, however cheap the test.
    """
    if os.environ.get("MUTANT_UNDER_TEST", "") in NOT_A_MUTANT:
        yield
        return
    deadline = time.monotonic() + 60.0 + 10.0 * _costs().get(item.nodeid, 0.0)
    if not _deadline:
        _deadline.append(deadline)
        threading.Thread(target=_watch, args=(_deadline, _lock), daemon=True).start()
    with _lock:
        _deadline[0] = deadline
    yield
    with _lock:
        _deadline[0] = math.inf


def _costs():
    if not _cache:
        _cache.append(json.loads(COSTS.read_text()) if COSTS.exists() else {})
    return _cache[0]


def pytest_runtest_logreport(report):
    if os.environ.get("MUTANT_UNDER_TEST") == "stats":
        _measured[report.nodeid] = _measured.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session):
    if os.environ.get("MUTANT_UNDER_TEST") == "stats" and _measured:
        costs = json.loads(COSTS.read_text()) if COSTS.exists() else {}
        COSTS.write_text(json.dumps({**costs, **_measured}))
'''


def prepare(group: str, workdir: Path, multiplier: float = 3.0) -> Path:
    """Copy the tracked files into ``workdir/group`` and write that group's mutmut config.

    ``multiplier`` scales the tests' measured time in mutmut's CPU-time limit.
    """
    target = workdir / group
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, check=True, capture_output=True,
                           text=True).stdout.split()
    for name in files:
        source, destination = ROOT / name, target / name
        if source.is_file() and (not destination.exists()
                                 or destination.read_bytes() != source.read_bytes()):
            destination.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, destination)
    (target / "mutation_isolation.py").write_text(ISOLATION)
    also_copy = ["urdf", "examples", "benchmarks", "docs", "mutation_isolation.py"]
    for extension in native_extensions():
        shutil.copy2(extension, target / "wmm" / extension.name)
        also_copy.append(f"wmm/{extension.name}")
    modules, tests = GROUPS[group]
    text = (ROOT / "pyproject.toml").read_text()
    head, _, _ = text.partition("[tool.mutmut]")
    config = "\n".join([
        "[tool.mutmut]",
        'source_paths = ["wmm", "controllers"]',
        f"only_mutate = {json.dumps(modules)}",
        f"also_copy = {json.dumps(also_copy)}",
        'pytest_add_cli_args = ["-p", "mutation_isolation", "-p", "no:cacheprovider", "-q", '
        '"-m", "not process", "-n", "0"]',
        f"pytest_add_cli_args_test_selection = {json.dumps(tests)}",
        # mutmut times a test's call, not its fixtures' setup (a closed-loop run shared by a
        # few tests): the constant [s] covers the longest setup, so no timeout is spurious
        f"timeout_multiplier = {multiplier}", "timeout_constant = 15.0",
        # each mutant forks from a server that has only collected the tests: by default
        # mutmut forks them from its own process after it ran them all, where a Dask
        # cluster's test leaves distributed's offload thread, and in a fork that thread is
        # gone while its executor still takes work: every study test waits for it forever
        'process_isolation = "forkserver"', ""])
    (target / "pyproject.toml").write_text(head + config)
    return target


def generate(mutmut: str, target: Path, children: list[str], env: dict[str, str]) -> None:
    """Have mutmut generate the group's mutants and its stats, and stop it there.

    ``mutmut run`` goes on with a clean run of the tests it would run, which for a mutant
    that does not exist is every test of the group: a whole pass for nothing. It announces
    that run on its output first, so the process (in a session of its own, with every process
    its tests started) ends when the announcement appears.
    """
    process = subprocess.Popen([mutmut, "run", *children, "none-such-mutant"], cwd=target,
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               start_new_session=True)
    assert process.stdout is not None
    seen = b""
    try:
        while chunk := os.read(process.stdout.fileno(), 4096):
            seen = (seen + chunk)[-200:]
            if b"Running clean tests" in seen:
                break
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGTERM)
        process.wait()
        process.stdout.close()


def native_extensions() -> list[Path]:
    """The installed native core's files (none when it was not built)."""
    try:
        import wmm._native as native
    except ImportError:
        return []
    return [Path(native.__file__)]


def _exit_codes(target: Path) -> dict[str, int | None]:
    codes: dict[str, int | None] = {}
    for meta in (target / "mutants").rglob("*.py.meta"):
        codes.update(json.loads(meta.read_text())["exit_code_by_key"])
    return codes


def tally(target: Path, names: list[str] | None = None) -> Counter:
    """Count the outcomes mutmut recorded in a group's copy (of ``names`` only, if given)."""
    codes = _exit_codes(target)
    return Counter(status_of(codes[name]) for name in (names or codes))


def status_of(code: int) -> str:
    """Return the outcome mutmut names by an exit code (``killed``, ``timeout``...)."""
    from mutmut.stats import status_by_exit_code

    return status_by_exit_code[code]


def sample(target: Path, size: int, seed: int) -> list[str]:
    """A seeded random sample of ``size`` of the group's mutant names (sorted)."""
    import random

    names = sorted(_exit_codes(target))
    return sorted(random.Random(seed).sample(names, min(size, len(names))))


def wilson(caught: int, total: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a proportion ``caught / total``."""
    p, n = caught / total, total
    centre, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n)


#: Outcomes in which the tests caught the mutant (not a timeout: see the module's doc).
CAUGHT = ("killed", "segfault", "caught by type check")
#: Outcomes that do not count either way.
UNCOUNTED = ("not checked", "skipped", "check was interrupted by user")


def survivors(target: Path, names: list[str] | None = None) -> list[str]:
    """Names of the surviving mutants (``mutmut show NAME`` prints one)."""
    codes = _exit_codes(target)
    return sorted(name for name in (names or codes) if codes[name] == 0)


def main(argv: list[str] | None = None) -> int:
    """Run the chosen groups (all by default) and print and save the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", help=f"any of {', '.join(GROUPS)} (all by default)")
    parser.add_argument("--workdir", type=Path, default=Path("/tmp/wmm-mutation"))
    parser.add_argument("--report", type=Path, default=None, help="write the report as JSON")
    parser.add_argument("--sample", type=int, default=None,
                        help="test a seeded random sample of this many mutants per group")
    parser.add_argument("--seed", type=int, default=0, help="the sample's seed")
    parser.add_argument("--timeouts", action="store_true",
                        help="test again the mutants that timed out, with a CPU-time limit ten "
                             "times longer: a mutant whose tests merely ran long (fixtures mutmut "
                             "does not time, threads) survives or is killed then")
    parser.add_argument("--max-children", type=int, default=None,
                        help="mutants tested at once (mutmut's default: one per core)")
    parser.add_argument("--again", action="store_true",
                        help="test again the mutants that survived, had no test or were not "
                             "checked (after new tests), keeping the others' outcomes")
    args = parser.parse_args(argv)
    mutmut = shutil.which("mutmut") or str(Path(sys.executable).with_name("mutmut"))
    report = {}
    unknown = [group for group in args.groups if group not in GROUPS]
    if unknown:
        parser.error(f"unknown groups {unknown}; expected some of {list(GROUPS)}")
    # one BLAS thread: mutmut's timeouts are CPU-time limits, which spinning threads would
    # spend at twice the wall time; the native core finds Pinocchio's libraries by name
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1", "LD_LIBRARY_PATH": os.pathsep.join(
               [str(Path(sys.prefix) / "lib" / f"python{sys.version_info.major}."
                    f"{sys.version_info.minor}" / "site-packages" / "cmeel.prefix" / "lib"),
                os.environ.get("LD_LIBRARY_PATH", "")])}
    for group in args.groups or list(GROUPS):
        target = prepare(group, args.workdir, 30.0 if args.timeouts else 3.0)
        print(f"== {group}: mutating {GROUPS[group][0]}, tests {GROUPS[group][1]}", flush=True)
        chosen = None
        children = [] if args.max_children is None else ["--max-children", str(args.max_children)]
        # the timed-out mutants, read before mutmut sees the longer limit and forgets them
        timed_out = {name for name, code in _exit_codes(target).items()
                     if code is not None and status_of(code) == "timeout"} \
            if args.timeouts and (target / "mutants").exists() else set()
        if args.sample or args.again or args.timeouts:
            # mutmut generates the mutants (again, for changed functions) before it matches
            generate(mutmut, target, children, env)
        if args.sample:
            chosen = sample(target, args.sample, args.seed)
        names = chosen
        if args.again or args.timeouts:
            codes = _exit_codes(target)
            again = (None, 0, 33) if args.again else ()
            names = [name for name in (chosen or sorted(codes))
                     if codes[name] in again or name in timed_out]
        if names != []:
            subprocess.run([mutmut, "run", *children, *(names or [])], cwd=target, check=False,
                           env=env)
        outcomes = tally(target, chosen)
        total = sum(n for status, n in outcomes.items() if status not in UNCOUNTED)
        caught = sum(outcomes[status] for status in CAUGHT)
        report[group] = {**outcomes, "total": total, "caught": caught,
                         "score": caught / total if total else None,
                         "interval": wilson(caught, total) if chosen and total else None,
                         "sampled": len(chosen) if chosen else None,
                         "survivors": survivors(target, chosen)}
        print(f"{group}: {dict(outcomes)}; score {caught}/{total}", flush=True)
    print(f"{'group':<12}{'mutants':>8}{'killed':>8}{'timeout':>8}{'survived':>9}"
          f"{'no tests':>9}{'score':>8}")
    for group, row in report.items():
        score = "-" if row["score"] is None else f"{100 * row['score']:.1f}%"
        if row["interval"]:
            low, high = row["interval"]
            score += f" (95% {100 * low:.0f}-{100 * high:.0f}%)"
        print(f"{group:<12}{row['total']:>8}{row.get('killed', 0):>8}{row.get('timeout', 0):>8}"
              f"{row.get('survived', 0):>9}{row.get('no tests', 0):>9}{score:>8}")
    caught = sum(row["caught"] for row in report.values())
    total = sum(row["total"] for row in report.values())
    if total:
        print(f"{'all':<12}{total:>8}{'':>34}{100 * caught / total:>7.1f}%")
    if args.report:
        args.report.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
