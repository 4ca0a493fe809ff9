"""Benchmark cases on the paper's robot: Pinocchio's terms, wmm's terms, the control loop."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

import wmm
from benchmarks.registry import REGISTRY, Check, Prepared
from controllers import TaskSpaceComputedTorque
from wmm import paper
from wmm.dynamics import terms as wmm_terms
from wmm.dynamics.state import State
from wmm.scenarios import PAPER_QP0
from wmm.sim.plants import ModelPlant

_DATA: dict = {}


def _data(r):
    """One Pinocchio data per robot for the bare calls (states bring their own)."""
    data = _DATA.get(id(r))
    if data is None or data[0] is not r:
        data = _DATA[id(r)] = (r, r.model.createData())
    return data[1]

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@functools.lru_cache(maxsize=1)
def robot() -> wmm.MobileManipulator:
    return wmm.paper_robot()


def states(quick: bool, seed: int = 7) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Random regular states ``(q, nu, tau)`` of the paper robot (arm away from singularity)."""
    rng = np.random.default_rng(seed)
    r = robot()
    out = []
    for _ in range(4 if quick else 64):
        qp = np.concatenate((rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi, 2),
                             [rng.uniform(-1.0, 1.0), rng.choice([-1, 1]) * rng.uniform(0.5, 2.3)]))
        out.append((paper.q_from_paper(r, qp), rng.uniform(-2, 2, r.nu_size),
                    rng.uniform(-5, 5, r.nu_size)))
    return out


def controller() -> TaskSpaceComputedTorque:
    return TaskSpaceComputedTorque(robot(), wmm.trajectories.circle())


def terms_call(r: wmm.MobileManipulator, stack):
    """Return ``call(t, q, nu)``: everything the law reads, from one validated state.

    The state (validation, ``v = S nu``, one kinematics pass), the stack's terms (x, J,
    Jdot nu against the reference) and ``Hbar``, ``Cbar nu + Gbar``.
    """
    def call(t: float, q: np.ndarray, nu: np.ndarray):
        state = State(r, q, nu)
        task = stack.compute(state, t)
        return wmm_terms.mass_matrix(state), wmm_terms.bias(state), task
    return call


def step_call(ctrl):
    """Return ``call(t, q, nu)``: one control step, the validated state included."""
    r = ctrl.robot

    def call(t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        return ctrl.compute(t, State(r, q, nu))
    return call


# --------------------------------------------------------------------------- Pinocchio alone
@REGISTRY.register("pinocchio/crba [H]")
def _crba(quick: bool) -> Prepared:
    """pin.crba on the full model."""
    r = robot()
    return Prepared(lambda q: pin.crba(r.model, _data(r), q), [(q,) for q, _, _ in states(quick)])


@REGISTRY.register("pinocchio/coriolis [C]")
def _coriolis(quick: bool) -> Prepared:
    """pin.computeCoriolisMatrix on the full model."""
    r = robot()
    S = r.S()
    args = [(q, S @ nu) for q, nu, _ in states(quick)]
    return Prepared(lambda q, v: pin.computeCoriolisMatrix(r.model, _data(r), q, v), args)


@REGISTRY.register("pinocchio/gravity [G]")
def _gravity(quick: bool) -> Prepared:
    """pin.computeGeneralizedGravity on the full model."""
    r = robot()
    return Prepared(lambda q: pin.computeGeneralizedGravity(r.model, _data(r), q),
                    [(q,) for q, _, _ in states(quick)])


@REGISTRY.register("pinocchio/nonLinearEffects")
def _nle(quick: bool) -> Prepared:
    """pin.nonLinearEffects (RNEA with zero acceleration)."""
    r = robot()
    S = r.S()
    args = [(q, S @ nu) for q, nu, _ in states(quick)]

    def check() -> list[Check]:
        q, v = args[0]
        full = wmm_terms.full_dynamics(r.model, r.model.createData(), q, v)
        return [Check("nle = C v + G", pin.nonLinearEffects(r.model, _data(r), q, v).copy(),
                      full.C @ v + full.G)]
    return Prepared(lambda q, v: pin.nonLinearEffects(r.model, _data(r), q, v), args, check)


@REGISTRY.register("pinocchio/J_q (jacobians + 2 frames)")
def _jq(quick: bool) -> Prepared:
    """computeJointJacobians(q) and the two frame Jacobians (E, C)."""
    r = robot()
    ee, c = r.frame_ids

    def call(q: np.ndarray) -> None:
        pin.computeJointJacobians(r.model, _data(r), q)
        pin.getFrameJacobian(r.model, _data(r), ee, LWA)
        pin.getFrameJacobian(r.model, _data(r), c, LWA)
    return Prepared(call, [(q,) for q, _, _ in states(quick)])


@REGISTRY.register("pinocchio/Jdot nu (fk + 2 accelerations)")
def _jdot(quick: bool) -> Prepared:
    """forwardKinematics(q, v, 0) and the two classical frame accelerations."""
    r = robot()
    ee, c = r.frame_ids
    S, zero = r.S(), np.zeros(r.nv)

    def call(q: np.ndarray, v: np.ndarray) -> None:
        pin.forwardKinematics(r.model, _data(r), q, v, zero)
        pin.getFrameClassicalAcceleration(r.model, _data(r), ee, LWA)
        pin.getFrameClassicalAcceleration(r.model, _data(r), c, LWA)
    return Prepared(call, [(q, S @ nu) for q, nu, _ in states(quick)])


def floor_call(r: wmm.MobileManipulator):
    """Return ``call(q, v)``: the Pinocchio calls one computed-torque step makes, alone."""
    m, d = r.model, _data(r)
    ee, c = r.frame_ids
    zero = np.zeros(r.nv)

    def call(q: np.ndarray, v: np.ndarray) -> None:
        pin.forwardKinematics(m, d, q, v, zero)
        pin.getFrameClassicalAcceleration(m, d, ee, LWA)
        pin.getFrameClassicalAcceleration(m, d, c, LWA)
        pin.updateFramePlacement(m, d, ee)
        pin.updateFramePlacement(m, d, c)
        pin.computeJointJacobians(m, d)
        pin.getFrameJacobian(m, d, ee, LWA)
        pin.getFrameJacobian(m, d, c, LWA)
        pin.crba(m, d, q)
        pin.nonLinearEffects(m, d, q, v)
    return call


@REGISTRY.register("floor/control step (Pinocchio calls only)")
def _floor(quick: bool) -> Prepared:
    """The Pinocchio calls one computed-torque step makes, timed alone."""
    r = robot()
    S = r.S()
    return Prepared(floor_call(r), [(q, S @ nu) for q, nu, _ in states(quick)])


@REGISTRY.register("floor/forward dynamics (Pinocchio calls only)")
def _floor_fd(quick: bool) -> Prepared:
    """crba and nonLinearEffects: what a reduced forward-dynamics evaluation needs."""
    r = robot()
    S = r.S()

    def call(q: np.ndarray, v: np.ndarray) -> None:
        pin.crba(r.model, _data(r), q)
        pin.nonLinearEffects(r.model, _data(r), q, v)
    return Prepared(call, [(q, S @ nu) for q, nu, _ in states(quick)])


# --------------------------------------------------------------------------- wmm terms
@REGISTRY.register("wmm/reduced Hbar, Cbar, Gbar")
def _reduced(quick: bool) -> Prepared:
    """wmm.paper.reduced_dynamics: the matrices of eq. (8), with the full Coriolis matrix."""
    r = robot()
    args = [(q, nu) for q, nu, _ in states(quick)]

    def check() -> list[Check]:
        q, nu = args[0]
        dyn = paper.reduced_dynamics(r, q, nu)
        state = State(r, q, nu)
        return [Check("Hbar", dyn.H, wmm_terms.mass_matrix(state)),
                Check("Cbar nu + Gbar", dyn.C @ nu + dyn.G, wmm_terms.bias(state))]
    return Prepared(lambda q, nu: paper.reduced_dynamics(r, q, nu), args, check)


@REGISTRY.register("wmm/control terms (Hbar, h, x, J, Jdot nu)",
                   baseline="floor/control step (Pinocchio calls only)")
def _terms(quick: bool) -> Prepared:
    """State, paper-stack terms and Hbar, h: every term the law needs, one kinematics pass."""
    r = robot()
    stack = controller().tasks
    call = terms_call(r, stack)
    args = [(0.1 * i, q, nu) for i, (q, nu, _) in enumerate(states(quick))]

    def check() -> list[Check]:
        t, q, nu = args[-1]
        H, h, task = call(t, q, nu)
        kinematics = paper.task(r, q, nu)
        dyn = paper.reduced_dynamics(r, q, nu)
        xd_ddot = stack.trajectory(t)[2]
        return [Check("x", task.value, kinematics.x), Check("J", task.jacobian, kinematics.J),
                Check("Jdot nu", task.drift + xd_ddot, kinematics.Jdot_nu),
                Check("Hbar", H, dyn.H), Check("h", h, dyn.C @ nu + dyn.G)]
    return Prepared(call, args, check)


@REGISTRY.register("wmm/operational space H~, C~, G~")
def _ops(quick: bool) -> Prepared:
    """wmm.paper.operational_space: eq. (9) with the J^-1 Jdot correction."""
    r = robot()
    args = [(q, nu) for q, nu, _ in states(quick)]

    def check() -> list[Check]:
        q, nu = args[0]
        ops = paper.operational_space(r, q, nu)
        task = paper.task(r, q, nu)
        tau = np.arange(1.0, 6.0)
        xddot = task.J @ paper.forward_dynamics(r, q, nu, tau) + task.Jdot_nu
        return [Check("H~ xdd + C~ xd + G~ = J^-T tau", ops.H @ xddot + ops.C @ task.J @ nu
                      + ops.G, np.linalg.solve(task.J.T, tau), atol=1e-8)]
    return Prepared(lambda q, nu: paper.operational_space(r, q, nu), args, check)


@REGISTRY.register("wmm/computed-torque step", baseline="floor/control step (Pinocchio calls only)")
def _ct(quick: bool) -> Prepared:
    """One computed-torque step: the validated state, terms, reference, law, LU with its
    condition number."""
    r, ctrl = robot(), controller()
    step = step_call(ctrl)
    args = [(0.1 * i, q, nu) for i, (q, nu, _) in enumerate(states(quick))]

    def check() -> list[Check]:
        t, q, nu = args[1]
        ops = paper.operational_space(r, q, nu)
        task = paper.task(r, q, nu)
        xd, xd_dot, xd_ddot = ctrl.trajectory(t)
        xdot = task.J @ nu
        command = xd_ddot - 4 * (xdot - xd_dot) - 4 * (task.x - xd)
        return [Check("eq. (10) via H~, C~, G~", step(t, q, nu),
                      task.J.T @ (ops.H @ command + ops.C @ xdot + ops.G), atol=1e-8)]
    return Prepared(step, args, check)


@REGISTRY.register("wmm/forward dynamics (reduced)",
                   baseline="floor/forward dynamics (Pinocchio calls only)")
def _fd(quick: bool) -> Prepared:
    """The model plant's nudot = Hbar^-1 (tau - Cbar nu - Gbar) (Cholesky), v = S nu given."""
    r = robot()
    plant = ModelPlant(r)
    args = [(q, nu, tau, r.S_matrix.dot(nu)) for q, nu, tau in states(quick)]

    def check() -> list[Check]:
        q, nu, tau, v = args[0]
        dyn = paper.reduced_dynamics(r, q, nu)
        return [Check("Hbar nudot + Cbar nu + Gbar = tau",
                      dyn.H @ plant.acceleration(q, nu, tau, v) + dyn.C @ nu + dyn.G, tau)]
    return Prepared(plant.acceleration, args, check)


@REGISTRY.register("wmm/RK4 step (4 evaluations, manifold chart)")
def _rk4(quick: bool) -> Prepared:
    """One RK4 step of the plant with a held torque (zero-order hold)."""
    r = robot()
    plant = ModelPlant(r)
    args = states(quick)

    def call(q: np.ndarray, nu: np.ndarray, tau: np.ndarray) -> None:
        plant.reset(q, nu)
        plant.step(tau, 1e-3)

    def check() -> list[Check]:
        q, nu, tau = args[0]
        reference = wmm.simulate(r, lambda t, q, nu: tau, q, nu, 1e-3, 1e-3, mode="solve_ivp")
        call(q, nu, tau)
        return [Check("one step vs solve_ivp", np.concatenate((plant.q, plant.nu)),
                      np.concatenate((reference.q_pin[-1], reference.nu[-1])), atol=1e-10)]
    return Prepared(call, args, check)


@REGISTRY.register("run/paper scenario 40 s, 1 kHz (seconds x 1e6)")
def _run(quick: bool) -> Prepared:
    """The whole paper run on the Python loop: ZOH at 1 kHz, RK4, no plots (quick: 0.4 s)."""
    r = robot()
    ctrl = TaskSpaceComputedTorque(r, wmm.trajectories.paper_line())
    q0 = paper.q_from_paper(r, PAPER_QP0)
    duration = 0.4 if quick else 40.0

    def call() -> None:
        wmm.simulate(r, ctrl, q0, np.zeros(5), duration, 1e-3, backend="python")

    def check() -> list[Check]:
        """The recorded x against eq. (4) on the recorded paper coordinates."""
        result = wmm.simulate(r, ctrl, q0, np.zeros(5), 0.4, 1e-3, backend="python")
        p = wmm.PaperParameters()
        x, y, phi, t1, t2, t3 = result.q[-1]
        reach = p.l2 * np.cos(t2) + p.l3 * np.cos(t2 + t3)
        eq4 = [x + reach * np.cos(phi + t1), y + reach * np.sin(phi + t1),
               p.l1 + p.l2 * np.sin(t2) + p.l3 * np.sin(t2 + t3), x, y]
        return [Check("x is eq. (4) of the recorded qp", result.x[-1], np.array(eq4),
                      atol=1e-12)]
    return Prepared(call, [()], check, repeat_once=True, rounds=5)

