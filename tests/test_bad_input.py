"""Bad inputs at every entry point: their error class, the item named, no traceback.

Each case gets its error class, a message naming the offending item, and at the
command line exit code 2 with no traceback.

Scenario cases edit the shipped ``paper`` scenario one key at a time and are
checked twice: the library (``load_scenario`` or ``Simulator``) raises the class,
and ``bipedctl run FILE`` exits 2 naming the key. Command-line cases give argv.
"""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.cli.main import main
from bipedctl.config import mapping_toml
from bipedctl.errors import ControllerError, URDFError
from bipedctl.hybrid.trajectory import TrajectoryFileError
from bipedctl.scenarios.scenario import ScenarioError, shipped_scenarios
from bipedctl.visualization.scene import frame_indices

PAPER = tomllib.loads(shipped_scenarios()["paper"].read_text())
NAN, INF = float("nan"), float("inf")

#: (dotted key, value, error class, text the message must contain, where it is raised).
#: A value of ``...`` deletes the key; "load" cases fail in load_scenario, "run" ones
#: when the run is set up (Simulator), before any sample.
SCENARIO_CASES: list[tuple[str, Any, type[Exception], str, str]] = [
    ("simulation.plant_dt_s", 0.0, ScenarioError, "simulation.plant_dt_s = 0.0", "load"),
    ("simulation.plant_dt_s", 0.0003, ScenarioError, "does not divide", "load"),
    ("simulation.plant_dt_s", NAN, ScenarioError, "simulation.plant_dt_s = nan", "load"),
    ("simulation.control_rate_hz", 0.0, ScenarioError, "control_rate_hz = 0.0", "load"),
    ("simulation.control_rate_hz", -5.0, ScenarioError, "control_rate_hz = -5.0", "load"),
    ("simulation.steps", 0, ScenarioError, "simulation.steps = 0", "load"),
    ("simulation.steps", 1.5, ScenarioError, "'simulation.steps' must be of type int", "load"),
    ("simulation.steps", 1_000_000, ScenarioError, "simulation.max_samples", "run"),
    ("simulation.max_samples", 0, ScenarioError, "simulation.max_samples = 0", "load"),
    ("simulation.max_time_s", 0.0, ScenarioError, "simulation.max_time_s = 0.0", "load"),
    ("simulation.fall_torso_pitch_rad", -1.0, ScenarioError, "fall_torso_pitch_rad", "load"),
    ("simulation.fall_hip_height_m", -0.1, ScenarioError, "fall_hip_height_m = -0.1", "load"),
    ("simulation.touchdown_time_tolerance_s", 0.0, ScenarioError, "touchdown_time", "load"),
    ("simulation.initial_velocity", "fast", ScenarioError, "initial_velocity", "load"),
    ("simulation.reference_blend_s", 5.0, ScenarioError, "reference_blend_s", "run"),
    ("seed", -1, ScenarioError, "seed = -1", "load"),
    ("seed", ..., ScenarioError, "missing required key 'seed'", "load"),
    ("seed", "zero", ScenarioError, "'seed' must be of type int", "load"),
    ("events.sensor_noise.theta_rad", -0.1, ScenarioError, "sensor_noise.theta_rad", "load"),
    ("events.sensor_noise.theta_rad", NAN, ScenarioError, "sensor_noise.theta_rad", "load"),
    ("events.sensor_noise.dtheta_rad_s", INF, ScenarioError, "dtheta_rad_s = inf", "load"),
    ("events.payloads.0.t_s", -0.5, ScenarioError, "events.payloads[0].t_s = -0.5", "load"),
    ("events.payloads.0.mass_kg", -1.0, ScenarioError, "payloads[0].mass_kg = -1.0", "load"),
    ("events.payloads.0.offset_m", [0.0, 0.0, NAN], ScenarioError, "offset_m[2]", "load"),
    ("events.payloads.0.offset_m", [0.0, 0.0], ScenarioError, "must have 3 entries", "load"),
    ("events.payloads.0.link", "wing", URDFError, "wing", "run"),
    ("events.torques.0.duration_s", INF, ScenarioError, "torques[0].duration_s = inf", "load"),
    ("events.torques.0.duration_s", 1e-4, ScenarioError, "shorter than the control", "load"),
    ("events.torques.0.t_s", -1.0, ScenarioError, "events.torques[0].t_s = -1.0", "load"),
    ("events.torques.0.torque_Nm", NAN, ScenarioError, "torques[0].torque_Nm = nan", "load"),
    ("plant.mass_scale", 0.0, ScenarioError, "plant.mass_scale = 0.0", "load"),
    ("plant.inertia_scale", -1.0, ScenarioError, "plant.inertia_scale = -1.0", "load"),
    ("plant.friction_coefficient", -0.1, ScenarioError, "friction_coefficient", "load"),
    (
        "plant.contact",
        "sticky",
        ScenarioError,
        "plant.contact = 'sticky' is not a registered contact model",
        "load",
    ),
    ("plant.masss_scale", 1.0, ScenarioError, "unknown key 'plant.masss_scale'", "load"),
    ("actuation.friction_fraction", 1.5, ScenarioError, "friction_fraction = 1.5", "load"),
    ("actuation.foot_servo_hz", 0.0, ScenarioError, "foot_servo_hz = 0.0", "load"),
    ("outputs.animation_rate_hz", 1e6, ScenarioError, "animation_rate_hz", "load"),
    ("outputs.animation_rate_hz", 0.0, ScenarioError, "animation_rate_hz = 0.0", "load"),
    ("controller.name", ":", ScenarioError, "controller.name = ':'", "load"),
    ("controller.name", "", ScenarioError, "controller.name = ''", "load"),
    ("controller.name", "nope", ControllerError, "no controller named 'nope'", "run"),
    ("controller.params", {"bogus": 1}, ControllerError, "bogus", "run"),
    ("gait_rule", "leg_length", ScenarioError, "gait_rule = 'leg_length'", "load"),
    ("robot", "no_such_robot", bc.RobotNotFoundError, "no_such_robot", "run"),
]


def _edited(key: str, value: Any) -> dict[str, Any]:
    data = tomllib.loads(mapping_toml(PAPER))  # a deep copy
    *parents, last = key.split(".")
    table: Any = data
    for part in parents:
        table = table[int(part)] if part.isdigit() else table.setdefault(part, {})
    if value is ...:
        del table[last]
    else:
        table[last] = value
    return data


def _scenario_file(tmp_path: Path, key: str, value: Any) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(mapping_toml(_edited(key, value)))
    return path


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


@pytest.mark.slow
@pytest.mark.parametrize(
    "key, value, error, needle, where",
    SCENARIO_CASES,
    ids=[f"{key}={value!r}" for key, value, *_ in SCENARIO_CASES],
)
def test_bad_scenario_value_names_its_key(tmp_path, capsys, key, value, error, needle, where):
    path = _scenario_file(tmp_path, key, value)
    with pytest.raises(error) as info:
        scenario = bc.load_scenario(path)
        assert where == "run", "load_scenario accepted it"
        bc.Simulator(scenario)
    assert needle in str(info.value)
    assert "fix:" in str(info.value)
    out = tmp_path / "out"
    code, err = _cli(["run", str(path), "--out", str(out)], capsys)
    assert code == 2 and needle in err and err.startswith("bipedctl: error:")
    assert not out.exists()  # nothing written for a run that never started


def _corrupt_npz(tmp_path: Path) -> str:
    path = tmp_path / "corrupt.npz"
    path.write_bytes(b"PK\x03\x04 not a zip archive")
    return str(path)


def _pickled_npz(tmp_path: Path) -> str:
    import numpy as np

    path = tmp_path / "objects.npz"
    np.savez(path, t_s=np.array([{"a": 1}], dtype=object))
    return str(path)


def _file(tmp_path: Path) -> str:
    path = tmp_path / "a_file"
    path.write_text("x")
    return str(path)


def _non_empty(tmp_path: Path) -> str:
    path = tmp_path / "earlier"
    path.mkdir()
    (path / "metrics.json").write_text("{}")
    return str(path)


def _empty_dir(tmp_path: Path) -> str:
    path = tmp_path / "empty"
    path.mkdir()
    return str(path)


def _continuous_knee(tmp_path: Path) -> str:
    """The seed robot with its left knee a URDF 'continuous' joint and no spec limits."""
    folder = Path(bc.load_robot("five_link").spec.source).parent
    urdf = (folder / "five_link_biped.urdf").read_text()
    urdf = urdf.replace('<joint name="left_knee" type="revolute">',
                        '<joint name="left_knee" type="continuous">')  # fmt: skip
    (tmp_path / "five_link_biped.urdf").write_text(urdf)
    spec = tomllib.loads((folder / "five_link_biped.toml").read_text())
    del spec["joint_limits_rad"]
    (tmp_path / "robot.toml").write_text(mapping_toml(spec))
    return str(tmp_path / "robot.toml")


def _table(tmp_path: Path) -> Path:
    """A copy of the shipped RABBIT table."""
    folder = Path(bc.load_robot("five_link").spec.source).parent
    path = tmp_path / "rabbit.table.toml"
    path.write_text((folder / "tables" / "rabbit.table.toml").read_text())
    return path


def _spec_with_unknown_key(tmp_path: Path) -> str:
    folder = Path(bc.load_robot("five_link").spec.source).parent
    spec = tomllib.loads((folder / "five_link_biped.toml").read_text())
    spec["urdf"] = str(folder / spec["urdf"])
    spec["knee_style"] = "backwards"
    (tmp_path / "robot.toml").write_text(mapping_toml(spec))
    return str(tmp_path / "robot.toml")


def _erd_robots() -> Path:
    from bipedctl.robot.packages import package_robots_dir

    return package_robots_dir("example-robot-data")[0]


def _talos_knee_about_x(tmp_path: Path) -> str:
    """Talos with its left knee turning about x: the ankle pitch is the next ±y hinge."""
    robots = _erd_robots()
    folder = tmp_path / "example-robot-data" / "robots" / "talos_data"
    (folder / "robots").mkdir(parents=True)
    (folder / "meshes").symlink_to(robots / "talos_data" / "meshes")
    urdf = (robots / "talos_data" / "robots" / "talos_reduced.urdf").read_text()
    knee = urdf.index('<joint name="leg_left_4_joint"')
    axis = urdf.index('<axis xyz="0 1 0"/>', knee)
    urdf = urdf[:axis] + '<axis xyz="1 0 0"/>' + urdf[axis + len('<axis xyz="0 1 0"/>') :]
    (folder / "robots" / "talos.urdf").write_text(urdf)
    return str(folder / "robots" / "talos.urdf")


def _truncated_urdf(tmp_path: Path) -> str:
    folder = Path(bc.load_robot("five_link").spec.source).parent
    path = tmp_path / "truncated.urdf"
    path.write_text((folder / "five_link_biped.urdf").read_text()[:3000])
    return str(path)


#: (id, argv builder, text the message must contain).
CLI_CASES = [
    ("plant-unknown", lambda p: ["run", "--plant", "x"],
     "plant.contact = 'x' is not a registered contact model"),
    ("compare-plant-unknown", lambda p: ["compare", "--plant", "x"],
     "plant.contact = 'x' is not a registered contact model"),
    ("controller-colon", lambda p: ["run", "--controller", ":"], "':'"),
    ("controller-empty", lambda p: ["run", "--controller", ""], "controller.name = ''"),
    ("controller-no-class", lambda p: ["run", "--controller", "json:"], "empty class name"),
    ("controller-no-module", lambda p: ["run", "--controller", ":Law"], "empty module name"),
    ("controller-missing-module", lambda p: ["run", "--controller", "no_such_pkg_x:Law"],
     "no_such_pkg_x"),
    ("controller-missing-class", lambda p: ["run", "--controller", "failing_controller:Nope"],
     "has no attribute 'Nope'"),
    ("controller-not-a-controller", lambda p: ["run", "--controller", "json:JSONDecoder"],
     "not a subclass of bipedctl.controllers.Controller"),
    ("compare-no-names", lambda p: ["compare", "--controllers", ","], "names no controller"),
    ("compare-twice", lambda p: ["compare", "--controllers", "ctc,pd,ctc"],
     "ctc more than once"),
    ("compare-unknown", lambda p: ["compare", "--controllers", "ctc,zzz"], "zzz"),
    ("out-is-a-file", lambda p: ["run", "--out", _file(p)], "is an existing file"),
    ("out-not-empty", lambda p: ["run", "--out", _non_empty(p)], "--overwrite"),
    ("out-unwritable", lambda p: ["run", "--out", "/proc/bipedctl-run"], "cannot write"),
    ("compare-out-not-empty", lambda p: ["compare", "--out", _non_empty(p)], "not empty"),
    ("steps-zero", lambda p: ["run", "--steps", "0"], "simulation.steps = 0"),
    ("steps-negative", lambda p: ["run", "--steps", "-3"], "simulation.steps = -3"),
    ("steps-huge", lambda p: ["run", "--steps", "1000000"], "simulation.max_samples"),
    ("robot-unknown", lambda p: ["run", "--robot", "no_such_robot"], "no_such_robot"),
    ("scenario-unknown", lambda p: ["run", "no-such-scenario"], "no-such-scenario"),
    ("view-corrupt-npz", lambda p: ["view", _corrupt_npz(p)], "not a readable"),
    ("view-pickled-npz", lambda p: ["view", _pickled_npz(p)], "objects.npz"),
    ("view-empty-folder", lambda p: ["view", _empty_dir(p)], "has no trajectory.npz"),
    ("view-rate-huge", lambda p: ["view", "paper", "--rate", "1e9"], "frames"),
    ("robot-continuous-knee", lambda p: ["run", "--robot", _continuous_knee(p)], "left_knee"),
    ("robot-spec-unknown-key", lambda p: ["run", "--robot", _spec_with_unknown_key(p)],
     "knee_style"),
    ("gait-negative-step", lambda p: ["gait", "--step-length", "-0.3"], "step_length_m"),
    ("gait-plot-unwritable", lambda p: ["gait", "--plot", "/proc/bipedctl/x.png"], "--plot"),
    ("table-output-unwritable", lambda p: ["urdf", "from-table", str(_table(p)), "-o",
                                           "/proc/bipedctl/r.urdf"], "cannot write -o"),
    ("sweep-unknown", lambda p: ["sweep", "no-such-sweep"], "no-such-sweep"),
    ("sweep-map-unknown", lambda p: ["sweep", "paper-robustness", "--map", "a,b"], "'a'"),
    ("sweep-report-not-a-sweep", lambda p: ["sweep", "--report", _empty_dir(p)], "sweep.toml"),
    ("sweep-samples-zero", lambda p: ["sweep", "paper-robustness", "--samples", "0"],
     "--samples 0"),
    ("sweep-samples-huge", lambda p: ["sweep", "paper-robustness", "--samples", "10000000000"],
     "more than a sweep's maximum of 100,000"),
    ("table-missing", lambda p: ["urdf", "from-table", str(p / "none.toml"), "-o",
                                 str(p / "r.urdf")], "none.toml"),
    ("import-unknown", lambda p: ["robots", "import", "asimo", "--out", str(p / "a.toml")],
     "asimo"),
    ("import-closed-chain", lambda p: ["robots", "import", "cassie", "--out",
                                       str(p / "c.toml")], "closed kinematic chain"),
    ("import-out-not-toml", lambda p: ["robots", "import", "g1", "--out", str(p / "g1.txt")],
     "not a .toml"),
    ("import-out-unwritable", lambda p: ["robots", "import", "g1", "--out",
                                         "/proc/bipedctl/g1.toml"], "cannot write"),
    ("import-no-posture", lambda p: ["robots", "import", "talos", "--posture", "lotus",
                                     "--out", str(p / "t.toml")], "lotus"),
    ("import-missing-urdf", lambda p: ["robots", "import", str(p / "none.urdf"), "--out",
                                       str(p / "n.toml")], "none.urdf"),
    ("import-out-folder-missing", lambda p: ["robots", "import", "g1", "--out", "nodir/g1.toml"],
     "the folder 'nodir' does not exist"),
    ("import-knee-not-lateral", lambda p: ["robots", "import", _talos_knee_about_x(p), "--out",
                                           str(p / "t.toml")],
     "'leg_left_4_joint' lies between them"),
    ("import-y-up", lambda p: ["robots", "import", str(_erd_robots() / "human_description"
                                                       / "robots" / "human.urdf"),
                               "--out", str(p / "h.toml")], "(a Y-up URDF)"),
    ("import-malformed", lambda p: ["robots", "import", _truncated_urdf(p), "--out",
                                    str(p / "m.toml")], "the URDF parser says: Error="),
    ("new-controller-shadows-numpy", lambda p: ["new-controller", "numpy", "--dir", str(p)],
     "'numpy' is the name of an importable module"),
    ("hzd-ankle-motors", lambda p: ["hzd", "design", "five_link", "--speed", "0.5", "--out",
                                    str(p / "g.toml")], "'five_link' has ankle motors"),
    ("hzd-speed-unreachable", lambda p: ["hzd", "design", "rabbit", "--speed", "10", "--out",
                                         str(p / "g.toml")], "--speed 10 m/s is beyond walking"),
    ("hzd-step-unreachable", lambda p: ["hzd", "design", "rabbit", "--speed", "0.5",
                                        "--step-length", "3", "--out", str(p / "g.toml")],
     "beyond the reach of two legs"),
]  # fmt: skip


@pytest.mark.parametrize("build, needle", [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_bad_command_line_exits_2_naming_the_problem(tmp_path, capsys, monkeypatch, build, needle):
    monkeypatch.chdir(tmp_path)  # default run folders land here
    code = main(build(tmp_path))
    out, err = capsys.readouterr()
    assert code == 2, err
    assert err.startswith("bipedctl: error:") and needle in err and "fix:" in err
    assert "Traceback" not in err and "iteration" not in out  # refused before any computing
    runs = tmp_path / "runs"
    assert not runs.exists() or not any(runs.iterdir())  # no empty folder left behind


def test_the_urdf_parsers_console_output_stays_off_the_terminal(tmp_path, capfd):
    """The URDF parser (urdfdom, C++) writes to file descriptor 2 with source locations."""
    code = main(["robots", "import", _truncated_urdf(tmp_path), "--out", str(tmp_path / "m.toml")])
    err = capfd.readouterr().err
    assert code == 2 and err.startswith("bipedctl: error: Pinocchio cannot parse")
    assert ".cpp" not in err and "XML_ERROR_PARSING" in err  # its words, not its locations


def test_a_y_up_urdf_is_told_the_rotation_that_stands_it_up(tmp_path, capsys):
    urdf = (_erd_robots() / "human_description" / "robots" / "human.urdf").read_text()
    assert (
        main(
            [
                "robots",
                "import",
                str(_erd_robots() / "human_description" / "robots" / "human.urdf"),
                "--out",
                str(tmp_path / "h.toml"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert 'fixed joint with <origin rpy="1.5708 0 0"/>' in err and "'middle_pelvis'" in err
    # The fix, applied, imports: a new root turned by +90° about x, meshes left out.
    urdf = re.sub(r"<(visual|collision)>.*?</\1>", "", urdf, flags=re.S)
    urdf = urdf.replace('<link name="middle_pelvis"', '<link name="z_up"/><joint name="z_up_'
                        'joint" type="fixed"><parent link="z_up"/><child link="middle_pelvis"/>'
                        '<origin rpy="1.5708 0 0" xyz="0 0 0"/></joint><link name="middle_pelvis"',
                        1)  # fmt: skip
    (tmp_path / "human_zup.urdf").write_text(urdf)
    assert main(["robots", "import", str(tmp_path / "human_zup.urdf"), "--out",
                 str(tmp_path / "h.toml")]) == 0  # fmt: skip
    robot = bc.load_robot(tmp_path / "h.toml")
    assert robot.spec.legs["left"].knee_joint == "left_knee_Z"
    assert 0.4 < robot.leg("left").thigh_length_m < 0.5


@pytest.mark.parametrize("argv", [["view", "paper", "--rate", "0"]])
def test_argument_type_errors_are_usage_errors(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "usage:" in err and "Traceback" not in err


def test_a_trajectory_file_that_is_not_one_is_named():
    with pytest.raises(TrajectoryFileError, match="does not exist"):
        bc.Trajectory.load("no/such/trajectory.npz")


def test_a_closed_pipe_ends_the_command_quietly():
    """`bipedctl gait | head` : the reader leaves early; no BrokenPipeError traceback."""
    process = subprocess.Popen(
        [sys.executable, "-m", "bipedctl", "gait"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert process.stdout is not None and process.stderr is not None
    process.stdout.close()  # the reader is gone before the first line is written
    err = process.stderr.read().decode()
    assert process.wait(timeout=120) == 0
    assert "Traceback" not in err and "BrokenPipe" not in err


def test_a_plugin_whose_constructor_refuses_a_value_is_named():
    with pytest.raises(ControllerError, match="failing_controller:Failing") as info:
        bc.make_controller("failing_controller:Failing", mode="explode")
    assert "mode 'explode'" in str(info.value)


PAPER_SCENARIO = bc.load_scenario("paper")

#: (id, library call, error class, text the message must contain).
LIBRARY_CASES = [
    ("controller-name-not-instance", lambda: bc.simulate(PAPER_SCENARIO, controller="anftsm"),
     ControllerError, "not a Controller instance"),
    ("progress-not-callable", lambda: bc.simulate(PAPER_SCENARIO, progress=3),
     bc.ConfigurationError, "progress=3"),
    ("scenario-a-string", lambda: bc.simulate("paper"), ScenarioError, "not a Scenario"),
    ("with-changes-unknown-field", lambda: PAPER_SCENARIO.with_changes(sead=3), ScenarioError,
     "no field 'sead'"),
    ("with-changes-wrong-type", lambda: PAPER_SCENARIO.with_changes(seed="x"), ScenarioError,
     "'seed' must be of type int"),
    ("replace-wrong-type", lambda: bc.simulate(dataclasses.replace(PAPER_SCENARIO, seed=1.5)),
     ScenarioError, "'seed' must be of type int"),
    ("initial-state-shape", lambda: bc.Simulator(PAPER_SCENARIO, initial_state=([0.0] * 3,
                                                                               [0.0] * 5)),
     bc.ConfigurationError, "initial_state has shapes (3,)"),
    ("initial-state-nan", lambda: bc.Simulator(PAPER_SCENARIO, initial_state=([NAN] * 5,
                                                                             [0.0] * 5)),
     bc.ConfigurationError, "not finite"),
    ("perturbed-zero-mass", lambda: bc.load_robot("five_link").perturbed(mass_scale=0.0),
     bc.ConfigurationError, "mass_scale = 0.0"),
    ("stance-side", lambda: bc.StanceCoordinates(bc.load_robot("five_link"), stance="middle"),
     bc.ConfigurationError, "'middle'"),
    ("controller-parameter", lambda: bc.make_controller("anftsm", gain=1), ControllerError,
     "gain"),
    ("gait-time-nan", lambda: bc.PaperGait().reference(NAN), bc.ConfigurationError, "t = nan"),
    ("gait-parameter-inf", lambda: bc.PaperGait(step_length_m=INF), bc.ConfigurationError,
     "step_length_m = inf"),
    ("frames-too-many", lambda: frame_indices(np.linspace(0, 100, 1001), 1e3),
     bc.ConfigurationError, "100,001 frames"),
]  # fmt: skip


@pytest.mark.parametrize(
    "call, error, needle", [c[1:] for c in LIBRARY_CASES], ids=[c[0] for c in LIBRARY_CASES]
)
def test_bad_library_argument_is_named(call, error, needle):
    with pytest.raises(error) as info:
        call()
    assert needle in str(info.value) and "fix:" in str(info.value)
