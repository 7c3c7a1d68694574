"""Sweeps on a real Dask cluster: equal to serial runs, resumable, surviving a killed worker.

The sweeps here are small (a few runs of the one-step paper scenario) so that
each test takes seconds; the 1000-sample study is ``benchmarks/bench_sweep.py``.
Starting a cluster's worker processes costs more than such a sweep's runs: the
tests here and the policy file's sweep share one local cluster (conftest's
:func:`scheduler`); a sweep's own local cluster is started by the tests of
signals (``--workers``) and of a script without the main guard here. Tests of
the bookkeeping (the command line, resumes, damaged parts, errors) sweep one
parameter and keep one metric, which leaves their reports one small figure.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

import bipedctl as bc
from bipedctl.cli.main import main
from bipedctl.config import mapping_toml
from bipedctl.outputs.metrics import headline_figures, summarize
from bipedctl.scenarios.scenario import ControllerConfig
from bipedctl.sweeps import SweepError, load_sweep
from bipedctl.sweeps import runner as sweep_runner
from bipedctl.sweeps.store import ResultStore
from bipedctl.sweeps.sweep_report import wilson_interval
from bipedctl.sweeps.sweep_spec import apply_values, load_base, runs

SMALL = {
    "name": "small",
    "seed": 7,
    "base": "paper",
    "controllers": ["ctc", "pd"],
    "samples": 3,
    "parameters": [
        {"name": "scale", "keys": ["plant.mass_scale", "plant.inertia_scale"],
         "kind": "uniform", "low": 0.9, "high": 1.4},
        {"name": "push_Nm", "keys": ["events.torques.0.torque_Nm"], "kind": "normal",
         "mean": 5.0, "std": 10.0},
        {"name": "noise", "keys": ["events.sensor_noise.theta_rad"], "kind": "choice",
         "values": [0.0, 0.002]},
    ],
    "trajectories": {"falls": True, "outliers": 1, "outlier_metric": "ise_total"},
}  # fmt: skip
#: A one-run sweep for the tests of bookkeeping: one parameter and one metric, so
#: no success map (it needs two parameters) and a one-panel figure.
ONE_RUN = {"samples": 1, "controllers": ["pd"], "parameters": SMALL["parameters"][1:2],
           "metrics": ["ise_total"]}  # fmt: skip
#: Columns that measure this machine, not the run.
TIMINGS = ("run_s", "simulate_s")


def _sweep_file(tmp_path: Path, **changes: object) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(mapping_toml({**SMALL, **changes}))
    return path


def _without_timings(table: pa.Table) -> dict[str, list[object]]:
    return {k: v for k, v in table.to_pydict().items() if k not in TIMINGS}


def test_draws_do_not_depend_on_the_sample_count(tmp_path):
    spec = load_sweep(_sweep_file(tmp_path))
    fewer, more = runs(spec.with_samples(2)), runs(spec.with_samples(5))
    assert fewer == more[: len(fewer)] and len(more) == 5 * 2
    assert [r.controller for r in more[:4]] == ["ctc", "pd", "ctc", "pd"]
    assert more[0].values == more[1].values  # paired: both laws meet the same draw


@pytest.mark.slow
def test_a_local_cluster_sweep_equals_serial_simulate_calls_bitwise(tmp_path, scheduler):
    spec = load_sweep(_sweep_file(tmp_path))
    table = sweep_runner.execute(spec, tmp_path / "out", scheduler=scheduler,
                                 progress=False).table()  # fmt: skip
    assert table.column("run_id").to_pylist() == list(range(6))
    base = load_base(spec)
    columns = table.to_pydict()
    for row, run in enumerate(runs(spec)):
        scenario = apply_values(base, run.values, spec).with_changes(
            controller=ControllerConfig(name=run.controller)
        )
        summary = summarize(bc.simulate(scenario))
        # mean_speed and sim_time are not headline figures: the summary's own fields.
        figures = {**headline_figures(summary), "mean_speed": summary.mean_speed,
                   "sim_time": summary.sim_time}  # fmt: skip
        for metric in spec.metrics:
            assert columns[metric][row] == figures.get(metric), (run.run_id, metric)
        assert columns["scale"][row] == run.values["scale"]
    assert not (tmp_path / "out" / "summary.md").exists()  # execute stores; reports are apart


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_running_only_the_missing_runs(
    tmp_path, monkeypatch, scheduler
):
    spec = load_sweep(_sweep_file(tmp_path))
    out = tmp_path / "out"
    calls = []
    real_run_one = sweep_runner.run_one

    def interrupted(task, spec, keep_trajectory=False):
        if len(calls) == 4:
            raise KeyboardInterrupt
        calls.append(task.run.run_id)
        return real_run_one(task, spec, keep_trajectory)

    monkeypatch.setattr(sweep_runner, "run_one", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sweep_runner.execute_serial(spec, out)
    monkeypatch.undo()
    store = ResultStore(out, spec)
    assert store.done_ids() == {0, 1, 2, 3}  # the rows done before Ctrl-C were kept
    parts_before = set((out / "runs").glob("part-*.parquet"))
    final = sweep_runner.execute(spec, out, scheduler=scheduler, progress=False).table()
    new_parts = set((out / "runs").glob("part-*.parquet")) - parts_before
    new_ids = sorted(i for p in new_parts for i in pa.parquet.read_table(p)["run_id"].to_pylist())
    assert new_ids == [4, 5]  # nothing run twice
    assert final.column("run_id").to_pylist() == list(range(6))
    reference = sweep_runner.execute_serial(spec, tmp_path / "serial").table()
    assert _without_timings(final) == _without_timings(reference)


def test_more_samples_extend_a_finished_sweep(tmp_path):
    spec = load_sweep(_sweep_file(tmp_path, **ONE_RUN))
    out = tmp_path / "out"
    sweep_runner.execute_serial(spec, out)
    table = sweep_runner.execute_serial(spec.with_samples(2), out).table()
    assert table.column("run_id").to_pylist() == [0, 1]


@pytest.mark.slow
def test_killing_a_worker_mid_sweep_still_gives_every_run_once(tmp_path, scheduler):
    """SIGKILL one worker once a run has finished and others are still to come.

    It is a worker of the shared cluster: its nanny starts another, which
    :func:`scheduler` waits for.
    """
    spec = load_sweep(_sweep_file(tmp_path, samples=5))
    killed: list[tuple[int, int, int]] = []  # (pid, runs finished, runs not yet finished)

    def kill_one_worker(client):
        pids = sorted(client.run(os.getpid).values())

        def kill():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                states = [future.status for future in client.futures.values()]
                done = states.count("finished")
                if done and len(states) - done >= 4:  # mid-sweep: some done, most to come
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append((pids[0], done, len(states) - done))
                    return
                time.sleep(0.005)

        threading.Thread(target=kill, daemon=True).start()

    table = sweep_runner.execute(spec, tmp_path / "out", scheduler=scheduler, progress=False,
                                 on_client=kill_one_worker).table()  # fmt: skip
    assert killed, "the worker was not killed mid-sweep"
    with pytest.raises(ProcessLookupError):
        os.kill(killed[0][0], 0)
    assert table.column("run_id").to_pylist() == list(range(10))
    assert table.column("error").to_pylist() == [None] * 10
    reference = sweep_runner.execute_serial(spec, tmp_path / "serial").table()
    assert _without_timings(table) == _without_timings(reference)


def _client_folder(tmp_path: Path) -> Path:
    """A client's folder: a sweep on a scenario and a robot given by relative paths.

    The scenario is the shipped ``paper`` on a copy of the seed robot, and the second
    controller is a loose module of the tests' folder: a worker elsewhere has none of
    these files.
    """
    client = tmp_path / "client"
    (client / "robots").mkdir(parents=True)
    shipped = Path(bc.load_robot("five_link").spec.source)
    for name in (shipped.name, "five_link_biped.urdf"):
        (client / "robots" / name).write_text((shipped.parent / name).read_text())
    scenario = tomllib.loads(bc.shipped_scenarios()["paper"].read_text())
    scenario["robot"] = f"robots/{shipped.name}"
    (client / "scenarios").mkdir()
    (client / "scenarios" / "mine.toml").write_text(mapping_toml(scenario))
    sweep = {**SMALL, "samples": 1, "base": "scenarios/mine.toml",
             "controllers": ["pd", "plugin_controller:MyController"]}  # fmt: skip
    (client / "sweep.toml").write_text(mapping_toml(sweep))
    return client


@pytest.mark.slow
def test_a_worker_in_another_folder_gives_the_same_table_as_a_local_cluster(
    tmp_path, monkeypatch, scheduler
):
    """An external scheduler whose only worker runs elsewhere: the tasks carry every file."""
    client = _client_folder(tmp_path)
    monkeypatch.chdir(client)
    spec = load_sweep("sweep.toml")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    scheduler_file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]  # the `dask` command of this environment
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    external = subprocess.Popen(
        [*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=elsewhere, env=environment,
    )  # fmt: skip
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists():
            assert time.monotonic() < deadline and external.poll() is None
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = subprocess.Popen(
            [*dask, "worker", address, "--nthreads", "1", "--no-dashboard", "--no-nanny"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=elsewhere, env=environment,
        )  # fmt: skip
        remote = sweep_runner.execute(spec, client / "remote", scheduler=address,
                                      progress=False).table()  # fmt: skip
    finally:
        for process in (worker, external):
            if process is not None:
                process.terminate()
                process.wait(timeout=30)
    local = sweep_runner.execute(spec, client / "local", scheduler=scheduler,
                                 progress=False).table()  # fmt: skip
    assert remote.column("error").to_pylist() == [None] * 2
    assert remote.column("outcome").to_pylist() == local.column("outcome").to_pylist()
    assert _without_timings(remote) == _without_timings(local)


@pytest.mark.slow
def test_the_command_line_runs_and_reports(tmp_path, capsys, scheduler):
    """The report written after the sweep is rebuilt from the store alone, the same."""
    path = _sweep_file(tmp_path, metrics=["ise_total"])  # one metric: one figure panel
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", scheduler]) == 0
    printed = capsys.readouterr().out
    assert "pd " in printed and "success" in printed
    figures = {p.name for p in (out / "figures").iterdir()}
    assert figures == {"metric_distributions.png", "success_map_scale_push_Nm.png"}
    summary_md = out / "summary.md"
    written = summary_md.read_text()
    summary_md.unlink()
    assert main(["sweep", "--report", str(out)]) == 0
    assert summary_md.read_text() == written and "| ctc | 3 |" in written
    other = _sweep_file(tmp_path, seed=8, **ONE_RUN)
    assert main(["sweep", str(other), "--out", str(out)]) == 2
    assert "another sweep" in capsys.readouterr().err


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    path = _sweep_file(tmp_path, samples=2, controllers=["failing_controller:Failing", "pd"],
                       trajectories={"falls": True, "outliers": 0})  # fmt: skip
    table = sweep_runner.execute_serial(load_sweep(path), tmp_path / "out").table().to_pydict()
    assert table["outcome"] == ["controller failed", "walked"] * 2
    assert "deliberate failure" in table["error"][0] and table["error"][1] is None
    assert (tmp_path / "out" / "trajectories" / "run-0.npz").is_file()  # failures keep theirs


def test_wilson_interval_closed_forms():
    z2 = 1.959963984540054**2
    assert wilson_interval(0, 10) == (0.0, pytest.approx(z2 / (10 + z2)))  # k = 0
    low, high = wilson_interval(10, 10)
    assert high == pytest.approx(1.0) and low == pytest.approx(10 / (10 + z2))
    low, high = wilson_interval(50, 100)
    assert (low + high) / 2 == pytest.approx(0.5) and high - low == pytest.approx(
        2 * 1.959963984540054 * np.sqrt(0.25 / 100 + z2 / 40000) / (1 + z2 / 100)
    )


#: (change to the sweep file, text the error must contain).
BAD_SWEEPS = [
    ({"sample_count": 3}, "unknown key 'sample_count'"),
    ({"controllers": ["ctc", "nope"]}, "no controller named 'nope'"),
    ({"controllers": []}, "controllers is empty"),
    ({"base": "no-such-scenario"}, "no-such-scenario"),
    ({"samples": 0}, "samples = 0"),
    ({"metrics": ["ise_total", "speed"]}, "metrics names 'speed'"),
    ({"parameters": [{"name": "x", "keys": ["plant.mass_scal"], "kind": "uniform", "low": 1.0,
                      "high": 2.0}]}, "unknown key 'plant.mass_scal'"),
    ({"parameters": [{"name": "x", "keys": ["events.payloads.3.mass_kg"], "kind": "uniform",
                      "low": 1.0, "high": 2.0}]}, "not an index"),
    ({"parameters": [{"name": "x", "keys": ["plant.mass_scale"], "kind": "uniform",
                      "low": -1.0, "high": 2.0}]}, "plant.mass_scale = -1.0"),
    ({"parameters": [{"name": "x", "keys": ["plant.mass_scale"], "kind": "uniform",
                      "low": 2.0}]}, "needs high"),
    ({"parameters": [{"name": "x", "keys": ["plant.mass_scale"], "kind": "triangular"}]},
     "'parameters[0].kind' = 'triangular'"),
    ({"parameters": [{"name": "x", "keys": ["plant.contact"], "kind": "choice",
                      "values": ["ideal", "icy"]}]},
     "plant.contact = 'icy' is not a registered contact model"),
    ({"parameters": [{"name": "steps", "keys": ["simulation.steps"], "kind": "grid",
                      "values": [1, 2]}]}, "the name is taken"),
    ({"trajectories": {"outliers": 2, "outlier_metric": "beauty"}}, "outlier_metric"),
    ({"parameters": [{"name": "outcome", "keys": ["plant.mass_scale"], "kind": "uniform",
                      "low": 1.0, "high": 2.0}]}, "taken by a result column"),
    ({"parameters": [{"name": "run_s", "keys": ["plant.mass_scale"], "kind": "uniform",
                      "low": 1.0, "high": 2.0}]}, "taken by a result column"),
    ({"parameters": [{"name": "floor", "keys": ["physical_floor"], "kind": "choice",
                      "values": [False, "yes"]}]}, "mix booleans and strings"),
    ({"parameters": [{"name": "floor", "keys": ["physical_floor"], "kind": "grid",
                      "values": [False, 3]}]}, "mix booleans and numbers"),
    ({"parameters": [{"name": "floor", "keys": ["physical_floor"], "kind": "choice",
                      "values": [0, 1]}]}, "holds a boolean, but the parameter draws numbers"),
    ({"parameters": [{"name": "floor", "keys": ["physical_floor"], "kind": "uniform",
                      "low": 0.0, "high": 1.0}]}, "holds a boolean"),
    ({"parameters": [{"name": "kp", "keys": ["controller.params.kp_per_s2"], "kind": "grid",
                      "values": [100.0, "high"]}]}, "mix numbers and strings"),
    ({"parameters": [{"name": "kp", "keys": ["controller.params.kp_per_s2"], "kind": "uniform",
                      "low": 100.0, "high": 200.0}]}, "sets every run's controller"),
    ({"parameters": [{"name": "offsets", "keys": ["simulation.initial_offset_rad"],
                      "kind": "uniform", "low": 0.0, "high": 0.1}]}, "is an array"),
    ({"parameters": [{"name": "", "keys": ["plant.mass_scale"], "kind": "uniform",
                      "low": 1.0, "high": 2.0}]}, "the name is empty"),
    ({"samples": 10_000_000_000}, "more than a sweep's maximum of 100,000"),
    ({"samples": 50_001}, "100,002 runs"),
]  # fmt: skip


@pytest.mark.parametrize("change, needle", BAD_SWEEPS, ids=[n for _, n in BAD_SWEEPS])
def test_bad_sweep_files_fail_naming_the_key(tmp_path, capsys, change, needle):
    path = _sweep_file(tmp_path, **change)
    with pytest.raises(bc.BipedctlError) as info:
        load_sweep(path)
    assert needle in str(info.value), str(info.value)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    assert isinstance(info.value, SweepError | bc.ScenarioError | bc.ControllerError)


def test_a_draw_the_scenario_refuses_fails_before_any_run_naming_the_sample(tmp_path, capsys):
    """A normal distribution whose mean is valid but whose tail is not: refused at once."""
    path = _sweep_file(tmp_path, samples=4, parameters=[
        {"name": "scale", "keys": ["plant.mass_scale"], "kind": "normal", "mean": 0.05,
         "std": 1.0}])  # fmt: skip
    spec = load_sweep(path)  # the mean is a valid mass scale
    negative = [r.sample for r in runs(spec) if r.values["scale"] <= 0]
    assert negative, "the seed draws no negative scale: the case tests nothing"
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"sample {negative[0]} (scale = " in err and "plant.mass_scale" in err
    assert "Traceback" not in err and not out.exists()  # nothing written, nothing run


def test_a_sweep_larger_than_the_memory_is_refused_before_any_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sweep_runner, "available_memory_bytes", lambda: 100_000)
    path, out = _sweep_file(tmp_path), tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "plans 6 runs, about 120 kB" in err and "100 kB are available" in err
    assert "give at most 1 sample here" in err
    assert not out.exists()


@pytest.mark.slow
def test_bc_sweep_returns_the_table_for_notebooks(tmp_path, scheduler):
    path = _sweep_file(tmp_path, **ONE_RUN)
    table = bc.sweep(path, tmp_path / "out", scheduler=scheduler)
    assert isinstance(table, pa.Table) and table.num_rows == 1
    assert table.column("controller").to_pylist() == ["pd"]
    assert (tmp_path / "out" / "summary.md").is_file()


@pytest.mark.slow
def test_a_damaged_part_is_moved_aside_and_its_runs_are_run_again(tmp_path, capsys):
    spec = load_sweep(_sweep_file(tmp_path, **ONE_RUN,
                                  trajectories={"falls": False, "outliers": 0}))  # fmt: skip
    out = tmp_path / "out"
    sweep_runner.execute_serial(spec, out)
    sweep_runner.execute_serial(spec.with_samples(2), out)  # a second part: run 1
    first, second = sorted((out / "runs").glob("part-*.parquet"))
    truncated = first.read_bytes()[:100]  # as a full disk or a broken copy leaves it
    first.write_bytes(truncated)
    assert main(["sweep", "--report", str(out)]) == 0
    err = capsys.readouterr().err
    damaged = out / "runs" / "damaged" / first.name
    assert f"bipedctl: warning: results part {first} cannot be read" in err
    assert f"moved to {damaged}" in err and "Traceback" not in err
    assert damaged.read_bytes() == truncated and not first.exists()  # moved, never deleted
    assert "| pd | 1 |" in (out / "summary.md").read_text()  # the report goes on with run 1
    table = sweep_runner.execute_serial(spec.with_samples(2), out).table()
    assert table.column("run_id").to_pylist() == [0, 1]  # run 0 ran again, stored once
    assert damaged.read_bytes() == truncated


def test_a_damaged_sweep_toml_is_named(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "sweep.toml").write_bytes(b"name = \x00\xff")
    assert main(["sweep", "--report", str(out)]) == 2
    err = capsys.readouterr().err
    assert "sweep.toml: not valid TOML" in err and "Traceback" not in err


@pytest.mark.slow
def test_runs_that_end_in_an_error_are_reported_apart_and_the_exit_code_says_so(
    tmp_path, capsys, scheduler
):
    """A plug-in a worker cannot build: its runs are errors, not failures of the law."""
    path = _sweep_file(tmp_path, **ONE_RUN | {
        "controllers": ["pd", "failing_controller:Unbuildable"],
        "trajectories": {"falls": True, "outliers": 0}})  # fmt: skip
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", scheduler]) == 1
    captured = capsys.readouterr()
    assert "1 of 2 runs ended in an error" in captured.err and "Traceback" not in captured.err
    assert "mode 'explode'" in captured.err  # the first error, named
    line = next(x for x in captured.out.splitlines() if "Unbuildable" in x)
    assert "success     0/0" in line and "—" in line and "errors 1" in line
    summary = (out / "summary.md").read_text()
    assert "| failing_controller:Unbuildable | 1 | 0 | 0 | — | 1 |" in summary
    assert "1 runs ended in an error" in summary
    with pytest.warns(bc.sweeps.SweepWarning, match="1 of 2 runs ended in an error"):
        table = bc.sweep(path, out, scheduler=scheduler)  # retried: still an error, apart
    assert table.column("outcome").to_pylist() == ["walked", "error"]


@pytest.mark.slow
def test_a_resume_with_nothing_left_says_so_without_starting_a_cluster(
    tmp_path, capsys, monkeypatch
):
    path = _sweep_file(tmp_path, **ONE_RUN, trajectories={"falls": False, "outliers": 0})
    out = tmp_path / "out"
    sweep_runner.execute_serial(load_sweep(path), out)

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started with nothing to run")

    monkeypatch.setattr(sweep_runner, "execute", no_cluster)
    assert main(["sweep", str(path), "--out", str(out)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == f"bipedctl sweep: 'small': all 1 runs are stored in {out}; nothing left to run"


def test_a_full_disk_names_the_part_and_leaves_no_half_written_file(tmp_path, monkeypatch):
    from bipedctl.sweeps import store as sweep_store

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "Error writing bytes to file. No space left on device")

    spec = load_sweep(_sweep_file(tmp_path))
    monkeypatch.setattr(sweep_store.pq, "write_table", full)
    with pytest.raises(OSError) as info:
        ResultStore(tmp_path / "out", spec).append([{"run_id": 0}])
    assert info.value.errno == errno.ENOSPC
    assert Path(info.value.filename).parent == tmp_path / "out" / "runs"
    assert list((tmp_path / "out" / "runs").iterdir()) == []  # no .partial left


@pytest.mark.slow
def test_a_full_disk_at_the_command_line_is_a_clean_message(tmp_path, capsys, monkeypatch):
    path = _sweep_file(tmp_path, **ONE_RUN, trajectories={"falls": False, "outliers": 0})
    out = tmp_path / "out"
    sweep_runner.execute_serial(load_sweep(path), out)

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(Path, "write_text", full)
    assert main(["sweep", "--report", str(out)]) == 74
    err = capsys.readouterr().err
    assert f"the disk is full: writing '{out / 'summary.md'}' failed" in err
    assert "Traceback" not in err and "fix: free space" in err


@pytest.mark.slow
def test_a_script_without_the_main_guard_is_told_to_add_it(tmp_path):
    """A worker process imports the script that starts it: an unguarded bc.sweep runs again."""
    path = _sweep_file(tmp_path, **ONE_RUN)
    script = tmp_path / "study.py"
    script.write_text(f"import bipedctl as bc\nbc.sweep({str(path)!r}, 'out', workers=1)\n")
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert done.returncode != 0
    last = done.stderr.strip().splitlines()[-2:]
    assert last[0] == (
        "bipedctl.sweeps.sweep_spec.SweepError: the local cluster's workers did not start"
        " (Nanny failed to start.)"
    )
    assert 'put the sweep under `if __name__ == "__main__":`' in last[1]


def test_metric_distributions_keep_the_plants_apart_in_their_units(tmp_path):
    """Ideal and physical-floor runs of one controller get a box each, never one pooled box."""
    from bipedctl.sweeps.sweep_report import metric_distributions, plants
    from bipedctl.sweeps.sweep_spec import METRIC_UNITS

    floor = {"name": "floor", "keys": ["physical_floor"], "kind": "choice", "values": [False, True]}
    spec = load_sweep(_sweep_file(tmp_path, parameters=[floor], metrics=["peak_u", "friction"]))
    rng = np.random.default_rng(5)
    rows = [(controller, on_floor) for controller in spec.controllers for on_floor in (False, True)
            for _ in range(7)]  # fmt: skip
    # On the floor the motors clip at 150 N·m; on the ideal plant the peaks reach 400.
    peak = [float(rng.uniform(140, 150) if on_floor else rng.uniform(200, 400))
            for _, on_floor in rows]  # fmt: skip
    table = pa.table({
        "controller": [c for c, _ in rows], "floor": [f for _, f in rows],
        "outcome": ["walked"] * len(rows), "success": [True] * len(rows),
        "peak_u": peak, "friction": [0.3] * len(rows),
    })  # fmt: skip
    assert plants(table, spec).tolist() == ["physical floor" if f else "ideal plant"
                                            for _, f in rows]  # fmt: skip
    figure = metric_distributions(table, spec)
    visible = [axis for axis in figure.axes if axis.get_visible()]
    assert [axis.get_ylabel() for axis in visible] == [
        f"peak_u [{METRIC_UNITS['peak_u']}]",
        f"friction [{METRIC_UNITS['friction']}]",
    ]
    assert METRIC_UNITS["peak_u"] == "N·m"
    (legend,) = figure.legends
    assert [text.get_text() for text in legend.get_texts()] == ["ideal plant", "physical floor"]
    medians = {line.get_gid(): line.get_ydata()[0] for line in visible[0].get_lines()
               if line.get_gid()}  # fmt: skip
    assert len(medians) == 2 * len(spec.controllers)
    for controller in spec.controllers:
        for on_floor, plant in ((False, "ideal plant"), (True, "physical floor")):
            values = [p for (c, f), p in zip(rows, peak, strict=True)
                      if c == controller and f == on_floor]  # fmt: skip
            assert medians[f"{controller} | {plant}"] == pytest.approx(np.median(values))
