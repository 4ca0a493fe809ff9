"""Robustness report: each law against payload, mass error, sensor noise and delay.

On the paper's scenario, for each controller (computed torque and the three laws that
survive model error: integral action, the disturbance observer, the adaptive payload law),
sweeps one perturbation at a time:

- an unknown payload at the end effector, 0 to 3 kg;
- the true masses and inertias scaled by 0.8 to 1.2;
- position noise sigma (and ten times that on the rates, per rad/s);
- a measurement delay of 0 to 40 control periods.

It prints one table (the largest end-effector error after the transient, or the cause of a
failure), writes it as CSV, and draws error against perturbation, one curve per law, failed
runs marked with a cross at the top.

    python examples/robustness.py [--quick] [--duration S] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

import wmm
from wmm.sim.mismatch import Mismatch, Payload
from wmm.sim.perturbations import Perturbations

LAWS = ("computed-torque", "integral", "observer", "adaptive")
AXES = {
    "payload [kg]": ((0.0, 0.5, 1.0, 2.0, 3.0),
                     lambda v: Perturbations(Mismatch(payload=Payload(v)))),
    "mass scale [-]": ((0.8, 0.9, 1.0, 1.1, 1.2),
                       lambda v: Perturbations(Mismatch(mass_scale=v))),
    "position noise [m, rad]": ((0.0, 1e-4, 3e-4, 1e-3),
                                lambda v: Perturbations(position_noise=v, rate_noise=10 * v,
                                                        seed=1)),
    "delay [periods]": ((0, 5, 10, 20, 40), lambda v: Perturbations(delay=int(v))),
}
QUICK = {"payload [kg]": (0.0, 0.5, 2.0), "mass scale [-]": (0.8, 1.2),
         "position noise [m, rad]": (0.0, 1e-3), "delay [periods]": (0, 20)}


def main(argv: list[str] | None = None) -> list[dict]:
    """Run the sweeps; ``argv`` as on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer levels, shorter runs")
    parser.add_argument("--duration", type=float, default=None, help="[s] (default 20, or 12 "
                        "with --quick)")
    parser.add_argument("--laws", nargs="+", default=list(LAWS), choices=LAWS)
    parser.add_argument("--out", type=Path, default=Path("runs/robustness"))
    args = parser.parse_args(argv)
    duration = args.duration or (12.0 if args.quick else 20.0)
    transient = min(10.0, 0.5 * duration)
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup()
    rows = []
    for axis, (levels, make) in AXES.items():
        for level in (QUICK[axis] if args.quick else levels):
            for law in args.laws:
                start = time.perf_counter()
                result = scenario.run(law, make(level), setup=setup, duration=duration)
                late = result.t >= transient
                error = (float(np.abs(result.error[late, :3]).max())
                         if result.completed and late.any() else float("nan"))
                rows.append({"axis": axis, "level": level, "controller": law,
                             "status": result.status, "cause": result.meta.get("cause", ""),
                             "ee_error_after_transient": error,
                             "wall_time_s": time.perf_counter() - start})
                shown = f"{error:.2e} m" if result.completed else f"{result.status}: " \
                    f"{result.meta.get('cause', '')[:60]}"
                print(f"{axis:<24}{level:>8g}  {law:<16}{shown}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "robustness.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    _figure(rows, args.laws, args.out / "robustness.png", transient)
    print(f"wrote {args.out / 'robustness.csv'} and robustness.png")
    return rows


def _figure(rows: list[dict], laws, path: Path, transient: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes_names = list(dict.fromkeys(r["axis"] for r in rows))
    fig, axes = plt.subplots(1, len(axes_names), figsize=(4 * len(axes_names), 3.6))
    for ax, axis in zip(np.atleast_1d(axes), axes_names, strict=True):
        top = max([r["ee_error_after_transient"] for r in rows if r["axis"] == axis
                   and np.isfinite(r["ee_error_after_transient"])] or [1.0]) * 3
        for index, law in enumerate(laws):
            mine = [r for r in rows if r["axis"] == axis and r["controller"] == law]
            levels = [r["level"] for r in mine]
            errors = [r["ee_error_after_transient"] for r in mine]
            line, = ax.semilogy(levels, errors, "o-", ms=3, label=law, color=f"C{index}")
            failed = [r["level"] for r in mine if r["status"] != "completed"]
            ax.plot(failed, [top] * len(failed), "x", color=line.get_color(), ms=8)
        ax.set_xlabel(axis)
        ax.set_ylabel(f"E error after {transient:g} s [m]")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.suptitle("Paper scenario: error against perturbation (x: the run failed)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
