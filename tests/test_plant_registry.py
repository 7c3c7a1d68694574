"""Plants are registered plug-ins: names, one construction path, settings checked by the plant."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.errors import ConfigurationError
from bipedctl.hybrid import RunSetup
from bipedctl.plant import (
    FrictionalPlant,
    FrictionalSettings,
    IdealPlant,
    PlantError,
    available_plants,
    plant_class,
    register_plant,
    register_plant_reference,
)
from bipedctl.plant import registry as plant_registry
from bipedctl.scenarios.scenario import PlantConfig


def test_the_shipped_plants_are_registered_by_name():
    assert {"ideal", "frictional", "mujoco"} <= set(available_plants())
    assert plant_class("ideal") is IdealPlant and plant_class("frictional") is FrictionalPlant
    assert IdealPlant.holds_feet and not FrictionalPlant.holds_feet


def test_an_unknown_plant_lists_the_registered_ones():
    with pytest.raises(PlantError) as info:
        plant_class("sticky")
    assert "'sticky'" in info.value.problem
    assert all(name in (info.value.fix or "") for name in available_plants())


def test_a_name_registers_once(monkeypatch):
    monkeypatch.setattr(plant_registry, "_PLANTS", dict(plant_registry._PLANTS))
    with pytest.raises(PlantError, match="already registered"):
        register_plant("ideal")(type("Again", (IdealPlant,), {}))
    with pytest.raises(PlantError, match="not a Plant subclass"):
        register_plant("thing")(dict)  # type: ignore[arg-type]


def test_a_plant_whose_module_is_missing_names_the_extra_to_install(monkeypatch):
    monkeypatch.setattr(plant_registry, "_PLANTS", dict(plant_registry._PLANTS))
    register_plant_reference("quantum", "bipedctl_no_such_module:QuantumPlant", extra="quantum")
    with pytest.raises(PlantError) as info:
        plant_class("quantum")
    assert 'pip install "bipedctl[quantum]"' in (info.value.fix or "")


def test_each_plant_reads_its_own_settings_strictly():
    frictional = PlantConfig(contact="frictional", friction_coefficient=0.4,
                             settings={"tolerance_Ns": 1e-8, "max_iterations": 50})  # fmt: skip
    settings = FrictionalPlant.settings_from(frictional)
    assert settings == FrictionalSettings(friction_coefficient=0.4, tolerance_Ns=1e-8,
                                          max_iterations=50)  # fmt: skip
    with pytest.raises(ConfigurationError, match="plant.settings.tolerance"):
        FrictionalPlant.settings_from(replace(frictional, settings={"tolerance": 1e-8}))
    with pytest.raises(ConfigurationError, match="repeats a key of \\[plant\\]"):
        FrictionalPlant.settings_from(replace(frictional, settings={"friction_coefficient": 1}))
    with pytest.raises(ConfigurationError, match="takes no \\[plant.settings\\]"):
        IdealPlant.settings_from(PlantConfig(settings={"tolerance_Ns": 1e-8}))


def test_a_scenario_with_a_bad_plant_setting_fails_at_load(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\nseed = 0\n[plant]\ncontact = "frictional"\n'
                    "[plant.settings]\nmax_iteration = 5\n")  # fmt: skip
    with pytest.raises(bc.ScenarioError, match="plant.settings.max_iteration"):
        bc.load_scenario(path)


def test_the_scenario_settings_reach_the_plant_the_simulator_builds():
    scenario = bc.load_scenario("paper-physical")
    scenario = replace(scenario, plant=replace(scenario.plant, settings={"tolerance_Ns": 1e-9}))
    plant = bc.Simulator(scenario).loop.plant
    assert isinstance(plant, FrictionalPlant) and plant.settings.tolerance_Ns == 1e-9
    assert plant.settings.friction_coefficient == scenario.plant.friction_coefficient


class _MirroredIdeal(IdealPlant):
    """A contact model defined outside bipedctl: the ideal plant under another name."""

    name = "mirror"


@pytest.mark.slow
def test_a_new_contact_model_runs_without_touching_the_simulator(monkeypatch):
    """Registered under a new name, a plant runs the paper's step; its record names it."""
    monkeypatch.setattr(plant_registry, "_PLANTS", dict(plant_registry._PLANTS))
    register_plant("mirror")(_MirroredIdeal)
    paper = bc.load_scenario("paper")
    mirrored = bc.simulate(replace(paper, plant=replace(paper.plant, contact="mirror")))
    original = bc.simulate(paper)
    assert mirrored.record.plant.contact_model == "mirror"
    assert np.array_equal(mirrored.q, original.q)  # the same physics, bit for bit


def test_the_simulator_and_the_closed_loop_build_the_same_plant():
    scenario = bc.load_scenario("paper-physical")
    setup = RunSetup.from_scenario(scenario)
    loop = bc.closed_loop(scenario)
    simulator = bc.Simulator(scenario)
    for plant in (loop.plant, simulator.loop.plant, setup.make_plant()):
        assert type(plant) is FrictionalPlant
        assert plant.settings == FrictionalPlant.settings_from(scenario.plant)
        assert plant.robot.total_mass_kg == pytest.approx(1.2 * setup.nominal.total_mass_kg)
