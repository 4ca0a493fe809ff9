"""Every built-in law at its defaults, on both plants and on both robots' lines.

Each run lasts 8 s from the scenario's initial error; the bound is on the largest error over
its last 2 s, three times what the run reaches here (observed in the table). The paper's
line starts 1.9 m off its reference and its Kp = Kd = 4 loop decays as (1 + 2t) e^{-2t}, so
after 6 s the error is still ~1.5e-4 m: these bounds prove that every law completes and
converges on each plant, not the floor each law reaches (tests/test_simulation.py has that).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

import wmm
from controllers.adaptive import physical_payload

DURATION, WINDOW = 8.0, 6.0

#: The largest |e| [m] over t in [6, 8] s, observed per (scenario, plant, law).
OBSERVED = {
    ("paper-line", "model"): {"computed-torque": 1.45e-4, "pd-gravity": 4.4e-4,
                              "resolved-rate": 7.9e-5, "integral": 1.54e-4,
                              "observer": 1.45e-4, "adaptive": 1.45e-4, "qp": 1.45e-4},
    ("paper-line", "mujoco"): {"computed-torque": 3.1e-4, "pd-gravity": 5.2e-4,
                               "resolved-rate": 8.1e-5, "integral": 1.65e-4,
                               "observer": 8.2e-5, "adaptive": 6.4e-3, "qp": 3.1e-4},
    ("tiago-line", "model"): {"computed-torque": 1.3e-6, "pd-gravity": 1.7e-4,
                              "resolved-rate": 7.7e-6, "integral": 3.8e-6,
                              "observer": 1.3e-6, "adaptive": 1.3e-6, "qp": 1.3e-6},
    ("tiago-line", "mujoco"): {"computed-torque": 4.6e-6, "pd-gravity": 1.7e-4,
                               "resolved-rate": 8.1e-6, "integral": 3.4e-6,
                               "observer": 1.2e-6, "adaptive": 1.4e-5, "qp": 4.6e-6},
}
CASES = [(scenario, plant, law) for (scenario, plant), laws in OBSERVED.items()
         for law in laws]


@pytest.fixture(scope="module")
def setups():
    return {name: wmm.scenarios.get(name).setup() for name in ("paper-line", "tiago-line")}


def test_the_matrix_covers_every_built_in_law():
    from wmm import registry

    for key, laws in OBSERVED.items():
        assert set(laws) == set(registry.names("controllers")), key


@pytest.mark.parametrize(("scenario", "plant", "law"), CASES)
def test_every_law_completes_and_tracks_on_both_plants(setups, scenario, plant, law):
    result = wmm.scenarios.get(scenario).run(law, plant=plant, duration=DURATION,
                                             setup=setups[scenario])
    assert result.status == "completed", result.meta.get("cause")
    late = np.abs(result.error[result.t >= WINDOW])
    assert np.isfinite(late).all()
    assert late.max() < 3.0 * OBSERVED[scenario, plant][law]


def _nearest_by_slsqp(theta: np.ndarray, radius: float) -> np.ndarray:
    """The nearest ``[m, m c]`` with ``|m c| <= r m`` by SLSQP (the independent reference)."""
    cone = {"type": "ineq", "fun": lambda x: radius * x[0] - np.linalg.norm(x[1:])}
    start = np.concatenate(([abs(theta[0]) + 1.0], np.zeros(3)))
    found = minimize(lambda x: np.sum((x - theta) ** 2), start, constraints=[cone],
                     method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
    return found.x


def test_the_payload_projection_is_the_nearest_physical_payload():
    """Against SLSQP on the cone, for points inside, outside and in the polar cone."""
    rng = np.random.default_rng(7)
    radius = 0.5
    for _ in range(40):
        theta = rng.normal(size=4) * np.array([1.0, 1.0, 1.0, 1.0])
        projected = physical_payload(theta, radius)
        assert np.linalg.norm(projected[1:]) <= radius * projected[0] + 1e-12
        np.testing.assert_allclose(physical_payload(projected, radius), projected, atol=1e-14)
        reference = _nearest_by_slsqp(theta, radius)
        # SLSQP ends up to ~3e-7 outside the cone (and so that much nearer): the projection
        # is no farther than SLSQP's point brought inside (its moment shortened to r m)
        mass = max(reference[0], 0.0)
        moment = reference[1:] * min(1.0, radius * mass / max(np.linalg.norm(reference[1:]),
                                                              1e-300))
        inside = np.concatenate(([mass], moment))
        assert np.linalg.norm(inside[1:]) <= radius * inside[0] * (1 + 1e-15)
        assert np.linalg.norm(projected - theta) <= np.linalg.norm(inside - theta) + 1e-14
        np.testing.assert_allclose(projected, reference, atol=1e-4)
    inside = np.array([2.0, 0.1, 0.2, -0.3])
    np.testing.assert_array_equal(physical_payload(inside, radius), inside)
    np.testing.assert_array_equal(physical_payload(np.array([-1.0, 0.1, 0.0, 0.0]), radius),
                                  np.zeros(4))


def test_the_adaptive_law_refuses_a_non_positive_max_offset():
    from controllers import CONTROLLERS

    robot = wmm.paper_robot()
    with pytest.raises(wmm.InvalidArgumentError, match="max_offset"):
        CONTROLLERS["adaptive"](robot, wmm.trajectories.PaperLine(), max_offset=0.0)
