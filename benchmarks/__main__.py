"""Run the benchmark cases: ``python -m benchmarks [--quick] [--save F] [--compare A B]``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from benchmarks import registry


def load_cases() -> None:
    """Import the modules that register cases."""
    from benchmarks import baselines, cases, native, platform  # noqa: F401


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="few states and samples")
    parser.add_argument("--filter", default=None, help="only cases whose name contains this")
    parser.add_argument("--save", default=None, metavar="FILE", help="write the JSON report")
    parser.add_argument("--compare", nargs=2, metavar=("A", "B"),
                        help="print the medians of two saved reports and their ratios")
    parser.add_argument("--no-check", action="store_true", help="skip the numerical checks")
    args = parser.parse_args(argv)
    if args.compare:
        a, b = (json.loads(Path(path).read_text()) for path in args.compare)
        for report in (a, b):
            registry.validate(report)
        print(registry.compare(a, b))
        return 0
    load_cases()
    report = registry.run(registry.REGISTRY.select(args.filter), quick=args.quick,
                          check=not args.no_check)
    print()
    for name, case in report["cases"].items():
        for baseline, ratio in case["ratios"].items():
            print(f"{name}: {ratio:.2f} x {baseline}")
    if args.save:
        registry.save(report, args.save)
        print(f"wrote {args.save}")
    return 1 if any(c["mismatches"] for c in report["cases"].values()) else 0


if __name__ == "__main__":
    sys.exit(main())
