"""``wmm animate`` and ``wmm view``: meshcat views of a recorded run or a scenario's robot."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

import click

from wmm import scenarios as scenarios_mod
from wmm._signals import deferred_signals
from wmm.cli.options import HOST_HELP, positive, viewer_host
from wmm.exceptions import InvalidArgumentError, WmmError

if TYPE_CHECKING:
    from wmm.io.record import Record
    from wmm.model.robot import MobileManipulator


def load_robot(name: str) -> MobileManipulator:
    """The robot of a recorded run by its name: the paper's robot or TIAGo.

    The names are those the robots record (``robot.name``): TIAGo with its hand is
    ``tiago``, without it ``tiago_no_hand``.
    """
    from wmm.model.robots import paper_robot, tiago

    if name in ("paper", "wmm_paper"):
        return paper_robot()
    if name == "tiago_no_hand":
        return tiago(hand=False)
    if name in ("tiago", "tiago_hand"):
        return tiago(hand=True)
    raise click.BadParameter(f"unknown robot {name!r}; expected paper or tiago")


def wait_for_interrupt(wait: bool) -> None:
    """Keep the viewer open until Ctrl-C (when ``wait``)."""
    if not wait:
        return
    click.echo("press Ctrl-C to close the viewer")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        click.echo("closing the viewer")


def show(robot: MobileManipulator, result: Record, speed: float, wait: bool, host: str) -> None:
    """Play a run in a new viewer (``simulate --viz``)."""
    from wmm.io.viewer import Viewer, frame_count

    try:
        frame_count(result, speed)
    except InvalidArgumentError as exc:
        raise click.BadParameter(f"{exc} (the run is saved; no viewer opened)",
                                 param_hint="--speed") from exc
    with Viewer(robot, host=host) as viewer:
        frames = viewer.play(result, speed=speed)
        click.echo(f"viewer: {viewer.url} ({frames} frames at {speed:g} x real time)")
        wait_for_interrupt(wait)


def reason(exc: BaseException) -> str:
    """An OSError's reason and file, or an error's message."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror + (f" ({exc.filename})" if exc.filename else "")
    return str(exc) or type(exc).__name__


def _loaded(results: Path, speed: float, fps: float) -> tuple[Record, MobileManipulator]:
    from wmm.io.result import Result
    from wmm.io.viewer import frame_count

    try:
        result = Result.load(results)
    except WmmError as exc:
        raise click.BadParameter(str(exc), param_hint="RESULTS") from exc
    robot = load_robot(str(result.meta.get("robot", "paper")))
    if result.q_pin.shape[1] != robot.nq:
        raise click.BadParameter(f"configurations have {result.q_pin.shape[1]} entries; "
                                 f"{robot.name} has nq = {robot.nq}", param_hint="RESULTS")
    try:
        frame_count(result, speed, fps)
    except InvalidArgumentError as exc:
        raise click.BadParameter(str(exc), param_hint="--speed/--fps") from exc
    return result, robot


def _export(robot: MobileManipulator, result: Record, html_path: Path, speed: float,
            fps: float) -> None:
    from wmm._files import check_file_target
    from wmm.io.viewer import export_html

    try:
        check_file_target(html_path, "--html")  # before the viewer starts
        frames = export_html(robot, result, html_path, speed=speed, fps=fps)
    except InvalidArgumentError as exc:
        message = str(exc)
        for prefix in ("--html ", "path "):  # the path stays, its option is in the hint
            message = message.removeprefix(prefix)
        raise click.BadParameter(message, param_hint="--html") from exc
    except OSError as exc:
        click.echo(f"error: {html_path} was not written: {reason(exc)}", err=True)
        raise SystemExit(1) from None
    click.echo(f"wrote {html_path} ({frames} frames, self-contained)")


@click.command()
@click.argument("results", type=click.Path(exists=True, path_type=Path))
@click.option("--html", "html_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write a self-contained HTML animation here instead of opening a viewer.")
@click.option("--speed", default=1.0, show_default=True, type=float, callback=positive,
              help="Playback speed.")
@click.option("--fps", default=30.0, show_default=True, type=float, callback=positive,
              help="Animation frames per second.")
@click.option("--wait/--no-wait", default=True, show_default=True,
              help="Without --html, keep the viewer open until Ctrl-C.")
@click.option("--host", default="127.0.0.1", show_default=True, callback=viewer_host,
              help=HOST_HELP)
def animate(results: Path, html_path: Path | None, speed: float, fps: float, wait: bool,
            host: str) -> None:
    """Animate a recorded run (results.npz or its directory) in meshcat, or export HTML."""
    with deferred_signals():
        from wmm.io.viewer import Viewer
    result, robot = _loaded(results, speed, fps)
    if html_path is not None:
        _export(robot, result, html_path, speed, fps)
        return
    with Viewer(robot, host=host) as viewer:
        frames = viewer.play(result, speed=speed, fps=fps)
        click.echo(f"viewer: {viewer.url} ({frames} frames)")
        wait_for_interrupt(wait)


@click.command()
@click.option("--scenario", default="paper-line", show_default=True,
              type=click.Choice(scenarios_mod.names()))
@click.option("--wait/--no-wait", default=True, show_default=True,
              help="Keep the viewer open until Ctrl-C.")
@click.option("--host", default="127.0.0.1", show_default=True, callback=viewer_host,
              help=HOST_HELP)
def view(scenario: str, wait: bool, host: str) -> None:
    """Show a scenario's robot at its initial configuration and print the viewer URL."""
    with deferred_signals():
        from wmm.io.viewer import Viewer

    setup = scenarios_mod.get(scenario).setup()
    with Viewer(setup.robot, host=host) as viewer:
        viewer.display(setup.q0)
        click.echo(f"viewer: {viewer.url}")
        wait_for_interrupt(wait)
