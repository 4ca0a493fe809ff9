"""Reproduce the paper's section 4: computed torque tracks E and C for 40 s.

Runs the ``paper-line`` scenario (eq. 16 from the paper's initial pose, Kp = Kd = 4), prints
the largest error of each task row after the 10 s transient against the paper's bounds
(2 cm for the end effector, 1 mm for the platform), and writes the result and the paper's
figures 2-4 into ``runs/example-paper``.

    python examples/paper_reproduction.py [--duration 40] [--out runs/example-paper]
"""

from __future__ import annotations

import argparse

import wmm


def main(argv: list[str] | None = None) -> wmm.Result:
    """Run the example; ``argv`` as on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--out", default="runs/example-paper")
    args = parser.parse_args(argv)

    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup()
    controller = scenario.controller(setup=setup)  # TaskSpaceComputedTorque, kp = kd = 4
    result = wmm.simulate(setup.robot, controller, setup.q0, setup.nu0,
                          duration=args.duration, meta=scenario.meta())
    for row in result.summary(transient=scenario.transient):
        print(f"{row.label}: max |e| after {scenario.transient:g} s = "
              f"{row.max_after_transient:.2e} {row.units} (paper: < {row.bound:g})")
    print(f"wrote {result.save(args.out)}")
    return result


if __name__ == "__main__":
    main()
