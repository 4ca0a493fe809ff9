"""Studies: runs per second against Dask workers, against a plain serial loop.

``python -m benchmarks.sweep [--quick] [--save FILE]``

The same runs three ways, each repeated and the median taken:

- **serial**: a loop in this process calling the worker's own function
  (:func:`wmm.studies.execute.execute`: ``Scenario.run`` on a robot built once, then the
  metrics), with no Dask and no Parquet;
- **dask, 1 worker** and **dask, 2 workers**: ``wmm.studies.run`` on a LocalCluster already
  started (its start-up is reported apart), rows written to Parquet included.

The scheduling overhead per run is measured on runs of one control period, where the run
itself costs next to nothing: (1-worker time - serial time) / runs.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

STUDY = """\
[study]
scenario = "paper-line"
controllers = ["computed-torque", "integral"]
duration = {duration}
dt = 0.001
transient = {transient}

[grid]
payload = [{payloads}]
"""


def _spec(duration: float, runs: int) -> str:
    payloads = ", ".join(f"{0.3 * i / (runs // 2):.6f}" for i in range(runs // 2))
    return STUDY.format(duration=duration, transient=duration / 2, payloads=payloads)


def _serial(text: str) -> float:
    import wmm.studies
    from wmm.studies.execute import execute

    runs = wmm.studies.load_spec(text).runs()
    execute(runs[0])  # builds the robot once, as a worker does
    start = time.perf_counter()
    for run in runs:
        execute(run)
    return time.perf_counter() - start


def _dask(text: str, client) -> float:
    import wmm.studies

    out = Path(tempfile.mkdtemp(prefix="wmm-sweep-bench-"))
    try:
        start = time.perf_counter()
        wmm.studies.run(text, out / "study", client=client, progress=False, echo=lambda s: None)
        return time.perf_counter() - start
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main(argv: list[str] | None = None) -> dict:
    import distributed

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer runs and repeats")
    parser.add_argument("--save", type=Path, help="write the JSON report")
    args = parser.parse_args(argv)
    runs, repeats = (8, 1) if args.quick else (40, 3)
    work = _spec(10.0, runs)
    tiny = _spec(0.001, runs)
    report = {"runs": runs, "duration_s": 10.0, "repeats": repeats, "rows": []}
    serial = [_serial(work) for _ in range(repeats)]
    serial_tiny = [_serial(tiny) for _ in range(repeats)]
    report["rows"].append({"engine": "serial loop", "workers": 1,
                           "seconds": float(np.median(serial))})
    for workers in (1, 2):
        start = time.perf_counter()
        with distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                      processes=True, dashboard_address=":0") as cluster, \
                distributed.Client(cluster) as client:
            startup = time.perf_counter() - start
            _dask(_spec(0.01, 4), client)  # the workers import wmm and build the robot
            seconds = [_dask(work, client) for _ in range(repeats)]
            tiny_seconds = [_dask(tiny, client) for _ in range(repeats)]
        row = {"engine": "dask LocalCluster", "workers": workers,
               "seconds": float(np.median(seconds)), "startup_s": startup}
        if workers == 1:
            report["overhead_per_run_ms"] = 1e3 * (np.median(tiny_seconds)
                                                  - np.median(serial_tiny)) / runs
        report["rows"].append(row)
    base = report["rows"][0]["seconds"]
    print(f"{runs} runs of the paper line, {report['duration_s']:g} s each at 1 kHz "
          f"(median of {repeats})")
    print(f"{'engine':<20}{'workers':>8}{'wall [s]':>10}{'runs/s':>9}{'vs serial':>11}")
    for row in report["rows"]:
        row["runs_per_s"] = runs / row["seconds"]
        row["speedup"] = base / row["seconds"]
        print(f"{row['engine']:<20}{row['workers']:>8}{row['seconds']:>10.2f}"
              f"{row['runs_per_s']:>9.1f}{row['speedup']:>10.2f}x"
              + (f"   (cluster start {row['startup_s']:.1f} s)" if "startup_s" in row else ""))
    print(f"scheduling overhead: {report['overhead_per_run_ms']:.1f} ms per run (1 worker, "
          f"runs of one period, against the serial loop)")
    if args.save:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        args.save.write_text(json.dumps(report, indent=2))
    return report


if __name__ == "__main__":
    main()
