"""Strict scenario TOML: shipped scenarios load; every malformed input names its key."""

from __future__ import annotations

import dataclasses

import pytest

import bipedctl as bc
from bipedctl.scenarios.scenario import shipped_scenarios


def _write(tmp_path, text: str):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


BASE = 'name = "t"\nseed = 1\n'


def test_shipped_scenarios_state_the_paper_setup():
    assert {"paper", "paper-walk"} <= set(shipped_scenarios())
    paper = bc.load_scenario("paper")
    assert paper.plant.mass_scale == paper.plant.inertia_scale == 1.2
    assert [(p.t_s, p.link, p.mass_kg) for p in paper.events.payloads] == [(0.5, "torso", 5.0)]
    torque = paper.events.torques[0]
    assert (torque.t_s, torque.torque_Nm, torque.link) == (0.4, 5.0, "torso")
    assert torque.duration_s > 0
    assert paper.gait.step_length_m == 0.6 and paper.simulation.initial_velocity == "zero"
    assert paper.controller.name == "anftsm" and paper.simulation.steps == 1
    assert bc.load_scenario("paper-walk").simulation.steps == 10


@pytest.mark.parametrize(
    ("text", "named"),
    [
        (BASE + "colour = 3\n", "colour"),
        (BASE + "[plant]\nmass_scale = 1.2\nmas_scale = 1\n", "plant.mas_scale"),
        (BASE + "[plant]\nmass_scale = 'heavy'\n", "plant.mass_scale"),
        (BASE + "[simulation]\nsteps = 1.5\n", "simulation.steps"),
        (BASE + "[simulation]\ninitial_velocity = 'fast'\n", "simulation.initial_velocity"),
        (BASE + "[gait]\nstep_lenght_m = 0.6\n", "gait.step_lenght_m"),
        (BASE + "[[events.torques]]\nt_s = 0.4\nduration_s = 0.1\nlink = 'torso'\n",
         "events.torques[0].torque_Nm"),
        (BASE + "[[events.payloads]]\nt_s = 0.5\nlink = 'torso'\nmass_kg = 5\nextra = 1\n",
         "events.payloads[0].extra"),
        ('name = "t"\n', "seed"),
        (BASE + "[simulation]\nplant_dt_s = 0.0003\n", "plant_dt_s"),
        (BASE + "steps = [\n", "not valid TOML"),
        (BASE + "[plant]\nfriction_coefficient = -0.1\n", "plant.friction_coefficient"),
        (BASE + "[plant]\nfriction_coefficient = nan\n", "plant.friction_coefficient"),
        (BASE + "[plant]\ncontact = 'icy'\n", "plant.contact"),
        (BASE + "[simulation]\ntouchdown_force_fraction = 1.5\n", "touchdown_force_fraction"),
        (BASE + "[simulation]\nreference_blend_s = -0.1\n", "simulation.reference_blend_s"),
        (BASE + "[simulation]\ntouchdown_search_speed_mps = 0\n", "touchdown_search_speed_mps"),
        (BASE + "[simulation]\ntouchdown_debounce_s = inf\n", "touchdown_debounce_s"),
        (BASE + "[actuation]\nfriction_fraction = 1.2\n", "actuation.friction_fraction"),
        (BASE + "[actuation]\nmin_normal_force_fraction = 1\n", "min_normal_force_fraction"),
        (BASE + "[actuation]\ncop_margin_m = -0.01\n", "actuation.cop_margin_m"),
        (BASE + "[actuation]\nfoot_servo_hz = 0\n", "actuation.foot_servo_hz"),
        (BASE + "[[events.torques]]\nt_s = 0.4\nduration_s = 0.0005\nlink = 'torso'\n"
         "torque_Nm = 5.0\n", "events.torques[0].duration_s"),
    ],
    ids=["top", "nested", "type", "int", "literal", "gait", "missing-in-array",
         "unknown-in-array", "no-seed", "dt-ratio", "syntax", "friction-negative", "friction-nan",
         "contact-unknown", "touchdown-force", "blend", "search-speed", "debounce",
         "layer-friction", "layer-normal", "layer-cop", "servo", "short-torque"],
)  # fmt: skip
def test_malformed_scenarios_name_the_key(tmp_path, text, named):
    with pytest.raises(bc.ScenarioError) as info:
        bc.load_scenario(_write(tmp_path, text))
    assert named in str(info.value)


def test_unknown_scenario_lists_the_shipped_ones():
    with pytest.raises(bc.ScenarioError, match="paper-walk"):
        bc.load_scenario("no-such-scenario")


def test_minimal_scenario_takes_stated_defaults(tmp_path):
    scenario = bc.load_scenario(_write(tmp_path, BASE))
    assert scenario.robot == "five_link"
    assert scenario.simulation.control_rate_hz == 1000.0
    assert scenario.simulation.plant_dt_s == 1e-3
    assert scenario.controller.name == "anftsm"


def _seed_spec_without_foot(tmp_path) -> str:
    """The seed robot's spec with its [foot] table removed (point feet, ankle motors)."""
    shipped = bc.shipped_robot_specs()["five_link"]
    text = shipped.read_text()
    start = text.index("\n[foot]\n")
    end = text.index("\n[", start + 1)
    text = text[:start] + text[end:]
    text = text.replace(
        'urdf = "five_link_biped.urdf"', f'urdf = "{shipped.parent}/five_link_biped.urdf"'
    )
    path = tmp_path / "pointy.toml"
    path.write_text(text.replace('name = "five_link"', 'name = "pointy"'))
    return str(path)


@pytest.mark.parametrize(
    ("plant", "robot", "named"),
    [
        ({"contact": "frictional"}, "pointy", "[foot]"),
        ({"contact": "frictional", "feet": "point"}, "five_link", "cannot take an ankle torque"),
        ({"feet": "sole"}, "rabbit", "[foot]"),
        ({"contact": "frictional", "virtual_ankle_torque": True}, "rabbit",
         "plant.virtual_ankle_torque"),
    ],
    ids=["frictional-without-feet", "frictional-point-feet", "soles-without-foot",
         "virtual-ankles-on-a-real-floor"],
)  # fmt: skip
def test_a_plant_the_robot_cannot_have_is_refused_naming_the_key(tmp_path, plant, robot, named):
    from dataclasses import replace

    from bipedctl.scenarios.scenario import PlantConfig

    robot = _seed_spec_without_foot(tmp_path) if robot == "pointy" else robot
    scenario = replace(bc.load_scenario("paper"), robot=robot, plant=PlantConfig(**plant))
    with pytest.raises(bc.ScenarioError) as info:
        bc.Simulator(scenario)
    assert named in str(info.value) and "fix:" in str(info.value)


@pytest.mark.parametrize(
    ("ideal", "physical"), [("paper", "paper-physical"), ("paper-walk", "paper-walk-physical")]
)
def test_the_shipped_physical_scenarios_are_the_papers_on_a_physical_floor(ideal, physical):
    """The TOMLs restate Scenario.on_physical_floor(); they must not drift apart."""
    moved = bc.load_scenario(ideal).on_physical_floor()
    shipped = bc.load_scenario(physical)
    differ = {key for key, value in dataclasses.asdict(moved).items()
              if dataclasses.asdict(shipped)[key] != value}  # fmt: skip
    assert differ == {"name", "description"}
    assert moved.description.startswith(bc.load_scenario(ideal).description)
