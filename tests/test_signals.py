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
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import IO

import pyarrow.parquet as pq
import pytest

from bipedctl.config import mapping_toml
from bipedctl.scenarios.scenario import load_scenario, scenario_toml
from bipedctl.sweeps import load_sweep
from bipedctl.sweeps.runner import execute_serial
from bipedctl.sweeps.sweep_spec import runs

#: ``python -m bipedctl`` as a terminal starts it: SIGINT and SIGTERM at their defaults and
#: no signal blocked, whatever this test process inherited or does in its other threads
#: (under the full suite a group SIGINT was twice ignored by a sweep that then ran to its
#: end; the command's signal state at the signal is kept in SIGNAL_STATE for the message).
COMMAND = [sys.executable, "-c",
           "import os, signal, sys; signal.pthread_sigmask(signal.SIG_SETMASK, []);"
           " signal.signal(signal.SIGINT, signal.SIG_DFL);"
           " signal.signal(signal.SIGTERM, signal.SIG_DFL);"
           " os.execv(sys.executable,"
           " [sys.executable, '-m', 'bipedctl', *sys.argv[1:]])"]  # fmt: skip
SIGNAL_STATE: dict[str, str] = {}


def _terminated(
    argv: list[str],
    cwd: Path,
    after_s: float = 0.0,
    signum: int = signal.SIGTERM,
    group: bool = False,
    lines: int = 1,
    ready: Callable[[], bool] = lambda: True,
    cpu_s: float = 0.0,
) -> tuple[int, str, str]:
    """Start ``bipedctl argv``, signal it when it is at the point wanted; (code, out, err).

    The point: the command has printed ``lines`` lines (the first: it has parsed
    its input and started), then ``ready()``, then it has computed ``cpu_s`` more
    seconds of CPU (as many steps on a loaded machine as on a quiet one), then
    ``after_s`` have passed. With ``group`` the signal goes to the command's whole
    process group, as a terminal's Ctrl-C and a batch queue's stop do: its worker
    processes get it too.
    """
    process = subprocess.Popen(
        [*COMMAND, *argv], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=group,
    )  # fmt: skip
    assert process.stdout is not None and process.stderr is not None
    out: list[str] = []
    err: list[str] = []
    # Threads read both pipes to their end: nothing a reader buffered is lost, and
    # a command writing much to one pipe never blocks on it.
    readers = [threading.Thread(target=_read, args=pipe, daemon=True)
               for pipe in ((process.stdout, out), (process.stderr, err))]  # fmt: skip
    for reader in readers:
        reader.start()
    deadline = time.monotonic() + 120
    while (len(out) < lines or not ready()) and process.poll() is None:
        assert time.monotonic() < deadline, "never ready"
        time.sleep(0.02)
    computed_s = _cpu_s(process.pid) if process.poll() is None else 0.0  # ended: asserted below
    while process.poll() is None and _cpu_s(process.pid) < computed_s + cpu_s:
        assert time.monotonic() < deadline, "never computed enough"
        time.sleep(0.02)
    time.sleep(after_s)
    assert process.poll() is None, f"it ended before the signal: {''.join(out)}"
    status = Path(f"/proc/{process.pid}/status").read_text().splitlines()
    SIGNAL_STATE["at the signal"] = " ".join(
        line for line in status if line.startswith(("SigBlk", "SigIgn", "SigCgt"))
    )
    if group:
        os.killpg(process.pid, signum)
    else:
        os.kill(process.pid, signum)
    process.wait(timeout=120)
    for reader in readers:
        reader.join(timeout=120)
    return process.returncode, "".join(out), "".join(err)


def _read(pipe: IO[str], into: list[str]) -> None:
    """Append ``pipe``'s lines to ``into`` as they come, to its end."""
    for line in pipe:
        into.append(line)


def _cpu_s(pid: int) -> float:
    """The CPU time process ``pid`` has used [s]: user + system (``/proc/PID/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.slow
def test_sigterm_mid_run_writes_the_partial_run_marked_incomplete(tmp_path):
    argv = ["run", "paper-walk", "--steps", "40", "--out", "out", "--no-figures",
            "--no-animation"]  # fmt: skip
    # 0.5 s of CPU after its first line: ~4 of the 40 steps on the compiled core.
    code, out, err = _terminated(argv, tmp_path, cpu_s=0.5)
    assert code == 143, err
    assert "Traceback" not in err and "SIGTERM" in err
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["outcome"] == "interrupted"
    assert "SIGTERM" in metrics["stop_reason"]
    assert 0 < metrics["steps_completed"] < 40


@pytest.mark.slow
def test_sigterm_mid_compare_keeps_the_finished_controllers(tmp_path):
    # The signal comes once the first controller's line has ended (its run is over)
    # and the second's run has computed 0.1 s: of the ~0.5 s its 6 steps take.
    walk = load_scenario("paper-walk")
    scenario = replace(walk, simulation=replace(walk.simulation, steps=6))
    (tmp_path / "paper-walk-6.toml").write_text(scenario_toml(scenario))
    argv = ["compare", "paper-walk-6.toml", "--controllers", "ctc,pd,smc", "--out", "out"]
    code, out, err = _terminated(argv, tmp_path, lines=2, cpu_s=0.1)
    assert code == 143, err
    assert "Traceback" not in err and " interrupted (SIGTERM)" in out
    names = ["ctc", "pd", "smc"]
    stopped = next(i for i, name in enumerate(names) if f"{name} ... interrupted" in out)
    assert stopped == 1, out  # signalled mid-run of the second: one before it, one after
    for index, name in enumerate(names):
        path = tmp_path / "out" / f"metrics-{name}.json"
        if index > stopped:
            assert not path.exists()  # never started
        else:
            complete = json.loads(path.read_text())["complete"]
            assert complete is (index < stopped), name  # the stopped one: partial, marked


#: Runs of the signalled sweeps (~0.09 s each: the signal comes 0.1 s after the first
#: ended): half of them fall (a 3000 N·m push), early, and keep their trajectory at
#: once, which shows that runs are finishing. With 12 runs, the ~1 s left after the
#: first was too short on a loaded machine: the sweep ended before the signal, which
#: then landed in the interpreter's exit (code 0).
SAMPLES = 20
#: The group-signal sweeps are never resumed, so runs after the signal cost nothing:
#: ~20 s of runs are left after the first (with 60, ~5 s, the full suite's load still
#: let one such sweep end before its signal).
GROUP_SAMPLES = 200


def _sweep_folder(tmp_path: Path, samples: int = SAMPLES) -> Path:
    sweep = {"name": "terminated", "seed": 3, "base": "paper", "controllers": ["pd"],
             "samples": samples, "trajectories": {"falls": True, "outliers": 0},
             "parameters": [{"name": "push_Nm", "keys": ["events.torques.0.torque_Nm"],
                             "kind": "choice", "values": [0.0, 3000.0]}]}  # fmt: skip
    (tmp_path / "sweep.toml").write_text(mapping_toml(sweep))
    return tmp_path / "sweep.toml"


def _stored_ids(out: Path) -> list[int]:
    return [i for part in (out / "runs").glob("part-*.parquet")
            for i in pq.read_table(part)["run_id"].to_pylist()]  # fmt: skip


def _a_run_finished(out: Path) -> Callable[[], bool]:
    return lambda: any((out / "trajectories").glob("run-*.npz"))


@pytest.mark.slow
def test_sigterm_mid_sweep_stores_the_finished_rows_and_a_resume_runs_each_run_once(tmp_path):
    """SIGTERM to the client alone, as `kill PID` sends it."""
    path, out = _sweep_folder(tmp_path), tmp_path / "out"
    code, printed, err = _terminated(["sweep", "sweep.toml", "--out", "out", "--workers", "1"],
                                     tmp_path, 0.1, ready=_a_run_finished(out))  # fmt: skip
    assert code == 143, err
    assert "Traceback" not in err and "leaked" not in err and "interrupted (SIGTERM)" in err
    stored = _stored_ids(out)
    assert 0 < len(stored) < SAMPLES, "the signal did not land mid-sweep"
    spec = load_sweep(path)
    table = execute_serial(spec, out).table()
    assert sorted(_stored_ids(out)) == [run.run_id for run in runs(spec)]  # each once, none lost
    assert table.column("error").to_pylist() == [None] * SAMPLES


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_to_the_whole_group_stops_the_sweep_without_worker_tracebacks(
    tmp_path, signum, code
):
    """Ctrl-C in a terminal, or a batch queue's stop, reaches the workers too: they leave it."""
    _sweep_folder(tmp_path, GROUP_SAMPLES)
    argv = ["sweep", "sweep.toml", "--out", "out", "--workers", "1"]
    returned, printed, err = _terminated(argv, tmp_path, 0.1, signum=signum, group=True,
                                         ready=_a_run_finished(tmp_path / "out"))  # fmt: skip
    assert returned == code, err or (
        f"the sweep ended after the signal as if it had none ({SIGNAL_STATE}): {printed}"
    )
    assert "Traceback" not in err and "leaked" not in err and "KeyboardInterrupt" not in err
    assert err.strip().splitlines()[-1].startswith("bipedctl sweep: interrupted")
    stored = _stored_ids(tmp_path / "out")
    assert 0 < len(stored) < GROUP_SAMPLES and len(set(stored)) == len(stored)
