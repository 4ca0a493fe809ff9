"""What the command line accepts: option types, checks, and the perturbations they build.

Every option is checked before anything runs; a bad one ends the command with one line
naming it (exit code 2), through :class:`click.BadParameter`.
"""

from __future__ import annotations

import contextlib
import math
import signal
from typing import TYPE_CHECKING, Any, cast

import click
import numpy as np

from wmm.exceptions import InvalidArgumentError, Terminated, WmmError

if TYPE_CHECKING:
    from wmm.sim.mismatch import Mismatch
    from wmm.sim.perturbations import Perturbations

#: The most steps a run may have: past 2**53 the step index is no longer exact as a float.
MAX_STEPS = 2.0 ** 53

HOST_HELP = ("Address the viewer's web page listens on: 127.0.0.1 is this machine only, "
             "0.0.0.0 every interface (then anyone who reaches it can watch).")


def on_signal(signum: int, frame: object) -> None:
    """Stop what runs as Ctrl-C does, naming the signal."""
    raise Terminated(f"{signal.Signals(signum).name}")


def install_signal_handlers() -> None:
    """SIGTERM and SIGHUP stop a run as Ctrl-C does, unless ignored (``nohup`` ignores HUP)."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        with contextlib.suppress(ValueError, OSError):  # not the main thread
            if signal.getsignal(sig) is not signal.SIG_IGN:
                signal.signal(sig, on_signal)


class Gains(click.ParamType):
    """A positive number, or comma- or space-separated positive numbers."""

    name = "gains"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> Any:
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


def positive(ctx: click.Context, param: click.Parameter, value: float | None) -> float | None:
    """A click callback: a positive finite number, or None."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise click.BadParameter(f"expected a positive finite number, got {value!r}")
    return value


def non_negative(ctx: click.Context, param: click.Parameter,
                 value: float | None) -> float | None:
    """A click callback: a finite number >= 0, or None."""
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise click.BadParameter(f"expected a finite number >= 0, got {value!r}")
    return value


def viewer_host(ctx: click.Context, param: click.Parameter, value: str) -> str:
    """A click callback: an address of this machine for the viewer's web page."""
    from wmm.io.viewer import check_host

    try:
        check_host(value)
    except InvalidArgumentError as exc:
        raise click.BadParameter(str(exc)) from exc
    return value


def numbers(text: str, option: str, counts: tuple[int, ...]) -> list[float]:
    """Parse comma-separated finite numbers, as many as one of ``counts``."""
    try:
        values = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise click.BadParameter(f"expected {' or '.join(map(str, counts))} comma-separated "
                                 f"numbers, got {text!r}", param_hint=option) from None
    if len(values) not in counts or not all(math.isfinite(n) for n in values):
        raise click.BadParameter(f"expected {' or '.join(map(str, counts))} finite numbers, "
                                 f"got {text!r}", param_hint=option)
    return values


def check_steps(duration: float, dt: float) -> None:
    """Refuse a run of more steps than a run can count."""
    steps = duration / dt
    if not steps <= MAX_STEPS:
        raise click.BadParameter(f"{duration:g} s at dt = {dt:g} s is more steps ({steps:.3g}) "
                                 f"than the {MAX_STEPS:.3g} a run can count; shorten the run or "
                                 "lengthen dt", param_hint="--duration")


# --------------------------------------------------------------------------- perturbations
def _refuse(exc: BaseException, option: str) -> None:
    raise click.BadParameter(str(exc), param_hint=option) from exc


def _mismatch(payload: str | None, mass_scale: float | None,
              wheel_radius_error: float | None) -> Mismatch:
    from wmm.sim.mismatch import Mismatch, Payload

    options: dict[str, Any] = {}
    if payload is not None:
        values = numbers(payload, "--payload", (1, 4))
        try:
            options["payload"] = Payload(values[0], cast(  # 1 or 4 numbers
                "tuple[float, float, float]", tuple(values[1:4]) or (0, 0, 0)))
        except WmmError as exc:
            _refuse(exc, "--payload")
    if mass_scale is not None:
        options["mass_scale"] = mass_scale
    if wheel_radius_error is not None:
        options["wheel_radius_error"] = wheel_radius_error
    try:
        return Mismatch(**options)
    except WmmError as exc:
        _refuse(exc, "--mass-scale/--wheel-radius-error")
        raise  # unreachable: _refuse raises


def effort_limit_option(text: str | None) -> str | float | tuple[float, ...] | None:
    """``--effort-limit``: ``"urdf"``, one positive number, or one per independent velocity."""
    if text is None or text == "urdf":
        return text
    values = numbers(text, "--effort-limit", tuple(range(1, 11)))
    if any(n <= 0 for n in values):
        _refuse(ValueError(f"expected positive limits [N m], got {text!r}"), "--effort-limit")
    return values[0] if len(values) == 1 else tuple(values)


def _noise(text: str | None) -> tuple[float, float]:
    if text is None:
        return 0.0, 0.0
    values = numbers(text, "--noise", (1, 2))
    if any(n < 0 for n in values):
        _refuse(ValueError(f"expected noise levels >= 0, got {text!r}"), "--noise")
    return values[0], values[1] if len(values) > 1 else 0.0


def _disturbances(texts: tuple[str, ...]) -> tuple:
    from wmm.sim.disturbances import parse

    out = []
    for text in texts:
        try:
            out.append(parse(text))
        except WmmError as exc:
            _refuse(exc, "--disturbance")
    return tuple(out)


def perturbations_from_options(payload: str | None, mass_scale: float | None,
                               wheel_radius_error: float | None, effort_limit: str | None,
                               rate_limit: float | None, motor_lag: float | None,
                               noise: str | None, quantization: float | None,
                               delay: int | None, seed: int,
                               disturbance: tuple[str, ...]) -> Perturbations:
    """Build the run's :class:`~wmm.sim.perturbations.Perturbations` from the command line."""
    from wmm.sim.perturbations import Perturbations

    mismatch = _mismatch(payload, mass_scale, wheel_radius_error)
    limit = effort_limit_option(effort_limit)
    position_noise, rate_noise = _noise(noise)
    disturbances = _disturbances(disturbance)
    try:
        return Perturbations(mismatch, limit, rate_limit, motor_lag, position_noise,
                             rate_noise, quantization or 0.0, delay or 0, seed, disturbances)
    except WmmError as exc:
        _refuse(exc, "--effort-limit")
        raise  # unreachable: _refuse raises


# --------------------------------------------------------------------------- law parameters
def parse_param(text: str) -> tuple[str, object]:
    """``--param NAME=VALUE``: a number, comma-separated numbers, ``true``/``false`` or text."""
    name, sep, value = text.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or not name.isidentifier():
        raise click.BadParameter(f"expected NAME=VALUE, got {text!r}", param_hint="--param")
    value = value.strip()
    if value.lower() in ("true", "false"):
        return name, value.lower() == "true"
    try:
        parsed = [float(v) for v in value.replace(",", " ").split()]
    except ValueError:
        return name, value
    if not parsed:
        raise click.BadParameter(f"{name}: expected a value, got {text!r}",
                                 param_hint="--param")
    return name, parsed[0] if len(parsed) == 1 else np.array(parsed)
