from __future__ import annotations

import numpy as np
import pytest

import wmm


@pytest.fixture(scope="session")
def robot() -> wmm.MobileManipulator:
    return wmm.paper_robot()


@pytest.fixture(scope="session")
def closed_form():
    import closed_form as cf

    return cf.derive()


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


def random_paper_state(rng: np.random.Generator, regular: bool = True):
    """A random (qp, nu); with regular=True the arm keeps away from its singularities."""
    qp = rng.uniform(-np.pi, np.pi, 6)
    qp[:2] = rng.uniform(-3.0, 3.0, 2)
    if regular:
        qp[4] = rng.uniform(-1.2, 1.2)
        qp[5] = rng.choice([-1.0, 1.0]) * rng.uniform(0.4, 2.5)
    nu = rng.uniform(-3.0, 3.0, 5)
    return qp, nu
