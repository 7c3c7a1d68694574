"""SIGTERM (what a batch queue or ``kill`` sends) stops run, compare and sweep as Ctrl-C does.

Each case starts the command line in a subprocess, sends SIGTERM while it
computes, and checks what Ctrl-C would have kept: the partial run written and
marked incomplete, the finished comparison rows, the finished sweep rows (a resume
then runs each missing run once), exit code 143 and no traceback.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from bipedctl.config import mapping_toml
from bipedctl.sweeps import load_sweep
from bipedctl.sweeps.runner import execute_serial
from bipedctl.sweeps.spec import runs

COMMAND = [sys.executable, "-m", "bipedctl.cli"]


def _terminated(argv: list[str], cwd: Path, after_s: float) -> tuple[int, str, str]:
    """Start ``bipedctl argv``, SIGTERM it ``after_s`` after its first line; (code, out, err)."""
    process = subprocess.Popen(
        [*COMMAND, *argv], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert process.stdout is not None
    first = process.stdout.readline()  # the command has parsed its input and started
    time.sleep(after_s)
    assert process.poll() is None, f"it ended before the signal: {first}"
    os.kill(process.pid, signal.SIGTERM)
    out, err = process.communicate(timeout=120)
    return process.returncode, first + out, err


@pytest.mark.slow
def test_sigterm_mid_run_writes_the_partial_run_marked_incomplete(tmp_path):
    argv = ["run", "paper-walk", "--steps", "40", "--out", "out", "--no-figures",
            "--no-animation"]  # fmt: skip
    code, out, err = _terminated(argv, tmp_path, after_s=1.5)
    assert code == 143, err
    assert "Traceback" not in err and "SIGTERM" in err
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["outcome"] == "interrupted"
    assert "SIGTERM" in metrics["stop_reason"]
    assert 0 < metrics["steps_completed"] < 40


@pytest.mark.slow
def test_sigterm_mid_compare_keeps_the_finished_controllers(tmp_path):
    argv = ["compare", "paper-walk", "--controllers", "ctc,pd,smc", "--out", "out"]
    code, out, err = _terminated(argv, tmp_path, after_s=2.5)
    assert code == 143, err
    assert "Traceback" not in err and " interrupted (SIGTERM)" in out
    names = ["ctc", "pd", "smc"]
    stopped = next(i for i, name in enumerate(names) if f"{name} ... interrupted" in out)
    for index, name in enumerate(names):
        path = tmp_path / "out" / f"metrics-{name}.json"
        if index > stopped:
            assert not path.exists()  # never started
        else:
            complete = json.loads(path.read_text())["complete"]
            assert complete is (index < stopped), name  # the stopped one: partial, marked


@pytest.mark.slow
def test_sigterm_mid_sweep_stores_the_finished_rows_and_a_resume_runs_each_run_once(tmp_path):
    sweep = {"name": "terminated", "seed": 3, "base": "paper", "controllers": ["pd"],
             "samples": 150, "trajectories": {"falls": False, "outliers": 0},
             "parameters": [{"name": "scale", "keys": ["plant.mass_scale"], "kind": "uniform",
                             "low": 0.9, "high": 1.1}]}  # fmt: skip
    (tmp_path / "sweep.toml").write_text(mapping_toml(sweep))
    code, out, err = _terminated(["sweep", "sweep.toml", "--out", "out", "--workers", "1"],
                                 tmp_path, after_s=9.0)  # fmt: skip
    assert code == 143, err
    assert "Traceback" not in err and "leaked" not in err and "interrupted (SIGTERM)" in err
    parts = sorted((tmp_path / "out" / "runs").glob("part-*.parquet"))
    stored = [i for part in parts for i in pq.read_table(part)["run_id"].to_pylist()]
    assert 0 < len(stored) < 150, "the signal did not land mid-sweep"
    spec = load_sweep(tmp_path / "sweep.toml")
    table = execute_serial(spec, tmp_path / "out").table()
    every = [i for part in (tmp_path / "out" / "runs").glob("part-*.parquet")
             for i in pq.read_table(part)["run_id"].to_pylist()]  # fmt: skip
    assert sorted(every) == [run.run_id for run in runs(spec)]  # each run once, none lost
    assert table.column("error").to_pylist() == [None] * 150
