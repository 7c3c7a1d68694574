"""Trained policies: the file round trip, ``policy:FILE`` as a controller, ARS's step.

* a policy file written and read back gives the same arrays, bit for bit, and the
  same actions; a file that is not a policy fails naming the problem;
* ``policy:FILE`` resolves to the ``policy`` controller (``module:Class`` still
  works), passes the controller contract, runs in ``bipedctl run`` and ``compare``,
  and a sweep ships the file's content to its workers;
* ARS's update is the formula of Mania et al. (2018), and the running statistics
  merged from batches are those of all the samples at once.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.cli.main import main
from bipedctl.controllers import PolicyController, check_controller, controller_class
from bipedctl.controllers.policy import Policy, feature_names, load_policy, shipped_policies
from bipedctl.envs.ars import ARS, ARSSettings, RunningStats
from bipedctl.sweeps.shipping import ship_controller

TESTS = Path(__file__).resolve().parent


def _policy(seed: int = 0, **fields: object) -> Policy:
    rng = np.random.default_rng(seed)
    n = len(feature_names())
    return Policy(rng.normal(0.0, 0.2, (5, n)), rng.normal(0.0, 0.1, n), rng.uniform(0.5, 2, n),
                  np.full(5, 3.0), law="ctc", **fields)  # fmt: skip


def test_a_policy_file_round_trips_bit_for_bit(tmp_path):
    policy = _policy(env={"scenario": "paper"}, training={"rollouts": 3})
    loaded = load_policy(policy.save(tmp_path / "p.json"))
    for name in ("weights", "observation_mean", "observation_std", "residual_scale_Nm"):
        assert np.array_equal(getattr(loaded, name), getattr(policy, name)), name
    assert (loaded.law, loaded.env, loaded.training) == ("ctc", {"scenario": "paper"},
                                                         {"rollouts": 3})  # fmt: skip
    features = np.random.default_rng(1).normal(size=len(feature_names()))
    assert np.array_equal(loaded.residual_Nm(features), policy.residual_Nm(features))
    action = policy.action(10.0 * features)
    assert np.abs(action).max() == 1.0  # clipped


@pytest.mark.parametrize(
    ("content", "needle"),
    [("{", "JSON"), ('{"format": "other"}', "not a bipedctl policy"),
     ('{"format": "bipedctl-policy", "version": 99}', "version 99"),
     ('{"format": "bipedctl-policy", "version": 1}', "lacks")],
)  # fmt: skip
def test_a_file_that_is_not_a_policy_fails_naming_why(tmp_path, content, needle):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(bc.BipedctlError, match=needle):
        load_policy(path)


def test_a_policy_with_wrong_shapes_is_refused():
    with pytest.raises(bc.BipedctlError, match="shape"):
        Policy(np.zeros((5, 3)), np.zeros(23), np.ones(23), np.ones(5), law="ctc")


def test_policy_file_resolves_to_the_policy_controller_and_module_class_still_works(tmp_path):
    path = _policy().save(tmp_path / "p.json")
    assert controller_class(f"policy:{path}") is PolicyController
    controller = bc.make_controller(f"policy:{path}")
    assert isinstance(controller, PolicyController) and controller.parameters() == {
        "path": str(path)
    }
    assert (
        controller_class(f"{TESTS / 'plugin_controller.py'}:MyController").__name__
        == "MyController"
    )
    with pytest.raises(bc.BipedctlError, match="neither a shipped policy nor a file"):
        controller_class(f"policy:{tmp_path / 'missing.json'}")
    with pytest.raises(bc.BipedctlError, match="once"):
        bc.make_controller(f"policy:{path}", path=str(path))


def test_a_policy_controller_meets_the_contract(tmp_path):
    check_controller(f"policy:{_policy().save(tmp_path / 'p.json')}")


def test_a_policy_reading_foot_forces_cannot_run_as_a_controller(tmp_path):
    n = len(feature_names()) + 4
    names = (*feature_names(), "force_left_x", "force_left_z", "force_right_x", "force_right_z")
    policy = Policy(np.zeros((5, n)), np.zeros(n), np.ones(n), np.ones(5), law="ctc",
                    features=names)  # fmt: skip
    with pytest.raises(bc.BipedctlError, match="force_left_x"):
        bc.make_controller(f"policy:{policy.save(tmp_path / 'p.json')}")


@pytest.mark.slow
def test_a_zero_policy_is_its_law(tmp_path):
    scenario = bc.load_scenario("paper")
    zero = Policy.zero("anftsm", 5.0, law_params=dict(scenario.controller.params))
    with_zero = bc.simulate(scenario, controller=bc.make_controller(
        f"policy:{zero.save(tmp_path / 'z.json')}"))  # fmt: skip
    reference = bc.simulate(scenario)
    assert np.array_equal(with_zero.q, reference.q)
    assert np.array_equal(with_zero.T_theta, reference.T_theta)


@pytest.mark.slow
def test_bipedctl_run_and_compare_take_policy_file(tmp_path, capsys):
    path = _policy().save(tmp_path / "p.json")
    out = tmp_path / "run"
    code = main(["run", "paper", "--controller", f"policy:{path}", "--out", str(out),
                 "--no-figures", "--no-animation"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["controller"] == "policy"
    law = bc.make_controller(f"policy:{path}")
    expected = bc.summarize(bc.simulate(bc.load_scenario("paper"), controller=law))
    assert summary["ise_error"] == list(expected.ise_error)
    compared = tmp_path / "compare"
    assert main(["compare", "paper", "--controllers", f"ctc,policy:{path}",
                 "--out", str(compared)]) == 0  # fmt: skip
    assert f"policy:{path}" in capsys.readouterr().out
    written = {p.name for p in compared.iterdir()}
    assert {"metrics-ctc.json", "metrics-policy_p.json", "scenario-policy_p.toml"} <= written


def test_a_sweep_ships_the_policy_file_as_content(tmp_path, monkeypatch):
    path = _policy().save(tmp_path / "p.json")
    reference = f"policy:{path}"
    shipped = ship_controller(reference)
    assert shipped is not None and shipped.files == (("p.json", path.read_text()),)
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path / "worker"))
    unpacked = shipped.unpack()
    assert unpacked.startswith("policy:") and str(tmp_path / "worker") in unpacked
    worker = bc.make_controller(unpacked)
    assert np.array_equal(worker.policy.weights, load_policy(path).weights)
    assert shipped.restore(f"controller {unpacked} failed") == f"controller {reference} failed"
    assert ship_controller("policy:anftsm-residual") is None  # shipped: travels by name


def test_the_shipped_policy_loads_and_names_its_training():
    policies = shipped_policies()
    assert "anftsm-residual" in policies
    policy = load_policy("anftsm-residual")
    assert policy.law == "anftsm" and policy.training["rollouts"] > 0
    assert policy.env["randomization"] == "paper-robustness-floor"
    check_controller("policy")  # the default: the shipped policy


def test_running_statistics_merged_from_batches_are_those_of_all_samples():
    rng = np.random.default_rng(2)
    batches = [rng.normal(3.0, 2.0, (k, 4)) for k in (1, 7, 30, 2)]
    stats = RunningStats(4)
    for batch in batches:
        stats.merge(len(batch), batch.sum(axis=0), (batch**2).sum(axis=0))
    everything = np.concatenate(batches)
    np.testing.assert_allclose(stats.mean, everything.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(stats.std(1e-6), everything.std(axis=0), rtol=1e-10)


def test_the_ars_step_is_the_papers_formula():
    """W ← W + α/(b σ_R) Σ_top (r⁺ − r⁻) δ, top by max(r⁺, r⁻) (Mania et al. 2018, Alg. 1)."""
    settings = ARSSettings(directions=4, top=2, step_size=0.1, noise=0.05)
    ars = ARS((2, 3), settings, seed=0)
    ars.weights = np.arange(6.0).reshape(2, 3)
    start = ars.weights.copy()
    deltas = ars.directions()
    returns = np.array([1.0, 0.0, 5.0, -1.0, 0.5, 0.4, -2.0, 3.0])  # (+, −) per direction
    candidates = ars.candidates(deltas)
    np.testing.assert_array_equal(candidates[2], start + 0.05 * deltas[1])
    np.testing.assert_array_equal(candidates[3], start - 0.05 * deltas[1])
    ars.update(deltas, returns)
    kept = np.array([[5.0, -1.0], [-2.0, 3.0]])  # directions 1 and 3: max 5 and 3
    expected = start + 0.1 / (2 * kept.std()) * (6.0 * deltas[1] + (-5.0) * deltas[3])
    np.testing.assert_allclose(ars.weights, expected, rtol=1e-14)


def test_ars_climbs_a_quadratic():
    """On r(W) = −‖W − W*‖² the search gets close to W* (a known optimum)."""
    target = np.array([[0.5, -0.3], [0.2, 0.8]])
    ars = ARS((2, 2), ARSSettings(directions=8, top=4, step_size=0.05, noise=0.05), seed=3)
    for _ in range(200):
        deltas = ars.directions()
        returns = [-np.sum((w - target) ** 2) for w in ars.candidates(deltas)]
        ars.update(deltas, np.array(returns))
    assert np.abs(ars.weights - target).max() < 0.05


@pytest.mark.slow
def test_a_sweep_on_its_cluster_runs_a_policy_file_as_a_run_here_does(tmp_path, scheduler):
    """On the shared cluster (conftest's :func:`scheduler`): runs in processes of their own."""
    from bipedctl.config import mapping_toml
    from bipedctl.outputs.metrics import headline_figures
    from bipedctl.sweeps import load_sweep
    from bipedctl.sweeps import runner as sweep_runner
    from bipedctl.sweeps.sweep_spec import apply_values, load_base, runs

    policy = f"policy:{_policy().save(tmp_path / 'p.json')}"
    path = tmp_path / "sweep.toml"
    path.write_text(mapping_toml({
        "name": "policy", "seed": 3, "base": "paper", "controllers": [policy], "samples": 2,
        "parameters": [{"name": "scale", "keys": ["plant.mass_scale"], "kind": "uniform",
                        "low": 0.9, "high": 1.3}],
    }))  # fmt: skip
    spec = load_sweep(path)
    out = tmp_path / "out"
    table = sweep_runner.execute(spec, out, scheduler=scheduler, progress=False).table()
    columns = table.to_pydict()
    assert columns["controller"] == [policy, policy] and columns["error"] == [None, None]
    for row, run in enumerate(runs(spec)):
        scenario = apply_values(load_base(spec), run.values, spec)
        law = bc.make_controller(policy)
        expected = headline_figures(bc.summarize(bc.simulate(scenario, controller=law)))
        assert columns["ise_total"][row] == expected["ise_total"]
