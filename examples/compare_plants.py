"""The same laws on two plants: the model they were derived from, and MuJoCo.

For each scenario (the paper's line and TIAGo's) and each controller, runs the model plant
(the reduced model: no slip, massless wheels) and the MuJoCo plant (a free platform on a
floor, wheels in friction contact, 1 kg wheels on the paper's robot), and prints one table:
the largest error of E and C after the transient, the largest lateral slip of P after it,
and the wall time. Writes the table as CSV and a bar chart as PNG.

    python examples/compare_plants.py [--duration S] [--scenario paper-line ...] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

import wmm
from wmm.sim.plants.mujoco import MuJoCoPlant

CONTROLLERS = ("computed-torque", "pd-gravity", "resolved-rate")


def run_one(scenario: wmm.scenarios.Scenario, setup, controller: str, plant: str,
            duration: float) -> dict:
    """One run: its errors after the transient, slip and wall time."""
    law = scenario.controller(controller, setup)
    physics = MuJoCoPlant(setup.robot) if plant == "mujoco" else None
    start = time.perf_counter()
    result = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, duration, scenario.dt,
                          plant=physics, raise_on_failure=False)
    wall = time.perf_counter() - start
    transient = min(scenario.transient, 0.5 * duration)
    late = result.t >= transient
    errors = np.abs(result.error[late])
    slip = result.series.get("slip_lateral")
    return {"scenario": scenario.name, "controller": controller, "plant": plant,
            "status": result.status,
            "ee_error_after_transient": float(errors[:, :3].max()) if late.any() else np.nan,
            "c_error_after_transient": float(errors[:, -2:].max()) if late.any() else np.nan,
            "lateral_slip_after_transient": (float(np.abs(slip[late]).max())
                                             if slip is not None and late.any() else 0.0),
            "wall_time_s": wall}


def main(argv: list[str] | None = None) -> list[dict]:
    """Run the comparison; ``argv`` as on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None,
                        help="length of every run [s] (default: each scenario's)")
    parser.add_argument("--scenario", action="append", default=None,
                        help="scenarios to compare (default: paper-line and tiago-line)")
    parser.add_argument("--controller", action="append", default=None, choices=CONTROLLERS)
    parser.add_argument("--out", type=Path, default=Path("runs/compare-plants"))
    args = parser.parse_args(argv)
    rows = []
    for name in args.scenario or ["paper-line", "tiago-line"]:
        scenario = wmm.scenarios.get(name)
        setup = scenario.setup()
        duration = args.duration or scenario.duration
        for controller in args.controller or CONTROLLERS:
            for plant in ("model", "mujoco"):
                rows.append(run_one(scenario, setup, controller, plant, duration))
                row = rows[-1]
                print(f"{row['scenario']:<12}{row['controller']:<17}{plant:<8}"
                      f"E {row['ee_error_after_transient']:9.2e} m  "
                      f"C {row['c_error_after_transient']:9.2e} m  "
                      f"slip {row['lateral_slip_after_transient']:9.2e} m/s  "
                      f"{row['wall_time_s']:6.2f} s  {row['status']}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "compare_plants.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    _figure(rows, args.out / "compare_plants.png")
    print(f"wrote {args.out / 'compare_plants.csv'} and compare_plants.png")
    return rows


def _figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{r['scenario']}\n{r['controller']}" for r in rows if r["plant"] == "model"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=False)
    width = 0.38
    for ax, key, title in ((axes[0], "ee_error_after_transient", "E error after transient"),
                           (axes[1], "c_error_after_transient", "C error after transient")):
        for offset, plant in ((-width / 2, "model"), (width / 2, "mujoco")):
            values = [r[key] for r in rows if r["plant"] == plant]
            ax.bar(np.arange(len(values)) + offset, values, width, label=plant)
        ax.set_yscale("log")
        ax.set_xticks(np.arange(len(labels)), labels, fontsize=7)
        ax.set_ylabel("[m]")
        ax.set_title(title)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
