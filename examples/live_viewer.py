"""Watch a run in the browser: meshcat shows the robot, the paths of E and C, and plays it.

Runs a short paper scenario, opens a meshcat viewer (its server is a child process that
ends with the viewer), draws the executed and desired paths, and plays the animation. Open
the printed address in a browser; Ctrl-C closes the viewer. The viewer listens on 127.0.0.1
(this machine only); ``--host 0.0.0.0`` lets other machines watch.

    python examples/live_viewer.py [--duration 10] [--speed 2] [--host 127.0.0.1] [--no-wait]
"""

from __future__ import annotations

import argparse
import time

import wmm
from wmm.io.viewer import Viewer


def main(argv: list[str] | None = None) -> str:
    """Run the example; ``argv`` as on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--speed", type=float, default=2.0)
    parser.add_argument("--host", default="127.0.0.1",
                        help="address the viewer listens on (0.0.0.0: every interface)")
    parser.add_argument("--no-wait", action="store_true", help="close at once (for tests)")
    args = parser.parse_args(argv)

    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup()
    result = wmm.simulate(setup.robot, scenario.controller(setup=setup), setup.q0, setup.nu0,
                          duration=args.duration)
    with Viewer(setup.robot, host=args.host) as viewer:
        frames = viewer.play(result, speed=args.speed)
        print(f"open {viewer.url}: {frames} frames at {args.speed:g} x real time")
        if not args.no_wait:
            try:
                while True:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                print("closing the viewer")
        return viewer.url


if __name__ == "__main__":
    main()
