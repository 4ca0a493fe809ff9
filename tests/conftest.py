from __future__ import annotations

import os
from collections.abc import Callable

# One BLAS thread per xdist worker and per process a test starts: the matrices here are
# small, and OpenBLAS's idle threads spin on the other core, which the other worker needs.
os.environ["OPENBLAS_NUM_THREADS"] = "1"

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import wmm

_ONE_BLAS_THREAD = threadpool_limits(limits=1, user_api="blas")  # if numpy came in first


def shared(default: str):
    """A fixture scope: ``default``, but one fixture per test while mutmut collects its stats.

    mutmut records, once, which functions each test runs, and later runs for each mutant the
    tests that ran the mutated function: a fixture built once for many tests would hide from
    that record that they all depend on it. Its stats run sets ``MUTANT_UNDER_TEST=stats``;
    the mutants' runs then share the fixture again (built with the mutant in place), which
    keeps each mutant's run as short as the suite's.
    """
    def scope(fixture_name: str, config: object) -> str:
        return "function" if os.environ.get("MUTANT_UNDER_TEST") == "stats" else default
    return scope


def _module_shared(item: pytest.Item) -> bool:
    """Whether the test uses a fixture its own module builds once for several tests.

    Those are the long closed-loop runs and the clusters (a module- or session-scoped
    fixture defined in the test's module).
    """
    info = getattr(item, "_fixtureinfo", None)
    module = item.nodeid.split("::")[0]
    for name in getattr(item, "fixturenames", ()):
        definitions = info.name2fixturedefs.get(name) if info is not None else None
        if definitions and definitions[-1].scope != "function" and (
                definitions[-1].baseid == module):
            return True
    return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Keep a module's tests that share one of its long runs on one xdist worker.

    Under ``--dist loadgroup`` a group runs on one worker, so each long run is computed
    once, not once per worker that happens to receive one of its tests.
    """
    for item in items:
        if _module_shared(item):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))


@pytest.fixture(scope=shared("session"))
def robot() -> wmm.MobileManipulator:
    return wmm.paper_robot()


def computed_once(tmp_path_factory: pytest.TempPathFactory, name: str,
                  compute: Callable[[], dict[str, wmm.Result]]) -> dict[str, wmm.Result]:
    """``compute()`` once per test session, whichever xdist worker asks first: the others
    wait for it (a file lock, no polling) and load its results from the session's directory.
    Mark the tests that use it with one ``xdist_group``, so that no worker waits idle.
    """
    import fcntl

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # every worker's directory is under the session's
    stored = root / f"computed-once-{name}"
    with open(root / f"computed-once-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if (stored / "complete").exists():
            return {path.name: wmm.Result.load(path) for path in stored.iterdir()
                    if path.is_dir()}
        results = compute()
        for key, result in results.items():
            result.save(stored / key, plots=False)
        (stored / "complete").touch()
        return results


@pytest.fixture(scope=shared("session"))
def paper_line_40s(tmp_path_factory) -> dict[str, wmm.Result]:
    """The paper's 40 s line with computed torque, on the Python loop and the native one."""
    scenario = wmm.scenarios.get("paper-line")

    def compute() -> dict[str, wmm.Result]:
        setup = scenario.setup()
        return {backend: scenario.run(setup=setup, duration=40.0, backend=backend)
                for backend in ("python", "native")}
    return computed_once(tmp_path_factory, "paper-line-40s", compute)


@pytest.fixture(scope="session")
def closed_form():
    import closed_form as cf

    return cf.derive()


@pytest.fixture(autouse=True)
def _seeded_pinocchio() -> None:
    """Seed Pinocchio's own generator (``pin.randomConfiguration``) before every test: each
    test draws the same states whatever ran before it, on every run."""
    import pinocchio as pin

    pin.seed(20261214)


@pytest.fixture()
def meminfo(monkeypatch: pytest.MonkeyPatch, tmp_path):
    """A stand-in for ``/proc/meminfo``: the path of a file that ``open("/proc/meminfo")``
    reads instead (write it, or delete it to have no such file)."""
    import builtins

    fake = tmp_path / "meminfo"
    real_open = builtins.open
    monkeypatch.setattr(builtins, "open", lambda path, *args, **kwargs: real_open(
        fake if path == "/proc/meminfo" else path, *args, **kwargs))
    return fake


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


def random_paper_state(rng: np.random.Generator, regular: bool = True):
    """A random (qp, nu); with regular=True the arm keeps away from its singularities."""
    qp = rng.uniform(-np.pi, np.pi, 6)
    qp[:2] = rng.uniform(-3.0, 3.0, 2)
    if regular:
        qp[4] = rng.uniform(-1.2, 1.2)
        qp[5] = rng.choice([-1.0, 1.0]) * rng.uniform(0.4, 2.5)
    nu = rng.uniform(-3.0, 3.0, 5)
    return qp, nu


def default_signals() -> None:
    """``preexec_fn`` of the processes the tests signal: SIGINT, SIGTERM and SIGHUP take their
    default actions in the child, whatever the suite inherited (a shell's background job
    ignores SIGINT, ``nohup`` SIGHUP)."""
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
