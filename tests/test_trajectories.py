from __future__ import annotations

import numpy as np
import pytest

import wmm
from wmm import trajectories
from wmm.trajectories import evaluate

ALL = [trajectories.paper_line(), trajectories.circle(), trajectories.figure_eight(),
       trajectories.circle(radius=2.0, speed=0.5, offset=0.3, height=0.7, start=(1.0, -1.0)),
       trajectories.figure_eight(half_length=0.5, period=17.0, bob=0.2),
       trajectories.PaperLine(speed=0.3, ee_x=0.5, ramp=7.0),
       trajectories.Circle(radius=1.2, offset=-0.2, lead=0.4, ramp=6.0, height=0.8)]


@pytest.mark.parametrize("traj", ALL, ids=lambda t: type(t).__name__)
def test_derivatives_against_finite_differences(traj):
    h = 1e-5
    for t in np.linspace(0.0, 40.0, 17):
        xd, xd_dot, xd_ddot = traj(t)
        plus, minus = traj(t + h), traj(t - h)
        np.testing.assert_allclose((plus[0] - minus[0]) / (2 * h), xd_dot, atol=1e-9)
        np.testing.assert_allclose((plus[1] - minus[1]) / (2 * h), xd_ddot, atol=1e-9)
        assert xd.shape == xd_dot.shape == xd_ddot.shape == (5,)


def test_paper_line_is_eq_16():
    for t in (0.0, 3.3, 40.0):
        xd, xd_dot, xd_ddot = trajectories.paper_line()(t)
        np.testing.assert_array_equal(xd, [0.2 * t, 1.0, 0.5, 0.2 * t, 0.5])
        np.testing.assert_array_equal(xd_dot, [0.2, 0.0, 0.0, 0.2, 0.0])
        np.testing.assert_array_equal(xd_ddot, 0.0)


def test_circle_geometry():
    c = trajectories.circle()
    centre = np.array([0.0, 2.0])
    for t in np.linspace(0, 40, 9):
        xd, xd_dot, _ = c(t)
        assert np.linalg.norm(xd[3:] - centre) == pytest.approx(1.5)
        assert np.linalg.norm(xd[:2] - centre) == pytest.approx(1.0)
        assert np.linalg.norm(xd_dot[3:]) == pytest.approx(0.2)
        assert xd[2] == 0.5
    np.testing.assert_allclose(c(0.0)[0], [0.0, 1.0, 0.5, 0.0, 0.5], atol=1e-15)


def test_figure_eight_is_closed_and_crosses_itself():
    f = trajectories.figure_eight()
    np.testing.assert_allclose(f(0.0)[0], f(40.0)[0], atol=1e-12)
    np.testing.assert_allclose(f(0.0)[0][3:], f(20.0)[0][3:], atol=1e-12)  # the crossing
    assert not np.allclose(f(0.0)[1], f(20.0)[1])


def test_evaluate_names_what_is_wrong():
    with pytest.raises(wmm.InvalidArgumentError, match=r"xd_dot has shape \(4,\)"):
        evaluate(lambda t: (np.zeros(5), np.zeros(4), np.zeros(5)), 1.5)
    with pytest.raises(wmm.InvalidArgumentError, match="returned 2 items"):
        evaluate(lambda t: (np.zeros(5), np.zeros(5)), 0.0)
    with pytest.raises(wmm.InvalidArgumentError, match="xd is not finite"):
        evaluate(lambda t: (np.full(5, np.nan), np.zeros(5), np.zeros(5)), 0.0)
    with pytest.raises(wmm.InvalidArgumentError, match="traj\\(t\\)"):
        evaluate(lambda: None, 0.0)


@pytest.mark.parametrize("kwargs", [dict(radius=0.0), dict(speed=-1.0), dict(offset=2.0),
                                    dict(ramp=-1.0)])
def test_bad_circle(kwargs):
    with pytest.raises(wmm.InvalidArgumentError, match="Circle"):
        trajectories.circle(**kwargs)
