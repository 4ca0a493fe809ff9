"""A researcher's own law, scenario and study: laws and scenarios found by name, by
``module:attr`` and through entry points; scenario files; a law's parameters as study axes;
``[zip]``; bad input refused before the first run in one line; a local cluster that closes
quietly.

Every wait is on a process's end; nothing sleeps and nothing is timed.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import wmm
import wmm.studies
from wmm import registry, scenarios
from wmm.cli import main
from wmm.paper import PAPER_QP0
from wmm.scenarios.file import ScenarioFileError
from wmm.studies.spec import SpecError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "wmm-impedance"
WMM = str(Path(sys.executable).with_name("wmm"))
DEADLINE = 600.0  # [s] for a child process, on a loaded machine

#: A module of one's own: a law extending the computed torque, a scenario, and others.
LAWS = '''
from controllers.computed_torque import TaskSpaceComputedTorque
from wmm.scenarios.builtin import PAPER_LINE


class Scaled(TaskSpaceComputedTorque):
    """The computed torque with its torques scaled."""

    parameter_units = {"scale": "-"}
    parameter_ranges = {"scale": "(0, 10]"}

    def __init__(self, robot, trajectory, scale: float = 1.0, flag: bool = False,
                 **options):
        if scale == 7.0:
            raise ValueError("scale: 7 is unlucky")
        super().__init__(robot, trajectory, **options)
        self.scale, self.flag = scale, flag

    def compute(self, t, state):
        return self.scale * super().compute(t, state)


class Loose(TaskSpaceComputedTorque):
    """The computed torque with a parameter of no annotation and no number for a default."""

    def __init__(self, robot, trajectory, extra=None, **options):
        super().__init__(robot, trajectory, **options)
        self.extra = extra


NotALaw = 3
LINE = PAPER_LINE

from wmm.sim.plants.model import ModelPlant


class HeavyPlant(ModelPlant):
    """The model plant under a tenth more torque than commanded (a plant of one's own)."""

    def step(self, tau, dt):
        super().step(1.1 * tau, dt)
'''


@pytest.fixture()
def laws(tmp_path, monkeypatch):
    """``mylab_laws`` importable (on sys.path), and nothing of it cached before or after."""
    folder = tmp_path / "lab"
    folder.mkdir()
    (folder / "mylab_laws.py").write_text(LAWS)
    monkeypatch.syspath_prepend(str(folder))
    _forget()
    yield folder
    _forget()


def _forget() -> None:
    from wmm.studies.run import setup

    sys.modules.pop("mylab_laws", None)
    for key in [k for k in registry._loaded if "mylab" in k[1] or k[1].endswith(".toml")]:
        registry._loaded.pop(key)
    setup.cache_clear()


def _study(body: str, controllers: str = '"mylab_laws:Scaled"',
           scenario: str = '"paper-line"') -> str:
    return (f"[study]\nscenario = {scenario}\ncontrollers = [{controllers}]\n"
            f"duration = 0.2\ndt = 0.01\ntransient = 0.1\n{body}")


# --------------------------------------------------------------------------- [zip]
def test_zip_lists_advance_together_crossed_with_the_grid():
    spec = wmm.studies.load_spec(textwrap.dedent("""\
        [study]
        scenario = "paper-line"
        duration = 0.2
        [grid]
        payload = [0.0, 0.1]
        [zip]
        kp = [4, 9, 16]
        kd = [4, 6, 8]
        """))
    runs = spec.runs()
    assert spec.count() == len(runs) == 6  # 3 zipped rows x 2 payloads, not 18
    assert sorted((r.parameters["payload"], r.parameters["kp"], r.parameters["kd"])
                  for r in runs) == sorted(
        (p, kp, kd) for p in (0.0, 0.1) for kp, kd in ((4.0, 4.0), (9.0, 6.0), (16.0, 8.0)))
    assert "zip 3" in spec.sizes()


def test_a_zip_of_unequal_lengths_is_refused_naming_the_key_and_line(tmp_path):
    text = "[study]\nscenario = 'paper-line'\n[zip]\nkp = [4.0, 9.0, 16.0]\nkd = [4.0, 6.0]\n"
    out = tmp_path / "never"
    with pytest.raises(SpecError) as info:
        wmm.studies.run(text, out, progress=False)
    assert "line 5: zip.kd: 2 values, but zip.kp has 3" in str(info.value)
    assert not out.exists()


def test_a_zipped_axis_set_in_the_grid_too_is_refused():
    with pytest.raises(SpecError, match=r"line 6: zip.kp: set twice"):
        wmm.studies.load_spec("[study]\nscenario = 'paper-line'\n[grid]\nkp = [1.0]\n"
                              "[zip]\nkp = [4.0]\nkd = [4.0]\n")


# --------------------------------------------------------------------------- a law's axes
def test_a_law_s_own_parameters_are_axes_and_the_built_in_gains_reach_it(laws):
    spec = wmm.studies.load_spec(_study("[grid]\nscale = [0.5, 2.0]\n[fixed]\nkp = 9.0\n"
                                        "flag = true\n"))
    assert [r.parameters for r in spec.runs()] == [
        {"kp": 9.0, "scale": 0.5, "flag": True}, {"kp": 9.0, "scale": 2.0, "flag": True}]
    axis = spec.axis("scale")
    assert (axis.units, axis.kind, axis.range) == ("-", "float", "(0, 10]")
    assert spec.axis("flag").kind == "bool"
    assert all(r.parameters["flag"] is True for r in spec.runs())  # a bool, not 1.0
    from wmm.studies.execute import execute

    rows = {r.parameters["scale"]: execute(r) for r in spec.runs()}
    assert all(row["status"] == "completed" for row in rows.values())
    # the law scales its torques by `scale`: the runs differ, as they must
    assert rows[0.5]["torque_rms"] != rows[2.0]["torque_rms"]


def test_a_law_s_axis_of_any_kind_has_one_spelling_per_value(laws):
    """A number is a float (2 and 2.0 are one run), a boolean or a string stays as it is."""
    spec = wmm.studies.load_spec(_study("[grid]\nextra = [2, 3.5, true, 'soft']\n",
                                        controllers='"mylab_laws:Loose"'))
    assert spec.axis("extra").kind == "any"
    assert {(type(r.parameters["extra"]), r.parameters["extra"]) for r in spec.runs()} == {
        (float, 2.0), (float, 3.5), (bool, True), (str, "soft")}
    (two,) = wmm.studies.load_spec(_study("[grid]\nextra = [2.0]\n",
                                          controllers='"mylab_laws:Loose"')).runs()
    assert two.run_id in {r.run_id for r in spec.runs()}


def test_a_law_s_axis_runs_the_law_with_that_keyword(laws):
    from wmm.studies.execute import execute

    spec = wmm.studies.load_spec(_study("[fixed]\nscale = 2.0\n"))
    row = execute(spec.runs()[0])
    setup = scenarios.get("paper-line").setup()
    law = scenarios.get("paper-line").controller("mylab_laws:Scaled", setup, scale=2.0)
    by_hand = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.2, 0.01)
    assert row["torque_rms"] == pytest.approx(float(np.sqrt(np.mean(by_hand.tau ** 2))),
                                              rel=1e-12)


@pytest.mark.parametrize(("body", "controllers", "scenario", "message"), [
    ("[grid]\nstiff = [1.0]\n", None, None,
     "line 8: grid.stiff: unknown axis: neither a parameter of the study's laws "
     "(mylab_laws:Scaled takes scale, flag, kp, kd"),
    ("[grid]\nscale = ['big']\n", None, None,
     "line 8: grid.scale: expected a number, got 'big' [-]"),
    ("[grid]\nscale = [20.0]\n", None, None, "line 8: grid.scale: expected <= 10, got 20.0 [-]"),
    ("[grid]\nscale = [0.0]\n", None, None, "line 8: grid.scale: expected > 0, got 0.0 [-]"),
    ("[fixed]\nflag = 1\n", None, None, "line 8: fixed.flag: expected true or false, got 1"),
    ("[random]\ncount = 2\nflag = { uniform = [0, 1] }\n", None, None,
     "random.flag: uniform: flag is no number axis; draw it with choice = [...]"),
    ("[zip]\nscale = [7.0, 2.0]\nkp = [1.0, 2.0]\n", None, None,
     "the law refuses it: ValueError: scale: 7 is unlucky"),
    ("", '"nomodule_xyz:Law"', None,
     "line 3: study.controllers: controller 'nomodule_xyz:Law': module 'nomodule_xyz' (for "
     "attribute 'Law') does not import: ModuleNotFoundError: No module named 'nomodule_xyz'"),
    ("", '"mylab_laws:Missing"', None,
     "study.controllers: controller 'mylab_laws:Missing': module 'mylab_laws' has no "
     "attribute 'Missing'"),
    ("", '"mylab_laws:NotALaw"', None, "is 3, not a controller class"),
    ("", '"impedence"', None, "study.controllers: unknown 'impedence'"),
    ("", None, '"mylab_laws:Scaled"', "line 2: study.scenario: scenario 'mylab_laws:Scaled': "
     "is <class 'mylab_laws.Scaled'>, not a wmm.scenarios.Scenario"),
    ("", None, '"nowhere.toml"', "line 2: study.scenario: cannot read the scenario file"),
    ("[grid]\nki = [1.0]\n", None, None, "grid.ki: no controller of the study uses it"),
    ("plant = 'mylab_laws:Scaled'\n", None, None,
     "study.plant: plant 'mylab_laws:Scaled': is <class 'mylab_laws.Scaled'>, not a plant"),
    ("plant = 'nowhere_xyz:Plant'\n", None, None,
     "study.plant: plant 'nowhere_xyz:Plant': module 'nowhere_xyz' (for attribute 'Plant') "
     "does not import"),
    ("[grid]\ndt = [0.002]\n", '"qp"', None,  # qp's dt: its horizon apart from the period
     "line 8: grid.dt: the run's period is [study] dt"),
])
def test_bad_input_is_refused_before_the_first_run(laws, tmp_path, body, controllers,
                                                    scenario, message):
    text = _study(body, controllers or '"mylab_laws:Scaled"', scenario or '"paper-line"')
    out = tmp_path / "never"
    with pytest.raises(SpecError) as info:
        wmm.studies.run(text, out, progress=False)
    assert message in str(info.value)
    assert "\n" not in str(info.value)
    assert not out.exists()


def test_the_cli_refuses_a_bad_study_in_one_line_and_writes_nothing(laws, tmp_path):
    spec = tmp_path / "study.toml"
    spec.write_text(_study("[zip]\nscale = [1.0, 2.0]\nkp = [4.0]\n"))
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out), "--no-progress"])
    assert result.exit_code == 2, result.output
    errors = [line for line in result.output.splitlines() if line.startswith("Error")]
    assert len(errors) == 1 and "line 9: zip.kp: 1 values, but zip.scale has 2" in errors[0]
    assert "Traceback" not in result.output and not out.exists()


def test_a_study_runs_on_a_plant_of_one_s_own_named_module_attr(laws, tmp_path):
    """The plant the spec names simulates every run: its 10 % more torque shows in the
    result against the same study on the model plant."""
    rows = {}
    for plant in ("model", "mylab_laws:HeavyPlant"):
        text = _study(f"plant = '{plant}'\n", '"computed-torque"')
        out = tmp_path / plant.replace(":", "_")
        wmm.studies.run(text, out, progress=False, workers=1)
        rows[plant] = wmm.studies.load(out).iloc[0]
    assert (rows["model"]["status"], rows["mylab_laws:HeavyPlant"]["status"]) == (
        "completed", "completed")
    assert rows["model"]["run_id"] != rows["mylab_laws:HeavyPlant"]["run_id"]
    assert rows["mylab_laws:HeavyPlant"]["ee_error_max_after_transient"] != (
        rows["model"]["ee_error_max_after_transient"])


def test_a_declared_range_that_cannot_be_read_is_named(laws):
    (laws / "mylab_laws.py").write_text(LAWS.replace('"(0, 10]"', '"0 to 10"'))
    _forget()
    with pytest.raises(SpecError, match=r"grid.scale: Scaled.parameter_ranges\['scale'\]: "
                                        r"expected an interval"):
        wmm.studies.load_spec(_study("[grid]\nscale = [1.0]\n"))


# --------------------------------------------------------------------------- scenario files
def _paper_file(folder: Path, extra: str = "", **tables: str) -> Path:
    """The paper's line as a scenario file, its robot loaded from urdf/wmm.urdf."""
    parts = {
        "scenario": "name = 'urdf-line'\nduration = 0.2\ndt = 0.01\ntransient = 0.1\n",
        "robot": (f"urdf = '{ROOT / 'urdf' / 'wmm.urdf'}'\nee_frame = 'ee_link'\n"
                  "wheels = ['wheel_left_joint', 'wheel_right_joint']\nd = 0.3\n"
                  "wheel_radius = 0.1\nhalf_track = 0.3\n"),
        "initial": f"qp = {list(PAPER_QP0)}\n",
        "trajectory": "type = 'line'\n",
    }
    parts.update(tables)
    text = "".join(f"[{name}]\n{body}" for name, body in parts.items() if body) + extra
    path = folder / "line.toml"
    path.write_text(text)
    return path


def test_a_scenario_file_of_the_paper_robot_runs_as_the_built_in_scenario(laws, tmp_path):
    scenario = scenarios.get(str(_paper_file(tmp_path, "[gains.computed-torque]\nkp = 9.0\n")))
    assert (scenario.name, scenario.duration, scenario.dt) == ("urdf-line", 0.2, 0.01)
    mine = scenario.run("computed-torque")
    builtin = scenarios.get("paper-line").run("computed-torque", duration=0.2, dt=0.01,
                                              gains={"kp": 9.0})
    assert mine.completed and mine.tau.shape == builtin.tau.shape
    np.testing.assert_allclose(mine.tau, builtin.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mine.error, builtin.error, rtol=0, atol=1e-12)


def test_a_scenario_file_is_checked_again_when_its_urdf_changes(laws, tmp_path):
    """A file read once is not read again while unchanged; a change to the URDF it names
    (the end effector's link renamed) is seen at the next load, as a change to the file is."""
    import shutil

    urdf = tmp_path / "robot.urdf"
    shutil.copy(ROOT / "urdf" / "wmm.urdf", urdf)
    path = _paper_file(tmp_path)
    path.write_text(path.read_text().replace(str(ROOT / "urdf" / "wmm.urdf"), "robot.urdf"))
    first = scenarios.get(str(path))
    assert scenarios.get(str(path)) is first  # unchanged: the same scenario
    urdf.write_text(urdf.read_text().replace('"ee_link"', '"hand_link"'))
    with pytest.raises(ScenarioFileError, match=r"robot.*ee_link"):
        scenarios.get(str(path))
    urdf.write_text(urdf.read_text().replace('"hand_link"', '"ee_link"') + " ")
    again = scenarios.get(str(path))
    assert again is not first and again.setup().robot.ee_frame == "ee_link"
    urdf.unlink()
    with pytest.raises(ScenarioFileError, match=r"robot.urdf.*no such file"):
        scenarios.get(str(path))


def test_a_scenario_file_s_tasks_and_initial_joints_are_its_own(laws, tmp_path):
    path = _paper_file(tmp_path, "[[tasks]]\ntype = 'position'\nname = 'hand'\n"
                       "[[tasks]]\ntype = 'planar'\nname = 'base'\n",
                       initial="platform = [0.0, -1.0, 1.5]\njoints = { joint2 = 0.5 }\n",
                       trajectory="type = 'circle'\nradius = 2.0\nstart = [0.0, -1.0]\n")
    scenario = scenarios.get(str(path))
    setup = scenario.setup()
    assert setup.tasks.labels == ("x_hand", "y_hand", "z_hand", "x_base", "y_base")
    np.testing.assert_array_equal(scenario.initial(setup.robot), [0.0, -1.0, 1.5, 0.0, 0.5, 0.0])
    assert setup.trajectory == wmm.trajectories.Circle(radius=2.0, start=(0.0, -1.0))


@pytest.mark.parametrize(("tables", "extra", "message"), [
    ({}, "[robots]\nx = 1\n", "line 17: robots: unknown table"),
    ({"robot": "urdf = 'nowhere.urdf'\nee_frame = 'ee_link'\nwheels = ['a', 'b']\n"}, "",
     "line 7: robot.urdf: no such file"),
    ({"trajectory": "type = 'spiral'\n"}, "", "line 16: trajectory.type: expected type = one "
     "of line, circle, figure-eight, got 'spiral'"),
    ({"trajectory": "type = 'line'\nsped = 0.2\n"}, "", "line 17: trajectory.sped: unknown "
     "key of a line"),
    ({"trajectory": "type = 'circle'\nradius = -1.0\n"}, "",
     "trajectory: Circle.radius: expected a positive"),
    ({"initial": "qp = [0.0, 0.0]\n"}, "", "line 14: initial.qp: expected 6 numbers"),
    ({"initial": "joints = { elbow = 1.0 }\n"}, "",
     "line 14: initial.joints: no arm joint 'elbow'"),
    ({}, "[gains.computed-torque]\nstiffness = 3.0\n",
     "line 17: gains.computed-torque: stiffness: law 'computed-torque' has no parameter"),
    ({}, "[gains.computed-torque]\nkp = -3.0\n", "gains.computed-torque: the law refuses them"),
    ({}, "[[tasks]]\ntype = 'position'\n[[tasks]]\ntype = 'joint'\n",
     "line 20: tasks[1].type: expected one of position, planar, orientation, posture"),
    ({}, "[[tasks]]\ntype = 'position'\nframe = 'hand'\n[[tasks]]\ntype = 'planar'\n",
     "line 17: tasks: FramePosition('hand', axes='xyz'): no frame named 'hand'"),
    ({"scenario": "duration = 'long'\n"}, "", "line 2: scenario.duration: expected a positive "
     "number [s], got 'long'"),
    ({}, "[gains.computed-torque]\nkp = ['a', 'b']\n",  # not a traceback
     "line 17: gains.computed-torque: kp: expected numbers, or rows of numbers of one length"),
    ({}, "[gains.qp]\nposition_limits = [[0.0, 0.0, 0.0], [1.0, 1.0]]\n",
     "gains.qp: position_limits: expected numbers, or rows of numbers"),
    ({"scenario": "name = '/tmp/elsewhere'\n"}, "", "line 2: scenario.name: expected a name "
     "of letters, digits"),  # it names the default output folder
    ({"scenario": "name = '../up'\n"}, "", "scenario.name: expected a name"),
    ({"scenario": "bounds = { E = 0.02, hand = 0.1 }\n"}, "",
     "line 2: scenario.bounds: no task is named hand; the tasks are E, C"),
])
def test_a_bad_scenario_file_is_refused_naming_its_line_and_key(laws, tmp_path, tables, extra,
                                                                message):
    path = _paper_file(tmp_path, extra, **tables)
    with pytest.raises(ScenarioFileError) as info:
        scenarios.get(str(path))
    assert f"{path}, " in str(info.value) and message in str(info.value)
    assert "\n" not in str(info.value)


def test_a_scenario_file_s_orientation_task_keeps_the_rows_of_its_axes(laws, tmp_path):
    path = tmp_path / "level.toml"
    path.write_text("[robot]\nbuiltin = 'tiago'\n[trajectory]\ntype = 'line'\n[[tasks]]\n"
                    "type = 'position'\n[[tasks]]\ntype = 'planar'\n[[tasks]]\n"
                    "type = 'orientation'\naxes = 'yz'\nname = 'R'\n")
    task = scenarios.get(str(path)).setup().tasks.tasks[2]
    assert isinstance(task, wmm.tasks.FrameOrientation)
    assert (task.axes, task.labels) == ("yz", ("ry_R", "rz_R"))


def test_the_default_output_of_a_scenario_is_one_folder_under_runs(laws, tmp_path,
                                                                   monkeypatch):
    """A module:attr scenario's name is not a path: runs/<name> stays under runs/."""
    (laws / "mylab_named.py").write_text(
        "import dataclasses\nfrom wmm.scenarios.builtin import PAPER_LINE\n"
        "UP = dataclasses.replace(PAPER_LINE, name='../../up')\n")
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["simulate", "--scenario", "mylab_named:UP",
                                       "--duration", "0.01", "--no-plots", "--no-progress"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "runs" / "-..-up" / "results.npz").is_file()
    assert not (tmp_path.parent / "up").exists()


def test_wmm_simulate_runs_a_scenario_file_and_refuses_a_bad_one_in_one_line(laws, tmp_path):
    path = _paper_file(tmp_path)
    out = tmp_path / "out"
    args = ["simulate", "--no-plots", "--no-progress", "--out", str(out)]
    good = CliRunner().invoke(main, [*args, "--scenario", str(path)])
    assert good.exit_code == 0, good.output
    assert "scenario urdf-line" in good.output and (out / "results.npz").is_file()
    bad = _paper_file(tmp_path, "", trajectory="type = 'spiral'\n")
    out = tmp_path / "never"
    result = CliRunner().invoke(main, [*args[:-1], str(out), "--scenario", str(bad)])
    assert result.exit_code == 2, result.output
    errors = [line for line in result.output.splitlines() if line.startswith("Error")]
    assert len(errors) == 1 and "line 16: trajectory.type" in errors[0], result.output
    assert "Traceback" not in result.output and not out.exists()


def test_wmm_simulate_takes_a_law_and_a_scenario_by_module_attr(laws, tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["simulate", "--scenario", "mylab_laws:LINE",
                                       "--controller", "mylab_laws:Scaled", "--param",
                                       "scale=2.0", "--duration", "0.2", "--dt", "0.01",
                                       "--no-plots", "--no-progress", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "mylab_laws:Scaled: wmm_paper, scenario paper-line" in result.output
    mine = wmm.Result.load(out)
    # the first sample's torque is the computed torque's at the same state, doubled
    reference = scenarios.get("paper-line").run("computed-torque", duration=0.2, dt=0.01)
    np.testing.assert_allclose(mine.tau[0], 2.0 * reference.tau[0], rtol=1e-12)


def test_a_study_s_scenario_file_is_found_beside_the_spec_and_named_by_its_text(laws, tmp_path):
    runs = {}
    for folder in ("a", "b"):
        where = tmp_path / folder
        where.mkdir()
        _paper_file(where)
        spec = where / "study.toml"
        spec.write_text(_study("[grid]\nscale = [1.0, 2.0]\n", scenario='"line.toml"'))
        loaded = wmm.studies.load_spec(spec)
        assert loaded.scenario == str(where / "line.toml")
        runs[folder] = ([r.run_id for r in loaded.runs()], loaded.fingerprint)
    assert runs["a"] == runs["b"]  # the same file elsewhere: the same study
    _paper_file(tmp_path / "b", "", trajectory="type = 'line'\nspeed = 0.3\n")
    edited = wmm.studies.load_spec(tmp_path / "b" / "study.toml")
    assert edited.fingerprint != runs["a"][1]  # an edited file: another study
    from wmm.studies.execute import execute

    assert execute(edited.runs()[0])["status"] == "completed"


# --------------------------------------------------------------------------- entry points
def _dist_info(folder: Path) -> Path:
    """A stand-in for ``pip install examples/wmm-impedance``: its metadata and entry points
    on sys.path, where importlib.metadata finds installed distributions."""
    info = folder / "wmm_impedance-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: wmm-impedance\n"
                                   "Version: 0.1.0\n")
    (info / "entry_points.txt").write_text(
        "[wmm.controllers]\nimpedance = wmm_impedance:Impedance\n\n"
        "[wmm.scenarios]\nimpedance-circle = wmm_impedance:CIRCLE\n")
    return folder


def test_the_example_package_s_law_is_the_computed_torque_at_k_over_m(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE / "src"))
    from wmm_impedance import Impedance

    scenario = scenarios.get("paper-line")
    setup = scenario.setup()
    law = Impedance(setup.robot, setup.trajectory, stiffness=90.0, damping=60.0, mass=10.0)
    mine = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, 0.2, 0.01)
    reference = scenario.run("computed-torque", duration=0.2, dt=0.01,
                             gains={"kp": 9.0, "kd": 6.0})
    np.testing.assert_allclose(mine.tau, reference.tau, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("installed", [False, True])
def test_the_example_scenario_gives_its_gains_to_the_law_by_either_name(tmp_path, monkeypatch,
                                                                         installed):
    """circle.toml keys its gains by ``wmm_impedance:Impedance``: the law gets them under that
    name with the package only on the path, and under its installed name ``impedance``."""
    monkeypatch.syspath_prepend(str(EXAMPLE / "src"))
    if installed:
        monkeypatch.syspath_prepend(str(_dist_info(tmp_path / "site")))
    registry._loaded.pop(("controllers", "impedance"), None)
    scenario = scenarios.get(str(EXAMPLE / "circle.toml"))
    robot = scenario.setup().robot
    gains = {"stiffness": 90.0, "damping": 60.0, "mass": 10.0}
    assert scenario.options_for("wmm_impedance:Impedance", robot) == gains
    if installed:
        assert scenario.options_for("impedance", robot) == gains
    else:
        with pytest.raises(wmm.InvalidArgumentError, match="no controller is registered"):
            scenario.options_for("impedance", robot)
    assert scenario.options_for("computed-torque", robot) == {}
    registry._loaded.pop(("controllers", "impedance"), None)


@pytest.mark.process
def test_an_installed_law_runs_from_the_cli_and_in_a_study_on_dask(tmp_path):
    site = _dist_info(tmp_path / "site")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(EXAMPLE / "src"), str(site), os.environ.get("PYTHONPATH", "")])}
    simulate = subprocess.run(
        [WMM, "simulate", "--controller", "impedance", "--scenario", "impedance-circle",
         "--param", "stiffness=90", "--duration", "0.2", "--dt", "0.01", "--no-plots",
         "--no-progress", "--out", str(tmp_path / "run")],
        env=env, capture_output=True, text=True, timeout=DEADLINE, cwd=tmp_path)
    assert simulate.returncode == 0, simulate.stderr
    assert "impedance: wmm_paper, scenario impedance-circle" in simulate.stdout
    spec = tmp_path / "study.toml"
    spec.write_text(f"[study]\nscenario = '{EXAMPLE / 'circle.toml'}'\n"
                    "controllers = ['impedance']\nduration = 0.2\ndt = 0.01\n"
                    "transient = 0.1\n[grid]\nstiffness = [40.0, 90.0]\n")
    sweep = subprocess.run([WMM, "sweep", str(spec), "--out", str(tmp_path / "study"),
                            "--workers", "1", "--no-progress"], env=env, capture_output=True,
                           text=True, timeout=DEADLINE, cwd=tmp_path)
    assert sweep.returncode == 0, sweep.stdout + sweep.stderr
    rows = wmm.studies.load(tmp_path / "study").sort_values("stiffness")
    assert list(rows["stiffness"]) == [40.0, 90.0]
    assert (rows["status"] == "completed").all(), rows["cause"].tolist()
    assert rows["torque_rms"].iloc[0] != rows["torque_rms"].iloc[1]


def test_an_entry_point_that_does_not_load_is_one_line_naming_it(tmp_path, monkeypatch):
    site = tmp_path / "site"
    info = site / "broken-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[wmm.controllers]\nbroken = no_such_lab.laws:Law\n")
    monkeypatch.syspath_prepend(str(site))
    registry._loaded.pop(("controllers", "broken"), None)
    with pytest.raises(SpecError) as info_:
        wmm.studies.load_spec("[study]\nscenario = 'paper-line'\ncontrollers = ['broken']\n")
    assert ("line 3: study.controllers: controller 'broken': its entry point "
            "'no_such_lab.laws:Law' (module 'no_such_lab.laws', attribute 'Law') does not "
            "load: ModuleNotFoundError: No module named 'no_such_lab'") in str(info_.value)


# --------------------------------------------------------------------------- a quiet close
@pytest.fixture()
def dask_levels():
    """The Dask loggers' levels, restored after the test."""
    names = ("distributed", "distributed.worker", "tornado", "asyncio")
    levels = {name: logging.getLogger(name).level for name in names}
    yield
    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)


def test_a_worker_closing_after_an_interrupt_logs_no_heartbeat_traceback(dask_levels):
    from wmm.studies.engine import IgnoreInterrupts

    logger = logging.getLogger("distributed.worker")
    logger.setLevel(logging.INFO)
    assert logger.isEnabledFor(logging.ERROR)
    # a worker tears its plugins down before it stops its heartbeat and closes its comms
    IgnoreInterrupts().teardown(worker=None)
    assert not logger.isEnabledFor(logging.ERROR)  # "Failed to communicate ... heartbeat"
    assert not logging.getLogger("distributed.nanny").isEnabledFor(logging.ERROR)


def test_the_client_s_dask_loggers_are_quiet_while_the_cluster_closes_then_as_before(
        dask_levels):
    from wmm.studies.engine import _dask_quiet

    logging.getLogger("distributed").setLevel(logging.INFO)
    with _dask_quiet():
        assert not logging.getLogger("distributed.scheduler").isEnabledFor(logging.ERROR)
    assert logging.getLogger("distributed").level == logging.INFO
