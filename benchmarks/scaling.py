"""Control-step cost as the arm grows: chains of 3 to 30 links on the paper's drive.

``python -m benchmarks.scaling [--quick] [--out DIR] [--budget SECONDS]`` times, for each
chain, the Pinocchio floor, the terms and one computed-torque step (the dynamically
consistent inverse for the redundant chains), and the closed-form baseline's derivation and
step for as long as its derivation stays under the budget. Writes ``scaling.json`` and
``scaling.png``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import wmm
from benchmarks.baselines import closed_form_module, closed_form_step
from benchmarks.cases import floor_call, step_call, terms_call
from benchmarks.registry import Prepared, machine, save, time_case
from controllers import TaskSpaceComputedTorque
from wmm import paper

LINKS = (3, 4, 6, 8, 10, 15, 20, 30)


def chain_states(chain: wmm.MobileManipulator, count: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        qp = np.concatenate((rng.uniform(-2, 2, 3), rng.uniform(-0.8, 0.8, chain.paper_size - 3)))
        out.append((rng.uniform(0, 40), paper.q_from_paper(chain, qp),
                    rng.uniform(-1, 1, chain.nu_size),
                    qp))
    return out


def run(quick: bool, budget: float) -> dict:
    trajectory = wmm.trajectories.circle()
    rows = []
    closed_form_feasible = True
    for links in (LINKS[:2] if quick else LINKS):
        chain = wmm.paper_robot(links=links)
        ctrl = TaskSpaceComputedTorque(chain, trajectory)
        args = chain_states(chain, 4 if quick else 32)
        row = {"links": links, "nu_size": chain.nu_size}
        floor, S = floor_call(chain), chain.S()
        row["floor_us"] = time_case(Prepared(
            lambda t, q, nu, qp, floor=floor, S=S: floor(q, S.dot(nu)), args), quick).median
        terms, step = terms_call(chain, ctrl.tasks), step_call(ctrl)
        row["terms_us"] = time_case(Prepared(
            lambda t, q, nu, qp, terms=terms: terms(t, q, nu), args), quick).median
        row["ct_step_us"] = time_case(Prepared(
            lambda t, q, nu, qp, step=step: step(t, q, nu), args), quick).median
        row["closed_form_derive_s"] = row["closed_form_step_us"] = None
        if closed_form_feasible:
            start = time.perf_counter()
            model = closed_form_module().derive_reduced(links=links)
            row["closed_form_derive_s"] = time.perf_counter() - start
            t, q, nu, qp = args[0]
            mismatch = np.abs(closed_form_step(model, trajectory, t, qp, nu)
                              - step(t, q, nu)).max()
            row["closed_form_max_difference"] = float(mismatch)
            row["closed_form_step_us"] = time_case(Prepared(
                lambda t, q, nu, qp, model=model: closed_form_step(model, trajectory, t, qp, nu),
                args), quick).median
            closed_form_feasible = row["closed_form_derive_s"] < budget
        rows.append(row)
        print("  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                        for k, v in row.items()))
    return {"schema": "wmm-scaling/1", "quick": quick, "budget_s": budget,
            "machine": machine(), "rows": rows, "tiago": tiago_row(quick)}


def tiago_row(quick: bool) -> dict:
    """The same timings on TIAGo (10 independent velocities, a 7-joint arm and a torso)."""
    scenario = wmm.scenarios.get("tiago-circle")
    setup = scenario.setup()
    robot = setup.robot
    ctrl = scenario.controller(setup=setup)
    args = chain_states(robot, 4 if quick else 32)
    floor, S = floor_call(robot), robot.S()
    row = {"robot": robot.name, "nu_size": robot.nu_size}
    row["floor_us"] = time_case(Prepared(
        lambda t, q, nu, qp: floor(q, S.dot(nu)), args), quick).median
    terms, step = terms_call(robot, ctrl.tasks), step_call(ctrl)
    row["terms_us"] = time_case(Prepared(
        lambda t, q, nu, qp: terms(t, q, nu), args), quick).median
    row["ct_step_us"] = time_case(Prepared(
        lambda t, q, nu, qp: step(t, q, nu), args), quick).median
    return row


def table(report: dict) -> str:
    lines = [f"{'links':>5}{'nu':>4}{'floor [us]':>12}{'terms [us]':>12}{'CT step [us]':>14}"
             f"{'closed-form step [us]':>23}{'derivation [s]':>16}"]
    for r in report["rows"]:
        cf_step = f"{r['closed_form_step_us']:.1f}" if r["closed_form_step_us"] else "-"
        cf_derive = f"{r['closed_form_derive_s']:.1f}" if r["closed_form_derive_s"] else "-"
        lines.append(f"{r['links']:>5}{r['nu_size']:>4}{r['floor_us']:>12.1f}"
                     f"{r['terms_us']:>12.1f}{r['ct_step_us']:>14.1f}{cf_step:>23}{cf_derive:>16}")
    t = report.get("tiago")
    if t:
        lines.append(f"{'TIAGo':>5}{t['nu_size']:>4}{t['floor_us']:>12.1f}{t['terms_us']:>12.1f}"
                     f"{t['ct_step_us']:>14.1f}{'-':>23}{'-':>16}")
    return "\n".join(lines)


def plot(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = report["rows"]
    links = [r["links"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(links, [r["floor_us"] for r in rows], "k--", marker=".", label="Pinocchio floor")
    ax.plot(links, [r["ct_step_us"] for r in rows], marker="o", label="wmm computed-torque step")
    cf = [(r["links"], r["closed_form_step_us"]) for r in rows if r["closed_form_step_us"]]
    if cf:
        ax.plot(*zip(*cf, strict=True), marker="s", label="closed form (sympy CSE) step")
    ax.set_xlabel("arm links")
    ax.set_ylabel("median time per step [us]")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title("Control-step cost as the arm grows")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.scaling", description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default="runs/bench", help="output directory")
    parser.add_argument("--budget", type=float, default=60.0,
                        help="stop deriving the closed form after one takes this long [s]")
    args = parser.parse_args(argv)
    report = run(args.quick, args.budget)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    save(report, out / "scaling.json")
    plot(report, out / "scaling.png")
    print(table(report))
    print(f"wrote {out / 'scaling.json'} and {out / 'scaling.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
