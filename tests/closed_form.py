"""An independent closed-form model of the paper's robot, derived with sympy.

Written from the paper (eq. 4) and docs/model.md alone, in the paper's coordinates
qp = [x_C, y_C, phi, theta1, theta2, theta3]; nothing here calls Pinocchio or wmm's
kinematics. The Lagrangian of the free system gives M(qp) and the velocity-plus-gravity
term h(qp, qpdot); the no-slip null space of docs/model.md gives the reduced model

    Hbar = S^T M S,    Cbar nu + Gbar = S^T (M Sdot nu + h(qp, S nu)).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
import sympy as sp

from wmm.model.params import PaperParameters


class ClosedForm(NamedTuple):
    mass: object  # M(qp) -> (6, 6)
    bias: object  # h(qp, qpdot) -> (6,)
    task: object  # x(qp) -> (5,)
    task_jac: object  # dx/dqp (qp) -> (5, 6)
    task_curv: object  # (d/dqp (dx/dqp qpdot)) qpdot -> (5,)
    params: PaperParameters


def _lagrangian(p: PaperParameters, links: int):
    """Symbols, M, h, the task and its derivatives of the free system (no constraint)."""
    n = 3 + links
    q = sp.symbols(f"x y phi th1:{links + 1}", real=True)
    qd = sp.symbols(f"xd yd phid thd1:{links + 1}", real=True)
    x, y, phi = q[:3]
    psi = phi + q[3]
    psid = qd[2] + qd[3]
    ez = sp.Matrix([0, 0, 1])

    def time_derivative(expr):
        return sp.Matrix(expr).jacobian(q) * sp.Matrix(qd)

    def direction(pitch):
        return sp.Matrix([sp.cos(pitch) * sp.cos(psi), sp.cos(pitch) * sp.sin(psi),
                          sp.sin(pitch)])

    # Joint axes of the pitch links (about -y of the yawed frame) in the world.
    pitch_axis = sp.Matrix([sp.sin(psi), -sp.cos(psi), 0])

    kinetic = sp.Rational(1, 2) * (p.m0 + p.m1) * (qd[0] ** 2 + qd[1] ** 2)
    kinetic += sp.Rational(1, 2) * p.j0 * qd[2] ** 2 + sp.Rational(1, 2) * p.j1 * psid ** 2
    potential = p.gravity * p.m1 * p.r1

    joint = sp.Matrix([x, y, 0]) + p.l1 * ez  # joint 2, l1 above C
    pitch, pitch_rate = 0, 0
    for k in range(2, links + 1):
        length, com, mass, inertia = ((p.l2, p.r2, p.m2, p.j2) if k == 2
                                      else (p.l3, p.r3, p.m3, p.j3))
        pitch += q[k + 2]
        pitch_rate += qd[k + 2]
        axis = direction(pitch)
        velocity = time_derivative(joint + com * axis)
        omega = psid * ez + pitch_rate * pitch_axis
        along = (omega.T * axis)[0]
        kinetic += sp.Rational(1, 2) * mass * (velocity.T * velocity)[0]
        kinetic += sp.Rational(1, 2) * inertia * ((omega.T * omega)[0] - along ** 2)
        potential += p.gravity * mass * (joint + com * axis)[2]
        joint = joint + length * axis
    effector = joint

    M = sp.hessian(kinetic, qd)
    Mqd = M * sp.Matrix(qd)
    h = Mqd.jacobian(q) * sp.Matrix(qd) - sp.Matrix([kinetic]).jacobian(q).T
    h += sp.Matrix([potential]).jacobian(q).T

    task = sp.Matrix([effector[0], effector[1], effector[2], x, y])
    task_jac = task.jacobian(q)
    task_curv = (task_jac * sp.Matrix(qd)).jacobian(q) * sp.Matrix(qd)
    assert len(q) == n
    return q, qd, M, h, task, task_jac, task_curv


def _fn(expr, args):
    """Lambdify with CSE to scalar ``math`` code that builds one numpy array at the end."""
    scalar = sp.lambdify(args, expr, modules=[{"ImmutableDenseMatrix": np.array}, "math"],
                         cse=True)

    def evaluate(*values):
        return scalar(*(v.tolist() if isinstance(v, np.ndarray) else v for v in values))
    return evaluate


@functools.lru_cache(maxsize=8)
def derive(params: PaperParameters | None = None, links: int = 3) -> ClosedForm:
    """Derive the model; ``links > 3`` repeats link 3 (the chains of the scaling benchmark)."""
    p = params if params is not None else PaperParameters()
    q, qd, M, h, task, task_jac, task_curv = _lagrangian(p, links)
    return ClosedForm(mass=_fn(M, [q]), bias=_fn(h, [q, qd]), task=_fn(task, [q]),
                      task_jac=_fn(task_jac, [q]), task_curv=_fn(task_curv, [q, qd]), params=p)


class ReducedClosedForm(NamedTuple):
    hbar: object  # Hbar(qp) -> (n, n)
    h: object  # Cbar nu + Gbar (qp, nu) -> (n,)
    jacobian: object  # J(qp) -> (5, n)
    drift: object  # Jdot nu (qp, nu) -> (5,)
    task: object  # x(qp) -> (5,)
    fused: object  # (qp, nu) -> [Hbar, h, J, Jdot nu, x]: one function, one CSE over all


@functools.lru_cache(maxsize=8)
def derive_reduced(params: PaperParameters | None = None, links: int = 3) -> ReducedClosedForm:
    """The reduced model with S of docs/model.md substituted symbolically, then CSE-lambdified:
    Hbar, Cbar nu + Gbar, J and Jdot nu as single closed-form expressions, each alone and all
    fused into one function whose common subexpressions are shared (the strongest closed form
    of a control step)."""
    p = params if params is not None else PaperParameters()
    q, qd, M, h, task, task_jac, task_curv = _lagrangian(p, links)
    nu = sp.symbols(f"nu1:{links + 3}", real=True)
    k = p.r / (2 * p.b)
    c, s_ = sp.cos(q[2]), sp.sin(q[2])
    S = sp.zeros(len(q), len(nu))
    S[0, 0], S[0, 1] = p.r / 2 * c - p.d * k * s_, p.r / 2 * c + p.d * k * s_
    S[1, 0], S[1, 1] = p.r / 2 * s_ + p.d * k * c, p.r / 2 * s_ - p.d * k * c
    S[2, 0], S[2, 1] = k, -k
    for i in range(links):
        S[3 + i, 2 + i] = 1
    nu_vec = sp.Matrix(nu)
    qd_of_nu = dict(zip(qd, S * nu_vec, strict=True))
    S_dot = S.diff(q[2]) * (k * (nu[0] - nu[1]))
    hbar = S.T * M * S
    h_reduced = S.T * (M * S_dot * nu_vec + h.subs(qd_of_nu))
    drift = task_curv.subs(qd_of_nu) + task_jac * S_dot * nu_vec
    jacobian = task_jac * S
    return ReducedClosedForm(hbar=_fn(hbar, [q]), h=_fn(h_reduced, [q, nu]),
                             jacobian=_fn(jacobian, [q]), drift=_fn(drift, [q, nu]),
                             task=_fn(task, [q]),
                             fused=_fn([hbar, h_reduced, jacobian, drift, task], [q, nu]))


def S_paper(params: PaperParameters, qp: np.ndarray) -> np.ndarray:
    """docs/model.md's null space in paper coordinates: qpdot = S nu."""
    r, b, d = params.r, params.b, params.d
    k = r / (2 * b)
    c, s = np.cos(qp[2]), np.sin(qp[2])
    joints = qp.size - 3
    S = np.zeros((3 + joints, 2 + joints))
    S[0, :2] = (r / 2) * c - d * k * s, (r / 2) * c + d * k * s
    S[1, :2] = (r / 2) * s + d * k * c, (r / 2) * s - d * k * c
    S[2, :2] = k, -k
    S[3:, 2:] = np.eye(joints)
    return S


def S_paper_dot(params: PaperParameters, qp: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Time derivative of S_paper along qpdot = S nu (only phi enters S)."""
    r, b, d = params.r, params.b, params.d
    k = r / (2 * b)
    phid = k * (nu[0] - nu[1])
    c, s = np.cos(qp[2]), np.sin(qp[2])
    dS = np.zeros((qp.size, qp.size - 1))
    dS[0, :2] = -(r / 2) * s - d * k * c, -(r / 2) * s + d * k * c
    dS[1, :2] = (r / 2) * c - d * k * s, (r / 2) * c + d * k * s
    return dS * phid


class Reference(NamedTuple):
    Hbar: np.ndarray
    h: np.ndarray  # Cbar nu + Gbar
    x: np.ndarray
    J: np.ndarray
    Jdot_nu: np.ndarray


def reference(model: ClosedForm, qp: np.ndarray, nu: np.ndarray) -> Reference:
    """The reduced terms of the closed-form model at (qp, nu)."""
    S = S_paper(model.params, qp)
    dS = S_paper_dot(model.params, qp, nu)
    qpd = S @ nu
    M = np.asarray(model.mass(qp), dtype=float)
    h = np.asarray(model.bias(qp, qpd), dtype=float).ravel()
    Jx = np.asarray(model.task_jac(qp), dtype=float)
    curv = np.asarray(model.task_curv(qp, qpd), dtype=float).ravel()
    return Reference(
        Hbar=S.T @ M @ S,
        h=S.T @ (M @ dS @ nu + h),
        x=np.asarray(model.task(qp), dtype=float).ravel(),
        J=Jx @ S,
        Jdot_nu=curv + Jx @ dS @ nu,
    )


def reduced_reference(model: ReducedClosedForm, qp: np.ndarray, nu: np.ndarray) -> Reference:
    """The reduced terms at (qp, nu) from the symbolically reduced model, in one fused call."""
    hbar, h, J, drift, x = model.fused(qp, nu)
    return Reference(Hbar=hbar, h=h.ravel(), x=x.ravel(), J=J, Jdot_nu=drift.ravel())
