from __future__ import annotations

import os

import numpy as np
import pytest

import wmm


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
