"""The native core against its floors: the same Pinocchio calls, timed inside C++ and from Python.

Each native case is timed by the core's own clock (``inside``) over the states the Python
cases use, and reported against the bare Pinocchio calls it makes, timed the same way
(``cpp-floor/...``), and against the Python path and the Python floor of the same work. The
forward-dynamics floor includes the Cholesky solve of a matrix of Hbar's size (the plant's
own solver); the RK4 floor is four of them with the stage integrations; the run's floor is
every period's control-step calls and RK4 floor along the run's recorded states.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

import wmm
from benchmarks.cases import controller, floor_call, robot, states
from benchmarks.registry import REGISTRY, Check, Prepared
from controllers import TaskSpaceComputedTorque
from wmm import paper
from wmm.dynamics.state import State
from wmm.sim import native

_DATA: dict = {}


def _data(r):
    """One Pinocchio data per robot for the bare calls (states bring their own)."""
    data = _DATA.get(id(r))
    if data is None or data[0] is not r:
        data = _DATA[id(r)] = (r, r.model.createData())
    return data[1]

try:
    from wmm._native import bench  # the timings made inside C++
except ImportError:  # the native core is not built
    bench = None

PYTHON_FLOOR = "floor/control step (Pinocchio calls only)"
PYTHON_FD_FLOOR = "floor/forward dynamics (Pinocchio calls only)"


def _available() -> bool:
    return native.AVAILABLE


def register(name: str, baseline=None):
    """Register a case only when the native core is built (the Python path serves otherwise)."""
    def decorate(setup):
        return REGISTRY.register(name, baseline)(setup) if _available() else setup
    return decorate


@functools.lru_cache(maxsize=2)
def _step_engine():
    """The native engine of the benchmark's computed-torque controller (the circle)."""
    ctrl = controller()
    return ctrl, native.NativeController(ctrl)


def _arrays(quick: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = states(quick)
    return tuple(np.ascontiguousarray([row[i] for row in rows]) for i in range(3))


def _inside(timer, engine, *arrays) -> Callable[[int], np.ndarray]:
    """``inside(rounds)``: the samples [us] of a timing of ``_native.bench`` on ``engine``."""
    return lambda rounds: np.asarray(timer(engine, *arrays, rounds).samples_ns) * 1e-3


# --------------------------------------------------------------------------- control step
@register("cpp-floor/control step (timed in C++)")
def _cpp_floor_step(quick: bool) -> Prepared:
    """The Pinocchio calls of one control step (floor_call's), made and timed in C++."""
    _, fast = _step_engine()
    Q, NU, _ = _arrays(quick)
    return Prepared(lambda: None, [()], inside=_inside(bench.time_step_floor, fast.engine, Q, NU))


@register("native/computed-torque step (timed in C++)",
          baseline=("cpp-floor/control step (timed in C++)", PYTHON_FLOOR,
                    "wmm/computed-torque step"))
def _native_step(quick: bool) -> Prepared:
    """The native computed-torque step (terms, reference, law, LU with its condition)."""
    ctrl, fast = _step_engine()
    Q, NU, _ = _arrays(quick)
    r = ctrl.robot

    def check() -> list[Check]:
        t = 0.1
        return [Check("native torque = Python torque", fast.torque(Q[1], NU[1], t),
                      ctrl.compute(t, State(r, Q[1], NU[1])), atol=1e-11)]
    return Prepared(lambda: None, [()], check, inside=_inside(bench.time_step, fast.engine, Q, NU))


@register("native/computed-torque step (called from Python)",
          baseline=("wmm/computed-torque step", "cpp-floor/control step (timed in C++)"))
def _native_step_python(quick: bool) -> Prepared:
    """NativeController.torque from Python: the state validated, the step, the array back."""
    _, fast = _step_engine()
    args = [(q, nu, 0.1 * i) for i, (q, nu, _) in enumerate(states(quick))]
    return Prepared(fast.torque, args)


# --------------------------------------------------------------------------- plant
@register("cpp-floor/forward dynamics (timed in C++)")
def _cpp_floor_fd(quick: bool) -> Prepared:
    """crba, nonLinearEffects and a Cholesky solve of a matrix of Hbar's size, in C++."""
    _, fast = _step_engine()
    Q, NU, _ = _arrays(quick)
    return Prepared(lambda: None, [()],
                    inside=_inside(bench.time_forward_dynamics_floor, fast.engine, Q, NU))


@register("native/forward dynamics (timed in C++)",
          baseline=("cpp-floor/forward dynamics (timed in C++)", PYTHON_FD_FLOOR,
                    "wmm/forward dynamics (reduced)"))
def _native_fd(quick: bool) -> Prepared:
    """The native reduced forward dynamics: crba, nle, S^T M S, the Cholesky solve."""
    _, fast = _step_engine()
    Q, NU, TAU = _arrays(quick)

    def check() -> list[Check]:
        dyn = paper.reduced_dynamics(robot(), Q[0], NU[0])
        return [Check("Hbar nudot + Cbar nu + Gbar = tau",
                      dyn.H @ fast.forward_dynamics(Q[0], NU[0], TAU[0]) + dyn.C @ NU[0]
                      + dyn.G, TAU[0])]
    return Prepared(lambda: None, [()], check,
                    inside=_inside(bench.time_forward_dynamics, fast.engine, Q, NU, TAU))


@register("cpp-floor/RK4 step (timed in C++)")
def _cpp_floor_rk4(quick: bool) -> Prepared:
    """Four forward-dynamics floors, four integrations and a difference, in C++."""
    _, fast = _step_engine()
    Q, NU, _ = _arrays(quick)
    return Prepared(lambda: None, [()], inside=_inside(bench.time_rk4_floor, fast.engine, Q, NU))


@register("native/RK4 step (timed in C++)",
          baseline=("cpp-floor/RK4 step (timed in C++)",
                    "wmm/RK4 step (4 evaluations, manifold chart)"))
def _native_rk4(quick: bool) -> Prepared:
    """One native RK4 step of the model plant on the manifold, torques held."""
    _, fast = _step_engine()
    Q, NU, TAU = _arrays(quick)

    def check() -> list[Check]:
        from wmm.sim.plants import ModelPlant

        plant = ModelPlant(robot())
        plant.reset(Q[0], NU[0])
        plant.step(TAU[0], 1e-3)
        q, nu = fast.rk4_step(Q[0], NU[0], TAU[0], 1e-3)
        return [Check("native step = ModelPlant step", np.concatenate((q, nu)),
                      np.concatenate((plant.q, plant.nu)), atol=1e-14)]
    return Prepared(lambda: None, [()], check,
                    inside=_inside(bench.time_rk4, fast.engine, Q, NU, TAU))


# --------------------------------------------------------------------------- the paper run
@functools.lru_cache(maxsize=2)
def _paper_run(quick: bool):
    """The paper scenario, its controller and the native run's recorded states."""
    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup(robot())
    ctrl = scenario.controller(setup=setup)
    duration = 0.4 if quick else 40.0
    result = wmm.simulate(setup.robot, ctrl, setup.q0, setup.nu0, duration, 1e-3,
                          backend="native")
    return setup, ctrl, duration, result


def python_run_floor(r: wmm.MobileManipulator, Q: np.ndarray, NU: np.ndarray) -> None:
    """The run's floor made from Python: per period the control step's Pinocchio calls and
    four Cholesky solves with the RK4 integrations, on three crba + nonLinearEffects (the
    first stage takes the control step's, as the native plant does)."""
    m, d = r.model, _data(r)
    step = floor_call(r)
    S, n = r.S_matrix, r.nu_size
    pin.crba(m, d, Q[0])  # (what the first stage finds at the first period)
    pin.nonLinearEffects(m, d, Q[0], S.dot(NU[0]))
    for k in range(len(Q)):
        q, v = Q[k], S.dot(NU[k])
        step(q, v)
        if k + 1 == len(Q):
            break
        dq = v * 1e-3
        for stage in range(4):
            if stage:
                pin.crba(m, d, q)
                pin.nonLinearEffects(m, d, q, v)
            factor = lapack.dpotrf(d.M[:n, :n])[0]
            lapack.dpotrs(factor, d.nle[:n])
            q_out = pin.integrate(m, q, dq)
        pin.difference(m, q, q_out)


@register("cpp-floor/paper run 40 s (timed in C++, seconds x 1e6)")
def _cpp_floor_run(quick: bool) -> Prepared:
    """Every period of the paper run: the control step's calls and the RK4 floor, in C++."""
    setup, ctrl, _, result = _paper_run(quick)
    engine = native._engine(ctrl, setup.robot)
    Q, NU = np.ascontiguousarray(result.q_pin), np.ascontiguousarray(result.nu)
    return Prepared(lambda: None, [()], repeat_once=True,
                    inside=lambda rounds: np.array([bench.time_run_floor(engine, Q, NU) * 1e6
                                                    for _ in range(rounds)]))


@register("floor/paper run 40 s (Pinocchio calls from Python, seconds x 1e6)",
          baseline="cpp-floor/paper run 40 s (timed in C++, seconds x 1e6)")
def _python_floor_run(quick: bool) -> Prepared:
    """The same calls as the C++ run floor, made from Python along the same states."""
    setup, _, _, result = _paper_run(quick)
    Q, NU = result.q_pin, result.nu
    return Prepared(lambda: python_run_floor(setup.robot, Q, NU), [()], repeat_once=True,
                    rounds=5)


@register("native/paper run 40 s, 1 kHz (seconds x 1e6)",
          baseline=("cpp-floor/paper run 40 s (timed in C++, seconds x 1e6)",
                    "floor/paper run 40 s (Pinocchio calls from Python, seconds x 1e6)",
                    "run/paper scenario 40 s, 1 kHz (seconds x 1e6)"))
def _native_run(quick: bool) -> Prepared:
    """wmm.simulate(..., backend="native") of the paper scenario, recording included."""
    setup, ctrl, duration, _ = _paper_run(quick)
    r = setup.robot

    def call() -> None:
        wmm.simulate(r, ctrl, setup.q0, setup.nu0, duration, 1e-3, backend="native")

    def check() -> list[Check]:
        a = wmm.simulate(r, ctrl, setup.q0, setup.nu0, 0.4, 1e-3, backend="native")
        b = wmm.simulate(r, ctrl, setup.q0, setup.nu0, 0.4, 1e-3, backend="python")
        return [Check("native run = Python run (q over 0.4 s)", a.q_pin, b.q_pin, 1e-12),
                Check("native run = Python run (tau over 0.4 s)", a.tau, b.tau, 1e-10)]
    return Prepared(call, [()], check, repeat_once=True, rounds=15)


# --------------------------------------------------------------------------- TIAGo
@functools.lru_cache(maxsize=2)
def _tiago(quick: bool):
    scenario = wmm.scenarios.get("tiago-line")
    setup = scenario.setup()
    return setup, scenario.controller(setup=setup), 0.4 if quick else 10.0


def _tiago_case(backend: str):
    def setup_case(quick: bool) -> Prepared:
        setup, ctrl, duration = _tiago(quick)

        def call() -> None:
            wmm.simulate(setup.robot, ctrl, setup.q0, setup.nu0, duration, 1e-3,
                         backend=backend)
        return Prepared(call, [()], repeat_once=True, rounds=3 if backend == "python" else 15)
    setup_case.__doc__ = f"TIAGo's 10 s line at 1 kHz on the {backend} loop, recording included."
    return setup_case


REGISTRY.register("run/tiago line 10 s, 1 kHz (seconds x 1e6)")(_tiago_case("python"))
register("native/tiago line 10 s, 1 kHz (seconds x 1e6)",
         baseline="run/tiago line 10 s, 1 kHz (seconds x 1e6)")(_tiago_case("native"))


# --------------------------------------------------------------------------- the qp law
@functools.lru_cache(maxsize=4)
def _qp_states(name: str, quick: bool, overrides: tuple = ()):
    """A scenario's qp law, its native engine and states along its native run (consecutive
    samples, so that each solve starts from the previous one's active set). ``overrides``
    (``(name, value)`` pairs) change the law but not the states: they come from the
    scenario's own law."""
    scenario = wmm.scenarios.get(name)
    setup = scenario.setup()
    law = scenario.controller("qp", setup=setup)
    run = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.2 if quick else 2.0, 1e-3,
                       backend="native")
    Q, NU = np.ascontiguousarray(run.q_pin), np.ascontiguousarray(run.nu)
    if overrides:
        law = scenario.controller("qp", setup=setup, **dict(overrides))
    return setup, law, native.NativeController(law), Q, NU


def _qp_step(name: str, overrides: tuple = ()):
    def setup_case(quick: bool) -> Prepared:
        setup, law, fast, Q, NU = _qp_states(name, quick, overrides)

        def check() -> list[Check]:
            law.reset()
            k = len(Q) // 2
            return [Check("native qp torque = Python qp torque", fast.torque(Q[k], NU[k], 0.1),
                          law.compute(0.1, State(setup.robot, Q[k], NU[k])), atol=1e-8)]
        return Prepared(lambda: None, [()], check,
                        inside=_inside(bench.time_step, fast.engine, Q, NU))
    setup_case.__doc__ = (f"The native qp step along {name}'s run (terms, bounds, the cascade's "
                          "QPs built and solved from the last active set, the KKT checks).")
    return setup_case


def _ct_step(name: str):
    def setup_case(quick: bool) -> Prepared:
        _, law, _, Q, NU = _qp_states(name, quick)
        ct = native.NativeController(TaskSpaceComputedTorque(law.robot, law.tasks.trajectory,
                                                             tasks=law.tasks))
        return Prepared(lambda: None, [()], inside=_inside(bench.time_step, ct.engine, Q, NU))
    setup_case.__doc__ = f"The native computed-torque step along {name}'s qp run (the base)."
    return setup_case


register("native/computed-torque step, paper-line-limited states (timed in C++)")(
    _ct_step("paper-line-limited"))
register("native/qp step, paper-line-limited (timed in C++)",
         baseline="native/computed-torque step, paper-line-limited states (timed in C++)")(
             _qp_step("paper-line-limited"))
register("native/qp step, tiago-limits (timed in C++)")(_qp_step("tiago-limits"))
register("native/qp step, paper-line-tip states without contact rows (timed in C++)")(
    _qp_step("paper-line-tip", (("traction_mu", None), ("min_normal", None))))
register("native/qp step with contact rows, paper-line-tip (timed in C++)",
         baseline="native/qp step, paper-line-tip states without contact rows (timed in C++)")(
             _qp_step("paper-line-tip"))


def _qp_run(backend: str):
    def setup_case(quick: bool) -> Prepared:
        scenario = wmm.scenarios.get("paper-line-limited")
        setup = scenario.setup()
        law = scenario.controller("qp", setup=setup)
        duration = 0.4 if quick else 40.0

        def call() -> None:
            wmm.simulate(setup.robot, law, setup.q0, setup.nu0, duration, 1e-3, backend=backend)
        return Prepared(call, [()], repeat_once=True, rounds=1 if backend == "python" else 10)
    setup_case.__doc__ = (f"paper-line-limited's 40 s at 1 kHz with the qp law on the {backend} "
                          "loop, recording included.")
    return setup_case


REGISTRY.register("run/qp paper-line-limited 40 s, 1 kHz (seconds x 1e6)")(_qp_run("python"))
register("native/qp paper-line-limited 40 s, 1 kHz (seconds x 1e6)",
         baseline="run/qp paper-line-limited 40 s, 1 kHz (seconds x 1e6)")(_qp_run("native"))

__all__ = ["python_run_floor"]
