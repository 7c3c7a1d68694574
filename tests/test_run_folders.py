"""Run folders: atomic, never mixed, reproducible from their own scenario.toml, strict JSON.

Also what happens to a run its controller (or Ctrl-C) stops: it is written,
marked incomplete, and ``compare`` goes on past it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import jsonschema
import numpy as np
import pytest

import bipedctl as bc
from bipedctl.cli.main import main
from bipedctl.outputs import artifacts, run_folder

FAST = ["--no-figures", "--no-animation"]
SCHEMA = json.loads(resources.files("bipedctl.outputs").joinpath("metrics.schema.json").read_text())


def _strict(text: str) -> object:
    def refuse(constant: str) -> None:
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(text, parse_constant=refuse)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def paper_traj(simulated: Callable[[bc.Scenario], bc.Trajectory]) -> bc.Trajectory:
    """The paper scenario's run, for the tests that only read it."""
    return simulated(bc.load_scenario("paper"))


def _old_run(tmp_path: Path) -> Path:
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text('{"old": true}\n')
    (out / "animation.html").write_text("an earlier run's animation")
    return out


@pytest.mark.slow
def test_a_non_empty_out_is_refused_and_overwrite_replaces_it_whole(tmp_path, capsys):
    out = _old_run(tmp_path)
    before = _snapshot(out)
    assert main(["run", "paper", "--controller", "ctc", "--out", str(out), *FAST]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert _snapshot(out) == before
    assert main(["run", "paper", "--controller", "ctc", "--out", str(out), "--overwrite",
                 *FAST]) == 0  # fmt: skip
    assert not (out / "animation.html").exists()  # nothing of the old run is left beside it
    assert _strict((out / "metrics.json").read_text())["controller"] == "ctc"  # type: ignore[index]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary folder left


def test_an_interrupted_write_leaves_the_old_folder_untouched(tmp_path, monkeypatch, capsys):
    """Ctrl-C after the trajectory and metrics are written, before the report."""
    out = _old_run(tmp_path)
    before = _snapshot(out)

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(artifacts.report, "render", interrupt)
    code = main(["run", "paper", "--controller", "ctc", "--out", str(out), "--overwrite", *FAST])
    assert code == 130
    assert _snapshot(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


@pytest.mark.slow
def test_killing_the_writer_leaves_the_old_folder_or_the_complete_new_one(tmp_path):
    """SIGKILL while the run folder is being written (its temporary sibling exists)."""
    out = _old_run(tmp_path)
    before = _snapshot(out)
    process = subprocess.Popen(
        [sys.executable, "-m", "bipedctl", "run", "paper", "--out", str(out),
         "--overwrite", "--no-animation"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".run.partial-*")) and process.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.002)
    assert process.poll() is None, "the run ended before its folder was seen being written"
    process.send_signal(signal.SIGKILL)  # mid-write: the figures take seconds
    process.wait()
    assert _snapshot(out) == before
    # the next writer removes the dead one's temporary folder
    assert main(["run", "paper", "--controller", "pd", "--out", str(out), "--overwrite",
                 *FAST]) in (0, 1)  # fmt: skip
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_concurrent_default_runs_get_their_own_folders(tmp_path, monkeypatch):
    monkeypatch.setattr(run_folder.time, "strftime", lambda fmt: "20261216-120000")
    claimed: list[Path] = []
    threads = [
        threading.Thread(
            target=lambda: claimed.append(run_folder.claim_run_folder(None, "paper", root=tmp_path))
        )
        for _ in range(8)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(set(claimed)) == 8 and all(path.is_dir() for path in claimed)


@pytest.mark.slow
def test_two_processes_started_together_write_two_complete_folders(tmp_path):
    command = [sys.executable, "-m", "bipedctl", "run", "paper", "--controller", "ctc", *FAST]
    processes = [subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.DEVNULL)
                 for _ in range(2)]  # fmt: skip
    assert [p.wait(timeout=300) for p in processes] == [0, 0]
    folders = sorted((tmp_path / "runs").iterdir())
    assert len(folders) == 2
    for folder in folders:
        assert {"metrics.json", "trajectory.npz", "scenario.toml", "report.md"} <= {
            p.name for p in folder.iterdir()
        }


def test_a_second_writer_of_one_out_fails_at_once_naming_the_first(tmp_path, capsys):
    out = tmp_path / "out"
    with run_folder.writer_lock(out):  # a run of this process is writing out
        assert main(["run", "paper", "--out", str(out), *FAST]) == 2
        err = capsys.readouterr().err
        assert f"'{out}' is being written by another bipedctl process (pid {os.getpid()}" in err
        assert "Traceback" not in err and not out.exists()
        with pytest.raises(run_folder.RunFolderError, match="another bipedctl process"):
            bc.sweep("paper-robustness", out, samples=1)
    assert not (tmp_path / ".out.lock").exists()  # released


@pytest.mark.slow
def test_a_killed_writer_s_lock_is_taken_over(tmp_path, capsys):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / ".out.lock").write_text(f"{dead.pid}\n")
    assert main(["run", "paper", "--controller", "ctc", "--out", str(tmp_path / "out"),
                 *FAST]) == 0  # fmt: skip
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_folder_filled_meanwhile_is_not_replaced_the_run_is_kept_beside_it(tmp_path):
    """A writer that took no lock fills out while the run computes: both results are kept."""
    out = tmp_path / "out"
    with pytest.raises(run_folder.RunFolderError, match="kept in") as info:
        with run_folder.atomic_folder(out) as partial:
            (partial / "mine.txt").write_text("this run")
            out.mkdir()
            (out / "theirs.txt").write_text("another run")
    assert (out / "theirs.txt").read_text() == "another run"
    kept = [p for p in tmp_path.iterdir() if p.name.startswith("out-")]
    assert len(kept) == 1 and (kept[0] / "mine.txt").read_text() == "this run"
    assert str(kept[0]) in str(info.value)


@pytest.mark.slow
def test_two_runs_into_one_out_started_together_cannot_both_succeed(tmp_path):
    out = tmp_path / "out"
    command = [sys.executable, "-m", "bipedctl", "run", "paper", "--controller", "ctc",
               "--out", str(out), *FAST]  # fmt: skip
    processes = [subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                  text=True) for _ in range(2)]  # fmt: skip
    codes = [p.wait(timeout=300) for p in processes]
    errors = [p.stderr.read() for p in processes]  # type: ignore[union-attr]
    assert sorted(codes) == [0, 2], errors
    loser = errors[codes.index(2)]
    assert "is being written by another bipedctl process" in loser or "not empty" in loser
    assert _strict((out / "metrics.json").read_text())["controller"] == "ctc"  # type: ignore[index]


@pytest.mark.slow
def test_a_run_is_reproduced_bit_for_bit_from_its_scenario_toml(tmp_path, capsys):
    first, second = tmp_path / "first", tmp_path / "second"
    overrides = ["--controller", "nftsm", "--steps", "2"]
    assert main(["run", "paper-walk-physical", *overrides, "--out", str(first), *FAST]) == 0
    text = (first / "scenario.toml").read_text()
    for name in ("bipedctl", "pinocchio", "numpy", "scipy", "python"):
        assert f"{name} " in text.splitlines()[0]  # the versions header
    assert json.loads((first / "metrics.json").read_text())["versions"]["pinocchio"]
    assert main(["run", str(first / "scenario.toml"), "--out", str(second), *FAST]) == 0
    a, b = (bc.Trajectory.load(folder / "trajectory.npz") for folder in (first, second))
    for name in ("t_s", "q", "v", "T_theta", "u", "contact_point_forces_N", "phase", "step"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.events == b.events
    assert a.record == b.record
    assert dataclasses.replace(a.result, wall_time_s=0.0) == dataclasses.replace(
        b.result, wall_time_s=0.0
    )
    assert (second / "scenario.toml").read_text() == text  # the same scenario, the same software


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper", "rabbit-walk"])
def test_metrics_json_is_strict_and_follows_the_shipped_schema(tmp_path, capsys, scenario):
    """RABBIT's virtual ankles have no torque limit: null, not Infinity."""
    out = tmp_path / "run"
    assert main(["run", scenario, "--steps", "1", "--out", str(out), *FAST]) == 0
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    for path in out.rglob("metrics.json"):  # the run and its physical companion
        summary = _strict(path.read_text())
        jsonschema.validate(summary, SCHEMA)
    if scenario == "rabbit-walk":
        assert None in summary["torque_limits"]  # type: ignore[index]


def test_the_schema_rejects_what_strict_json_forbids(paper_traj):
    summary = dict(bc.summarize(paper_traj))
    summary["wall_time"] = "fast"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(_strict(artifacts.strict_json(summary)), SCHEMA)


def test_a_controller_raising_mid_run_is_named_and_its_samples_saved(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "paper", "--controller", "failing_controller:Failing", "--out", str(out),
                 *FAST])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "at t = 0.2000 s (ssp, step 0" in err and "'Failing' raised" in err
    summary = _strict((out / "metrics.json").read_text())
    jsonschema.validate(summary, SCHEMA)
    assert summary["complete"] is False and summary["outcome"] == "controller failed"  # type: ignore[index]
    traj = bc.Trajectory.load(out / "trajectory.npz")
    assert len(traj) == 200 and traj.t_s[-1] == pytest.approx(0.199)  # every sample before it
    assert "incomplete" in (out / "report.md").read_text()


@pytest.mark.parametrize("mode, what", [("nan", "not five finite numbers"),
                                        ("shape", "shape (3,)")])  # fmt: skip
def test_a_bad_command_names_the_controller_not_a_fall(mode, what):
    with pytest.raises(bc.ControllerFailure) as info:
        controller = bc.make_controller("failing_controller:Failing", mode=mode)
        bc.simulate(bc.load_scenario("paper"), controller=controller)
    assert what in str(info.value) and "'Failing'" in str(info.value)
    assert info.value.trajectory.result.outcome == "controller failed"  # type: ignore[attr-defined]


def test_a_controller_that_refuses_on_purpose_keeps_its_own_fix():
    """A ControllerError from compute() (the hzd law without a gait) passes on its fix."""
    controller = bc.make_controller("failing_controller:Failing", mode="refuse")
    with pytest.raises(bc.ControllerFailure) as info:
        bc.simulate(bc.load_scenario("paper"), controller=controller)
    assert "'Failing' refused: no gait for this robot at t = 0.2000 s" in info.value.problem
    assert info.value.fix == "design one with the tool"


def test_ctrl_c_mid_run_saves_the_samples_marked_incomplete():
    controller = bc.make_controller("failing_controller:Failing", at_s=0.3, mode="interrupt")
    with pytest.raises(bc.RunInterrupted) as info:
        bc.simulate(bc.load_scenario("paper"), controller=controller)
    traj = info.value.trajectory
    assert len(traj) == 300 and traj.result.complete is False  # type: ignore[attr-defined]
    assert bc.summarize(traj)["outcome"] == "interrupted"  # type: ignore[arg-type]


def test_ctrl_c_at_the_command_line_exits_130_with_the_partial_run(tmp_path, capsys, monkeypatch):
    from bipedctl.hybrid import ClosedLoop

    original = ClosedLoop.step

    def interrupted_step(self):  # Ctrl-C arrives 0.25 s into the run
        _interrupt_after(self.t_s, 0.25)
        return original(self)

    monkeypatch.setattr(ClosedLoop, "step", interrupted_step)
    out = tmp_path / "run"
    assert main(["run", "paper", "--out", str(out), *FAST]) == 130
    captured = capsys.readouterr()
    assert "interrupted (Ctrl-C)" in captured.err and "Traceback" not in captured.err
    summary = _strict((out / "metrics.json").read_text())
    assert summary["outcome"] == "interrupted" and summary["complete"] is False  # type: ignore[index]
    assert "incomplete" in captured.out


def _interrupt_after(t_s: float, at_s: float) -> None:
    if t_s >= at_s:
        raise KeyboardInterrupt


def test_compare_records_a_failing_controller_and_goes_on(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", "paper", "--controllers", "failing_controller:Failing,ctc",
                 "--out", str(out)])  # fmt: skip
    printed = capsys.readouterr().out
    assert code == 0
    table = (out / "comparison.md").read_text()
    rows = _verdicts(table)
    assert rows["failing_controller:Failing"].startswith("controller failed, ")
    assert rows["ctc"].startswith("walked, 1 step; ")
    assert "deliberate failure" in table  # the reason, under the table
    assert (out / "scenario-ctc.toml").is_file() and "failed:" in printed
    assert os.path.getsize(out / "overlay_errors.png") > 0


@pytest.mark.slow
def test_ctrl_c_during_compare_keeps_the_runs_done(tmp_path, capsys, undrawn_figures):
    out = tmp_path / "cmp"
    code = main(["compare", "paper", "--controllers", "ctc,failing_controller:Interrupting,pd",
                 "--out", str(out)])  # fmt: skip
    assert code == 130
    table = (out / "comparison.md").read_text()
    rows = _verdicts(table)
    assert rows["ctc"].startswith("walked, ")
    assert rows["failing_controller:Interrupting"].startswith("interrupted, ")
    assert "pd" not in rows  # not started after Ctrl-C


def _verdicts(comparison_md: str) -> dict[str, str]:
    """Controller → its verdict cell (the last column) in comparison.md's first table."""
    first = comparison_md.split("## Verdict and margins", 1)[1].split("\n## ", 1)[0]
    rows = [line.split(" | ") for line in first.splitlines()[4:] if line.startswith("| ")]
    return {cells[0].removeprefix("| "): cells[-1].removesuffix(" |") for cells in rows}


@pytest.mark.slow
def test_the_verdict_is_told_before_any_figure_and_is_what_metrics_json_holds(
    paper_traj, tmp_path, undrawn_figures
):
    """write_run tells the summary first, then each slow part as it starts.

    The folder is the same as one written without listeners.
    """
    traj = paper_traj
    heard: list[tuple[str, object, set[str]]] = []

    def files_so_far() -> set[str]:
        return {p.name for p in tmp_path.rglob("*") if p.is_file()}

    written = artifacts.write_run(
        traj, tmp_path / "told", animation=False,
        on_metrics=lambda summary: heard.append(("metrics", summary, files_so_far())),
        progress=lambda part: heard.append(("part", part, files_so_far())),
    )  # fmt: skip
    kinds = [kind for kind, _, _ in heard]
    assert kinds[0] == "metrics" and kinds.count("metrics") == 1
    _, summary, before = heard[0]
    assert not any(name.endswith(".png") for name in before)
    told = json.loads(artifacts.strict_json(summary))
    on_disk = json.loads((tmp_path / "told" / "metrics.json").read_text())
    assert told == on_disk
    parts = [what for kind, what, _ in heard if kind == "part"]
    figures = [p for p in written if p.suffix == ".png"]
    assert parts == [f"figures/ ({len(figures)})", "report.md"]
    artifacts.write_run(traj, tmp_path / "quiet", animation=False)
    assert _snapshot(tmp_path / "quiet").keys() == _snapshot(tmp_path / "told").keys()
    assert (tmp_path / "quiet" / "report.md").read_text() == (
        tmp_path / "told" / "report.md").read_text()  # fmt: skip
