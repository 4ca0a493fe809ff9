"""``wmm simulate``: run a scenario in closed loop with one or more laws, write the results.

Three stages: every option is checked and turned into a :class:`Request` (one line naming
the option when one is wrong, exit code 2, nothing run); each law runs and its result is
written whole; the tables are printed. A run that stops early (Ctrl-C, SIGTERM, SIGHUP, a
failing law, divergence, a singularity) saves what it recorded, says why in one line and
exits with code 1.
"""

from __future__ import annotations

import contextlib
import re
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from wmm import registry
from wmm import scenarios as scenarios_mod
from wmm._signals import deferred_signals
from wmm.cli.options import (
    HOST_HELP,
    Gains,
    check_steps,
    non_negative,
    parse_param,
    perturbations_from_options,
    positive,
    viewer_host,
)
from wmm.cli.tables import comparison_table, effort_line, slip_table, summary_table
from wmm.cli.views import reason, show
from wmm.exceptions import InvalidArgumentError, WmmError

if TYPE_CHECKING:
    from wmm.io.result import Result
    from wmm.scenarios import Scenario, Setup
    from wmm.sim.perturbations import Perturbations

#: The built-in laws that ``--controller all`` compares.
CONTROLLER_NAMES = ("computed-torque", "pd-gravity", "resolved-rate", "integral", "observer",
                    "adaptive")
#: Each built-in law's keyword for each gain option of the command line.
_GAIN_OPTIONS = {
    "computed-torque": {"kp": "kp", "kd": "kd"},
    "pd-gravity": {"pd_kp": "kp", "pd_kd": "kd"},
    "resolved-rate": {"rate_gain": "kp", "velocity_gain": "kd"},
    "integral": {"kp": "kp", "kd": "kd", "ki": "ki"},
    "observer": {"kp": "kp", "kd": "kd"},
    "adaptive": {"kp": "kp", "kd": "kd"},
}
_GAIN_HINT = "--kp/--kd/--ki/--pd-kp/--pd-kd/--rate-gain/--velocity-gain/--param"
#: The options that set one law's parameter (the qp law's), by keyword: they go to the laws
#: of the run that take it, as the gain options do, so that such a law can be compared.
LAW_OPTIONS = {"priorities": "--priority", "weights": "--weights",
               "traction_mu": "--traction-mu", "min_normal": "--min-normal"}


@dataclass(frozen=True)
class Viz:
    """``--viz``: play the last run in a viewer."""

    speed: float
    wait: bool
    host: str


@dataclass(frozen=True)
class Request:
    """What one ``wmm simulate`` asks for, every option checked."""

    scenario: Scenario
    laws: tuple[str, ...]
    duration: float
    dt: float
    transient: float
    mode: str
    backend: str
    plant: str
    plant_options: dict
    perturbations: Perturbations
    max_torque: float
    out: Path
    plots: bool
    progress: bool
    gains: dict
    params: dict
    viz: Viz | None
    law_options: dict = field(default_factory=dict)

    def out_of(self, law: str) -> Path:
        """Where a law's result goes: ``out``, or ``out/<law>`` when laws are compared."""
        if len(self.laws) == 1:
            return self.out
        return self.out / law.replace(":", "-")

    def options_of(self, law: str) -> dict:
        """The keyword arguments of ``law``: its gains, the law options it takes, ``--param``."""
        known = scenarios_mod.law_parameters(scenarios_mod.controller_class(law))
        mapping = _gain_mapping(law)
        gains = {keyword: self.gains[option] for option, keyword in mapping.items()
                 if self.gains.get(option) is not None}
        own = {key: value for key, value in self.law_options.items() if key in known}
        return {**gains, **own, **self.params}


@dataclass
class Writes:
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


# --------------------------------------------------------------------------- the command
@click.command()
@click.option("--scenario", default=None,
              help="A registered scenario (see `wmm scenarios`), a scenario file "
              "(path/to/file.toml), or module:attr; else --robot and --trajectory.")
@click.option("--robot", "robot_name", default="paper", show_default=True,
              type=click.Choice(["paper", "tiago"]),
              help="The paper's robot, or TIAGo from example-robot-data.")
@click.option("--trajectory", "trajectory_name", default="line", show_default=True,
              type=click.Choice(["line", "circle", "figure-eight"]))
@click.option("--duration", default=None, type=float, callback=positive,
              help="Length of the run [s] (default: the scenario's).")
@click.option("--dt", default=None, type=float, callback=positive,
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
              help="Resolved rate: velocity-loop bandwidth Kv [1/s] (on the model's inertia).")
@click.option("--param", "params", multiple=True, metavar="NAME=VALUE",
              help="A parameter of the law, by its name in the law's signature (e.g. "
              "null_damping=3, kp=4,4,4,4,4); repeat for more.")
@click.option("--priority", "priority", default=None, metavar="TASK,TASK,...",
              help="qp law: the tasks' priority levels, highest first (e.g. ee,platform; "
                   "TASK+TASK shares a level); the law's priorities= parameter.")
@click.option("--weights", "task_weights", default=None, metavar="TASK=W,...",
              help="qp law: the tasks' weights inside their levels (e.g. E=1,C=0.1); the "
                   "law's weights= parameter.")
@click.option("--traction-mu", "traction_mu", default=None, type=float, callback=positive,
              metavar="MU",
              help="qp law: keep each drive wheel's ground force in the friction pyramid of "
                   "MU (below the floor's); the law's traction_mu= parameter.")
@click.option("--min-normal", "min_normal", default=None, type=float, callback=non_negative,
              metavar="N",
              help="qp law: keep every contact's normal force (wheels, casters) at least N "
                   "[N]: nothing lifts, the base does not tip; the law's min_normal= "
                   "parameter.")
@click.option("--controller", "controller_names", multiple=True,
              help="Law(s) by registered name (computed-torque, pd-gravity, resolved-rate, "
              "integral, observer, adaptive, and installed ones) or module:attr; repeat, or "
              "'all' for the built-ins, for a comparison table [default: computed-torque].")
@click.option("--mode", default="zoh", show_default=True,
              type=click.Choice(["zoh", "continuous", "solve_ivp"]),
              help="Zero-order hold (digital control), continuous-time control in RK4, "
              "or solve_ivp.")
@click.option("--backend", default="auto", show_default=True,
              type=click.Choice(["auto", "python", "native"]),
              help="The loop: native (C++) when it serves the run, or the Python reference.")
@click.option("--plant", "plant_name", default="model", show_default=True,
              help="model: the reduced model (what the law was derived from); mujoco: a free "
              "platform whose wheels roll on a floor by friction; or an installed plant, or "
              "module:attr.")
@click.option("--friction", default=None, type=float, callback=positive,
              help="MuJoCo plant: wheel-floor friction coefficient [default 1].")
@click.option("--wheel-mass", default=None, type=float, callback=positive,
              help="MuJoCo plant: mass of each drive wheel [kg] (default: the model's, or 1 kg "
              "where the model's wheels are massless).")
@click.option("--payload", default=None,
              help="An unknown payload MASS[,x,y,z] [kg, m] at the end effector (the plant "
              "has it, the controller's model does not).")
@click.option("--mass-scale", default=None, type=float, callback=positive,
              help="The true masses and inertias are the model's times this.")
@click.option("--wheel-radius-error", default=None, type=float,
              help="The true wheel radius is r (1 + this).")
@click.option("--effort-limit", default=None,
              help="Saturate the motors at 'urdf' (the model's effort limits) or at this many "
              "N m (one, or one per independent velocity).")
@click.option("--rate-limit", default=None, type=float, callback=positive,
              help="Torque rate limit [N m/s].")
@click.option("--motor-lag", default=None, type=float, callback=positive,
              help="First-order motor time constant [s].")
@click.option("--noise", default=None,
              help="Sensor noise sigma POS[,RATE] [m and rad, rad/s].")
@click.option("--quantization", default=None, type=float, callback=non_negative,
              help="Encoder resolution [rad].")
@click.option("--delay", default=None, type=click.IntRange(min=0),
              help="Measurement delay [control periods].")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the noise.")
@click.option("--disturbance", multiple=True,
              help="A wrench TARGET:fx,fy,fz[,tx,ty,tz][@start,end] on 'ee', 'platform' or a "
              "frame [N, N m, s]; repeat for more.")
@click.option("--max-torque", default=1e6, show_default=True, type=float, callback=positive,
              help="Torque ceiling [N m] above which a run is declared diverged.")
@click.option("--out", "out_dir", default=None, type=click.Path(path_type=Path),
              help="Output directory [default: runs/<scenario>] (one sub-directory per law "
              "when comparing).")
@click.option("--no-plots", is_flag=True, help="Do not write the PNG figures.")
@click.option("--transient", default=None, type=float, callback=non_negative,
              help="Start of the after-transient window of the summary [s] (default: the "
              "scenario's, within the run's first half).")
@click.option("--progress/--no-progress", default=True, show_default=True)
@click.option("--viz", is_flag=True, help="Open the meshcat viewer and play the run after it.")
@click.option("--speed", default=1.0, show_default=True, type=float, callback=positive,
              help="Playback speed with --viz.")
@click.option("--wait/--no-wait", default=True, show_default=True,
              help="With --viz, keep the viewer open until Ctrl-C.")
@click.option("--host", default="127.0.0.1", show_default=True, callback=viewer_host,
              help=HOST_HELP)
def simulate(**options: Any) -> None:
    """Run a scenario in closed loop (the paper's section 4 by default); write the results."""
    from wmm.io.storage import ResultExistsError, result_lock

    writes = Writes()
    out_dir = options["out_dir"]
    try:
        with deferred_signals():  # no signal inside a C extension's initialisation
            _import_for_run(plots=not options["no_plots"], progress=options["progress"])
        request = build_request(options)
        out_dir = request.out
        try:
            with result_lock(request.out):
                run_request(request, writes)
        except ResultExistsError as exc:
            raise click.UsageError(str(exc)) from exc
    except KeyboardInterrupt as exc:  # outside a run (a run keeps its samples itself)
        click.echo(f"error: interrupted by {str(exc) or 'Ctrl-C'} "
                   f"{writes.state(out_dir or Path('runs'))}", err=True)
        raise SystemExit(1) from None


def _import_for_run(plots: bool, progress: bool) -> None:
    """Import now, before the run, what the run and its saving import later."""
    import wmm.io.limit_report
    import wmm.sim.native

    if plots:
        import wmm.io.figures  # noqa: F401
    if progress:
        import tqdm  # noqa: F401


# --------------------------------------------------------------------------- the request
def build_request(options: dict) -> Request:
    """Check every option and gather them: one line naming the option when one is wrong."""
    scenario = _scenario(options["scenario"], options["robot_name"], options["trajectory_name"])
    duration = scenario.duration if options["duration"] is None else options["duration"]
    dt = scenario.dt if options["dt"] is None else options["dt"]
    check_steps(duration, dt)
    transient = (scenarios_mod.default_transient(scenario.transient, duration)
                 if options["transient"] is None else options["transient"])
    plant, plant_options = _plant(options)
    perturbations = perturbations_from_options(
        options["payload"], options["mass_scale"], options["wheel_radius_error"],
        options["effort_limit"], options["rate_limit"], options["motor_lag"],
        options["noise"], options["quantization"], options["delay"], options["seed"],
        options["disturbance"])
    laws = _laws(options["controller_names"])
    out = options["out_dir"] if options["out_dir"] is not None else default_out(scenario.name)
    _check_out(out, laws)
    viz = Viz(options["speed"], options["wait"], options["host"]) if options["viz"] else None
    gains = {key: options[key] for key in ("kp", "kd", "ki", "pd_kp", "pd_kd", "rate_gain",
                                           "velocity_gain")}
    params = dict(parse_param(text) for text in options["params"])
    if "dt" in params:
        raise click.BadParameter("dt: a law that takes dt is told the run's period; set it "
                                 "with --dt", param_hint="--param")
    law_options = task_levels(options["priority"], options["task_weights"])
    law_options.update({key: options[key] for key in ("traction_mu", "min_normal")
                        if options[key] is not None})
    _check_law_options(law_options, laws)
    _check_gains(gains, laws)
    return Request(scenario, laws, duration, dt, transient, options["mode"], options["backend"],
                   plant, plant_options, perturbations, options["max_torque"], out,
                   not options["no_plots"], options["progress"], gains, params, viz,
                   law_options)


def default_out(name: str) -> Path:
    """``runs/<name>``, the name made one plain folder name (a name is not a path)."""
    plain = re.sub(r"[^A-Za-z0-9._-]", "-", name).lstrip(".") or "scenario"
    return Path("runs") / plain


def _check_law_options(law_options: dict, laws: tuple[str, ...]) -> None:
    """Refuse a law option (``--priority``...) that no law of the run takes."""
    for key in law_options:
        if not any(key in scenarios_mod.law_parameters(scenarios_mod.controller_class(law))
                   for law in laws):
            raise click.BadParameter(f"sets the parameter {key} of the qp law, which no law "
                                     f"of this run ({', '.join(laws)}) takes; add "
                                     "--controller qp", param_hint=LAW_OPTIONS[key])


def _gain_mapping(law: str) -> dict[str, str]:
    """The gain options (``kp``, ``pd_kp``...) a law takes, and its keyword for each."""
    mapping = _GAIN_OPTIONS.get(law)
    if mapping is None:  # a law of one's own: --kp, --kd, --ki by their own names
        known = scenarios_mod.law_parameters(scenarios_mod.controller_class(law))
        mapping = {key: key for key in ("kp", "kd", "ki") if key in known}
    return mapping


def _check_gains(gains: dict, laws: tuple[str, ...]) -> None:
    """Refuse a gain option (``--kp``...) that no law of the run takes (never drop it)."""
    taken = {option for law in laws for option in _gain_mapping(law)}
    for option, value in gains.items():
        if value is not None and option not in taken:
            instead = sorted("--" + o.replace("_", "-") for o in taken)
            raise click.BadParameter(
                f"no law of this run ({', '.join(laws)}) takes it; they take "
                f"{', '.join(instead) if instead else 'no gain option (use --param)'}",
                param_hint="--" + option.replace("_", "-"))


def task_levels(priority: str | None, weights: str | None) -> dict:
    """``--priority`` and ``--weights`` as the ``priorities`` and ``weights`` parameters."""
    out: dict = {}
    if priority is not None:
        pairs = [(name.strip(), level) for level, group in enumerate(priority.split(","))
                 for name in group.split("+")]
        if not all(name for name, _ in pairs):
            raise click.BadParameter(f"expected task names separated by commas (or +), "
                                     f"highest first, got {priority!r}", param_hint="--priority")
        out["priorities"] = _once(pairs, priority, "--priority")
    if weights is not None:
        entries = []
        for part in weights.split(","):
            name, sep, value = part.partition("=")
            try:
                if not sep or not name.strip():
                    raise ValueError(part)
                entries.append((name.strip(), float(value)))
            except ValueError:
                raise click.BadParameter(f"expected TASK=WEIGHT pairs separated by commas, "
                                         f"got {weights!r}", param_hint="--weights") from None
        out["weights"] = _once(entries, weights, "--weights")
    return out


def _once(pairs: list[tuple[str, Any]], text: str, option: str) -> dict:
    """The pairs as a mapping; a task named twice is refused (the later would win)."""
    seen: set[str] = set()
    for name, _ in pairs:
        if name.casefold() in seen:
            raise click.BadParameter(f"the task {name!r} is named twice in {text!r}",
                                     param_hint=option)
        seen.add(name.casefold())
    return dict(pairs)


def _option_of(message: str) -> str:
    """The option a law's refusal is about: a law option's when it names its keyword."""
    for keyword, option in LAW_OPTIONS.items():
        if re.match(rf"{keyword}\b", message):
            return option
    return _GAIN_HINT


def _scenario(scenario: str | None, robot: str, trajectory: str) -> Scenario:
    if scenario is None:
        name = f"{robot}-{trajectory}"
        if name not in scenarios_mod.names():
            raise click.BadParameter(
                f"no scenario {name!r} ({robot} robot, {trajectory} trajectory); known: "
                f"{', '.join(scenarios_mod.names())}", param_hint="--robot/--trajectory")
        scenario = name
    try:
        return scenarios_mod.get(scenario)
    except WmmError as exc:
        raise click.BadParameter(str(exc), param_hint="--scenario") from exc


def _plant(options: dict) -> tuple[str, dict]:
    from wmm.sim.perturbations import plant_class

    plant = options["plant_name"]
    try:
        plant_class(plant)
    except WmmError as exc:
        raise click.BadParameter(str(exc), param_hint="--plant") from exc
    extras = {k: options[k] for k in ("friction", "wheel_mass") if options[k] is not None}
    if plant != "mujoco" and extras:
        raise click.BadParameter("--friction and --wheel-mass set the MuJoCo plant; add "
                                 "--plant mujoco", param_hint="--friction/--wheel-mass")
    if plant == "mujoco" and options["mode"] != "zoh":
        raise click.BadParameter("the MuJoCo plant runs digital control: use --mode zoh",
                                 param_hint="--mode")
    return plant, extras


def _laws(names: tuple[str, ...]) -> tuple[str, ...]:
    """The laws asked for, each found by name now (one line naming a bad one)."""
    laws = list(dict.fromkeys(names)) or ["computed-torque"]
    if "all" in laws:
        laws = [name for name in CONTROLLER_NAMES if name not in laws] + [
            name for name in laws if name != "all" and name not in CONTROLLER_NAMES]
    for name in laws:
        try:
            scenarios_mod.controller_class(name)
        except registry.RegistryError as exc:
            raise click.BadParameter(str(exc), param_hint="--controller") from exc
    return tuple(laws)


def _check_out(out: Path, laws: tuple[str, ...]) -> None:
    from wmm.io.storage import check_writable

    try:
        check_writable(out)
        for law in laws if len(laws) > 1 else ():
            check_writable(out / law.replace(":", "-"))
    except InvalidArgumentError as exc:
        raise click.BadParameter(str(exc), param_hint="--out") from exc


# --------------------------------------------------------------------------- the runs
def run_request(request: Request, writes: Writes) -> None:
    """Run every law of ``request``, write and report each; exit 1 if one stopped early."""
    setup = request.scenario.setup()
    _check_laws(request, setup)
    results: dict[str, Result] = {}
    failed = lost = False
    for law in request.laws:
        result, written = _run_one(request, setup, law, writes)
        results[law] = result
        lost = lost or written != request.out_of(law)
        if not result.completed:
            failed = True
            click.echo(f"error: {law} stopped at t = {result.meta['failed_at']:.6g} s "
                       f"({result.status}): {result.meta['cause']}", err=True)
            if result.status == "interrupted":
                break
    if len(results) > 1:
        click.echo("\ncomparison")
        click.echo(comparison_table(results, request.transient))
    if request.viz is not None and results and not failed:
        viz = request.viz
        show(setup.robot, results[request.laws[-1]], viz.speed, viz.wait, viz.host)
    if failed or lost:
        raise SystemExit(1)


def _check_laws(request: Request, setup: Setup) -> None:
    """Build every law and the perturbations' parts before the first run starts."""
    for law in request.laws:
        try:
            scenarios_mod.check_law_parameters(law, scenarios_mod.controller_class(law),
                                               request.params)
            request.scenario.controller(law, setup, **request.options_of(law))
        except WmmError as exc:
            raise click.BadParameter(str(exc), param_hint=_option_of(str(exc))) from exc
    try:  # the payload's frame, the disturbances' frames, the URDF limits: named now
        request.perturbations.parts(setup.robot, "model")
    except WmmError as exc:
        raise click.UsageError(str(exc)) from exc
    if request.mode != "zoh" and (request.perturbations.sensed
                                  or request.perturbations.actuated):
        raise click.BadParameter("noise, delay and motor limits need digital control: use "
                                 "--mode zoh", param_hint="--mode")


def _run_one(request: Request, setup: Setup, law: str,
             writes: Writes) -> tuple[Result, Path | None]:
    """Run one law, write its result, print its tables; return it and where it went."""
    from wmm.sim.divergence import DivergenceLimits

    click.echo(f"{law}: {setup.robot.name}, scenario {request.scenario.name}, plant "
               f"{request.plant}, mode {request.mode}, dt = {request.dt:g} s, "
               f"{request.duration:g} s")
    start = time.perf_counter()
    with deferred_signals():
        _check_mujoco(request.plant)
    try:
        with _notes():
            result = request.scenario.run(
                law, request.perturbations, request.plant, request.plant_options,
                request.duration, request.dt, request.options_of(law), setup,
                mode=request.mode, backend=request.backend, progress=request.progress,
                divergence=DivergenceLimits(max_torque=request.max_torque))
    except InvalidArgumentError as exc:
        raise click.UsageError(str(exc)) from exc
    elapsed = time.perf_counter() - start
    out = request.out_of(law)
    written = save(result, out, request.plots, request.transient, writes)
    report(result, setup, request, elapsed, written, out)
    return result, written


@contextlib.contextmanager
def _notes():
    """Show the run's warnings and the ``wmm`` logger's notices as ``note:`` lines."""
    import logging

    class _Echo(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            click.echo(f"note: {record.getMessage()}", err=True)

    logger = logging.getLogger("wmm")
    handler, level = _Echo(level=logging.INFO), logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        with warnings.catch_warnings(record=True) as notices:
            warnings.simplefilter("always")
            yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    for notice in notices:  # e.g. the native loop lacks this plant: one line, no path
        click.echo(f"note: {notice.message}", err=True)


def _check_mujoco(plant_name: str) -> None:
    """Say which extra to install when the MuJoCo plant is asked for without mujoco."""
    if plant_name != "mujoco":
        return
    from wmm.sim.plants.mujoco import MuJoCoMissingError, _mujoco

    try:
        _mujoco()
    except MuJoCoMissingError as exc:
        raise click.UsageError(str(exc)) from exc


def report(result: Result, setup: Setup, request: Request, elapsed: float,
           written: Path | None, out: Path) -> None:
    """Print a run's tables: errors, joint limits, slip, effort, and where it was written."""
    from wmm.io.limit_report import limit_usage, limits_table, qp_table

    robot = setup.robot
    click.echo(summary_table(result, request.transient))
    usage = limit_usage(robot, result)
    click.echo(limits_table(usage))
    bounds = qp_table(result, [row.joint for row in usage])
    if bounds is not None:
        click.echo(bounds)
    violated = [row.joint for row in usage if row.violated]
    if violated:
        click.echo(f"joint limits exceeded: {', '.join(violated)}")
    lateral = result.meta.get("max_lateral_velocity")
    if lateral is not None:
        click.echo(f"lateral velocity of P over a step (a check): max {lateral:.2e} m/s")
    if "slip_lateral" in result.series:
        click.echo(slip_table(result, request.transient))
    click.echo(effort_line(result, robot.effort_units))
    click.echo(f"run time {elapsed:.2f} s ({result.meta.get('backend', 'python')} loop); "
               + ("nothing written" if written is None else
                  f"wrote {written}/results.npz, summary.json"
                  + ("" if not request.plots or written != out else " and the figures")))


# --------------------------------------------------------------------------- saving
def save(result: Result, out: Path, plots: bool, transient: float,
         writes: Writes) -> Path | None:
    """Save ``result`` in ``out``; if that fails, in a new temporary directory.

    ``writes.saving`` names the directory being written until it is (an interrupt leaves
    it set, for the message).

    Returns:
        Where the result was written, or None (after saying so) if it could not be.
    """
    from wmm.io.storage import ResultExistsError

    writes.saving = out
    try:
        result.save(out, plots=plots, transient=transient, on_written=writes.written.append)
        writes.saving = None
        return out
    except ResultExistsError:
        raise
    except (OSError, WmmError) as exc:
        why = reason(exc)
    return _save_elsewhere(result, out, transient, writes, why)


def _save_elsewhere(result: Result, out: Path, transient: float, writes: Writes,
                    why: str) -> Path | None:
    fallback = None
    try:
        fallback = Path(tempfile.mkdtemp(prefix=f"wmm-{out.name[:60]}-"))
        writes.saving = fallback
        result.save(fallback, plots=False, transient=transient,
                    on_written=writes.written.append)
        writes.saving = None
    except (OSError, WmmError) as again:
        writes.saving = None
        if fallback is not None:
            with contextlib.suppress(OSError):  # the empty directory made for it
                fallback.rmdir()
        click.echo(f"error: the samples were not written: {out}: {why}; nor to a temporary "
                   f"directory: {reason(again)}; make room or give another --out, and rerun",
                   err=True)
        return None
    click.echo(f"error: the samples were not written to {out}: {why}; they were written to "
               f"{fallback} instead (results.npz and summary.json, no figures)", err=True)
    return fallback
