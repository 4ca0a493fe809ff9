"""One run of a study, where it executes (a Dask worker, or this process).

A process builds each scenario's robot once (:func:`setup`), and each plant once per true
robot, plant options and disturbances (:data:`PLANTS`), and reuses them for every run it is
given; only the :class:`~wmm.studies.spec.Run` comes in and a row of numbers goes out. A run
that raises becomes a row with status ``error`` and its cause: nothing escapes.
"""

from __future__ import annotations

import math
import os
import socket
import time
import traceback
from pathlib import Path

import numpy as np

from wmm.studies.metrics import compute
from wmm.studies.run import MAX_PLANTS, PLANTS, Run, arguments, setup


def blank_row(run: Run, status: str, cause: str = "") -> dict:
    """The row of ``run`` with nothing measured yet: its identity, a status and a cause."""
    return {"run_id": run.run_id, "index": run.index, "scenario": run.scenario,
            "plant": run.plant, "controller": run.controller, **run.parameters,
            "seed": run.seed, "duration": run.duration, "dt": run.dt,
            "transient": run.transient, "status": status, "cause": cause, "backend": "",
            "t_end": math.nan, "wall_time": math.nan, "worker": "",
            **{name: math.nan for name in run.metrics}}


def execute(run: Run, series_dir: str | None = None) -> dict:
    """Run ``run`` and return its row: status, cause, metrics, wall time, where it ran.

    Args:
        run: The run.
        series_dir: Where its arrays go as ``<run_id>.npz`` when the study keeps them.
    """
    from wmm import scenarios

    start = time.perf_counter()
    row = blank_row(run, "error")
    try:
        perturbations, gains, plant_options = arguments(run)
        scenario = scenarios.get(run.scenario)
        if len(PLANTS) >= MAX_PLANTS:
            PLANTS.clear()
        result = scenario.run(run.controller, perturbations, run.plant, plant_options or None,
                              run.duration, run.dt, gains, setup=setup(run.scenario),
                              plants=PLANTS, backend=run.backend, progress=False)
        row.update(status=result.status, cause=result.meta.get("cause") or "",
                   backend=result.meta.get("backend", ""),
                   t_end=float(result.t[-1]) if result.t.size else math.nan)
        row.update(compute(result, run.transient, run.metrics))
        if series_dir is not None:
            _save_series(Path(series_dir) / f"{run.run_id}.npz", result)
    except Exception as exc:  # a row with its cause, never a lost run
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        where = f" (at {Path(last[0].filename).name}:{last[0].lineno})" if last else ""
        row.update(status="error", cause=f"{type(exc).__name__}: {exc}{where}")
    row["wall_time"] = time.perf_counter() - start
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _save_series(path: Path, result) -> None:
    from wmm.studies.store import write_whole

    arrays = {"t": result.t, "q": result.q, "nu": result.nu, "tau": result.tau, "x": result.x,
              "xd": result.xd, "error": result.error,
              "labels": np.array(result.labels, dtype=str)}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_whole(path, lambda f: np.savez_compressed(f, **arrays))
