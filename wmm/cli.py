"""Command-line interface: ``wmm simulate | animate | view | info``."""

from __future__ import annotations

import time
from pathlib import Path

import click
import numpy as np

#: The paper's initial state (section 4): C at (0, -1), phi = pi/2, arm (pi/4, pi/4, pi/3).
PAPER_Q0 = (0.0, -1.0, np.pi / 2, np.pi / 4, np.pi / 4, np.pi / 3)


def load_robot(name: str):
    """The robot of a scenario by name: ``paper`` or ``tiago`` (also as recorded in runs)."""
    import wmm
    from wmm.robot import tiago

    if name in ("paper", "wmm_paper"):
        return wmm.paper_robot()
    if name in ("tiago", "tiago_no_hand"):
        return tiago(hand=False)
    raise click.BadParameter(f"unknown robot {name!r}; expected paper or tiago")


def scenario(robot_name: str, trajectory_name: str):
    """Return ``(robot, q0, trajectory, controller options)`` of a named scenario.

    ``paper``: section 4 of the paper. ``tiago``: the end effector at table height (0.8 m),
    0.5 m ahead of C, while the base drives; the arm's null space is pulled to a comfortable
    posture.
    """
    from wmm import trajectories as tr
    from wmm.robot import TIAGO_POSTURE

    robot = load_robot(robot_name)
    if robot_name == "paper":
        return robot, robot.q_from_paper(PAPER_Q0), tr.TRAJECTORIES[trajectory_name](), {}
    posture = np.array([TIAGO_POSTURE[name] for name in robot.joint_names])
    q0 = robot.q_from_paper(np.concatenate(([0.0, 0.0, 0.0], posture)))
    # E starts where the posture puts it, 0.5 m ahead of C at table height, from rest.
    radius, lead = 1.5, 0.5
    trajectories = {
        "line": lambda: tr.PaperLine(speed=0.2, ee_x=lead, ee_y=0.0, ee_z=0.8, platform_y=0.0,
                                     ramp=4.0),
        "circle": lambda: tr.Circle(radius=radius, offset=radius - np.hypot(radius, lead),
                                    lead=np.arctan2(lead, radius), height=0.8,
                                    start=(0.0, 0.0), ramp=4.0),
    }
    if trajectory_name not in trajectories:
        raise click.BadParameter(f"{trajectory_name!r} is defined for the paper robot; TIAGo "
                                 f"runs {' or '.join(trajectories)}", param_hint="--trajectory")
    trajectory = trajectories[trajectory_name]()
    options = {"posture": posture, "null_damping": 10.0, "posture_gain": 25.0}
    return robot, q0, trajectory, {"computed-torque": options}


@click.group()
def main() -> None:
    """Computed-torque control of wheeled mobile manipulators, on Pinocchio."""


@main.command()
def info() -> None:
    """Print the model's terms at the paper's initial state."""
    import wmm

    robot = wmm.paper_robot()
    q = robot.q_from_paper(PAPER_Q0)
    nu = np.zeros(robot.nu_size)
    dyn = robot.reduced_dynamics(q, nu)
    task = robot.task(q, nu)
    with np.printoptions(precision=4, suppress=True, linewidth=120):
        click.echo(f"robot {robot.name}: nq={robot.nq} nv={robot.nv} nu={robot.nu_size}")
        click.echo(f"qp0 = {np.array(PAPER_Q0)}")
        click.echo(f"S (native) =\n{robot.S()}")
        click.echo(f"Hbar =\n{dyn.H}\nGbar = {dyn.G}")
        click.echo(f"x = {task.x}\nJ =\n{task.J}\ndet J = {np.linalg.det(task.J):.6g}")


def _gains(values: str | None) -> float | np.ndarray | None:
    if values is None:
        return None
    numbers = [float(v) for v in values.replace(",", " ").split()]
    return numbers[0] if len(numbers) == 1 else np.array(numbers)


def _summary_table(result, transient: float) -> str:
    lines = [f"{'coordinate':<11}{'max [m]':>11}{'RMS [m]':>11}{'final [m]':>11}"
             f"{f'max t>={transient:g}s':>14}{'paper bound':>13}  within"]
    for row in result.summary(transient):
        late = row.max_after_transient
        within = "-" if np.isnan(late) else ("yes" if late < row.bound else "NO")
        late_text = "-" if np.isnan(late) else f"{late:.3e}"
        lines.append(f"{row.label:<11}{row.max:>11.3e}{row.rms:>11.3e}{row.final:>11.3e}"
                     f"{late_text:>14}{row.bound:>13.1e}  {within}")
    return "\n".join(lines)


def _comparison_table(results: dict, transient: float) -> str:
    lines = [f"{'controller':<17}{'E max t>=' + format(transient, 'g') + 's':>15}"
             f"{'C max t>=' + format(transient, 'g') + 's':>15}{'E final':>11}{'C final':>11}"
             f"{'RMS all':>11}  status"]
    for name, result in results.items():
        rows = result.summary(transient)
        ee = max(r.max_after_transient for r in rows[:3])
        c = max(r.max_after_transient for r in rows[3:])
        ee_final = max(r.final for r in rows[:3])
        c_final = max(r.final for r in rows[3:])
        rms = float(np.sqrt(np.nanmean(result.error ** 2)))
        lines.append(f"{name:<17}{ee:>15.3e}{c:>15.3e}{ee_final:>11.3e}{c_final:>11.3e}"
                     f"{rms:>11.3e}  {result.meta.get('status', '')}")
    return "\n".join(lines)


@main.command()
@click.option("--duration", default=40.0, show_default=True, help="Length of the run [s].")
@click.option("--dt", default=1e-3, show_default=True,
              help="Control and integration period [s]; must divide the duration.")
@click.option("--kp", default=None, help="Proportional gain(s), e.g. 4 or '4,4,4,4,4' "
              "(default: the controller's; computed-torque 4 [1/s^2]).")
@click.option("--kd", default=None, help="Derivative gain(s) (default: the controller's; "
              "computed-torque 4 [1/s]).")
@click.option("--trajectory", "trajectory_name", default="line", show_default=True,
              type=click.Choice(["line", "circle", "figure-eight"]))
@click.option("--controller", "controller_names", multiple=True,
              type=click.Choice(["computed-torque", "pd-gravity", "kinematic", "all"]),
              help="Controller(s); repeat or give 'all' for a comparison table "
              "[default: computed-torque].")
@click.option("--mode", default="zoh", show_default=True,
              type=click.Choice(["zoh", "continuous", "solve_ivp"]),
              help="Zero-order hold (digital control), continuous-time control in RK4, "
              "or solve_ivp.")
@click.option("--out", "out_dir", default="runs/paper", show_default=True,
              type=click.Path(file_okay=False, path_type=Path),
              help="Output directory (one sub-directory per controller when comparing).")
@click.option("--no-plots", is_flag=True, help="Do not write the PNG figures.")
@click.option("--transient", default=10.0, show_default=True,
              help="Start of the after-transient window of the summary [s].")
@click.option("--progress/--no-progress", default=True, show_default=True)
@click.option("--robot", "robot_name", default="paper", show_default=True,
              type=click.Choice(["paper", "tiago"]),
              help="The paper's robot, or TIAGo from example-robot-data.")
@click.option("--viz", is_flag=True, help="Open the meshcat viewer and play the run after it.")
@click.option("--speed", default=1.0, show_default=True, help="Playback speed with --viz.")
@click.option("--wait/--no-wait", default=True, show_default=True,
              help="With --viz, keep the viewer open until Ctrl-C.")
def simulate(duration: float, dt: float, kp: str | None, kd: str | None, trajectory_name: str,
             controller_names: tuple[str, ...], mode: str, out_dir: Path, no_plots: bool,
             transient: float, progress: bool, robot_name: str, viz: bool, speed: float,
             wait: bool) -> None:
    """Run the paper's scenario (section 4) in closed loop and write results and figures."""
    import wmm
    from controllers import CONTROLLERS
    from wmm.simulation import simulate as run
    names = list(controller_names) or ["computed-torque"]
    if "all" in names:
        names = list(CONTROLLERS)
    from wmm.limits import limit_usage, limits_table

    robot, q0, trajectory, options = scenario(robot_name, trajectory_name)
    nu0 = np.zeros(robot.nu_size)
    gains = {k: v for k, v in (("kp", _gains(kp)), ("kd", _gains(kd))) if v is not None}
    results = {}
    failed = False
    for name in names:
        out = out_dir / name if len(names) > 1 else out_dir
        try:
            controller = CONTROLLERS[name](robot, trajectory, **gains, **options.get(name, {}))
        except wmm.WmmError as exc:
            raise click.BadParameter(str(exc)) from exc
        click.echo(f"{name}: {robot.name}, trajectory {trajectory_name}, mode {mode}, "
                   f"dt = {dt:g} s, {duration:g} s")
        start = time.perf_counter()
        try:
            result = run(robot, controller, q0, nu0, duration=duration, dt=dt, mode=mode,
                         progress=progress)
        except wmm.SimulationError as exc:
            result, failed = exc.result, True
            click.echo(f"error: {exc}", err=True)
        except wmm.InvalidArgumentError as exc:
            raise click.UsageError(str(exc)) from exc
        elapsed = time.perf_counter() - start
        result.save(out, plots=not no_plots, transient=transient)
        click.echo(_summary_table(result, transient))
        usage = limit_usage(robot, result)
        click.echo(limits_table(usage))
        violated = [row.joint for row in usage if row.violated]
        if violated:
            click.echo(f"joint limits exceeded: {', '.join(violated)}")
        click.echo(f"lateral velocity of P over a step (a check): max "
                   f"{result.meta['max_lateral_velocity']:.2e} m/s; run time {elapsed:.2f} s")
        click.echo(f"wrote {out}/results.npz, summary.json"
                   + ("" if no_plots else " and the figures (paths.png, errors_*.png, "
                      "torques.png)"))
        results[name] = result
    if len(results) > 1:
        click.echo("\ncomparison")
        click.echo(_comparison_table(results, transient))
    if viz:
        _show(robot, results[names[-1]], speed, wait)
    if failed:
        raise SystemExit(1)


def _show(robot, result, speed: float, wait: bool) -> None:
    from wmm.visualization import Viewer

    with Viewer(robot) as viewer:
        frames = viewer.play(result, speed=speed)
        click.echo(f"viewer: {viewer.url} ({frames} frames at {speed:g} x real time)")
        _wait(wait)


def _wait(wait: bool) -> None:
    if not wait:
        return
    click.echo("press Ctrl-C to close the viewer")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        click.echo("closing the viewer")


@main.command()
@click.argument("results", type=click.Path(exists=True, path_type=Path))
@click.option("--html", "html_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write a self-contained HTML animation here instead of opening a viewer.")
@click.option("--speed", default=1.0, show_default=True, help="Playback speed.")
@click.option("--fps", default=30.0, show_default=True, help="Animation frames per second.")
@click.option("--wait/--no-wait", default=True, show_default=True,
              help="Without --html, keep the viewer open until Ctrl-C.")
def animate(results: Path, html_path: Path | None, speed: float, fps: float, wait: bool) -> None:
    """Animate a recorded run (results.npz or its directory) in meshcat, or export HTML."""
    import wmm
    from wmm.visualization import Viewer, export_html

    try:
        result = wmm.Result.load(results)
    except wmm.WmmError as exc:
        raise click.BadParameter(str(exc), param_hint="RESULTS") from exc
    robot = load_robot(result.meta.get("robot", "paper"))
    if result.q_pin.shape[1] != robot.nq:
        raise click.BadParameter(f"configurations have {result.q_pin.shape[1]} entries; "
                                 f"{robot.name} has nq = {robot.nq}", param_hint="RESULTS")
    if html_path is not None:
        frames = export_html(robot, result, html_path, speed=speed, fps=fps)
        click.echo(f"wrote {html_path} ({frames} frames, self-contained)")
        return
    with Viewer(robot) as viewer:
        frames = viewer.play(result, speed=speed, fps=fps)
        click.echo(f"viewer: {viewer.url} ({frames} frames)")
        _wait(wait)


@main.command()
@click.option("--wait/--no-wait", default=True, show_default=True,
              help="Keep the viewer open until Ctrl-C.")
def view(wait: bool) -> None:
    """Show the paper's robot at its initial configuration and print the viewer URL."""
    import wmm
    from wmm.visualization import Viewer

    robot = wmm.paper_robot()
    with Viewer(robot) as viewer:
        viewer.display(robot.q_from_paper(PAPER_Q0))
        click.echo(f"viewer: {viewer.url}")
        _wait(wait)
