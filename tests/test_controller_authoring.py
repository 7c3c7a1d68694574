"""Writing a controller: the scaffold, loading from files, derived parameters, dt_s, the loop."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.cli.main import main
from bipedctl.controllers import Controller, Observation
from bipedctl.hybrid.events import event_from_dict

ROOT = Path(__file__).resolve().parents[1]
THETA_0 = np.array([0.055, -0.4755, 0.0, -0.1291, -0.4390])


@pytest.mark.slow
def test_new_controller_installs_passes_its_own_test_and_is_listed(tmp_path, capsys):
    assert main(["new-controller", "my_law", "--dir", str(tmp_path)]) == 0
    package = tmp_path / "my_law"
    assert (package / "my_law" / "law.py").is_file()
    site = tmp_path / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(site),
         str(package)], capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert install.returncode == 0, install.stderr
    env = {**os.environ, "PYTHONPATH": str(site)}
    test = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(package / "tests")],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
        env={**env, "PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1"},  # its tests use none of ours
    )  # fmt: skip
    assert test.returncode == 0 and "2 passed" in test.stdout, test.stdout + test.stderr
    listed = subprocess.run(
        [sys.executable, "-m", "bipedctl", "controllers", "--entry-points"],
        capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip
    assert "my_law " in listed.stdout
    assert main(["new-controller", "my_law", "--dir", str(tmp_path)]) == 2  # it exists
    assert main(["new-controller", "My-Law", "--dir", str(tmp_path)]) == 2
    assert main(["new-controller", "ctc", "--dir", str(tmp_path)]) == 2
    assert "taken" in capsys.readouterr().err


@pytest.mark.slow
def test_a_controller_from_a_file_or_the_current_folder(tmp_path, monkeypatch, capsys):
    (tmp_path / "hold_law.py").write_text((ROOT / "tests" / "plugin_controller.py").read_text())
    out = tmp_path / "a"
    path = f"{tmp_path / 'hold_law.py'}:MyController"
    assert main(["run", "paper", "--controller", path, "--out", str(out), "--no-figures",
                 "--no-animation"]) == 0  # fmt: skip
    assert bc.Trajectory.load(out / "trajectory.npz").record.controller.name == "MyController"
    monkeypatch.chdir(tmp_path)  # a console script does not search the current folder
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    assert bc.controllers.controller_class("hold_law:MyController").__name__ == "MyController"


class _Recorder(Controller):
    """Gravity compensation that records every observation's dt_s."""

    def __init__(self, *, scale: float = 1.0, **extra: float) -> None:
        self.scale = scale
        self.seen: list[float] = []

    def reset(self) -> None:
        self.seen = []

    def compute(self, observation: Observation) -> np.ndarray:
        self.seen.append(observation.dt_s)
        model = observation.model
        error, rate = observation.error, observation.error_rate
        return model.h + model.D.dot(observation.ddtheta_d - 400.0 * error - 40.0 * rate)


class _Child(_Recorder):
    def __init__(self, *, gain: float = 2.0) -> None:
        super().__init__(scale=gain, flag=1.0)


def test_parameters_come_from_the_constructor_most_derived_call_first():
    assert _Recorder(scale=3.0, extra_gain=1.5).parameters() == {"scale": 3.0, "extra_gain": 1.5}
    assert _Child().parameters() == {"gain": 2.0}  # not the super().__init__ call's
    arguments = [400.0] * 5
    law = bc.make_controller("ctc", kp_per_s2=arguments)
    arguments[0] = 1.0  # the caller's list changing later does not change the record
    assert law.parameters() == {"kp_per_s2": [400.0] * 5, "kd_per_s": 40.0}
    rebuilt = type(law)(**law.parameters())
    assert np.array_equal(rebuilt.kp_per_s2, law.kp_per_s2)
    for name in bc.available_controllers():
        assert "parameters" not in vars(bc.controllers.controller_class(name))
        bc.check_controller(name)


def test_dt_s_is_zero_first_then_the_control_period():
    recorder = _Recorder()
    bc.simulate(bc.load_scenario("paper"), controller=recorder)
    seen = np.array(recorder.seen)
    assert seen[0] == 0.0
    assert np.allclose(seen[1:], 1e-3, rtol=0, atol=1e-12) and len(seen) > 600  # 0.6 s SSP


def test_gravity_is_h_at_rest_and_h_minus_gravity_is_quadratic_in_the_rates(robot, rng):
    coords = bc.StanceCoordinates(robot, "left")
    theta, dtheta = THETA_0 + rng.uniform(-0.2, 0.2, 5), rng.uniform(-1.0, 1.0, 5)
    from bipedctl.controllers import NominalModel

    gravity = NominalModel(coords, theta, dtheta).gravity
    assert np.array_equal(gravity, coords.dynamics(theta, np.zeros(5))[1])
    h1 = coords.dynamics(theta, dtheta)[1] - gravity
    h2 = coords.dynamics(theta, 2.0 * dtheta)[1] - gravity
    np.testing.assert_allclose(h2, 4.0 * h1, rtol=1e-10, atol=1e-10)  # Coriolis: θ̇ᵀCθ̇


def test_the_closed_loop_in_three_lines_gives_computed_torque_by_hand():
    loop = bc.closed_loop("paper", "ctc")
    observation = loop.start("ssp", theta=THETA_0)  # held: zero error, at rest
    sample = loop.step()
    assert sample.observation.t_s == observation.t_s == 0.0
    np.testing.assert_allclose(sample.T_theta, observation.model.gravity, rtol=1e-12, atol=1e-12)
    assert np.array_equal(sample.u, sample.u_command)  # the paper scenario has no limits
    second = loop.step()
    assert second.observation.dt_s == pytest.approx(1e-3) and second.observation.t_s > 0


def test_an_event_of_an_unknown_kind_is_refused():
    with pytest.raises(bc.BipedctlError, match="'teleport'"):
        event_from_dict({"kind": "teleport", "t_s": 0.1})


def test_the_simulator_and_the_public_loop_compute_the_same_sample_bitwise():
    """One closed-loop sample exists: the simulator's first command is ClosedLoop.step's."""
    scenario = bc.load_scenario("paper")
    traj = bc.simulate(scenario)
    loop = bc.closed_loop(scenario)
    reference = (traj.theta_d[0], traj.dtheta_d[0], traj.ddtheta_d[0])
    loop.start("ssp", theta=traj.theta[0], dtheta=traj.dtheta[0], reference=lambda t: reference)
    sample = loop.step()
    assert np.array_equal(sample.T_theta, traj.T_theta[0])
    assert np.array_equal(sample.u, traj.u[0])
