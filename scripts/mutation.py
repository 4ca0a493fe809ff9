"""Mutation testing of the core modules with mutmut: which deliberate bugs the tests catch.

    python scripts/mutation.py [GROUP ...] [--workdir DIR] [--report FILE]

Each group mutates some core modules and runs the tests that cover them (mutmut picks, for
every mutant, the tests that executed the mutated function). A group runs in its own copy of
the repository under ``--workdir`` (default ``/tmp/wmm-mutation``), so the checkout is never
touched, and a rerun resumes where it stopped. The report gives, per group, the mutants
killed (a test failed), timed out (the tests hung: counted as caught), survived, not
covered by any test (counted as not caught), and the score ``caught / mutants``.

Groups: drive, terms, tasks, controllers, loop, limits. Requires ``pip install mutmut``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GROUPS: dict[str, tuple[list[str], list[str]]] = {
    "drive": (["wmm/drive.py"], ["tests/test_drive.py", "tests/test_robot.py"]),
    "terms": (["wmm/terms.py"], ["tests/test_dynamics.py", "tests/test_controllers.py"]),
    "tasks": (["wmm/tasks.py"], ["tests/test_tasks.py"]),
    "controllers": (["controllers/*"], ["tests/test_controllers.py", "tests/test_tasks.py",
                                        "tests/test_laws.py", "tests/test_robustness.py"]),
    "loop": (["wmm/loop.py", "wmm/plants/model.py"],
             ["tests/test_simulation.py", "tests/test_reliability.py", "tests/test_views.py"]),
    "limits": (["wmm/limits.py"], ["tests/test_views.py"]),
}


#: A pytest plugin loaded first in the mutation runs. An editable install by scikit-build-core
#: puts a finder on ``sys.meta_path`` that sends ``import wmm`` to the checkout, ahead of
#: ``sys.path``: the tests would then run the checkout's code, never the mutants. The plugin
#: takes that finder out, so ``wmm`` and ``controllers`` come from the mutants (and the Python
#: path serves: the mutants have no native core).
ISOLATION = '''"""Import wmm and controllers from the mutants, not from the editable install."""
import sys

sys.meta_path[:] = [f for f in sys.meta_path
                    if type(f).__name__ != "ScikitBuildRedirectingFinder"]
for _name in [m for m in sys.modules if m.split(".")[0] in ("wmm", "controllers")]:
    del sys.modules[_name]
'''


def prepare(group: str, workdir: Path) -> Path:
    """Copy the tracked files into ``workdir/group`` and write that group's mutmut config."""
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
    modules, tests = GROUPS[group]
    text = (ROOT / "pyproject.toml").read_text()
    head, _, _ = text.partition("[tool.mutmut]")
    config = "\n".join([
        "[tool.mutmut]",
        'source_paths = ["wmm", "controllers"]',
        f"only_mutate = {json.dumps(modules)}",
        'also_copy = ["urdf", "examples", "benchmarks", "docs", "mutation_isolation.py"]',
        'pytest_add_cli_args = ["-p", "mutation_isolation", "-p", "no:cacheprovider", "-q", '
        '"-m", "not process"]',
        f"pytest_add_cli_args_test_selection = {json.dumps(tests)}",
        "timeout_multiplier = 3.0", ""])
    (target / "pyproject.toml").write_text(head + config)
    return target


def tally(target: Path) -> Counter:
    """Count the outcomes mutmut recorded in the ``.meta`` files of a group's copy."""
    from mutmut.stats import status_by_exit_code

    outcomes: Counter = Counter()
    for meta in (target / "mutants").rglob("*.py.meta"):
        data = json.loads(meta.read_text())
        for code in data["exit_code_by_key"].values():
            outcomes[status_by_exit_code[code]] += 1
    return outcomes


#: Outcomes in which the tests caught the mutant (a timeout is a hang the suite exposed).
CAUGHT = ("killed", "timeout", "segfault", "caught by type check")
#: Outcomes that do not count either way.
UNCOUNTED = ("not checked", "skipped", "check was interrupted by user")


def survivors(target: Path) -> list[str]:
    """Names of the surviving mutants (``mutmut show NAME`` prints one)."""
    names = []
    for meta in (target / "mutants").rglob("*.py.meta"):
        data = json.loads(meta.read_text())
        names += [key for key, code in data["exit_code_by_key"].items() if code == 0]
    return sorted(names)


def main(argv: list[str] | None = None) -> int:
    """Run the chosen groups (all by default) and print and save the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", help=f"any of {', '.join(GROUPS)} (all by default)")
    parser.add_argument("--workdir", type=Path, default=Path("/tmp/wmm-mutation"))
    parser.add_argument("--report", type=Path, default=None, help="write the report as JSON")
    args = parser.parse_args(argv)
    mutmut = shutil.which("mutmut") or str(Path(sys.executable).with_name("mutmut"))
    report = {}
    unknown = [group for group in args.groups if group not in GROUPS]
    if unknown:
        parser.error(f"unknown groups {unknown}; expected some of {list(GROUPS)}")
    for group in args.groups or list(GROUPS):
        target = prepare(group, args.workdir)
        print(f"== {group}: mutating {GROUPS[group][0]}, tests {GROUPS[group][1]}", flush=True)
        env = {**os.environ, "WMM_MUTATION": "1"}  # fixtures per test: see tests/conftest.py
        subprocess.run([mutmut, "run"], cwd=target, check=False, env=env)
        outcomes = tally(target)
        total = sum(n for status, n in outcomes.items() if status not in UNCOUNTED)
        caught = sum(outcomes[status] for status in CAUGHT)
        report[group] = {**outcomes, "total": total, "caught": caught,
                         "score": caught / total if total else None,
                         "survivors": survivors(target)}
        print(f"{group}: {dict(outcomes)}; score {caught}/{total}", flush=True)
    print(f"{'group':<12}{'mutants':>8}{'killed':>8}{'timeout':>8}{'survived':>9}"
          f"{'no tests':>9}{'score':>8}")
    for group, row in report.items():
        score = "-" if row["score"] is None else f"{100 * row['score']:.1f}%"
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
