"""Baselines timed beside wmm: the closed-form (sympy, CSE) model and MuJoCo.

The closed-form model is the test suite's independent Lagrangian (``tests/closed_form.py``),
reduced symbolically through docs/model.md's S and lambdified with common-subexpression
elimination to scalar code: the way the paper's MATLAB model would be written. MuJoCo
compiles the same URDF, with the planar root written as two slide joints and a hinge.
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import numpy as np
from scipy.linalg import lapack

import wmm
from benchmarks.cases import robot, states
from benchmarks.registry import REGISTRY, Check, Prepared
from controllers import TaskSpaceComputedTorque
from wmm import paper
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.model.urdf import paper_urdf

TESTS = Path(__file__).resolve().parent.parent / "tests"


def closed_form_module():
    """Import the tests' closed-form derivation (it lives beside the tests it serves)."""
    if str(TESTS) not in sys.path:
        sys.path.insert(0, str(TESTS))
    import closed_form

    return closed_form


@functools.lru_cache(maxsize=8)
def closed_form_model(links: int = 3):
    """The reduced closed-form model (S substituted symbolically), CSE-lambdified."""
    return closed_form_module().derive_reduced(links=links)


def closed_form_step(model, trajectory, t: float, qp: np.ndarray, nu: np.ndarray,
                     null_damping: float = 2.0) -> np.ndarray:
    """The computed-torque law of docs/model.md (and its redundant form) on closed-form terms."""
    ref = closed_form_module().reduced_reference(model, qp, nu)
    xd, xd_dot, xd_ddot = trajectory(t)
    command = xd_ddot - 4.0 * (ref.J.dot(nu) - xd_dot) - 4.0 * (ref.x - xd) - ref.Jdot_nu
    if ref.J.shape[0] == ref.J.shape[1]:
        return ref.Hbar.dot(lapack.dgesv(ref.J, command)[2]) + ref.h
    tau0 = ref.Hbar.dot(nu) * -null_damping
    H_inv_JT = np.linalg.solve(ref.Hbar, ref.J.T)
    y = np.linalg.solve(ref.J.dot(H_inv_JT), command - H_inv_JT.T.dot(tau0))
    return ref.J.T.dot(y) + ref.h + tau0


def _paper_states(quick: bool):
    r = robot()
    return [(paper.paper_from_q(r, q), nu, q) for q, nu, _ in states(quick)]


@REGISTRY.register("closed-form/control terms (one fused CSE function)",
                   baseline="wmm/control terms (Hbar, h, x, J, Jdot nu)")
def _cf_terms(quick: bool) -> Prepared:
    """Closed-form Hbar, Cbar nu + Gbar, J, Jdot nu and x in one CSE-lambdified function.

    The same five terms as the wmm case it is reported against (ratio: closed form / wmm).
    """
    model = closed_form_model()
    args = _paper_states(quick)

    def check() -> list[Check]:
        qp, nu, q = args[0]
        hbar, h, J, drift, x = model.fused(qp, nu)
        dyn, task = paper.reduced_dynamics(robot(), q, nu), paper.task(robot(), q, nu)
        return [Check("Hbar", hbar, dyn.H), Check("Cbar nu + Gbar", h.ravel(),
                                                  dyn.C @ nu + dyn.G),
                Check("J", J, task.J), Check("Jdot nu", drift.ravel(), task.Jdot_nu),
                Check("x", x.ravel(), task.x)]
    return Prepared(model.fused, [(qp, nu) for qp, nu, _ in args], check)


@REGISTRY.register("closed-form/computed-torque step", baseline="wmm/computed-torque step")
def _cf_step(quick: bool) -> Prepared:
    """The same law on the fused closed-form terms (ratio: closed form / wmm)."""
    model = closed_form_model()
    trajectory = wmm.trajectories.circle()
    args = [(0.1 * i, qp, nu) for i, (qp, nu, _) in enumerate(_paper_states(quick))]

    def call(t: float, qp: np.ndarray, nu: np.ndarray) -> np.ndarray:
        return closed_form_step(model, trajectory, t, qp, nu)

    def check() -> list[Check]:
        t, qp, nu = args[0]
        ctrl = TaskSpaceComputedTorque(robot(), trajectory)
        return [Check("tau", call(t, qp, nu), ctrl(t, paper.q_from_paper(robot(), qp), nu), 1e-8)]
    return Prepared(call, args, check)


# --------------------------------------------------------------------------- MuJoCo
def mujoco_urdf(links: int = 3) -> str:
    """The paper robot's URDF with the planar root as joints MuJoCo can compile.

    The root ``base_link`` hangs from the world through two massless carriages (slide x,
    slide y) and a hinge about z, in this order, so MuJoCo's generalized velocity is
    ``[xdot_P, ydot_P, phidot, ...]`` with the platform velocity in the world frame.
    """
    text = paper_urdf(links=links)
    carriage = '<link name="{n}"/>'
    root = ''.join((
        '<mujoco><compiler discardvisual="true" fusestatic="false" boundmass="1e-9" '
        'boundinertia="1e-12"/></mujoco>',
        '<link name="world"/>', carriage.format(n="carriage_x"), carriage.format(n="carriage_y"),
        '<joint name="slide_x" type="prismatic"><parent link="world"/><child link="carriage_x"/>'
        '<axis xyz="1 0 0"/><limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/></joint>',
        '<joint name="slide_y" type="prismatic"><parent link="carriage_x"/>'
        '<child link="carriage_y"/><axis xyz="0 1 0"/>'
        '<limit lower="-1e3" upper="1e3" effort="1e3" velocity="1e3"/></joint>',
        '<joint name="yaw" type="continuous"><parent link="carriage_y"/><child link="base_link"/>'
        '<axis xyz="0 0 1"/></joint>',
    ))
    # MuJoCo wants positive masses and inertias: the massless wheels and carriages, and the
    # slender links' zero axial inertia, are bounded below (1e-9 kg, 1e-12 kg m^2).
    return text.replace('<robot name="wmm_paper">', '<robot name="wmm_paper">' + root, 1)


@functools.lru_cache(maxsize=1)
def mujoco_model():
    import mujoco

    model = mujoco.MjModel.from_xml_string(mujoco_urdf())
    model.opt.gravity[:] = (0.0, 0.0, -9.81)
    return model


def _mujoco_states(quick: bool):
    """(qpos, qvel) of MuJoCo and the matching Pinocchio (q, v), joint order mapped."""
    r, m = robot(), mujoco_model()
    out = []
    for q, nu, _ in states(quick):
        qp = paper.paper_from_q(r, q)
        v = r.S() @ nu
        phi = qp[2]
        qpos, qvel = np.zeros(m.nq), np.zeros(m.nv)
        qpos[:3] = q[0], q[1], phi
        c, s = np.cos(phi), np.sin(phi)
        qvel[:3] = c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]
        for j in range(2, r.model.njoints):
            name = r.model.names[j]
            joint = m.joint(name)
            pin_joint = r.model.joints[j]
            if pin_joint.nq == 1:
                qpos[joint.qposadr[0]] = q[pin_joint.idx_q]
            else:
                qpos[joint.qposadr[0]] = np.arctan2(q[pin_joint.idx_q + 1], q[pin_joint.idx_q])
            qvel[joint.dofadr[0]] = v[pin_joint.idx_v]
        out.append((qpos, qvel, q, v))
    return out


@REGISTRY.register("mujoco/mass matrix + bias forces",
                   baseline="floor/forward dynamics (Pinocchio calls only)")
def _mujoco(quick: bool) -> Prepared:
    """MuJoCo's M and bias forces alone: kinematics, com, CRB, com velocities, RNE, full M.

    The same work as Pinocchio's crba + nonLinearEffects it is reported against.
    """
    import mujoco

    m = mujoco_model()
    d = mujoco.MjData(m)
    full = np.zeros((m.nv, m.nv))
    args = _mujoco_states(quick)

    def call(qpos: np.ndarray, qvel: np.ndarray, *_: object) -> None:
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, d.qfrc_bias)
        mujoco.mj_fullM(m, d, full)

    def check() -> list[Check]:
        """Gravity and Hbar agree with Pinocchio (MuJoCo's base velocity is world-frame)."""
        qpos, qvel, q, _ = args[0]
        r = robot()
        call(qpos, np.zeros(m.nv))
        gravity_mj = d.qfrc_bias.copy()
        # Pinocchio's v = T qvel: the platform velocity rotated into the platform frame.
        T = np.zeros((r.nv, m.nv))
        phi = qpos[2]
        c, s = np.cos(phi), np.sin(phi)
        T[:2, :2] = [[c, s], [-s, c]]
        T[2, 2] = 1.0
        for j in range(2, r.model.njoints):
            T[r.model.joints[j].idx_v, m.joint(r.model.names[j]).dofadr[0]] = 1.0
        full_pin = terms.full_dynamics(r.model, r.model.createData(), q, np.zeros(r.nv))
        call(qpos, qvel)
        return [Check("G", gravity_mj, T.T @ full_pin.G, 1e-6),
                Check("M", full, T.T @ full_pin.H @ T, 1e-6)]
    return Prepared(call, args, check)


# --------------------------------------------------------------------------- plants
def _hundred_periods(plant, q: np.ndarray, tau: np.ndarray) -> None:
    plant.reset(q, np.zeros(robot().nu_size))
    for _ in range(100):
        plant.step(tau, 1e-3)


def _plant_args(quick: bool):
    """Initial states with the torque that holds the arm against gravity there."""
    r = robot()
    zero = np.zeros(r.nu_size)
    return [(q, terms.gravity(State(r, q, zero))) for q, _, _ in states(quick)[:4 if quick else 16]]


@REGISTRY.register("plant/model: 100 periods of 1 ms (RK4)")
def _model_plant(quick: bool) -> Prepared:
    """The model plant from a reset: 100 RK4 steps of 1 ms with held torques."""
    from wmm.sim.plants import ModelPlant

    plant = ModelPlant(robot())
    return Prepared(lambda q, tau: _hundred_periods(plant, q, tau), _plant_args(quick))


@REGISTRY.register("plant/mujoco: 100 periods of 1 ms (2 substeps)",
                   baseline="plant/model: 100 periods of 1 ms (RK4)")
def _mujoco_plant(quick: bool) -> Prepared:
    """The MuJoCo plant from a reset: 100 control periods (200 mj_step) and its readings."""
    from wmm.sim.plants.mujoco import MuJoCoPlant

    plant = MuJoCoPlant(robot())
    args = _plant_args(quick)

    def check() -> list[Check]:
        """Holding gravity, neither plant moves the arm much in 0.1 s; both agree on it."""
        from wmm.sim.plants import ModelPlant

        q, tau = args[0]
        model = ModelPlant(robot())
        _hundred_periods(model, q, tau)
        _hundred_periods(plant, q, tau)
        return [Check("arm joints after 0.1 s", plant.nu[2:], model.nu[2:], atol=5e-3)]
    return Prepared(lambda q, tau: _hundred_periods(plant, q, tau), args, check)
