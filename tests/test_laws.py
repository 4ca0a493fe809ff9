"""The laws' loop margins (docs/laws.md) against a simulation of the delayed linear loop."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from controllers.margins import loop_transfer, margins

LAWS = {"computed torque (Kp = Kd = 4)": (4.0, 4.0, 0.0), "integral (Ki = 5)": (4.0, 4.0, 5.0),
        "observer (K_O = 20)": (4.0, 4.0, 20.0)}
HOLD = 5e-4  # half of the 1 ms period: the zero-order hold's delay


def delayed_loop(kp, kd, ki, delay, h=2e-4, duration=60.0) -> float:
    """Simulate eddot = u(t - delay) under the law, from e = 1; return max |e| over the last
    10 s. The law in its expanded form: u = -(Kd + Ki) edot - (Kp + Kd Ki) e - Kp Ki int e."""
    n, lag = int(duration / h), round(delay / h)
    e, e_dot, z = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
    e[0] = 1.0
    for k in range(n):
        j = max(0, k - lag)
        u = -(kd + ki) * e_dot[j] - (kp + kd * ki) * e[j] - kp * ki * z[j]
        e_dot[k + 1] = e_dot[k] + h * u
        e[k + 1] = e[k] + h * e_dot[k + 1]
        z[k + 1] = z[k] + h * e[k + 1]
    return float(np.abs(e[-int(10.0 / h):]).max())


@pytest.mark.parametrize("law", list(LAWS))
def test_the_delay_margin_separates_stable_from_unstable(law):
    found = margins(*LAWS[law], delay=HOLD)
    assert delayed_loop(*LAWS[law], HOLD + 0.9 * found.delay_margin) < 1e-3
    assert delayed_loop(*LAWS[law], HOLD + 1.1 * found.delay_margin) > 10.0


@pytest.mark.parametrize("law", list(LAWS))
def test_margins_are_those_the_documentation_states(law):
    found = margins(*LAWS[law], delay=HOLD)
    # Crossover: |L| = 1; phase margin and gain margin read off L itself.
    assert abs(loop_transfer(found.crossover, *LAWS[law])) == pytest.approx(1.0, rel=1e-12)
    phase = math.degrees(np.angle(loop_transfer(found.crossover, *LAWS[law], delay=HOLD)))
    assert (phase + 180.0) % 360.0 == pytest.approx(found.phase_margin, abs=1e-9)
    assert 1 / abs(loop_transfer(found.phase_crossover, *LAWS[law], delay=HOLD)) == \
        pytest.approx(found.gain_margin)
    row = next(line for line in (Path(__file__).parent.parent / "docs" / "laws.md").read_text()
               .splitlines() if line.startswith(f"| {law} |"))
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    assert float(cells[1]) == pytest.approx(found.crossover, rel=5e-3)
    assert float(cells[2]) == pytest.approx(found.phase_margin, abs=0.05)
    assert float(cells[3]) == pytest.approx(found.delay_margin, rel=5e-3)
    assert float(cells[4].split()[0]) == pytest.approx(found.gain_margin, rel=5e-3)


def test_computed_torque_margins_without_delay_in_closed_form():
    """L = (Kd s + Kp) / s^2: |L(j w)| = 1 at w^2 = (Kd^2 + sqrt(Kd^4 + 4 Kp^2)) / 2, the phase
    margin is atan(Kd w / Kp), and with no delay no gain crosses -180 deg."""
    for kp, kd in ((4.0, 4.0), (9.0, 6.0), (1.0, 0.5)):
        w = math.sqrt((kd ** 2 + math.sqrt(kd ** 4 + 4 * kp ** 2)) / 2)
        m = margins(kp, kd)  # ki = 0, delay = 0 by default
        assert m.crossover == pytest.approx(w, rel=1e-12)
        assert m.phase_margin == pytest.approx(math.degrees(math.atan(kd * w / kp)), rel=1e-12)
        assert m.delay_margin == pytest.approx(math.atan(kd * w / kp) / w, rel=1e-12)
        assert m.gain_margin == m.phase_crossover == math.inf
        assert abs(loop_transfer(np.array([w]), kp, kd)[0]) == pytest.approx(1.0, rel=1e-12)
    # with a delay T the phase crosses -180 deg where atan(Kd w / Kp) = w T, and the gain
    # margin is 1 / |L| there
    kp, kd, delay = 4.0, 4.0, 0.05
    m = margins(kp, kd, delay=delay)
    w180 = m.phase_crossover
    assert math.atan(kd * w180 / kp) == pytest.approx(w180 * delay, rel=1e-9)
    assert m.gain_margin == pytest.approx(w180 ** 2 / math.hypot(kd * w180, kp), rel=1e-9)
    assert m.delay_margin == pytest.approx(margins(kp, kd).delay_margin - delay, rel=1e-12)


def test_the_loop_transfers_by_hand():
    """At w = 1 rad/s: L_CT = (Kd j + Kp) / j^2, no delay unless asked; L_I's numerator adds
    Ki; a delay T turns the phase by -w T and keeps the gain."""
    assert loop_transfer(1.0, 4.0, 4.0) == pytest.approx((4j + 4) / -1)
    assert loop_transfer(1.0, 4.0, 4.0, 5.0) == pytest.approx((9 * -1 + 24j + 20) / -1j)
    delayed = loop_transfer(1.0, 4.0, 4.0, delay=0.25)
    assert delayed == pytest.approx((4j + 4) / -1 * np.exp(-0.25j))


def test_the_integral_loop_transfer_with_a_unit_integral_gain():
    """Ki = 1 at w = 2: L_I = ((Kd + Ki) s^2 + (Kp + Kd Ki) s + Kp Ki) / s^3, not computed
    torque's."""
    s = 2j
    assert loop_transfer(2.0, 4.0, 4.0, 1.0) == pytest.approx(
        (5 * s * s + 8 * s + 4) / s ** 3, rel=1e-14)
