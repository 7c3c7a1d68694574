"""The run's record and summary are typed; files keep their content and say their format."""

from __future__ import annotations

import json
import zipfile
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.hybrid.record import RunRecord, RunResult
from bipedctl.hybrid.trajectory import FORMAT_VERSION, TrajectoryFileError
from bipedctl.outputs.schema import metrics_schema
from bipedctl.outputs.summary import Summary, SummaryFileError, load_summary

FORMAT1 = Path(__file__).parent / "data" / "format1"


@pytest.fixture(scope="module")
def short_run():
    paper = bc.load_scenario("paper-physical")
    return bc.simulate(replace(paper, simulation=replace(paper.simulation, max_time_s=0.04)))


def test_the_shipped_schema_is_the_one_the_summary_record_generates():
    shipped = json.loads(resources.files("bipedctl.outputs").joinpath("metrics.schema.json")
                         .read_text())  # fmt: skip
    assert shipped == metrics_schema()


def test_the_summary_reads_as_the_dict_metrics_json_holds(short_run):
    summary = bc.summarize(short_run)
    assert isinstance(summary, Summary)
    assert summary["actuation"]["changed_fraction"] == summary.actuation.changed_fraction
    assert dict(summary) == summary.to_json() and list(summary)[0] == "format_version"
    assert summary["torque_limits"] == list(short_run.record.robot.torque_limits_Nm)


def test_a_trajectory_round_trips_with_its_record(tmp_path, short_run):
    loaded = bc.Trajectory.load(short_run.save(tmp_path / "t.npz"))
    assert loaded.record == short_run.record and loaded.result == short_run.result
    assert isinstance(loaded.record, RunRecord) and isinstance(loaded.result, RunResult)
    for name in ("q", "v", "u", "contact_point_forces_N", "actuation_binding"):
        assert np.array_equal(getattr(loaded, name), getattr(short_run, name))
    assert loaded.events == short_run.events
    with np.load(tmp_path / "t.npz") as data:
        assert int(data["format_version"]) == FORMAT_VERSION


#: Format-1 fields whose definition changed with the verdict of the plant's contact truth.
REDEFINED = {
    "min_normal_force",
    "max_friction_ratio",
    "tensile_contact_fraction",
    "handover_samples",
    "max_slip_distance_m",
    "physically_valid",
    "validity_reasons",
}


def test_a_run_folder_of_format_1_still_loads_and_summarizes_to_its_metrics():
    """The typed pipeline recomputes the old file's metrics.json from its trajectory.

    Every field whose definition is unchanged comes out equal; the contact fields of
    :data:`REDEFINED` now read the plant's truth.
    """
    traj = bc.Trajectory.load(FORMAT1 / "trajectory.npz")
    assert traj.record.scenario == "format1-sample" and traj.outcome == "truncated"
    assert traj.record.plant.contact_model == "frictional" and not traj.record.plant.holds_feet
    assert traj.record.robot.soles and len(traj) == 41
    old = json.loads((FORMAT1 / "metrics.json").read_text())
    new = bc.summarize(traj).to_json()
    assert new.pop("format_version") == 2 and "format_version" not in old
    assert old.pop("versions") and new.pop("versions") is None
    assert {k: v for k, v in new.items() if k in old and k not in REDEFINED} == {
        k: v for k, v in old.items() if k not in REDEFINED
    }
    stored = load_summary(FORMAT1 / "metrics.json")
    assert stored.format_version == 1 and stored.outcome == "truncated"


def test_a_file_of_a_newer_format_is_refused_naming_its_version(tmp_path, short_run):
    path = short_run.save(tmp_path / "t.npz")
    newer = tmp_path / "newer.npz"
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(newer, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "format_version.npy":
                buffer = tmp_path / "v.npy"
                np.save(buffer, np.array(FORMAT_VERSION + 1))
                data = buffer.read_bytes()
            target.writestr(item, data)
    with pytest.raises(TrajectoryFileError, match=f"format {FORMAT_VERSION + 1}"):
        bc.Trajectory.load(newer)
    metrics = tmp_path / "metrics.json"
    metrics.write_text(json.dumps({**bc.summarize(short_run).to_json(), "format_version": 99}))
    with pytest.raises(SummaryFileError, match="format 99"):
        load_summary(metrics)
