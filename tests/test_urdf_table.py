"""URDF from a parameter table: the seed robot regenerated, RABBIT, the CLI, bad tables."""

from __future__ import annotations

import argparse
import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from closed_form import paper_dynamics
from conftest import random_state

import bipedctl as bc
from bipedctl.cli.urdf import add_urdf_parser
from bipedctl.model.robot import shipped_robots_dir
from bipedctl.robot.urdf_table import TableError, load_table, table_to_urdf

URDF_DIR = shipped_robots_dir()
SEED_TABLE = URDF_DIR / "tables" / "five_link_biped.table.toml"
RABBIT_TABLE = URDF_DIR / "tables" / "rabbit.table.toml"

#: RABBIT in the closed form's order (stance shank, stance thigh, torso, swing thigh,
#: swing shank); d_i from the joint nearer the stance foot, I_i about the COM.
RABBIT_CLOSED_FORM = dict(
    masses=np.array([3.2, 6.8, 12.0, 6.8, 3.2]),
    lengths=np.array([0.4, 0.4, 0.625, 0.4, 0.4]),
    com_distances=np.array([0.4 - 0.24, 0.4 - 0.11, 0.24, 0.11, 0.24]),
    inertias=np.array([0.20, 0.47, 1.33, 0.47, 0.20]),
)

#: Spec entries the seed table must reproduce (all but the file locations).
SPEC_KEYS = (
    "name",
    "description",
    "torso_link",
    "legs",
    "sole",
    "foot",
    "torque_limits_Nm",
    "ankle_actuated",
    "ankle_torque_limit_Nm",
    "joint_limits_rad",
    "paper_limits",
    "locked_joints",
)


def _toml_text(data: dict) -> str:
    """TOML for a table of scalars, arrays and one level of sub-tables."""
    lines = [f"{k} = {json.dumps(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for key, table in data.items():
        if isinstance(table, dict):
            lines += ["", f"[{key}]", *(f"{k} = {json.dumps(v)}" for k, v in table.items())]
    return "\n".join(lines) + "\n"


def _seed_table_with(tmp_path: Path, changes: dict[tuple[str, str], object]) -> Path:
    """The seed table with ``{(section, key): value}`` changed, written to tmp_path."""
    data = tomllib.loads(SEED_TABLE.read_text())
    for (section, key), value in changes.items():
        data[section][key] = value
    path = tmp_path / "changed.table.toml"
    path.write_text(_toml_text(data))
    return path


def _assert_same_dynamics(robot: bc.Robot, reference: bc.Robot, rng: np.random.Generator) -> None:
    """D, h in both stances and the mass matrix agree to 1e-12 at seeded random states."""
    for stance in ("left", "right"):
        coords = bc.StanceCoordinates(robot, stance=stance)
        coords_ref = bc.StanceCoordinates(reference, stance=stance)
        for _ in range(20):
            theta, dtheta = random_state(rng)
            D, h = coords.dynamics(theta, dtheta)
            D_ref, h_ref = coords_ref.dynamics(theta, dtheta)
            np.testing.assert_allclose(D, D_ref, rtol=0, atol=1e-12)
            np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-12)
    data, data_ref = robot.model.createData(), reference.model.createData()
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, robot.model.nq)
        np.testing.assert_allclose(
            pin.crba(robot.model, data, q), pin.crba(reference.model, data_ref, q), atol=1e-12
        )


def test_seed_table_regenerates_the_shipped_dynamics(tmp_path, rng):
    _, spec_path = table_to_urdf(SEED_TABLE, tmp_path / "five_link_biped.urdf")
    _assert_same_dynamics(bc.load_robot(spec_path), bc.load_robot("five_link"), rng)


def test_seed_table_regenerates_the_shipped_spec_and_limits(tmp_path):
    _, spec_path = table_to_urdf(SEED_TABLE, tmp_path / "five_link_biped.urdf")
    robot, shipped = bc.load_robot(spec_path), bc.load_robot("five_link")
    for key in SPEC_KEYS:
        assert getattr(robot.spec, key) == getattr(shipped.spec, key), key
    for limits in ("lowerPositionLimit", "upperPositionLimit", "effortLimit", "velocityLimit"):
        np.testing.assert_array_equal(
            getattr(robot.model, limits), getattr(shipped.model, limits), err_msg=limits
        )


def test_inertia_about_a_joint_and_com_from_the_far_end_give_the_same_robot(tmp_path, rng):
    # The thigh given as a user might copy it from another paper: COM from the knee,
    # inertia about the knee; the parallel-axis theorem must give back I_com = 0.033.
    mass, length, com_below_hip = 5.28, 0.302, 0.066
    table = _seed_table_with(
        tmp_path,
        {
            ("thigh", "com_m"): length - com_below_hip,
            ("thigh", "com_from"): "knee",
            ("thigh", "inertia_kgm2"): 0.033 + mass * (length - com_below_hip) ** 2,
            ("thigh", "inertia_about"): "knee",
            ("torso", "com_m"): 0.486 - 0.282,
            ("torso", "com_from"): "top",
        },
    )
    _, spec_path = table_to_urdf(table, tmp_path / "converted.urdf")
    assert load_table(table).inertia_about_com_kgm2("thigh") == pytest.approx(0.033, abs=1e-15)
    _assert_same_dynamics(bc.load_robot(spec_path), bc.load_robot("five_link"), rng)


def test_rabbit_loads_with_its_published_mass_and_legs():
    robot = bc.load_robot(URDF_DIR / "rabbit.toml")
    assert robot.name == "rabbit"
    assert robot.total_mass_kg == pytest.approx(12 + 2 * (6.8 + 3.2), abs=1e-12)
    for side in ("left", "right"):
        leg = robot.leg(side)
        assert (leg.thigh_length_m, leg.shank_length_m) == pytest.approx((0.4, 0.4), abs=1e-15)
    assert not robot.spec.ankle_actuated
    np.testing.assert_array_equal(robot.torque_limits_Nm(), [150, 150, 150, 150, 0, 0])


@pytest.mark.parametrize("stance", ["left", "right"])
def test_rabbit_reduced_dynamics_equal_the_closed_form(rng, stance):
    coords = bc.StanceCoordinates(bc.load_robot(URDF_DIR / "rabbit.toml"), stance=stance)
    for _ in range(20):
        theta, dtheta = random_state(rng)
        D, h = coords.dynamics(theta, dtheta)
        D_ref, h_ref = paper_dynamics(theta, dtheta, **RABBIT_CLOSED_FORM)
        np.testing.assert_allclose(D, D_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-11)


def test_committed_rabbit_files_are_what_its_table_generates(tmp_path):
    (tmp_path / "tables").mkdir()
    table = Path(shutil.copy(RABBIT_TABLE, tmp_path / "tables"))
    urdf_path, spec_path = table_to_urdf(table, tmp_path / "rabbit.urdf")
    assert urdf_path.read_text() == (URDF_DIR / "rabbit.urdf").read_text()
    assert spec_path.read_text() == (URDF_DIR / "rabbit.toml").read_text()


def test_cli_writes_a_urdf_and_spec_that_load(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="bipedctl")
    add_urdf_parser(parser.add_subparsers())
    urdf_path, spec_path = tmp_path / "out" / "my_rabbit.urdf", tmp_path / "specs" / "mine.toml"
    argv = ["urdf", "from-table", str(RABBIT_TABLE), "-o", str(urdf_path), "--spec", str(spec_path)]
    args = parser.parse_args(argv)
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert str(urdf_path) in out and str(spec_path) in out and "32.000 kg" in out
    assert 'urdf = "../out/my_rabbit.urdf"' in spec_path.read_text()
    robot = bc.load_robot(spec_path)
    assert robot.urdf_path.resolve() == urdf_path.resolve()
    assert robot.visual_model().ngeoms == 7
    help_args = parser.parse_args(["urdf"])
    assert help_args.func(help_args) == 2


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({("thigh", "length_m"): -0.302}, r"thigh\.length_m = -0\.302 is not positive"),
        ({("torso", "mass_kg"): 0.0}, r"torso\.mass_kg = 0\.0 is not positive"),
        ({("shank", "com_m"): 0.4}, r"shank\.com_m = 0\.4 m puts the COM outside the link"),
        ({("thigh", "com_m"): -0.01}, r"thigh\.com_m = -0\.01 m puts the COM outside"),
        ({("shank", "inertia_kgm2"): -0.033}, r"shank\.inertia_kgm2 = -0\.033 is not positive"),
        ({("thigh", "colour"): "red"}, r"unknown key 'thigh\.colour'"),
        ({("thigh", "com_from"): "ankle"}, r"thigh\.com_from = 'ankle' is not a point"),
        ({("torso", "inertia_about"): "knee"}, r"torso\.inertia_about = 'knee' is not a point"),
        (  # 0.033 kg m² about the knee < 2.23 kg × (0.143 m)²: no positive I about the COM.
            {("shank", "inertia_about"): "knee"},
            r"shank\.inertia_kgm2 = 0\.033 kg·m² about the knee is not more than m·r²",
        ),
        ({("hip", "lower_rad"): 2.0}, r"hip limits \[2\.0, 1\.1\] rad are empty"),
        ({("sole", "heel_m"): [0.3, 0.0]}, r"not behind toe"),
        ({("foot", "inertia_kgm2"): -1.0}, r"foot.inertia_kgm2"),
    ],
)
def test_bad_tables_are_rejected_naming_the_item(tmp_path, changes, match):
    table = _seed_table_with(tmp_path, changes)
    with pytest.raises(TableError, match=match) as info:
        table_to_urdf(table, tmp_path / "bad.urdf")
    assert str(table) in str(info.value) and info.value.fix
    assert not (tmp_path / "bad.urdf").exists()


def test_spec_path_that_would_overwrite_the_table_is_refused(tmp_path):
    table = Path(shutil.copy(SEED_TABLE, tmp_path / "robot.toml"))
    with pytest.raises(TableError, match="would overwrite the table"):
        table_to_urdf(table, tmp_path / "robot.urdf")
    assert table.read_text() == SEED_TABLE.read_text()
