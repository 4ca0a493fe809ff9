"""Command-line interface: ``wmm simulate | animate | view | info | scenarios | sweep``.

Bad input never shows a traceback: every option is checked, and a bad one ends with a
one-line message and exit code 2. A run that stops early (Ctrl-C, SIGTERM, SIGHUP, a failing
controller, divergence, a singularity) saves what it recorded, says why in one line and exits
with code 1.
"""

from __future__ import annotations

import contextlib
import math
import signal
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import click
import numpy as np

from wmm import paper
from wmm import scenarios as scenarios_mod
from wmm._signals import deferred_signals
from wmm.dynamics.state import State
from wmm.exceptions import Terminated

#: The built-in laws that ``--controller all`` compares.
CONTROLLER_NAMES = ("computed-torque", "pd-gravity", "resolved-rate", "integral", "observer",
                    "adaptive")
#: The most steps a run may have: past 2**53 the step index is no longer exact as a float.
MAX_STEPS = 2.0 ** 53


def _on_signal(signum: int, frame: object) -> None:
    raise Terminated(f"{signal.Signals(signum).name}")


def install_signal_handlers() -> None:
    """SIGTERM and SIGHUP stop a run as Ctrl-C does, unless ignored (``nohup`` ignores HUP)."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        with contextlib.suppress(ValueError, OSError):  # not the main thread
            if signal.getsignal(sig) is not signal.SIG_IGN:
                signal.signal(sig, _on_signal)


class Gains(click.ParamType):
    """A positive number, or comma- or space-separated positive numbers."""

    name = "gains"

    def convert(self, value, param, ctx):
        """Return a float or an array of floats; fail with a message otherwise."""
        if value is None or isinstance(value, (float, np.ndarray)):
            return value
        try:
            numbers = [float(v) for v in str(value).replace(",", " ").split()]
        except ValueError:
            self.fail(f"expected positive numbers like 4 or '4,4,4,4,4', got {value!r}",
                      param, ctx)
        if not numbers or not all(math.isfinite(n) and n > 0 for n in numbers):
            self.fail(f"expected positive finite numbers, got {value!r}", param, ctx)
        return numbers[0] if len(numbers) == 1 else np.array(numbers)


def _positive(ctx, param, value):
    if value is not None and not (math.isfinite(value) and value > 0):
        raise click.BadParameter(f"expected a positive finite number, got {value!r}")
    return value


def _non_negative(ctx, param, value):
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise click.BadParameter(f"expected a finite number >= 0, got {value!r}")
    return value


def _viewer_host(ctx, param, value):
    from wmm.exceptions import InvalidArgumentError
    from wmm.io.viewer import check_host

    try:
        check_host(value)
    except InvalidArgumentError as exc:
        raise click.BadParameter(str(exc)) from exc
    return value


_HOST_HELP = ("Address the viewer's web page listens on: 127.0.0.1 is this machine only, "
              "0.0.0.0 every interface (then anyone who reaches it can watch).")


def load_robot(name: str):
    """The robot of a recorded run by its name: the paper's robot or TIAGo."""
    import wmm

    if name in ("paper", "wmm_paper"):
        return wmm.paper_robot()
    if name in ("tiago", "tiago_no_hand"):
        return wmm.tiago(hand=False)
    if name == "tiago_hand":
        return wmm.tiago(hand=True)
    raise click.BadParameter(f"unknown robot {name!r}; expected paper or tiago")


@click.group()
def main() -> None:
    """Computed-torque control of wheeled mobile manipulators, on Pinocchio."""
    install_signal_handlers()


def _scenario_name(scenario: str | None, robot: str, trajectory: str) -> str:
    name = scenario or f"{robot}-{trajectory}"
    if name not in scenarios_mod.names():
        raise click.BadParameter(
            f"no scenario {name!r} ({robot} robot, {trajectory} trajectory); known: "
            f"{', '.join(scenarios_mod.names())}", param_hint="--robot/--trajectory/--scenario")
    return name


@main.command("scenarios")
def list_scenarios() -> None:
    """List the named scenarios."""
    for name in scenarios_mod.names():
        scenario = scenarios_mod.get(name)
        click.echo(f"{name:<20} {scenario.description} ({scenario.duration:g} s)")


@main.command()
@click.option("--scenario", default="paper-line", show_default=True,
              type=click.Choice(scenarios_mod.names()))
def info(scenario: str) -> None:
    """Print the model's terms at a scenario's initial state."""
    from wmm.dynamics import terms

    setup = scenarios_mod.get(scenario).setup()
    robot = setup.robot
    state = State(robot, setup.q0, setup.nu0)
    tasks = setup.tasks.bind(robot, setup.trajectory).compute(state, 0.0)
    with np.printoptions(precision=4, suppress=True, linewidth=120):
        click.echo(f"robot {robot.name}: nq={robot.nq} nv={robot.nv} nu={robot.nu_size}")
        click.echo(f"qp0 = {paper.paper_from_q(robot, setup.q0)}")
        click.echo(f"S (native) =\n{robot.S()}")
        click.echo(f"Hbar =\n{terms.mass_matrix(state)}\nGbar = {terms.gravity(state)}")
        click.echo(f"task rows {list(setup.tasks.labels)}\nx = {tasks.value}\nJ =\n"
                   f"{tasks.jacobian}")
        if tasks.jacobian.shape[0] == tasks.jacobian.shape[1]:
            click.echo(f"det J = {np.linalg.det(tasks.jacobian):.6g}")


def summary_table(result, transient: float) -> str:
    """The per-row error table of a run (bound and within-bound columns where known)."""
    lines = [f"{'row':<11}{'max':>11}{'RMS':>11}{'final':>11}"
             f"{f'max t>={transient:g}s':>14}{'bound':>11}  within"]
    for row in result.summary(transient):
        late = row.max_after_transient
        if math.isnan(late) or math.isnan(row.bound):
            within = "-"
        else:
            within = "yes" if late < row.bound else "NO"
        late_text = "-" if math.isnan(late) else f"{late:.3e}"
        bound = "-" if math.isnan(row.bound) else f"{row.bound:.1e}"
        lines.append(f"{row.label + ' [' + row.units + ']':<11}{row.max:>11.3e}{row.rms:>11.3e}"
                     f"{row.final:>11.3e}{late_text:>14}{bound:>11}  {within}")
    if not result.completed:
        lines.append(f"(the run stopped ({result.status}): its record ends at t = "
                     f"{result.last_time:.6g} s, where 'final' is taken)")
    return "\n".join(lines)


def comparison_table(results: dict, transient: float) -> str:
    """One line per controller: each task's largest error after the transient, and status."""
    first = next(iter(results.values()))
    tasks = first.meta.get("tasks", [])
    header = f"{'controller':<17}" + "".join(
        f"{task['name'] + ' max t>=' + format(transient, 'g') + 's':>18}" for task in tasks)
    lines = [header + f"{'RMS all':>11}{'peak tau':>10}{'saturated':>10}  status"]
    for name, result in results.items():
        rows = result.summary(transient)
        cells = "".join(f"{max(rows[i].max_after_transient for i in task['rows']):>18.3e}"
                        for task in tasks)
        rms = float(np.sqrt(np.nanmean(result.error ** 2))) if result.t.size else math.nan
        finite = np.abs(result.tau[np.all(np.isfinite(result.tau), axis=1)])
        peak = float(finite.max()) if finite.size else math.nan
        saturated = (result.meta.get("motors") or {}).get("saturation_time", 0.0)
        lines.append(f"{name:<17}{cells}{rms:>11.3e}{peak:>10.3g}{saturated:>9.3g}s  "
                     f"{result.status}")
    return "\n".join(lines)


def slip_table(result, transient: float) -> str:
    """Slip of a MuJoCo run: largest lateral slip of P and longitudinal slip of each wheel."""
    late = result.t >= transient
    window = late if late.any() else np.ones_like(late)
    lateral = np.abs(result.series["slip_lateral"])
    longitudinal = np.abs(result.series["slip_longitudinal"])
    return (f"slip [m/s]        max      max t>={transient:g}s\n"
            f"lateral of P  {lateral.max():>9.2e}  {lateral[window].max():>12.2e}\n"
            f"wheel right   {longitudinal[:, 0].max():>9.2e}  "
            f"{longitudinal[window, 0].max():>12.2e}\n"
            f"wheel left    {longitudinal[:, 1].max():>9.2e}  "
            f"{longitudinal[window, 1].max():>12.2e}")


def _gains(name: str, kp, kd, ki, pd_kp, pd_kd, rate_gain, velocity_gain) -> dict:
    computed = {"kp": kp, "kd": kd}
    options = {"computed-torque": computed, "pd-gravity": {"kp": pd_kp, "kd": pd_kd},
               "resolved-rate": {"kp": rate_gain, "kd": velocity_gain},
               "integral": {**computed, "ki": ki}, "observer": computed,
               "adaptive": computed}[name]
    return {k: v for k, v in options.items() if v is not None}


def _numbers(text: str, option: str, counts: tuple[int, ...]) -> list[float]:
    try:
        numbers = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise click.BadParameter(f"expected {' or '.join(map(str, counts))} comma-separated "
                                 f"numbers, got {text!r}", param_hint=option) from None
    if len(numbers) not in counts or not all(math.isfinite(n) for n in numbers):
        raise click.BadParameter(f"expected {' or '.join(map(str, counts))} finite numbers, "
                                 f"got {text!r}", param_hint=option)
    return numbers


def perturbations_from_options(payload, mass_scale, wheel_radius_error, effort_limit,
                               rate_limit, motor_lag, noise, quantization, delay, seed,
                               disturbance):
    """Build the run's :class:`~wmm.sim.perturbations.Perturbations` from the command line."""
    import wmm
    from wmm.sim.disturbances import parse
    from wmm.sim.mismatch import Mismatch, Payload
    from wmm.sim.perturbations import Perturbations

    def refuse(exc, option):
        raise click.BadParameter(str(exc), param_hint=option) from exc

    mismatch_options = {}
    if payload is not None:
        numbers = _numbers(payload, "--payload", (1, 4))
        try:
            mismatch_options["payload"] = Payload(numbers[0], tuple(numbers[1:4]) or (0, 0, 0))
        except wmm.WmmError as exc:
            refuse(exc, "--payload")
    if mass_scale is not None:
        mismatch_options["mass_scale"] = mass_scale
    if wheel_radius_error is not None:
        mismatch_options["wheel_radius_error"] = wheel_radius_error
    try:
        mismatch = Mismatch(**mismatch_options)
    except wmm.WmmError as exc:
        refuse(exc, "--mass-scale/--wheel-radius-error")
    limit = None
    if effort_limit is not None:
        limit = "urdf" if effort_limit == "urdf" else _numbers(effort_limit, "--effort-limit",
                                                               (1, 2, 3, 4, 5, 6, 7, 8, 9, 10))
        if isinstance(limit, list):
            if any(n <= 0 for n in limit):
                refuse(ValueError(f"expected positive limits [N m], got {effort_limit!r}"),
                       "--effort-limit")
            limit = limit[0] if len(limit) == 1 else tuple(limit)
    position_noise = rate_noise = 0.0
    if noise is not None:
        numbers = _numbers(noise, "--noise", (1, 2))
        if any(n < 0 for n in numbers):
            refuse(ValueError(f"expected noise levels >= 0, got {noise!r}"), "--noise")
        position_noise, rate_noise = numbers[0], numbers[1] if len(numbers) > 1 else 0.0
    disturbances = []
    for text in disturbance:
        try:
            disturbances.append(parse(text))
        except wmm.WmmError as exc:
            refuse(exc, "--disturbance")
    try:
        return Perturbations(mismatch, limit, rate_limit, motor_lag, position_noise,
                             rate_noise, quantization or 0.0, delay or 0, seed,
                             tuple(disturbances))
    except wmm.WmmError as exc:
        refuse(exc, "--effort-limit")


@main.command()
@click.option("--scenario", default=None, type=click.Choice(scenarios_mod.names()),
              help="A named scenario (see `wmm scenarios`); else --robot and --trajectory.")
@click.option("--robot", "robot_name", default="paper", show_default=True,
              type=click.Choice(["paper", "tiago"]),
              help="The paper's robot, or TIAGo from example-robot-data.")
@click.option("--trajectory", "trajectory_name", default="line", show_default=True,
              type=click.Choice(["line", "circle", "figure-eight"]))
@click.option("--duration", default=None, type=float, callback=_positive,
              help="Length of the run [s] (default: the scenario's).")
@click.option("--dt", default=None, type=float, callback=_positive,
              help="Control and integration period [s]; must divide the duration.")
@click.option("--kp", default=None, type=Gains(),
              help="Computed torque: proportional gain(s) Kp [1/s^2], e.g. 4 or '4,4,4,4,4'.")
@click.option("--kd", default=None, type=Gains(),
              help="Computed torque: derivative gain(s) Kd [1/s].")
@click.option("--pd-kp", default=None, type=Gains(), help="PD + gravity: stiffness [N/m].")
@click.option("--pd-kd", default=None, type=Gains(), help="PD + gravity: damping [N s/m].")
@click.option("--ki", default=None, type=Gains(),
              help="Integral law: integral gain Ki [1/s] (default 5).")
@click.option("--rate-gain", default=None, type=Gains(),
              help="Resolved rate: task gain K [1/s].")
@click.option("--velocity-gain", default=None, type=Gains(),
              help="Resolved rate: velocity-loop gain Kv [N m s/rad].")
@click.option("--controller", "controller_names", multiple=True,
              type=click.Choice([*CONTROLLER_NAMES, "all"]),
              help="Controller(s); repeat or give 'all' for a comparison table "
              "[default: computed-torque].")
@click.option("--mode", default="zoh", show_default=True,
              type=click.Choice(["zoh", "continuous", "solve_ivp"]),
              help="Zero-order hold (digital control), continuous-time control in RK4, "
              "or solve_ivp.")
@click.option("--backend", default="auto", show_default=True,
              type=click.Choice(["auto", "python", "native"]),
              help="The loop: native (C++) when it serves the run, or the Python reference.")
@click.option("--plant", "plant_name", default="model", show_default=True,
              type=click.Choice(["model", "mujoco"]),
              help="The reduced model (what the law was derived from) or MuJoCo (a free "
              "platform whose wheels roll on a floor by friction).")
@click.option("--friction", default=None, type=float, callback=_positive,
              help="MuJoCo plant: wheel-floor friction coefficient [default 1].")
@click.option("--wheel-mass", default=None, type=float, callback=_positive,
              help="MuJoCo plant: mass of each drive wheel [kg] (default: the model's, or 1 kg "
              "where the model's wheels are massless).")
@click.option("--payload", default=None,
              help="An unknown payload MASS[,x,y,z] [kg, m] at the end effector (the plant "
              "has it, the controller's model does not).")
@click.option("--mass-scale", default=None, type=float, callback=_positive,
              help="The true masses and inertias are the model's times this.")
@click.option("--wheel-radius-error", default=None, type=float,
              help="The true wheel radius is r (1 + this).")
@click.option("--effort-limit", default=None,
              help="Saturate the motors at 'urdf' (the model's effort limits) or at this many "
              "N m (one, or one per independent velocity).")
@click.option("--rate-limit", default=None, type=float, callback=_positive,
              help="Torque rate limit [N m/s].")
@click.option("--motor-lag", default=None, type=float, callback=_positive,
              help="First-order motor time constant [s].")
@click.option("--noise", default=None,
              help="Sensor noise sigma POS[,RATE] [m and rad, rad/s].")
@click.option("--quantization", default=None, type=float, callback=_non_negative,
              help="Encoder resolution [rad].")
@click.option("--delay", default=None, type=click.IntRange(min=0),
              help="Measurement delay [control periods].")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the noise.")
@click.option("--disturbance", multiple=True,
              help="A wrench TARGET:fx,fy,fz[,tx,ty,tz][@start,end] on 'ee', 'platform' or a "
              "frame [N, N m, s]; repeat for more.")
@click.option("--max-torque", default=1e6, show_default=True, type=float, callback=_positive,
              help="Torque ceiling [N m] above which a run is declared diverged.")
@click.option("--out", "out_dir", default="runs/paper", show_default=True,
              type=click.Path(path_type=Path),
              help="Output directory (one sub-directory per controller when comparing).")
@click.option("--no-plots", is_flag=True, help="Do not write the PNG figures.")
@click.option("--transient", default=None, type=float, callback=_non_negative,
              help="Start of the after-transient window of the summary [s].")
@click.option("--progress/--no-progress", default=True, show_default=True)
@click.option("--viz", is_flag=True, help="Open the meshcat viewer and play the run after it.")
@click.option("--speed", default=1.0, show_default=True, type=float, callback=_positive,
              help="Playback speed with --viz.")
@click.option("--wait/--no-wait", default=True, show_default=True,
              help="With --viz, keep the viewer open until Ctrl-C.")
@click.option("--host", default="127.0.0.1", show_default=True, callback=_viewer_host,
              help=_HOST_HELP)
def simulate(scenario: str | None, robot_name: str, trajectory_name: str,
             duration: float | None, dt: float | None, kp, kd, pd_kp, pd_kd, rate_gain,
             velocity_gain, ki, controller_names: tuple[str, ...], mode: str, backend: str,
             plant_name: str, friction: float | None, wheel_mass: float | None, payload,
             mass_scale, wheel_radius_error, effort_limit, rate_limit, motor_lag, noise,
             quantization, delay, seed, disturbance, max_torque: float,
             out_dir: Path, no_plots: bool, transient: float | None, progress: bool, viz: bool,
             speed: float, wait: bool, host: str) -> None:
    """Run a scenario in closed loop (the paper's section 4 by default); write the results."""
    writes = _Writes()
    try:
        with deferred_signals():  # no signal inside a C extension's initialisation
            _import_for_run(plots=not no_plots, progress=progress)
        _simulate_command(scenario, robot_name, trajectory_name, duration, dt, kp, kd, pd_kp,
                          pd_kd, rate_gain, velocity_gain, ki, controller_names, mode, backend,
                          plant_name, friction, wheel_mass, payload, mass_scale,
                          wheel_radius_error, effort_limit, rate_limit, motor_lag, noise,
                          quantization, delay, seed, disturbance, max_torque, out_dir, no_plots,
                          transient, progress, viz, speed, wait, host, writes)
    except KeyboardInterrupt as exc:  # outside a run (a run keeps its samples itself)
        click.echo(f"error: interrupted by {str(exc) or 'Ctrl-C'} {writes.state(out_dir)}",
                   err=True)
        raise SystemExit(1) from None


def _import_for_run(plots: bool, progress: bool) -> None:
    """Import now, before the run, what the run and its saving import later."""
    import wmm.io.limit_report
    import wmm.sim.native

    if plots:
        import wmm.io.figures  # noqa: F401
    if progress:
        import tqdm  # noqa: F401


@dataclass
class _Writes:
    """The result directories a command has written, and the one it is writing."""

    saving: Path | None = None
    written: list[Path] = field(default_factory=list)

    def state(self, out_dir: Path) -> str:
        """How the directories stand, for the line an interrupt ends the command with."""
        if self.saving is not None and self.saving not in self.written:
            return (f"while writing a result under {self.saving}; that result directory was "
                    "left as it was before")
        written = list(map(str, dict.fromkeys(self.written)))
        if len(written) == 1:
            return f"after writing {written[0]}, which holds its new result whole"
        if written:
            return f"after writing {', '.join(written)}, each holding its new result whole"
        return f"before any result was written; {out_dir} was left as it was before"


def _check_steps(duration: float, dt: float) -> None:
    steps = duration / dt
    if not steps <= MAX_STEPS:
        raise click.BadParameter(f"{duration:g} s at dt = {dt:g} s is more steps ({steps:.3g}) "
                                 f"than the {MAX_STEPS:.3g} a run can count; shorten the run or "
                                 "lengthen dt", param_hint="--duration")


def _simulate_command(scenario, robot_name, trajectory_name, duration, dt, kp, kd, pd_kp, pd_kd,
                      rate_gain, velocity_gain, ki, controller_names, mode, backend, plant_name,
                      friction, wheel_mass, payload, mass_scale, wheel_radius_error,
                      effort_limit, rate_limit, motor_lag, noise, quantization, delay, seed,
                      disturbance, max_torque, out_dir, no_plots, transient, progress, viz,
                      speed, wait, host, writes: _Writes) -> None:
    import wmm
    from wmm.io.limit_report import limit_usage, limits_table
    from wmm.io.result import ResultExistsError, check_writable, result_lock

    name = _scenario_name(scenario, robot_name, trajectory_name)
    chosen = scenarios_mod.get(name)
    duration = chosen.duration if duration is None else duration
    dt = chosen.dt if dt is None else dt
    _check_steps(duration, dt)
    transient = chosen.transient if transient is None else transient
    names = list(controller_names) or ["computed-torque"]
    if "all" in names:
        names = list(CONTROLLER_NAMES)
    if plant_name != "mujoco" and (friction is not None or wheel_mass is not None):
        raise click.BadParameter("--friction and --wheel-mass set the MuJoCo plant; add "
                                 "--plant mujoco", param_hint="--friction/--wheel-mass")
    if plant_name == "mujoco" and mode != "zoh":
        raise click.BadParameter("the MuJoCo plant runs digital control: use --mode zoh",
                                 param_hint="--mode")
    plant_options = {k: v for k, v in (("friction", friction), ("wheel_mass", wheel_mass))
                     if v is not None}
    perturbations = perturbations_from_options(payload, mass_scale, wheel_radius_error,
                                               effort_limit, rate_limit, motor_lag, noise,
                                               quantization, delay, seed, disturbance)
    try:
        check_writable(out_dir)
        for controller in names if len(names) > 1 else ():
            check_writable(out_dir / controller)
    except wmm.InvalidArgumentError as exc:
        raise click.BadParameter(str(exc), param_hint="--out") from exc
    try:
        with result_lock(out_dir):
            _simulate(chosen, names, duration, dt, (mode, backend), (plant_name, plant_options),
                      perturbations, max_torque, out_dir, no_plots, transient, progress, viz,
                      speed, wait, host, limit_usage, limits_table,
                      dict(kp=kp, kd=kd, ki=ki, pd_kp=pd_kp, pd_kd=pd_kd, rate_gain=rate_gain,
                           velocity_gain=velocity_gain), writes)
    except ResultExistsError as exc:
        raise click.UsageError(str(exc)) from exc


def _save(result, out: Path, plots: bool, transient: float, writes: _Writes) -> Path | None:
    """Save ``result`` in ``out``; if that fails, in a new temporary directory.

    ``writes.saving`` names the directory being written until it is (an interrupt leaves
    it set, for the message).

    Returns:
        Where the result was written, or None (after saying so) if it could not be.
    """
    import wmm
    from wmm.io.result import ResultExistsError

    writes.saving = out
    try:
        result.save(out, plots=plots, transient=transient, on_written=writes.written.append)
        writes.saving = None
        return out
    except ResultExistsError:
        raise
    except (OSError, wmm.WmmError) as exc:
        reason = _reason(exc)
    fallback = None
    try:
        fallback = Path(tempfile.mkdtemp(prefix=f"wmm-{out.name[:60]}-"))
        writes.saving = fallback
        result.save(fallback, plots=False, transient=transient,
                    on_written=writes.written.append)
        writes.saving = None
    except (OSError, wmm.WmmError) as again:
        writes.saving = None
        if fallback is not None:
            with contextlib.suppress(OSError):  # the empty directory made for it
                fallback.rmdir()
        click.echo(f"error: the samples were not written: {out}: {reason}; nor to a temporary "
                   f"directory: {_reason(again)}; make room or give another --out, and rerun",
                   err=True)
        return None
    click.echo(f"error: the samples were not written to {out}: {reason}; they were written to "
               f"{fallback} instead (results.npz and summary.json, no figures)", err=True)
    return fallback


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror + (f" ({exc.filename})" if exc.filename else "")
    return str(exc) or type(exc).__name__


def _check_mujoco(plant_name: str) -> None:
    """Say which extra to install when the MuJoCo plant is asked for without mujoco."""
    if plant_name != "mujoco":
        return
    from wmm.sim.plants.mujoco import MuJoCoMissingError, _mujoco

    try:
        _mujoco()
    except MuJoCoMissingError as exc:
        raise click.UsageError(str(exc)) from exc


def effort_line(result) -> str:
    """The peak torque of each independent velocity and the time spent in saturation."""
    peak = np.abs(result.tau[np.all(np.isfinite(result.tau), axis=1)])
    peak = peak.max(axis=0) if peak.size else np.full(result.tau.shape[1], np.nan)
    saturation = (result.meta.get("motors") or {}).get("saturation_time")
    text = "peak torque [N m]: " + " ".join(f"{v:.3g}" for v in peak)
    return text + ("" if saturation is None else f"; in saturation {saturation:.3g} s")


def _simulate(chosen, names, duration, dt, mode, plant_choice, perturbations, max_torque,
              out_dir, no_plots, transient, progress, viz, speed, wait, host, limit_usage,
              limits_table, gains, writes: _Writes) -> None:
    import wmm

    setup = chosen.setup()
    robot = setup.robot
    plant_name, plant_options = plant_choice
    mode, backend = mode
    for name in names:  # every option checked before the first run starts
        try:
            chosen.controller(name, setup, **_gains(name, **gains))
        except wmm.WmmError as exc:
            raise click.BadParameter(str(exc), param_hint="--kp/--kd/--ki/--pd-kp/--pd-kd/"
                                     "--rate-gain/--velocity-gain") from exc
    try:  # the payload's frame, the disturbances' frames, the URDF limits: named now
        perturbations.parts(robot, "model")
    except wmm.WmmError as exc:
        raise click.UsageError(str(exc)) from exc
    if mode != "zoh" and (perturbations.sensed or perturbations.actuated):
        raise click.BadParameter("noise, delay and motor limits need digital control: use "
                                 "--mode zoh", param_hint="--mode")
    results, failed, lost = {}, None, False
    for name in names:
        out = out_dir / name if len(names) > 1 else out_dir
        click.echo(f"{name}: {robot.name}, scenario {chosen.name}, plant {plant_name}, mode "
                   f"{mode}, dt = {dt:g} s, {duration:g} s")
        start = time.perf_counter()
        with deferred_signals():
            _check_mujoco(plant_name)
        try:
            with warnings.catch_warnings(record=True) as notices:
                warnings.simplefilter("always")
                result = chosen.run(name, perturbations, plant_name, plant_options, duration,
                                    dt, _gains(name, **gains), setup, mode=mode,
                                    backend=backend, progress=progress,
                                    divergence=wmm.DivergenceLimits(max_torque=max_torque))
        except wmm.InvalidArgumentError as exc:
            raise click.UsageError(str(exc)) from exc
        for notice in notices:  # e.g. the native loop lacks this plant: one line, no path
            click.echo(f"note: {notice.message}", err=True)
        elapsed = time.perf_counter() - start
        written = _save(result, out, not no_plots, transient, writes)
        lost = lost or written != out
        results[name] = result
        click.echo(summary_table(result, transient))
        usage = limit_usage(robot, result)
        click.echo(limits_table(usage))
        violated = [row.joint for row in usage if row.violated]
        if violated:
            click.echo(f"joint limits exceeded: {', '.join(violated)}")
        lateral = result.meta.get("max_lateral_velocity")
        if lateral is not None:
            click.echo(f"lateral velocity of P over a step (a check): max {lateral:.2e} m/s")
        if "slip_lateral" in result.series:
            click.echo(slip_table(result, transient))
        click.echo(effort_line(result))
        click.echo(f"run time {elapsed:.2f} s ({result.meta.get('backend', 'python')} loop); "
                   + ("nothing written" if written is None else
                      f"wrote {written}/results.npz, summary.json"
                      + ("" if no_plots or written != out else " and the figures")))
        if not result.completed:
            failed = (name, result)
            click.echo(f"error: {name} stopped at t = {result.meta['failed_at']:.6g} s "
                       f"({result.status}): {result.meta['cause']}", err=True)
            if result.status == "interrupted":
                break
    if len(results) > 1:
        click.echo("\ncomparison")
        click.echo(comparison_table(results, transient))
    if viz and results and failed is None:
        _show(robot, results[names[-1]], speed, wait, host)
    if failed is not None or lost:
        raise SystemExit(1)


def _show(robot, result, speed: float, wait: bool, host: str) -> None:
    from wmm.exceptions import InvalidArgumentError
    from wmm.io.viewer import Viewer, frame_count

    try:
        frame_count(result, speed)
    except InvalidArgumentError as exc:
        raise click.BadParameter(f"{exc} (the run is saved; no viewer opened)",
                                 param_hint="--speed") from exc
    with Viewer(robot, host=host) as viewer:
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
@click.option("--speed", default=1.0, show_default=True, type=float, callback=_positive,
              help="Playback speed.")
@click.option("--fps", default=30.0, show_default=True, type=float, callback=_positive,
              help="Animation frames per second.")
@click.option("--wait/--no-wait", default=True, show_default=True,
              help="Without --html, keep the viewer open until Ctrl-C.")
@click.option("--host", default="127.0.0.1", show_default=True, callback=_viewer_host,
              help=_HOST_HELP)
def animate(results: Path, html_path: Path | None, speed: float, fps: float, wait: bool,
            host: str) -> None:
    """Animate a recorded run (results.npz or its directory) in meshcat, or export HTML."""
    import wmm
    from wmm._files import check_file_target

    with deferred_signals():
        from wmm.io.viewer import Viewer, export_html, frame_count
    try:
        result = wmm.Result.load(results)
    except wmm.WmmError as exc:
        raise click.BadParameter(str(exc), param_hint="RESULTS") from exc
    robot = load_robot(str(result.meta.get("robot", "paper")))
    if result.q_pin.shape[1] != robot.nq:
        raise click.BadParameter(f"configurations have {result.q_pin.shape[1]} entries; "
                                 f"{robot.name} has nq = {robot.nq}", param_hint="RESULTS")
    try:
        frame_count(result, speed, fps)
    except wmm.InvalidArgumentError as exc:
        raise click.BadParameter(str(exc), param_hint="--speed/--fps") from exc
    if html_path is not None:
        try:
            check_file_target(html_path, "--html")  # before the viewer starts
            frames = export_html(robot, result, html_path, speed=speed, fps=fps)
        except wmm.InvalidArgumentError as exc:
            message = str(exc)
            for prefix in ("--html ", "path "):  # the path stays, its option is in the hint
                message = message.removeprefix(prefix)
            raise click.BadParameter(message, param_hint="--html") from exc
        except OSError as exc:
            click.echo(f"error: {html_path} was not written: {_reason(exc)}", err=True)
            raise SystemExit(1) from None
        click.echo(f"wrote {html_path} ({frames} frames, self-contained)")
        return
    with Viewer(robot, host=host) as viewer:
        frames = viewer.play(result, speed=speed, fps=fps)
        click.echo(f"viewer: {viewer.url} ({frames} frames)")
        _wait(wait)


@main.command()
@click.option("--scenario", default="paper-line", show_default=True,
              type=click.Choice(scenarios_mod.names()))
@click.option("--wait/--no-wait", default=True, show_default=True,
              help="Keep the viewer open until Ctrl-C.")
@click.option("--host", default="127.0.0.1", show_default=True, callback=_viewer_host,
              help=_HOST_HELP)
def view(scenario: str, wait: bool, host: str) -> None:
    """Show a scenario's robot at its initial configuration and print the viewer URL."""
    with deferred_signals():
        from wmm.io.viewer import Viewer

    setup = scenarios_mod.get(scenario).setup()
    with Viewer(setup.robot, host=host) as viewer:
        viewer.display(setup.q0)
        click.echo(f"viewer: {viewer.url}")
        _wait(wait)


@main.command()
@click.argument("spec", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="The study's directory (its Parquet rows; rerun into it to go on).")
@click.option("--workers", default=None, type=click.IntRange(min=1),
              help="Worker processes of the local Dask cluster [default: the cores].")
@click.option("--scheduler", default=None,
              help="Submit to a running Dask scheduler, e.g. tcp://host:8786.")
@click.option("--retries", default=2, show_default=True, type=click.IntRange(min=0),
              help="Reschedule a run whose worker dies this many times, then fail it.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@click.option("--max-runs", default=None, type=click.IntRange(min=1),
              help="The most runs the study may have [default: the spec's max_runs, or "
                   "100000].")
def sweep(spec: Path, out_dir: Path, workers: int | None, scheduler: str | None, retries: int,
          progress: bool, max_runs: int | None) -> None:
    """Run a study (a TOML spec) on Dask; its rows go to a Parquet dataset in --out."""
    import wmm
    import wmm.studies

    try:
        study = wmm.studies.load_spec(spec, max_runs=max_runs)
    except wmm.WmmError as exc:
        raise click.BadParameter(str(exc), param_hint="SPEC") from exc
    try:
        path = wmm.studies.run(study, out_dir, workers=workers, scheduler=scheduler,
                             retries=retries, progress=progress, echo=click.echo)
    except (wmm.studies.StudyMismatchError, wmm.studies.StudyLockedError) as exc:
        raise click.UsageError(str(exc)) from exc
    except wmm.WmmError as exc:
        raise click.BadParameter(str(exc)) from exc
    except OSError as exc:  # e.g. a scheduler that cannot be reached
        click.echo(f"error: {exc}", err=True)
        raise SystemExit(1) from None
    except KeyboardInterrupt as exc:
        click.echo(f"error: interrupted ({str(exc) or 'Ctrl-C'}); the finished runs are stored in "
                   f"{out_dir}: rerun the same command to go on", err=True)
        raise SystemExit(130) from None
    frame = wmm.studies.load(out_dir)
    failed = int((frame["status"] != "completed").sum()) if len(frame) else 0
    click.echo(f"wrote {path} ({len(frame)} rows, {failed} not completed); "
               f"`wmm sweep-report {out_dir}` summarizes it")


@main.command("sweep-report")
@click.argument("study", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--metric", default="ee_error_max_after_transient", show_default=True,
              help="The metric the tables and figures summarize.")
@click.option("--no-plots", is_flag=True, help="Write the CSV tables only.")
def sweep_report(study: Path, metric: str, no_plots: bool) -> None:
    """Summarize a study: tables by axis and controller (CSV) and figures (PNG)."""
    import wmm
    from wmm.studies import report

    try:
        written = report.write(study, metric=metric, plots=not no_plots)
    except wmm.WmmError as exc:
        raise click.BadParameter(str(exc), param_hint="STUDY/--metric") from exc
    click.echo(report.text(study, metric=metric))
    for path in written:
        click.echo(f"wrote {path}")
