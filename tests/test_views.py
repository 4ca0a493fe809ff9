"""Views of a result: the summary statistics, the command line's tables, the joint-limit
report and the plant's lateral-velocity check, each against numbers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wmm
from wmm import paper
from wmm.cli import comparison_table, summary_table
from wmm.io.limit_report import limit_usage, limits_table
from wmm.sim.plants import ModelPlant


def hand_result(robot, error: np.ndarray, t: np.ndarray, bounds=None, tau=None, nu=None,
                q_pin=None) -> wmm.Result:
    n = t.size
    q_pin = np.tile(robot.q_neutral(), (n, 1)) if q_pin is None else q_pin
    nu = np.zeros((n, robot.nu_size)) if nu is None else nu
    tau = np.zeros((n, robot.nu_size)) if tau is None else tau
    stack = wmm.paper.paper_stack(robot)
    meta = {"labels": list(stack.labels), "tasks": stack.describe(),
            "bounds": bounds or {}, "status": "completed"}
    x = np.zeros((n, 5))
    qp = robot.coordinates.paper_from_configurations(q_pin)
    return wmm.Result(t, qp, nu, tau, x + error, x, q_pin,
                      meta, {"error": error})


def test_summary_statistics_by_hand(robot):
    t = np.array([0.0, 1.0, 2.0, 3.0])
    error = np.zeros((4, 5))
    error[:, 0] = [3.0, -4.0, 1.0, -2.0]
    error[:, 4] = [0.0, 0.0, 0.5, -0.25]
    rows = hand_result(robot, error, t, {"E": 2.0, "C": 0.1}).summary(transient=2.0)
    assert rows[0] == ("x_E", 4.0, math.sqrt((9 + 16 + 1 + 4) / 4), 2.0, 2.0, 2.0, "m")
    assert rows[4] == ("y_C", 0.5, math.sqrt((0.25 + 0.0625) / 4), 0.25, 0.5, 0.1, "m")
    late = hand_result(robot, error, t).summary(transient=5.0)
    assert math.isnan(late[0].max_after_transient) and math.isnan(late[0].bound)


def test_the_summary_table_says_within_or_not(robot):
    t = np.array([0.0, 1.0])
    error = np.full((2, 5), 1e-3)
    table = summary_table(hand_result(robot, error, t, {"E": 2e-3, "C": 5e-4}), 0.5)
    lines = {line.split()[0]: line.split()[-1] for line in table.splitlines()[1:]}
    assert lines == {"x_E": "yes", "y_E": "yes", "z_E": "yes", "x_C": "NO", "y_C": "NO"}
    assert "1.000e-03" in table and "2.0e-03" in table
    assert summary_table(hand_result(robot, error, t), 0.5).splitlines()[1].endswith("-")


def test_the_comparison_table_reports_each_task(robot):
    t = np.array([0.0, 1.0, 2.0])
    first = np.zeros((3, 5))
    first[2, 1], first[2, 3] = 0.25, -0.125
    second = np.zeros((3, 5))
    second[1, 0] = 9.0  # before the transient: not counted
    table = comparison_table({"a": hand_result(robot, first, t), "b": hand_result(robot, second,
                                                                                   t)}, 1.5)
    a, b = table.splitlines()[1].split(), table.splitlines()[2].split()
    assert a[:3] == ["a", "2.500e-01", "1.250e-01"] and a[-1] == "completed"
    assert b[:3] == ["b", "0.000e+00", "0.000e+00"]
    assert float(a[3]) == pytest.approx(math.sqrt((0.0625 + 0.015625) / 15), rel=1e-3)
    assert a[4:6] == ["0", "0s"]  # no torque, no motors


def test_the_comparison_table_s_peak_torque_and_saturation_time(robot):
    t = np.array([0.0, 1.0, 2.0])
    tau = np.zeros((3, 5))
    tau[1, 2], tau[2, 4] = -37.5, 12.0
    tau_nan = tau.copy()
    tau_nan[2] = np.nan  # a failed last sample: not counted in the peak
    saturated = hand_result(robot, np.zeros((3, 5)), t, tau=tau)
    saturated.meta["motors"] = {"saturation_time": 0.25}
    table = comparison_table({"a": saturated, "b": hand_result(robot, np.zeros((3, 5)), t,
                                                               tau=tau_nan)}, 1.5)
    a, b = table.splitlines()[1].split(), table.splitlines()[2].split()
    assert table.splitlines()[0].split()[-4:] == ["peak", "tau", "saturated", "status"]
    assert a[4:6] == ["37.5", "0.25s"] and b[4:6] == ["37.5", "0s"]


def test_the_limit_report_by_hand(robot):
    """joint2 at pi/2 of its +-pi range, wheels at half their velocity limit, joint3 at a
    quarter of its effort limit; then each over its limit."""
    n = 3
    q_pin = np.tile(paper.q_from_paper(robot, [0, 0, 0, 0.0, np.pi / 2, 0.3]), (n, 1))
    nu = np.zeros((n, 5))
    nu[1, 0] = 50.0  # wheel_right at 0.5 of 100 rad/s
    tau = np.zeros((n, 5))
    tau[2, 4] = -250.0  # joint3 at 0.25 of 1000 N m
    usage = {row.joint: row for row in limit_usage(robot, hand_result(
        robot, np.zeros((n, 5)), np.arange(n) * 1.0, tau=tau, nu=nu, q_pin=q_pin))}
    assert usage["joint2"].position == pytest.approx(0.5)
    assert usage["wheel_right_joint"].velocity == pytest.approx(0.5)
    assert usage["joint3"].effort == pytest.approx(0.25)
    assert math.isnan(usage["wheel_left_joint"].position)  # continuous
    assert not any(row.violated for row in usage.values())
    nu[1, 0], tau[2, 4] = 150.0, 1200.0
    over = {row.joint: row for row in limit_usage(robot, hand_result(
        robot, np.zeros((n, 5)), np.arange(n) * 1.0, tau=tau, nu=nu, q_pin=q_pin))}
    assert over["wheel_right_joint"].violated and over["joint3"].violated
    assert not over["joint2"].violated
    table = limits_table(list(over.values()))
    assert table.count("VIOLATED") == 2 and "1.200" in table


def test_the_limit_report_edges():
    """Every independent joint, in nu's order; asymmetric, one-sided and missing limits; a
    column of non-finite torques; the table's exact layout."""
    robot = wmm.paper_robot()  # its own model: the limits below are changed
    model = robot.model
    j2 = model.joints[model.getJointId("joint2")]
    j3 = model.joints[model.getJointId("joint3")]
    model.lowerPositionLimit[j2.idx_q], model.upperPositionLimit[j2.idx_q] = 0.0, 2.0
    model.lowerPositionLimit[j3.idx_q] = -np.inf  # one-sided: no position ratio
    model.velocityLimit[j2.idx_v] = np.inf  # no velocity limit
    model.effortLimit[j3.idx_v] = 0.0  # no effort limit
    n = 2
    q_pin = np.tile(paper.q_from_paper(robot, [0, 0, 0, 0.0, 1.5, 0.3]), (n, 1))
    tau = np.ones((n, 5))
    tau[:, 2] = np.nan  # joint1 never had a finite torque
    usage = limit_usage(robot, hand_result(robot, np.zeros((n, 5)), np.arange(n) * 1.0,
                                           tau=tau, q_pin=q_pin))
    order = sorted(list(model.names)[2:], key=lambda name: list(robot.independent_v).index(
        model.joints[model.getJointId(name)].idx_v))
    assert [row.joint for row in usage] == order and len(usage) == robot.nu_size
    by = {row.joint: row for row in usage}
    assert by["joint2"].position == pytest.approx(0.5)  # |1.5 - 1| / 1
    assert math.isnan(by["joint3"].position) and math.isnan(by["joint2"].velocity)
    assert math.isnan(by["joint3"].effort) and math.isnan(by["joint1"].effort)
    table = limits_table([by["joint2"]]).splitlines()
    assert table[0] == (f"{'joint':<20}{'position':>10}{'velocity':>10}{'effort':>10}"
                        "  (1.0 = at the limit)")
    effort = by["joint2"].effort
    assert table[1] == f"{'joint2':<20}{'0.500':>10}{'-':>10}{effort:>10.3f}  "


def test_the_lateral_velocity_check_sees_slip(robot):
    """A plant whose S lets P slide sideways at 0.05 m/s per rad/s of the right wheel: the
    check reports it; the true model's stays at integration error."""
    slipping = ModelPlant(robot)
    S = robot.S_matrix.copy()
    S[1, 0] = 0.05
    slipping.S = S
    q0 = paper.q_from_paper(robot, wmm.scenarios.PAPER_QP0)
    torque = np.array([2.0, 1.0, 0.0, 0.0, 0.0])
    result = wmm.simulate(robot, lambda t, q, nu: torque, q0, np.zeros(5), 0.2, 1e-3,
                          plant=slipping)
    expected = 0.05 * np.abs(result.nu[:, 0]).max()
    assert result.meta["max_lateral_velocity"] == pytest.approx(expected, rel=0.02)
    exact = wmm.simulate(robot, lambda t, q, nu: torque, q0, np.zeros(5), 0.2, 1e-3)
    assert exact.meta["max_lateral_velocity"] < 2e-8  # observed 4.0e-9: RK4's error
