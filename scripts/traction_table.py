"""The traction table of docs/qp.md: law x friction on MuJoCo, peak slip, error, convergence.

    python scripts/traction_table.py [--duration 10] [--friction 1 0.5 0.3] [--ratio 0.8]

The paper's line (``paper-line``) on the MuJoCo plant at each floor friction, run with
computed torque and with the ``qp`` law whose only bounds are the traction rows at
``traction_mu = ratio * friction``. Printed per run, as a Markdown table: the peak
longitudinal wheel slip over the whole run [m/s] and when it happened [s]; the end
effector's error at the end [m]; the time after which that error stays below 1e-4 m [s]
(``-`` when it never does); beside them, for the ``qp`` runs, the largest gap between
MuJoCo's longitudinal wheel forces and the model's over the run [N] (the forces the rows
hold, ``contact_longitudinal_model``, against what the floor gave, ``contact_longitudinal``)
and the time at a traction bound [s]. Not part of the test suite: ten seconds of MuJoCo
per run.
"""

from __future__ import annotations

import argparse

import numpy as np

from wmm import scenarios

#: The error the convergence time is measured against [m].
CONVERGED = 1e-4


def converged_at(t: np.ndarray, error: np.ndarray, level: float = CONVERGED) -> float:
    """The time after which ``error`` stays below ``level`` [s]; nan when it ends above it."""
    above = np.nonzero(error >= level)[0]
    if len(above) == 0:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return float("nan")
    return float(t[above[-1] + 1])


def row(law: str, friction: float, ratio: float, duration: float) -> dict[str, float | str]:
    """One run of ``paper-line`` on MuJoCo and its numbers."""
    gains = {"traction_mu": ratio * friction} if law == "qp" else None
    result = scenarios.get("paper-line").run(law, plant="mujoco", duration=duration,
                                             plant_options={"friction": friction},
                                             gains=gains)
    slip = np.abs(result.series["slip_longitudinal"]).max(axis=1)
    peak = int(np.argmax(slip))
    error = np.linalg.norm(result.error[:, :3], axis=1)
    out: dict[str, float | str] = {
        "law": law if gains is None else f"qp, `traction_mu` {ratio * friction:g}",
        "friction": friction, "slip": float(slip[peak]), "slip_at": float(result.t[peak]),
        "error": float(error[-1]), "converged": converged_at(result.t, error),
        "completed": str(result.completed)}
    if gains is not None:
        gap = np.abs(result.series["contact_longitudinal"]
                     - result.series["contact_longitudinal_model"]).max()
        bound = result.series["qp_traction_bound"].any(axis=1)
        out.update(gap=float(gap), bound=float(bound.sum() * (result.t[1] - result.t[0])))
    return out


def main() -> None:
    """Print the table (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="run length [s]")
    parser.add_argument("--friction", type=float, nargs="+", default=[1.0, 0.5, 0.3])
    parser.add_argument("--ratio", type=float, default=0.8,
                        help="traction_mu as a fraction of the floor's friction")
    args = parser.parse_args()
    print("| law | friction | peak slip [m/s] (at [s]) | EE error at end [m] | "
          "converges (< 1e-4 m) [s] | model vs MuJoCo f_long [N] | at a traction bound [s] |")
    print("|---|---|---|---|---|---|---|")
    for friction in args.friction:
        for law in ("computed-torque", "qp"):
            r = row(law, friction, args.ratio, args.duration)
            converged = "-" if np.isnan(r["converged"]) else f"{r['converged']:.2f}"
            extra = (f"{r['gap']:.2g} | {r['bound']:.3f}" if "gap" in r else "- | -")
            note = "" if r["completed"] == "True" else " (did not complete)"
            print(f"| {r['law']}{note} | {friction:g} | {r['slip']:.3g} ({r['slip_at']:.3f}) | "
                  f"{r['error']:.3g} | {converged} | {extra} |", flush=True)


if __name__ == "__main__":
    main()
