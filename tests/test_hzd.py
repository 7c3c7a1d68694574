"""Hybrid zero dynamics: Bézier outputs, invariance, zero dynamics, Poincaré maps, the law.

The shipped RABBIT gait (bipedctl/hzd/gaits/rabbit.toml) is the subject; nothing is
optimised here except a deliberately starved NLP that must fail loudly.
"""

from __future__ import annotations

import dataclasses
import shlex
from collections.abc import Callable
from functools import cache

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.actuation import single_support_torques
from bipedctl.cli.hzd import design_settings
from bipedctl.cli.main import _parser, main
from bipedctl.controllers import check_controller, make_controller
from bipedctl.errors import ConfigurationError, ControllerError
from bipedctl.hybrid.events import Swap, Touchdown
from bipedctl.hzd.bezier import Bezier
from bipedctl.hzd.design import (
    DesignSettings,
    GaitDesignFailed,
    GaitProblem,
    decoupling_conditions,
    design_gait,
)
from bipedctl.hzd.hzd_gait import GaitFileError, HZDGait, load_gait, shipped_gaits
from bipedctl.hzd.impact import ImpactMap, invariant_constraints
from bipedctl.hzd.output_linearization import hzd_torque
from bipedctl.hzd.poincare import FullOrderMap, stability
from bipedctl.hzd.virtual_constraints import VirtualConstraints
from bipedctl.hzd.zero_dynamics import NoPeriodicWalk, Orbit, actuated_columns, unactuated_row


@pytest.fixture(scope="module")
def robots() -> Callable[[str], bc.Robot]:
    """The shipped robots by name, each loaded once for the module (a Robot is immutable)."""
    return cache(bc.load_robot)


@pytest.fixture(scope="module")
def orbits(robots) -> Callable[[str], Orbit]:
    """The orbit of each robot's shipped gait, computed once for the module."""
    return cache(lambda name: load_gait(name).orbit(robots(name)))


@pytest.fixture(scope="module")
def rabbit(robots):
    return robots("rabbit")


@pytest.fixture(scope="module")
def gait():
    return load_gait("rabbit")


@pytest.fixture(scope="module")
def orbit(orbits):
    return orbits("rabbit")


def test_bezier_derivatives_match_finite_differences_and_end_conditions():
    rng = np.random.default_rng(0)
    b = Bezier(rng.normal(size=(4, 6)))
    for s in (0.0, 0.3, 0.77, 1.0):
        eps = 1e-6
        numeric = (b.value(s + eps) - b.value(s - eps)) / (2 * eps)
        assert np.allclose(b.derivative(s), numeric, atol=1e-8)
        numeric2 = (b.derivative(s + eps) - b.derivative(s - eps)) / (2 * eps)
        assert np.allclose(b.second_derivative(s), numeric2, atol=1e-6)
    a = b.alpha
    assert np.allclose(b.value(0.0), a[:, 0]) and np.allclose(b.value(1.0), a[:, -1])
    assert np.allclose(b.derivative(0.0), 5 * (a[:, 1] - a[:, 0]))
    assert np.allclose(b.derivative(1.0), 5 * (a[:, -1] - a[:, -2]))


def test_output_derivatives_match_finite_differences(gait):
    """ẏ = J_y θ̇ and ÿ = J_y θ̈ + drift, against differences along a random motion."""
    vc = gait.constraints
    rng = np.random.default_rng(1)
    theta0 = vc.surface(0.4).theta + rng.normal(scale=0.05, size=5)
    dtheta, ddtheta = rng.normal(size=5), rng.normal(size=5)

    def path(t):
        return theta0 + t * dtheta + 0.5 * t**2 * ddtheta, dtheta + t * ddtheta

    eps = 1e-5
    out = vc.outputs(*path(0.0))
    y_plus, y_minus = vc.outputs(*path(eps)).y, vc.outputs(*path(-eps)).y
    assert np.allclose(out.dy, (y_plus - y_minus) / (2 * eps), atol=1e-8)
    dy_plus, dy_minus = vc.outputs(*path(eps)).dy, vc.outputs(*path(-eps)).dy
    assert np.allclose(out.jacobian @ ddtheta + out.drift, (dy_plus - dy_minus) / (2 * eps),
                       atol=1e-6)  # fmt: skip


def test_unactuated_row_is_the_stance_ankle_row(rabbit):
    coords = bc.StanceCoordinates(rabbit, "left")
    w = unactuated_row(coords)
    assert np.allclose(w, [1, 1, 1, -1, -1])  # u_ankle = Σ σ_i Tθ_i
    assert np.abs(w @ actuated_columns(coords)).max() < 1e-15


def test_designed_post_impact_state_is_on_the_surface(rabbit, gait, orbit):
    """HZD invariance: Δ of the orbit's pre-impact state has y = 0 and ẏ = 0."""
    after = ImpactMap(rabbit, "left")(orbit.theta_minus, orbit.dtheta_minus)
    out = gait.constraints.outputs(after.theta_plus, after.dtheta_plus)
    assert np.abs(out.y).max() <= 1e-8 and np.abs(out.dy).max() <= 1e-8
    assert abs(out.s) <= 1e-8
    # the gait file's α_0, α_1 are the ones the impact imposes
    rebuilt = invariant_constraints(ImpactMap(rabbit, "left"), gait.constraints.output_matrix,
                                    gait.constraints.phase_weights,
                                    gait.constraints.theta_minus_rad,
                                    gait.constraints.bezier.alpha[:, 2:])  # fmt: skip
    assert np.allclose(rebuilt.bezier.alpha, gait.constraints.bezier.alpha, atol=1e-12)


@pytest.mark.slow
def test_exact_model_on_the_surface_stays_on_it_over_a_step(rabbit, gait, orbit):
    step = FullOrderMap(rabbit, gait).step(np.concatenate([orbit.theta_plus, orbit.dtheta_plus]),
                                           samples=300)  # fmt: skip
    assert np.abs(step.y).max() <= 1e-8
    assert step.duration_s == pytest.approx(orbit.step_duration_s, rel=1e-6)


@pytest.mark.slow
def test_poincare_fixed_point_and_eigenvalues(rabbit, gait, orbit):
    """The full-order map's fixed point is the designed one, its largest eigenvalue λ_zd."""
    report = stability(rabbit, gait)
    assert report.fixed_point_residual <= 1e-6
    magnitudes = np.abs(report.full_order_eigenvalues)
    assert 0.0 < report.restricted_eigenvalue < 1.0 and report.stable
    # with the outputs converging at 20 rad/s over a 0.56 s step the transverse
    # eigenvalues are O(e^(-20 T)) ≈ 1e-5 and the largest is the zero dynamics' own
    assert magnitudes[0] == pytest.approx(report.restricted_eigenvalue, abs=1e-4)
    assert magnitudes[1] < 1e-3


def test_the_full_order_map_is_the_same_on_both_backends(rabbit, gait, orbit):
    """The compiled twins in the integrand change P(x) only at the integrator's tolerance."""
    x = np.concatenate([orbit.theta_plus, orbit.dtheta_plus * 1.05])
    compiled = FullOrderMap(rabbit, gait)(x)
    python = FullOrderMap(rabbit, gait, backend="python")(x)
    assert np.abs(compiled - python).max() <= 1e-9 * np.abs(python).max()
    with pytest.raises(ConfigurationError, match="backend 'c' is not one of"):
        FullOrderMap(rabbit, gait, backend="c")


@pytest.mark.slow
def test_restricted_map_is_the_affine_map_of_its_closed_form(rabbit, gait, orbit):
    """ζ⁺ → κ²(Φζ⁺ + Ψ): iterating the closed-loop step from a faster start contracts by λ_zd."""
    full = FullOrderMap(rabbit, gait)
    x = np.concatenate([orbit.theta_plus, orbit.dtheta_plus * 1.05])  # on the surface, faster
    c, delta = gait.constraints.phase_weights, gait.constraints.phase_span_rad
    zeta = [0.5 * (c @ x[5:] / delta) ** 2]
    for _ in range(2):
        x = full(x)
        zeta.append(0.5 * (c @ x[5:] / delta) ** 2)
    zeta_star = orbit.zeta[0]
    ratios = [(zeta[k + 1] - zeta_star) / (zeta[k] - zeta_star) for k in range(2)]
    assert ratios == pytest.approx([orbit.restricted_eigenvalue] * 2, rel=1e-5)


def test_decoupling_matrix_is_well_conditioned_along_the_gait(rabbit, gait, orbit):
    conditions = decoupling_conditions(bc.StanceCoordinates(rabbit, "left"), gait.constraints,
                                       np.linspace(0, 1, 41))  # fmt: skip
    assert np.isfinite(conditions).all() and conditions.max() <= 1e3


def test_shipped_gait_meets_every_design_constraint(rabbit, gait):
    settings = DesignSettings(**gait.design["settings"])
    problem = GaitProblem(rabbit, settings)
    assert problem.violations(problem.variables_of(gait.constraints)) == {}


@pytest.mark.slow
def test_stacked_rows_are_the_named_rows_and_one_evaluation_serves_a_gradient(rabbit, gait):
    """c_eq, c_in are the named rows in order; f, c_eq, c_in at x + h e_j: one orbit per point.

    SciPy's forward differences visit x and x + h e_j (j = 1 … n) for the cost, then
    for c_eq, then for c_in: n + 1 evaluations in all when they share the cache.
    """
    problem = GaitProblem(rabbit, DesignSettings(**gait.design["settings"]))
    x = problem.variables_of(gait.constraints)
    rows = problem.rows(x)
    eq, ineq = problem.equalities(x), problem.inequalities(x)
    assert np.array_equal(eq, np.concatenate([r for n, r in rows.items() if n.startswith("eq:")]))
    assert np.array_equal(
        ineq, np.concatenate([r for n, r in rows.items() if not n.startswith("eq:")])
    )
    named = problem.layout.named(eq, ineq)
    assert list(named) == list(rows)
    assert all(np.array_equal(named[n], rows[n]) for n in rows)
    before = problem.evaluations
    points = [x] + [x + 1.5e-8 * np.eye(len(x))[j] for j in range(len(x))]
    for function in (problem.cost, problem.equalities, problem.inequalities):
        for point in points:
            function(point.copy())
    assert problem.evaluations - before == len(x)  # x itself was evaluated above


def test_a_violated_stacked_row_is_named_back(rabbit, gait):
    """Raising the speed target by 10 % violates the 'eq:speed' row and only that one."""
    settings = DesignSettings(**gait.design["settings"])
    faster = dataclasses.replace(settings, speed_mps=1.1 * settings.speed_mps)
    problem = GaitProblem(rabbit, faster)
    violations = problem.violations(problem.variables_of(gait.constraints))
    assert list(violations) == ["speed"]
    assert violations["speed"] == pytest.approx(1.0 - 1.0 / 1.1, rel=1e-5)


def test_each_shipped_gait_records_the_command_of_its_settings():
    """The [design] command parses, and its settings are the file's [design.settings].

    That the command writes the file again byte for byte is checked by
    benchmarks/check_shipped_gaits.py (one full design per gait, minutes).
    """
    for robot, path in shipped_gaits().items():
        shipped = load_gait(path)
        argv = shlex.split(shipped.design["command"])
        assert argv[:4] == ["bipedctl", "hzd", "design", robot]
        args = _parser().parse_args(argv[1:])
        assert args.out.name == path.name and args.start is None
        recorded = {k: v for k, v in dataclasses.asdict(design_settings(args)).items()
                    if v is not None}  # fmt: skip
        assert recorded == shipped.design["settings"]


def test_an_unreachable_step_fails_naming_the_violated_constraints(rabbit):
    """A 2 m step for 0.8 m legs: the NLP cannot meet it, and says which rows failed."""
    settings = DesignSettings(speed_mps=0.6, step_length_m=2.0, max_iterations=3, intervals=10)
    with pytest.raises(GaitDesignFailed, match="violated: .*step length") as info:
        design_gait(rabbit, settings)
    assert "step length" in info.value.violations and "no gait was written" in str(info.value)


@pytest.mark.slow
def test_the_shipped_gait_is_a_solution_of_its_nlp(robots):
    """SLSQP started at the shipped Bolt gait stops there: a local optimum of the stated NLP."""
    robot, shipped = robots("bolt"), load_gait("bolt")
    settings = DesignSettings(**shipped.design["settings"])
    again = design_gait(robot, settings, start=shipped.constraints)
    assert again.design["iterations"] <= 2
    assert again.design["torque_cost"] == pytest.approx(shipped.design["torque_cost"], rel=1e-6)
    assert np.allclose(again.constraints.bezier.alpha, shipped.constraints.bezier.alpha,
                       atol=1e-6)  # fmt: skip


def test_the_law_uses_no_ankle_and_passes_the_contract(rabbit, gait, orbit):
    check_controller("hzd")  # the shipped gait of the seed robot ("auto")
    check_controller("hzd", robot=rabbit)
    coords = bc.StanceCoordinates(rabbit, "left")
    state = coords.evaluate(orbit.theta[10], orbit.dtheta[10])
    T_theta, *_ = hzd_torque(gait.constraints, actuated_columns(coords), orbit.theta[10],
                             orbit.dtheta[10], state.D, state.h, 400.0, 40.0)  # fmt: skip
    u = single_support_torques(coords, T_theta)
    assert u[4] == 0.0 and u[5] == 0.0
    assert np.allclose(coords.generalized_torques(u), T_theta, atol=1e-12)
    # on the orbit the law gives the orbit's torques
    assert np.allclose(u[:4], orbit.torque_Nm[10], rtol=1e-6, atol=1e-6)


def test_singular_decoupling_matrix_is_refused(rabbit, gait):
    """An output row along w D (the direction no hip or knee torque reaches) is singular."""
    coords = bc.StanceCoordinates(rabbit, "left")
    theta = gait.constraints.surface(0.5).theta
    D = coords.evaluate(theta, np.zeros(5)).D
    h0 = gait.constraints.output_matrix.copy()
    h0[0] = unactuated_row(coords) @ D
    alpha = np.tile((h0 @ theta)[:, None], (1, 6))
    vc = VirtualConstraints(h0, gait.constraints.phase_weights, gait.constraints.theta_plus_rad,
                            gait.constraints.theta_minus_rad, Bezier(alpha))  # fmt: skip
    controller = make_controller("hzd", gait="rabbit")
    controller.gait = HZDGait("rabbit", vc)
    observation = bc.controllers.contract.contract_observations(rabbit)[0]
    observation = dataclasses.replace(
        observation, theta=theta, dtheta=np.zeros(5),
        model=bc.controllers.NominalModel(coords, theta, np.zeros(5)),
    )  # fmt: skip
    with pytest.raises(ControllerError, match="decoupling matrix is singular"):
        controller.compute(observation)


def test_gait_for_another_robot_is_refused(robots, gait):
    with pytest.raises(GaitFileError, match="designed for robot 'rabbit', not 'bolt'"):
        gait.orbit(robots("bolt"))


def test_a_gait_whose_phase_stalls_is_refused(rabbit, gait):
    """Lowering the torso's lean far back makes ṡ reach zero: not a walk, said so."""
    alpha = gait.constraints.bezier.alpha.copy()
    alpha[1, 2:-1] -= 0.6  # lean back mid-step
    slow = dataclasses.replace(gait.constraints, bezier=Bezier(alpha))
    with pytest.raises(NoPeriodicWalk, match="not monotone along the gait"):
        HZDGait("rabbit", slow).orbit(rabbit)


def test_gait_file_round_trip(tmp_path, gait):
    path = tmp_path / "g.toml"
    gait.save(path)
    again = load_gait(path)
    assert np.array_equal(again.constraints.bezier.alpha, gait.constraints.bezier.alpha)
    (tmp_path / "bad.toml").write_text('robot = "rabbit"\nspeed = 1\n')
    with pytest.raises(GaitFileError, match="unknown keys \\['speed'\\]"):
        load_gait(tmp_path / "bad.toml")


# -- the shipped scenarios -----------------------------------------------------------


def _swap_times(traj):
    return np.array([event.t_s for event in traj.events_of(Swap)])


@pytest.mark.slow
@pytest.mark.parametrize("robot_name", ["rabbit", "bolt"])
def test_hzd_scenario_walks_20_steps_physically_valid_on_a_frictional_floor(robot_name):
    """Unilateral point contacts with Coulomb friction and the motors' limits: 20 steps, valid.

    One sample per step is an unsensed handover (the rear foot lifts inside the impact's
    plant step, the landing foot carries the robot): counted, not tension.
    """
    scenario = bc.load_scenario(f"{robot_name}-hzd").on_plant("frictional")
    traj = bc.simulate(scenario)
    summary = bc.summarize(traj)
    assert summary["outcome"] == "walked" and summary["steps_completed"] == 20
    assert summary["physically_valid"], summary["validity_reasons"]
    assert summary["handover_samples"] == 20
    assert summary["min_normal_force"] > 0.0
    assert summary["max_friction_ratio"] < scenario.plant.friction_coefficient
    assert max(summary["max_slip_distance_m"]) == 0.0
    assert (traj.u[:, 4:] == 0.0).all()  # no ankle torque, ever


@pytest.mark.slow
@pytest.mark.parametrize("robot_name", ["rabbit", "bolt"])
def test_hzd_scenario_walks_20_steps_physically_valid_on_point_feet(robots, orbits, robot_name):
    """Ideal plant, no virtual ankle: walked, valid, ankles exactly 0, converging at λ_zd."""
    scenario = bc.load_scenario(f"{robot_name}-hzd")
    robot, orbit = robots(robot_name), orbits(robot_name)
    sim = scenario.simulation
    # the start is the gait's post-impact state, torso +0.02 rad, every rate +10 %
    assert np.allclose(sim.initial_theta_rad, orbit.theta_plus + [0, 0, 0.02, 0, 0], atol=1e-12)
    assert np.allclose(sim.initial_dtheta_rad_s, 1.1 * orbit.dtheta_plus, atol=1e-12)
    assert not scenario.plant.virtual_ankle_torque and scenario.plant.contact == "ideal"
    traj = bc.simulate(scenario)
    summary = bc.summarize(traj)
    assert summary["outcome"] == "walked" and summary["steps_completed"] == 20
    assert summary["physically_valid"], summary["validity_reasons"]
    assert summary["min_normal_force"] > 0.0
    assert summary["max_friction_ratio"] < scenario.plant.friction_coefficient
    limits = robot.torque_limits_Nm()[:4]
    assert (np.array(summary["peak_joint_torque"][:4]) < limits).all()
    assert (traj.u[:, 4:] == 0.0).all() and (traj.u_command[:, 4:] == 0.0).all()
    # successive step times converge geometrically at the rate λ_zd of the restricted
    # map (fitted over steps 1-12; the 1 kHz zero-order hold shifts it by ~0.02) to the
    # designed step time, shifted by the hold too (measured 0.3 % on RABBIT, 2 % on
    # Bolt; first order in the hold period: next test)
    durations = np.diff(_swap_times(traj), prepend=0.0)
    changes = np.abs(np.diff(durations))[1:13]
    rate = np.exp(np.polyfit(np.arange(len(changes)), np.log(changes), 1)[0])
    assert rate == pytest.approx(orbit.restricted_eigenvalue, abs=0.03)
    assert abs(durations[-1] - orbit.step_duration_s) < 0.03 * orbit.step_duration_s


@pytest.mark.slow
def test_the_simulator_walks_the_designed_step_to_first_order_in_the_hold_period(orbits):
    """The simulator's first step from the designed fixed point takes the designed time.

    Up to an error proportional to the control period (the law is held between
    samples; the floating-base plant, Baumgarte contacts and localised impact add
    nothing visible), with the designed impulse.
    """
    orbit = orbits("bolt")
    scenario = bc.load_scenario("bolt-hzd")
    errors, impulses = [], []
    for rate_hz in (1000.0, 4000.0):
        simulation = dataclasses.replace(
            scenario.simulation, control_rate_hz=rate_hz, plant_dt_s=1.0 / rate_hz, steps=1,
            initial_theta_rad=tuple(orbit.theta_plus),
            initial_dtheta_rad_s=tuple(orbit.dtheta_plus),
        )  # fmt: skip
        traj = bc.simulate(scenario.with_changes(simulation=simulation))
        errors.append(abs(_swap_times(traj)[0] - orbit.step_duration_s))
        touchdown = traj.events_of(Touchdown)[0]
        impulses.append(np.array(touchdown.impulses_Ns[touchdown.side]))
    assert errors[0] < 1e-3 * orbit.step_duration_s
    assert 3.0 < errors[0] / errors[1] < 5.0  # a 4× shorter hold: a 4× smaller error
    assert np.allclose(impulses[1], orbit.front_impulse_Ns, rtol=0.01)


@pytest.mark.slow
def test_rabbit_hzd_on_the_frictional_floor_walks_on_point_contacts():
    """Unilateral point contacts, Coulomb friction, motors: the HZD law walks RABBIT.

    The one sample per step whose log shows the former stance foot unloaded is the
    impact sample: the foot leaves as designed inside that plant step, and the
    touchdown is sensed at the next control sample.
    """
    scenario = bc.load_scenario("rabbit-hzd").on_plant("frictional")
    scenario = scenario.with_changes(simulation=dataclasses.replace(scenario.simulation, steps=4))
    traj = bc.simulate(scenario)
    summary = bc.summarize(traj)
    assert summary["outcome"] == "walked" and summary["steps_completed"] == 4
    assert summary["max_friction_ratio"] < scenario.plant.friction_coefficient
    assert max(summary["max_slip_distance_m"]) == 0.0
    assert (traj.u[:, 4:] == 0.0).all()
    stance_force = traj.contact_forces_N[np.arange(len(traj.t_s)), traj.stance, 1]
    unloaded = traj.t_s[stance_force <= 0.0]
    touchdowns = np.array([e.t_s for e in traj.events_of(Touchdown)])
    assert len(unloaded) == len(touchdowns)
    assert np.allclose(unloaded, touchdowns - scenario.control_period_s, atol=1e-9)
    # ... a touchdown not yet sensed, the landing foot carrying the robot: not tension
    assert summary["handover_samples"] == len(touchdowns) == 4
    assert summary["physically_valid"], summary["validity_reasons"]
    assert summary["min_normal_force"] > 100.0  # N: every counted foot-down sample presses
    assert summary["saturation_fraction"][4:] == [0.0, 0.0]  # no motor is never "at its limit"


def test_cli_refuses_a_gait_for_another_robot_and_a_bad_speed(capsys):
    assert main(["hzd", "check", "rabbit", "--robot", "bolt"]) == 2
    assert "designed for robot 'rabbit', not 'bolt'" in capsys.readouterr().err
    assert main(["hzd", "design", "bolt", "--speed", "-1", "--out", "x.toml"]) == 2
    assert "--speed -1.0 is not a positive speed" in capsys.readouterr().err


def test_auto_gait_on_a_robot_without_one_says_what_to_do(rabbit):
    observation = bc.controllers.contract.contract_observations(rabbit.with_virtual_ankles())[0]
    with pytest.raises(ControllerError, match="no shipped HZD gait for robot 'rabbit\\[virtual"):
        make_controller("hzd").compute(observation)
