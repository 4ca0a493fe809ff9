"""Whole runs of a researcher's own law, of the MuJoCo plant, and of studies naming a law.

Each case times whole runs (``repeat_once``), each against the baseline a user would compare
it with, measured in the same report:

- the example's ``TaskImpedance`` (a law written against the public API, run on the native
  loop through its Python callback) against the built-in computed torque on the native loop,
  on the paper's 40 s line and TIAGo's 10 s line;
- the built-in computed torque on the MuJoCo plant (native loop, 40 s) against the bare
  ``mj_step`` calls of the same periods and substeps in a Python loop (the floor);
- a study of 100 runs of a law named ``module:attr`` against the same study of the built-in
  law by its registered name, on two local workers (the same class both ways, and the
  example's impedance law by ``module:attr``).
"""

from __future__ import annotations

import atexit
import functools
import importlib.util
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

import wmm
from benchmarks.registry import REGISTRY, Check, Prepared
from wmm.sim import native

ROOT = Path(__file__).resolve().parent.parent
NATIVE_CT = "run/native computed torque, paper 40 s"
NATIVE_CT_TIAGO = "run/native computed torque, TIAGo 10 s"
MJ_FLOOR = "run/bare mj_step, paper 40 s periods and substeps"
STUDY_BUILTIN = "study/100 runs, built-in computed torque, 2 workers"


def _impedance_class() -> type:
    """``TaskImpedance`` of ``examples/custom_controller.py``."""
    spec = importlib.util.spec_from_file_location("custom_controller",
                                                  ROOT / "examples" / "custom_controller.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.TaskImpedance


def _run_case(scenario: str, duration: float, law_name: str | None, plant: str = "model",
              quick: bool = False) -> Prepared:
    """A whole run of ``scenario`` with the built-in computed torque or TaskImpedance."""
    sc = wmm.scenarios.get(scenario)
    setup = sc.setup()
    duration = min(duration, 0.3) if quick else duration
    if law_name is None:
        law = _impedance_class()(setup.robot, setup.trajectory, tasks=setup.tasks)
    else:
        law = sc.controller(law_name, setup)
    parts = None
    if plant == "mujoco":
        parts = wmm.sim.perturbations.Perturbations().parts(setup.robot, "mujoco", None, None)

    def call() -> wmm.Result:
        options = {} if parts is None else {"plant": parts.plant, "sensor": parts.sensor,
                                            "actuator": parts.actuator}
        truth = parts.truth if parts is not None else setup.robot
        return wmm.simulate(truth, law, setup.q0, setup.nu0, duration, sc.dt,
                            backend="native" if native.AVAILABLE else "python", **options)

    def check() -> list[Check]:
        result = call()
        native_loop = result.meta["backend"] == "native"
        on_mujoco = "contact_normal" in result.series
        return [Check("completed", float(result.status == "completed"), 1.0),
                Check("on the plant asked for", float(on_mujoco), float(plant == "mujoco")),
                Check("on the native loop", float(native_loop), float(native.AVAILABLE))]
    return Prepared(call, [()], check, repeat_once=True, rounds=1 if quick else 5)


@REGISTRY.register(NATIVE_CT)
def _native_ct(quick: bool) -> Prepared:
    """The built-in computed torque, paper's line, 40 s at 1 kHz, native loop."""
    return _run_case("paper-line", 40.0, "computed-torque", quick=quick)


@REGISTRY.register("run/TaskImpedance (Python law, native loop), paper 40 s", baseline=NATIVE_CT)
def _impedance_paper(quick: bool) -> Prepared:
    """The example's impedance law on the native loop (one Python call per period)."""
    return _run_case("paper-line", 40.0, None, quick=quick)


@REGISTRY.register(NATIVE_CT_TIAGO)
def _native_ct_tiago(quick: bool) -> Prepared:
    """The built-in computed torque on TIAGo's line, 10 s at 1 kHz, native loop."""
    return _run_case("tiago-line", 10.0, "computed-torque", quick=quick)


@REGISTRY.register("run/TaskImpedance (Python law, native loop), TIAGo 10 s",
                   baseline=NATIVE_CT_TIAGO)
def _impedance_tiago(quick: bool) -> Prepared:
    """The example's impedance law on TIAGo's line, native loop."""
    return _run_case("tiago-line", 10.0, None, quick=quick)


@REGISTRY.register(MJ_FLOOR)
def _bare_mj_step(quick: bool) -> Prepared:
    """40 000 periods of ``mj_step(m, d, 2)`` with the gravity torque held: MuJoCo alone."""
    import mujoco

    from wmm.sim.plants.mujoco import MuJoCoPlant

    setup = wmm.scenarios.get("paper-line").setup()
    plant = MuJoCoPlant(setup.robot)
    plant.reset(setup.q0, setup.nu0)
    plant.set_period(1e-3)
    m, d, substeps = plant.model, plant.data, plant.parameters.substeps
    periods = 300 if quick else 40_000
    start_q, start_v = d.qpos.copy(), d.qvel.copy()

    def call() -> None:
        d.qpos[:], d.qvel[:] = start_q, start_v
        ctrl = d.ctrl
        for _ in range(periods):
            ctrl[:] = 0.0
            mujoco.mj_step(m, d, substeps)
    return Prepared(call, [()], repeat_once=True, rounds=1 if quick else 5)


@REGISTRY.register("run/MuJoCo plant, native computed torque, paper 40 s", baseline=MJ_FLOOR)
def _mujoco_run(quick: bool) -> Prepared:
    """The built-in computed torque on the MuJoCo plant, native loop, 40 s."""
    return _run_case("paper-line", 40.0, "computed-torque", plant="mujoco", quick=quick)


@functools.lru_cache(maxsize=1)
def _client():
    """One local cluster of two worker processes for every study case, started untimed (the
    start-up is the same for every law: the cases time the runs)."""
    from distributed import Client, LocalCluster

    sys.path.insert(0, str(ROOT / "examples" / "wmm-impedance" / "src"))  # workers inherit it
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    atexit.register(cluster.close)
    atexit.register(client.close)
    return client


def _study_case(controller: str, quick: bool) -> Prepared:
    """100 runs (4 with --quick) of 2 s on the paper's line, a payload grid, 2 workers."""
    count = 4 if quick else 100
    spec = {"study": {"scenario": "paper-line", "controllers": [controller],
                      "duration": 2.0, "transient": 1.0},
            "grid": {"payload": [float(v) for v in np.linspace(0.0, 0.5, count)]}}
    client = _client()

    def call() -> None:
        out = tempfile.mkdtemp(prefix="wmm-bench-study-")
        try:
            wmm.studies.run(spec, Path(out) / "study", client, progress=False,
                            echo=lambda _: None)
        finally:
            shutil.rmtree(out, ignore_errors=True)
    return Prepared(call, [()], repeat_once=True, rounds=1 if quick else 3)


@REGISTRY.register(STUDY_BUILTIN)
def _study_builtin(quick: bool) -> Prepared:
    """A study of the built-in law by its registered name."""
    return _study_case("computed-torque", quick)


@REGISTRY.register("study/100 runs, the same law by module:attr, 2 workers",
                   baseline=STUDY_BUILTIN)
def _study_module_attr(quick: bool) -> Prepared:
    """The same study, the law named ``controllers.computed_torque:TaskSpaceComputedTorque``."""
    return _study_case("controllers.computed_torque:TaskSpaceComputedTorque", quick)


@REGISTRY.register("study/100 runs, an impedance law by module:attr, 2 workers",
                   baseline=STUDY_BUILTIN)
def _study_impedance(quick: bool) -> Prepared:
    """The same study of the example package's law, ``wmm_impedance:Impedance``."""
    return _study_case("wmm_impedance:Impedance", quick)
