"""A Monte Carlo study on Dask: which law holds the end effector with payload and noise unknown.

Draws an unknown payload (0 to 0.3 kg) and position noise (1e-5 to 1e-3, log-uniform) for
each run, with a fresh noise seed per run, for computed torque and its integral and
observer variants on the paper's line; runs the study on a local Dask cluster; prints the
error after the transient per law (median, 90th percentile, max, failure rate) and writes
the report's tables and the distribution figure. Rerun it: the stored runs are skipped.

    python examples/monte_carlo_study.py [--quick] [--workers N] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import wmm.studies
from wmm.studies import report

STUDY = """\
[study]
name = "payload and noise, Monte Carlo"
scenario = "paper-line"
controllers = ["computed-torque", "integral", "observer"]
duration = {duration}
transient = {transient}

[random]
count = {count}
seed = 2026
payload = {{ uniform = [0.0, 0.3] }}
position_noise = {{ loguniform = [1e-5, 1e-3] }}
"""


def main(argv: list[str] | None = None) -> Path:
    """Run the study (the stored runs are skipped), print its summary, write its report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4 draws of 2 s (else 40 of 20 s)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes")
    parser.add_argument("--out", type=Path, default=Path("runs/monte_carlo"))
    args = parser.parse_args(argv)
    count, duration = (4, 2.0) if args.quick else (40, 20.0)
    spec = STUDY.format(count=count, duration=duration, transient=duration / 2)
    wmm.studies.run(spec, args.out, workers=args.workers, progress=not args.quick)
    print(report.text(args.out))
    for path in report.write(args.out):
        print(f"wrote {path}")
    return args.out


if __name__ == "__main__":  # Dask spawns its worker processes: guard the entry point
    main()
