"""Terms of the model against the closed-form Lagrangian, finite differences and identities."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from closed_form import reference
from conftest import random_paper_state

import wmm
from wmm import paper
from wmm.dynamics import terms
from wmm.dynamics.state import State

TOL = 1e-9


def test_reduced_model_and_task_match_the_closed_form_lagrangian(robot, closed_form, rng):
    for _ in range(100):
        qp, nu = random_paper_state(rng, regular=False)
        ref = reference(closed_form, qp, nu)
        q = paper.q_from_paper(robot, qp, wheel_angles=rng.uniform(-3, 3, 2))
        dyn = paper.reduced_dynamics(robot, q, nu)
        task = paper.task(robot, q, nu)
        np.testing.assert_allclose(dyn.H, ref.Hbar, rtol=0, atol=TOL)
        np.testing.assert_allclose(dyn.C @ nu + dyn.G, ref.h, rtol=0, atol=TOL)
        np.testing.assert_allclose(task.x, ref.x, rtol=0, atol=TOL)
        np.testing.assert_allclose(task.J, ref.J, rtol=0, atol=TOL)
        np.testing.assert_allclose(task.Jdot_nu, ref.Jdot_nu, rtol=0, atol=TOL)


def test_gravity_term_alone_matches_the_closed_form(robot, closed_form, rng):
    """With nu = 0 only Gbar is left: checks the split of Cbar nu + Gbar."""
    for _ in range(20):
        qp, _ = random_paper_state(rng)
        dyn = paper.reduced_dynamics(robot, paper.q_from_paper(robot, qp), np.zeros(5))
        np.testing.assert_allclose(dyn.G, reference(closed_form, qp, np.zeros(5)).h, atol=TOL)


def _flow(robot, q, nu, eps):
    v = robot.S() @ nu
    return pin.integrate(robot.model, q, eps * v), pin.integrate(robot.model, q, -eps * v)


def test_J_and_Jdot_nu_against_finite_differences_on_the_manifold(robot, rng):
    eps = 1e-6
    for _ in range(20):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp)
        task = paper.task(robot, q, nu)
        forward, backward = _flow(robot, q, nu, eps)
        tf, tb = paper.task(robot, forward, nu), paper.task(robot, backward, nu)
        np.testing.assert_allclose((tf.x - tb.x) / (2 * eps), task.J @ nu, atol=1e-8)
        np.testing.assert_allclose((tf.J - tb.J) @ nu / (2 * eps), task.Jdot_nu, atol=1e-7)
        Jdot = paper.task_jacobian_derivative(robot, q, nu)
        np.testing.assert_allclose((tf.J - tb.J) / (2 * eps), Jdot, atol=1e-7)
        np.testing.assert_allclose(Jdot @ nu, task.Jdot_nu, atol=1e-12)


def test_each_column_of_J_against_finite_differences(robot, rng):
    """Column by column, along each independent velocity alone."""
    eps = 1e-6
    qp, _ = random_paper_state(rng)
    q = paper.q_from_paper(robot, qp)
    J = paper.task(robot, q, np.zeros(5)).J
    for column in range(5):
        e = np.zeros(5)
        e[column] = 1.0
        forward, backward = _flow(robot, q, e, eps)
        dx = (paper.task(robot, forward, e).x - paper.task(robot, backward, e).x) / (2 * eps)
        np.testing.assert_allclose(dx, J[:, column], atol=1e-8)


def test_Hbar_dot_minus_2_Cbar_is_skew_symmetric(robot, rng):
    eps = 1e-6
    for _ in range(20):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp)
        forward, backward = _flow(robot, q, nu, eps)
        Hdot = (paper.reduced_dynamics(robot, forward, nu).H
                - paper.reduced_dynamics(robot, backward, nu).H) / (2 * eps)
        N = Hdot - 2 * paper.reduced_dynamics(robot, q, nu).C
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-7)
        assert np.abs(N).max() > 1e-3  # not trivially zero


def test_pinocchio_identities(robot, rng):
    model, data = robot.model, robot.model.createData()
    for _ in range(20):
        q = pin.randomConfiguration(model, -3 * np.ones(robot.nq), 3 * np.ones(robot.nq))
        v = rng.uniform(-2, 2, robot.nv)
        full = terms.full_dynamics(robot.model, robot.model.createData(), q, v)
        nle = pin.nonLinearEffects(model, data, q, v).copy()
        np.testing.assert_allclose(nle, full.C @ v + full.G, atol=1e-12)
        np.testing.assert_allclose(pin.rnea(model, data, q, v, np.zeros(robot.nv)), nle,
                                   atol=1e-12)
        np.testing.assert_allclose(full.H, full.H.T, atol=0)
        a = rng.uniform(-1, 1, robot.nv)
        np.testing.assert_allclose(pin.rnea(model, data, q, v, a), full.H @ a + nle, atol=1e-11)
        # The reduced model is the projection of the full one.
        nu = rng.uniform(-2, 2, 5)
        reduced = paper.reduced_dynamics(robot, q, nu)
        nle = pin.nonLinearEffects(model, data, q, robot.S() @ nu)
        np.testing.assert_allclose(reduced.C @ nu + reduced.G, robot.S().T @ nle, atol=1e-12)


def test_reduced_inertia_is_symmetric_positive_definite(robot, rng):
    for _ in range(20):
        qp, nu = random_paper_state(rng, regular=False)
        H = paper.reduced_dynamics(robot, paper.q_from_paper(robot, qp), nu).H
        np.testing.assert_allclose(H, H.T, atol=0)
        assert np.linalg.eigvalsh(H).min() > 1e-4


def test_forward_dynamics_inverts_the_reduced_model(robot, rng):
    qp, nu = random_paper_state(rng)
    q = paper.q_from_paper(robot, qp)
    tau = rng.uniform(-5, 5, 5)
    nudot = paper.forward_dynamics(robot, q, nu, tau)
    dyn = paper.reduced_dynamics(robot, q, nu)
    np.testing.assert_allclose(dyn.H @ nudot + dyn.C @ nu + dyn.G, tau, atol=1e-12)


def test_operational_space_model_reproduces_the_task_acceleration(robot, rng):
    """H~ xddot + C~ xdot + G~ = J^-T tau along the true motion (eq. 9 with J^-1 Jdot)."""
    for _ in range(20):
        qp, nu = random_paper_state(rng)
        q = paper.q_from_paper(robot, qp)
        tau = rng.uniform(-5, 5, 5)
        task = paper.task(robot, q, nu)
        xddot = task.J @ paper.forward_dynamics(robot, q, nu, tau) + task.Jdot_nu
        ops = paper.operational_space(robot, q, nu)
        lhs = ops.H @ xddot + ops.C @ (task.J @ nu) + ops.G
        np.testing.assert_allclose(lhs, np.linalg.solve(task.J.T, tau), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ops.H, ops.H.T, atol=1e-9)
        assert np.linalg.eigvalsh(ops.H).min() > 0


def test_printed_C_tilde_with_the_typo_would_be_wrong(robot, rng):
    """The paper's Jdot^-1 J form differs: the correction is not cosmetic."""
    qp, nu = random_paper_state(rng)
    q = paper.q_from_paper(robot, qp)
    task = paper.task(robot, q, nu)
    reduced = paper.reduced_dynamics(robot, q, nu)
    Jdot = paper.task_jacobian_derivative(robot, q, nu)
    J_inv = np.linalg.inv(task.J)
    typo = J_inv.T @ (reduced.C - reduced.H @ np.linalg.solve(Jdot, task.J)) @ J_inv
    assert np.abs(typo - paper.operational_space(robot, q, nu).C).max() > 1e-3


def test_det_J_is_the_closed_form_product(robot, closed_form, rng):
    """docs/model.md: det J = -(r^2 d / 2b) det(J_arm), J_arm = d(x_E, y_E, z_E)/d(theta)."""
    p = wmm.PaperParameters()
    for _ in range(20):
        qp, nu = random_paper_state(rng, regular=False)
        det = np.linalg.det(paper.task(robot, paper.q_from_paper(robot, qp), nu).J)
        det_arm = np.linalg.det(np.asarray(closed_form.task_jac(qp), dtype=float)[:3, 3:])
        assert det == pytest.approx(-(p.r ** 2 * p.d / (2 * p.b)) * det_arm, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("arm", [(0.3, 0.5, 0.0), (0.3, 0.5, np.pi), (0.2, (np.pi - 2.0) / 2, 2.0)],
                         ids=["stretched", "folded", "wrist-on-yaw-axis"])
def test_J_is_singular_at_the_arm_singularities(robot, arm):
    qp = np.array([0.4, -0.2, 0.7, *arm])
    q = paper.q_from_paper(robot, qp)
    J = paper.task(robot, q, np.zeros(5)).J
    assert abs(np.linalg.det(J)) < 1e-15
    with pytest.raises(wmm.SingularJacobianError) as info:
        paper.operational_space(robot, q, np.zeros(5))
    assert info.value.condition_number > robot.max_condition


def test_J_is_singular_everywhere_when_d_is_zero(rng):
    robot = wmm.paper_robot(wmm.PaperParameters(d=0.0))
    for _ in range(10):
        qp, nu = random_paper_state(rng)
        J = paper.task(robot, paper.q_from_paper(robot, qp), nu).J
        assert abs(np.linalg.det(J)) < 1e-15
        assert np.linalg.matrix_rank(J) == 4
        with pytest.raises(wmm.SingularJacobianError):
            terms.factor_task_jacobian(J, robot.max_condition)


def test_J_is_regular_on_the_paper_scenario(robot):
    p = wmm.PaperParameters()
    qp0 = np.array(wmm.scenarios.PAPER_QP0)
    # Initial state, and the steady state on the line: E 0.5 m left of C and 0.5 m above l1.
    steady_arm = _steady_arm(p)
    for qp in (qp0, np.array([1.0, 0.5, 0.0, *steady_arm])):
        J = paper.task(robot, paper.q_from_paper(robot, qp), np.zeros(5)).J
        assert abs(np.linalg.det(J)) > 1e-6
        factors = terms.factor_task_jacobian(J, robot.max_condition)
        assert np.isfinite(factors.condition_number)


def _steady_arm(p):
    """Inverse kinematics of eq. (4) for E - C = (0, 0.5, 0.5) at heading 0 (elbow up)."""
    horizontal, vertical = 0.5, 0.5 - p.l1
    cos3 = (horizontal ** 2 + vertical ** 2 - p.l2 ** 2 - p.l3 ** 2) / (2 * p.l2 * p.l3)
    t3 = np.arccos(cos3)
    t2 = np.arctan2(vertical, horizontal) - np.arctan2(p.l3 * np.sin(t3), p.l2 + p.l3 * np.cos(t3))
    return np.pi / 2, t2, t3


def test_a_longer_chain_matches_its_closed_form(rng):
    """The model is not hard-wired to three links: 4 links (redundant) against sympy."""
    import closed_form as cf

    chain = wmm.paper_robot(links=4)
    model = cf.derive(links=4)
    for _ in range(10):
        qp = rng.uniform(-2.0, 2.0, chain.paper_size)
        nu = rng.uniform(-2.0, 2.0, chain.nu_size)
        ref = reference(model, qp, nu)
        q = paper.q_from_paper(chain, qp)
        dyn, task = paper.reduced_dynamics(chain, q, nu), paper.task(chain, q, nu)
        np.testing.assert_allclose(dyn.H, ref.Hbar, atol=TOL)
        np.testing.assert_allclose(dyn.C @ nu + dyn.G, ref.h, atol=TOL)
        np.testing.assert_allclose(task.J, ref.J, atol=TOL)
        np.testing.assert_allclose(task.Jdot_nu, ref.Jdot_nu, atol=TOL)


def test_each_term_is_computed_once_per_state_and_read_only(robot, monkeypatch):
    calls = {"crba": 0, "nonLinearEffects": 0, "computeGeneralizedGravity": 0}
    for name in calls:
        original = getattr(pin, name)

        def counted(*args, original=original, name=name):
            calls[name] += 1
            return original(*args)
        monkeypatch.setattr(pin, name, counted)
    state = State(robot, paper.q_from_paper(robot, np.zeros(6)), np.ones(5))
    for _ in range(3):
        H, h, G = terms.mass_matrix(state), terms.bias(state), terms.gravity(state)
        terms.forward_dynamics(state, np.ones(5))
    assert calls == {"crba": 1, "nonLinearEffects": 1, "computeGeneralizedGravity": 1}
    for array in (H, h, G):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    other = State(robot, paper.q_from_paper(robot, [0.0, 0.0, 0.0, 0.0, 1.0, 0.5]), np.zeros(5))
    assert not np.allclose(terms.mass_matrix(other), H)  # a new state: new terms
    assert calls["crba"] == 2


def test_the_plant_s_forward_dynamics_is_the_state_s(robot, rng):
    """terms.reduced_forward_dynamics (no state, the plant's hot path) against the state's."""
    data = robot.model.createData()
    for _ in range(10):
        qp, nu = random_paper_state(rng)
        q, tau = paper.q_from_paper(robot, qp), rng.uniform(-5, 5, 5)
        expected = terms.forward_dynamics(State(robot, q, nu), tau)
        got = terms.reduced_forward_dynamics(robot.model, data, robot.S_matrix,
                                             robot.ST_matrix, q, robot.S_matrix @ nu, tau)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    with pytest.raises(np.linalg.LinAlgError, match="Hbar is not positive definite"):
        zero = np.zeros_like(robot.S_matrix)
        terms.reduced_forward_dynamics(robot.model, data, zero, zero.T.copy(), q,
                                       np.zeros(robot.nv), tau)


def test_factor_task_jacobian_at_its_edges():
    exact = terms.factor_task_jacobian(np.diag([1.0, 1e-2]), 100.0)  # condition exactly 100
    assert exact.condition_number == 100.0
    np.testing.assert_array_equal(exact.solve(np.array([1.0, 1.0])), [1.0, 100.0])
    with pytest.raises(wmm.SingularJacobianError, match="task Jacobian J is singular: "
                       "condition number 100 exceeds the limit 99"):
        terms.factor_task_jacobian(np.diag([1.0, 1e-2]), 99.0)
    with pytest.raises(wmm.SingularJacobianError, match=r"^M is singular: condition number inf"
                       ) as info:
        terms.factor_task_jacobian(np.zeros((3, 3)), 1e8, "M")
    assert info.value.condition_number == np.inf
    with pytest.raises(wmm.SingularJacobianError, match="condition number inf") as info:
        terms.factor_task_jacobian(np.array([[1.0, 2.0], [2.0, 4.0]]), 1e8)
