"""TIAGo from example-robot-data through the generic model: drive derived from the URDF,
redundancy resolved with the dynamically consistent inverse and a posture in the null space."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner
from conftest import shared
from test_simulation import departure

import wmm
from controllers import TaskSpaceComputedTorque
from wmm import paper
from wmm.cli import main
from wmm.io.limit_report import limit_usage
from wmm.model.robots import example_robot_data_share, tiago


@pytest.fixture(scope=shared("module"))
def robot():
    return tiago()


def test_tiago_is_read_from_the_installed_distribution(robot):
    assert robot.nu_size == 10
    assert robot.wheel_radius == (0.0985, 0.0985)  # the wheels' collision cylinders
    assert robot.half_track == pytest.approx(0.2022)
    names = list(robot.model.names)
    assert "head_1_joint" not in names and "torso_lift_joint" in names
    assert (example_robot_data_share() / "example-robot-data" / "robots").is_dir()
    hand = tiago(hand=True)
    assert hand.nu_size == 10 and not any(n.startswith("hand_") for n in hand.model.names)

    from wmm.cli.views import load_robot

    for loaded in (hand, robot):  # the robot a result records is the one animate shows
        assert load_robot(loaded.name).name == loaded.name


def test_a_missing_example_robot_data_is_named(monkeypatch):
    from importlib import metadata

    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "distribution", missing)
    with pytest.raises(wmm.RobotDescriptionError, match="example-robot-data: the package is not"):
        tiago()


def test_the_derived_S_satisfies_every_rolling_constraint(robot, rng):
    model, data = robot.model, robot.model.createData()
    for _ in range(20):
        q = pin.randomConfiguration(model, -2 * np.ones(robot.nq), 2 * np.ones(robot.nq))
        nu = rng.uniform(-3, 3, robot.nu_size)
        np.testing.assert_allclose(robot.A(q) @ robot.S(q), 0.0, atol=1e-12)
        pin.forwardKinematics(model, data, q, robot.S() @ nu)
        for name, radius in zip(("wheel_left_joint", "wheel_right_joint"), robot.wheel_radius,
                                strict=True):
            j = model.getJointId(name)
            rotation = data.oMi[j].rotation
            contact = rotation @ data.v[j].linear + np.cross(rotation @ data.v[j].angular,
                                                             [0.0, 0.0, -radius])
            np.testing.assert_allclose(contact[:2], 0.0, atol=1e-12)


def test_reduced_dynamics_against_rnea_on_the_full_model(robot, rng):
    """S^T rnea(q, S nu, S nudot) = Hbar nudot + Cbar nu + Gbar (Sdot = 0)."""
    S = robot.S()
    for _ in range(20):
        q = pin.randomConfiguration(robot.model, -2 * np.ones(robot.nq), 2 * np.ones(robot.nq))
        nu, nudot = rng.uniform(-2, 2, robot.nu_size), rng.uniform(-2, 2, robot.nu_size)
        dyn = paper.reduced_dynamics(robot, q, nu)
        expected = S.T @ pin.rnea(robot.model, robot.model.createData(), q, S @ nu, S @ nudot)
        np.testing.assert_allclose(dyn.H @ nudot + dyn.C @ nu + dyn.G, expected, atol=1e-9)
        assert np.linalg.eigvalsh(dyn.H).min() > 0


def test_the_tiago_run_follows_the_linear_ode_and_the_posture_stays_out_of_the_task(robot):
    scenario = wmm.scenarios.get("tiago-line")
    setup = scenario.setup(robot)
    traj = setup.trajectory
    posture = scenario.options_for("computed-torque", robot)
    runs = {}
    for name, kwargs in (("damping", {}), ("posture", posture)):
        ctrl = TaskSpaceComputedTorque(robot, traj, **kwargs)
        runs[name] = wmm.simulate(robot, ctrl, setup.q0, setup.nu0, 3.0, 1e-3, mode="continuous")
        assert departure(robot, runs[name], traj).max() < 1e-8
    np.testing.assert_allclose(runs["posture"].error, runs["damping"].error, atol=1e-9)
    assert np.abs(runs["posture"].q[:, 3:] - runs["damping"].q[:, 3:]).max() > 1e-2


@pytest.mark.parametrize("trajectory", ["line", "circle"])
def test_the_tiago_scenario_converges_within_the_urdf_limits(robot, trajectory):
    scenario = wmm.scenarios.get(f"tiago-{trajectory}")
    setup = scenario.setup(robot)
    result = wmm.simulate(robot, scenario.controller(setup=setup), setup.q0, setup.nu0, 15.0,
                          1e-3)
    assert np.abs(result.error[result.t >= 10.0]).max() < 1e-6
    usage = limit_usage(robot, result)
    assert len(usage) == 10 and not any(row.violated for row in usage)
    # A run at ten times those joint rates is flagged.
    fast = wmm.Result(result.t, result.q, 10 * result.nu, result.tau, result.x, result.xd,
                      result.q_pin, result.meta, result.series)
    assert {row.joint for row in limit_usage(robot, fast) if row.violated} >= {"arm_5_joint"}


def test_cli_runs_and_animates_tiago(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["simulate", "--robot", "tiago", "--duration", "0.5",
                                  "--no-progress", "--no-plots", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "arm_7_joint" in result.output and "tiago_no_hand" in result.output
    result = runner.invoke(main, ["animate", str(tmp_path), "--html", str(tmp_path / "t.html"),
                                  "--fps", "10"])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "t.html").read_text()
    assert text.count("fetch(") > 30  # the meshes, inlined
    result = runner.invoke(main, ["simulate", "--robot", "tiago", "--trajectory", "figure-eight"])
    assert result.exit_code == 2 and "no scenario 'tiago-figure-eight'" in result.output


def test_tiago_through_the_public_loader_and_its_errors(tmp_path):
    share = example_robot_data_share()
    path = share / "example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf"
    wheels = ("wheel_left_joint", "wheel_right_joint")
    with pytest.raises(wmm.RobotDescriptionError, match="ee_frame: no frame named 'gripper'"):
        wmm.MobileManipulator.from_urdf(path, ee_frame="gripper", d=0.2, wheels=wheels,
                                        package_dirs=[share])
    # The public form, without package_dirs: the meshes are found beside the URDF.
    robot = wmm.MobileManipulator.from_urdf(
        path, ee_frame="arm_tool_link", wheels=wheels, d=0.2, wheel_radius=None, half_track=None,
        locked_joints={"head_1_joint": 0.0, "head_2_joint": 0.0})
    assert robot.nu_size == 10 and len(robot.visual_model.geometryObjects) > 20
    moved = tmp_path / "tiago.urdf"
    moved.write_text(path.read_text())
    with pytest.raises(wmm.RobotDescriptionError, match="could not be loaded: Mesh package"):
        wmm.MobileManipulator.from_urdf(moved, ee_frame="arm_tool_link", d=0.2, wheels=wheels)
