"""Authoring: the worked example task, the public checker and its messages, partial
orientations, splines through waypoints (Python and native), MuJoCo's XML, data frames."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from test_simulation import analytic_error

import wmm
from wmm.dynamics.state import State
from wmm.tasks import FramePosition, TaskStack, TaskTerms
from wmm.testing import TaskCheckError, check_task, random_states

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _example(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def custom_task():
    return _example("custom_task")


# --------------------------------------------------------------------------- the worked example
def test_the_worked_example_passes_the_checker_and_follows_the_error_ode(custom_task, capsys):
    """Every row of the example's stack, its own task included, follows
    eddot + 4 edot + 4 e = 0 from the recorded start (continuous control, RK4 at 1 kHz)."""
    result = custom_task.main(["--duration", "3"])
    out = capsys.readouterr().out
    assert "check_task: worst discrepancy" in out and "rows: z_E, reach, x_C, y_C" in out
    assert result.completed and result.meta["labels"] == ["z_E", "reach", "x_C", "y_C"]
    expected = analytic_error(result.t, result.error[0], _rate0(result), 4.0, 4.0)
    assert np.abs(result.error[0, 1]) > 0.1  # a real transient on the reach row
    assert np.abs(result.error - expected).max() < 1e-9  # observed 2e-13


def _rate0(result):
    robot = wmm.paper_robot()
    module = _example("custom_task")
    stack = TaskStack([FramePosition(robot.ee_frame, "z", name="E"),
                       module.FrameDistance(robot.ee_frame, robot.c_frame, 0.7),
                       wmm.tasks.PlanarPoint(robot.c_frame, name="C")]).bind(robot,
                                                                             module.reference)
    return stack.compute(State(robot, result.q_pin[0], result.nu[0]), 0.0).error_rate


def test_the_example_task_s_terms_are_its_closed_forms(custom_task, robot):
    """Against an independent computation: e from the frames' positions; J by pinocchio's
    own frame Jacobians times S."""
    import pinocchio as pin

    task = TaskStack([custom_task.FrameDistance(robot.ee_frame, robot.c_frame, 0.7)]).bind(robot)
    data = robot.model.createData()
    for q, nu in random_states(robot, 3, rng=4):
        terms = task.compute(State(robot, q, nu), 0.0)
        pin.framesForwardKinematics(robot.model, data, q)
        pin.computeJointJacobians(robot.model, data, q)
        ids = [robot.model.getFrameId(f) for f in (robot.ee_frame, robot.c_frame)]
        d = data.oMf[ids[0]].translation - data.oMf[ids[1]].translation
        J = [pin.getFrameJacobian(robot.model, data, i, pin.LOCAL_WORLD_ALIGNED)[:3] for i in ids]
        n = d / np.linalg.norm(d)
        np.testing.assert_allclose(terms.error, [np.linalg.norm(d) - 0.7], atol=1e-14)
        np.testing.assert_allclose(terms.jacobian[0], n @ (J[0] - J[1]) @ robot.S_matrix,
                                   atol=1e-14)


# --------------------------------------------------------------------------- the checker
def _broken(custom_task, fault: str):
    class Broken(custom_task.FrameDistance):
        def compute(self, state, t, reference):
            terms = super().compute(state, t, reference)
            if fault == "J":
                J = terms.jacobian.copy()
                J[0, 3] += 1e-3
                return terms._replace(jacobian=J)
            if fault == "edot":
                return terms._replace(error_rate=terms.error_rate * 1.01)
            if fault == "drift":
                return terms._replace(drift=terms.drift - 1e-5)
            if fault == "shape":
                return terms._replace(jacobian=terms.jacobian[:, :-1])
            if fault == "nan":
                return terms._replace(drift=terms.drift * np.nan)
            raise AssertionError(fault)
    return Broken


@pytest.mark.parametrize("fault, message", [
    ("J", r"^check_task: J: row 0 \('reach' of FrameDistance\('ee_link', 'C', 0\.7\)\): "
          r"J\[:, 3\] is .*, finite differences give .*, off by .* \(allowed 1e-07\) at state "
          r"0 \(t = .* s\)$"),
    ("edot", r"^check_task: edot: row 0 \('reach' .*\): edot is .*, finite differences give"),
    ("drift", r"^check_task: drift: row 0 .*: J nudot \+ drift is .* off by 1e-05"),
    ("shape", r"^check_task: jacobian has shape \(1, 4\), expected \(1, 5\) \(1 rows: "
              r"\['reach'\]\) at state 0"),
    ("nan", r"^check_task: row 0 \('reach' .*\): drift is not finite at state 0"),
])
def test_the_checker_names_the_check_the_row_and_the_discrepancy(custom_task, robot, fault,
                                                                 message):
    task = _broken(custom_task, fault)(robot.ee_frame, robot.c_frame, 0.7)
    with pytest.raises(TaskCheckError, match=message) as info:
        check_task(task, robot)
    assert isinstance(info.value, AssertionError) and isinstance(info.value, wmm.WmmError)


def test_the_checker_passes_the_built_in_tasks_and_reports_its_worst(custom_task, robot):
    report = check_task(custom_task.FrameDistance(robot.ee_frame, robot.c_frame, 0.7), robot,
                        rng=np.random.default_rng(3))
    assert report.states == 6 and set(report.worst) == {"edot", "J", "drift"}
    assert 0 < max(report.worst.values()) < 1e-8  # observed 7e-11


def test_the_checker_refuses_bad_arguments(robot):
    with pytest.raises(wmm.InvalidArgumentError, match=r"^check_task: expected h > 0"):
        check_task(FramePosition(robot.ee_frame), robot, wmm.trajectories.paper_line(), h=0.0)
    with pytest.raises(wmm.InvalidArgumentError, match="takes 3 rows from a trajectory"):
        check_task(FramePosition(robot.ee_frame), robot)


def test_a_custom_task_term_class_is_the_contract():
    assert TaskTerms._fields == ("value", "target", "error", "error_rate", "jacobian", "drift")
