"""The compiled core equals its Python reference at the states the Python path records.

Each shipped scenario runs on the Python path (``simulation.backend = "python"``): a
floor scenario whole, an ideal-plant one over its first two steps (all its run crosses,
that test says why). At every plant step, actuation and observation of that run, the
compiled twin is given the same inputs (the frictional solver the same warm start) and
must give the same answer to 1e-10 (relative to the quantity's largest entry, or 1):
(q⁺, v⁺), each foot's force (and its moment: held, or on a sole through the ankle),
each point's normal force and status, the landmarks; D, h, the swing foot and the
center of mass; u_command, u, the layer's status, binding constraint and violation;
and, for a law with a compiled twin (the laws quiet stretches run in the core), its
Tθ and internals, the twin loaded with the law's state before each sample.
The pairs are checked at the run's end (:class:`Comparisons`). The frictional
solve must stop where the reference's does, at the scenario's tolerance and iteration
limit: the same iterations, the same convergence, the same count of unconverged steps.
The run goes on with the Python answers, so every state compared is one the reference
visits.

Two quantities are not determined to that precision by the problems themselves, in
either implementation, and are checked for what is:

* a sole resting on heel and toe shares its tangential force between them in any
  proportion (rigid contact): the solver's iterate picks one, and 1e-16 changes of its
  input move it. The feet's forces and the points' normal forces are determined and
  compared; the points' tangential forces are not. The feet's moments about the ankle
  are compared where the feet are held, and on a floor where heel and toe are at the
  ankle's height (the paper robot's soles: the moment is then fixed by the normal
  forces); a sole a height h below the ankle (the imported humanoids') adds h F_x, and
  F_x agrees to 1e-10 of the foot's force (mostly its weight), which h times exceeds
  1e-10 of a small moment (1.5e-10 measured on simple_humanoid-walk).
* in double support the feasibility layer's QP fixes the split of the ground reaction
  between the feet (the motion map's 2-3 null directions) by its effort term alone,
  ε = 1e-6 of the objective's scale, so rounding of 1e-16 in the problem moves u along
  them by about 1e-16/ε = 1e-10 relative. There the motion the torques give (θ̈, which
  the objective fixes) is compared to 1e-10, and u to 1e-8.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.actuation import FeasibilityStatus
from bipedctl.compiled import core
from bipedctl.hybrid.events import Swap, Touchdown
from bipedctl.hybrid.stages import Actuation, CompiledActuation, Law
from bipedctl.hybrid.trajectory import PHASE_CODES
from bipedctl.model import CompiledStanceCoordinates, Phase, StanceCoordinates
from bipedctl.plant import FrictionalPlant, IdealPlant, Plant

CORE = core()
pytestmark = pytest.mark.skipif(CORE is None, reason="the compiled core is not built")
TOLERANCE = 1e-10


class Comparisons:
    """Every (compiled, reference) pair of a run, kept as it comes and checked at its end.

    Checked one by one, a pair of a few entries costs more NumPy calls than the compiled
    call it checks; copied into the next row of its quantity's table, all of them are
    checked by a few array operations. The run goes on with the Python answers either
    way, so the pairs are the same; a failure names the quantity, the time of its first
    bad pair and both values.

    Attributes:
        t_s: The time of the sample being compared [s], which the caller keeps.
    """

    def __init__(self) -> None:
        """No pairs yet."""
        self.t_s = 0.0
        self._tables: dict[str, _Table] = {}

    def close(self, name: str, compiled: Any, reference: Any, tolerance: float = TOLERANCE) -> None:
        """``compiled`` must equal ``reference`` to ``tolerance`` of max(1, its largest entry).

        A quantity keeps the tolerance and the shape of its first pair: a pair whose two
        values differ in shape, or do not fit that shape, fails at once.
        """
        table = self._tables.get(name)
        if table is None:
            table = self._tables[name] = _Table(np.shape(reference), tolerance)
        n = len(table.times_s)
        if n == len(table.rows):
            table.rows = np.concatenate((table.rows, np.empty_like(table.rows)))
        try:  # a copy, as the values' buffers may be reused
            table.rows[n] = (compiled, reference)
        except ValueError:
            shapes = f"{np.shape(compiled)} compiled, {np.shape(reference)} Python"
            raise AssertionError(f"{name}: {shapes}, {table.rows.shape[2:]} earlier") from None
        table.times_s.append(self.t_s)

    def equal(self, name: str, compiled: np.ndarray, reference: np.ndarray) -> None:
        """``compiled`` must equal ``reference`` exactly (integer codes)."""
        self.close(name, compiled, reference, tolerance=0.0)

    def check(self) -> dict[str, float]:
        """Assert every pair within its tolerance.

        Returns:
            The largest relative difference of each compared quantity.
        """
        worst: dict[str, float] = {}
        for name, table in self._tables.items():
            count = len(table.times_s)
            pairs = table.rows[:count].reshape(count, 2, -1)
            compiled, reference = pairs[:, 0], pairs[:, 1]
            scale = np.maximum(1.0, np.abs(reference).max(axis=1, initial=0.0))
            errors = np.abs(compiled - reference).max(axis=1, initial=0.0) / scale
            bad = np.flatnonzero(~(errors <= table.tolerance))  # NaN is bad too
            if bad.size:
                k = bad[0]
                raise AssertionError(
                    f"{name}: compiled and Python differ by {errors.max():.3g} (relative), first"
                    f" at t = {table.times_s[k]:.4f} s by {errors[k]:.3g}: {compiled[k]} compiled,"
                    f" {reference[k]} Python"
                )
            worst[name] = float(errors.max())
        assert worst, "nothing was compared"
        return worst


class _Table:
    """One quantity's pairs: a row (compiled, reference) each, grown by doubling, their times."""

    def __init__(self, shape: tuple[int, ...], tolerance: float) -> None:
        self.rows = np.empty((256, 2, *shape))
        self.times_s: list[float] = []
        self.tolerance = tolerance


def _sole_through_ankle(plant: Plant) -> bool:
    """Whether the sole's heel and toe are at the ankle's height (the paper robot's soles).

    A foot's moment about its ankle is Σ r_z f_x − r_x f_z over its points. With heel and
    toe at the ankle's height r_z = 0 on a level sole, so it is −Σ r_x f_z, fixed by the
    normal forces (compared). A sole below the ankle (the imported humanoids') adds
    r_z F_x, with F_x only as close as the foot's force (module docstring).
    """
    return plant.robot.spec.sole.height_m == 0.0


def _on_python(scenario: bc.Scenario, seconds: float | None) -> bc.Scenario:
    simulation = dataclasses.replace(scenario.simulation, backend="python")
    if seconds is not None:
        simulation = dataclasses.replace(simulation, max_time_s=seconds)
    return dataclasses.replace(scenario, simulation=simulation)


class ShadowRun(NamedTuple):
    """What :func:`shadow_run` found.

    Attributes:
        worst: The largest relative difference of each compared quantity.
        trajectory: The Python path's run.
        convergence: Whether each frictional step's solve converged.
    """

    worst: dict[str, float]
    trajectory: bc.Trajectory
    convergence: list[bool]


def shadow_run(scenario: bc.Scenario, seconds: float | None = None) -> ShadowRun:
    """Run ``scenario`` on the Python path, checking every stage's compiled twin on the way.

    Args:
        scenario: The scenario.
        seconds: Stop the run after this time [s] (None: the scenario's end).
    """
    assert CORE is not None
    convergence: list[bool] = []
    simulator = bc.Simulator(_on_python(scenario, seconds))
    loop = simulator.loop
    compare = Comparisons()
    twins: dict[int, Plant] = {}
    #: The anchors each ideal twin holds its feet at: the reference's dict, which it
    #: replaces at each hold and lift (``IdealPlant._build``).
    anchored: dict[int, dict[str, Any]] = {}
    setup = loop.setup
    compiled_coords = {side: CompiledStanceCoordinates(setup.nominal, side, CORE)
                       for side in ("left", "right")}  # fmt: skip
    compiled_actuation = CompiledActuation(compiled_coords, setup.feasibility, setup.foot_servo,
                                           setup.motor_limits_Nm, CORE)  # fmt: skip
    plant_types = (FrictionalPlant, IdealPlant)
    originals: dict[tuple[type, str], Callable[..., Any]] = {}

    def twin_of(plant: Plant) -> Plant:
        twin = twins.get(id(plant))
        if twin is None or twin.robot is not plant.robot:
            twin = twins[id(plant)] = plant.with_core(CORE)
        elif isinstance(plant, IdealPlant) and anchored[id(plant)] is not plant._anchors:
            twin._build(dict(plant._anchors))
        if isinstance(plant, IdealPlant):
            anchored[id(plant)] = plant._anchors
        return twin

    def step(plant: Plant, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float) -> Any:
        compare.t_s = loop.t_s
        twin = twin_of(plant)
        if isinstance(plant, FrictionalPlant):
            twin.contacts.impulses_Ns = plant.contacts.impulses_Ns.copy()  # type: ignore[attr-defined]
            twin.contacts.worst_residual = plant.contacts.worst_residual  # type: ignore[attr-defined]
            unconverged_before = twin.contacts.unconverged_steps  # type: ignore[attr-defined]
            reference_before = plant.contacts.unconverged_steps
        q_next, v_next = originals[(type(plant), "step")](plant, q, v, tau, dt)
        q_twin, v_twin = originals[(type(twin), "step")](twin, q, v, tau, dt)
        if isinstance(plant, FrictionalPlant):  # the same tolerance and limit, the same count
            ours, theirs = twin.contacts, plant.contacts
            assert (ours.converged, ours.iterations) == (theirs.converged, theirs.iterations)
            assert ours.unconverged_steps - unconverged_before == (
                theirs.unconverged_steps - reference_before
            ), "unconverged steps"
            if not theirs.converged:
                compare.close("worst residual", ours.worst_residual, theirs.worst_residual)
            convergence.append(theirs.converged)
        compare.close("q", q_twin, q_next)
        compare.close("v", v_twin, v_next)
        compare.close("foot forces", twin.foot_forces_N(), plant.foot_forces_N())
        compare.close("normal forces", twin.point_forces_N[:, 1], plant.point_forces_N[:, 1])
        compare.equal("point status", twin.point_status, plant.point_status)
        if plant.holds_feet or _sole_through_ankle(plant):  # else the split shows (docstring)
            compare.close("foot moments", twin.foot_moments_Nm(), plant.foot_moments_Nm())
        compare.close("landmarks", twin.landmarks_m(q_next), plant.landmarks_m(q_next))
        return q_next, v_next

    def evaluate(coords: StanceCoordinates, theta: np.ndarray, dtheta: np.ndarray) -> Any:
        compare.t_s = loop.t_s
        state = originals[(StanceCoordinates, "evaluate")](coords, theta, dtheta)
        twin = compiled_coords[coords.stance].evaluate(theta, dtheta)
        for name, value, reference in zip(state._fields, twin, state, strict=True):
            compare.close(name, value, reference)
        return state

    def center_of_mass(coords: StanceCoordinates, theta: np.ndarray, dtheta: np.ndarray) -> Any:
        compare.t_s = loop.t_s
        result = originals[(StanceCoordinates, "center_of_mass")](coords, theta, dtheta)
        twin = compiled_coords[coords.stance].center_of_mass(theta, dtheta)
        for name, value, reference in zip(("com", "com jacobian", "com drift"), twin, result,
                                          strict=True):  # fmt: skip
            compare.close(name, value, reference)
        return result

    def actuate(actuation: Actuation, observation: Any, T_theta: Any, q: Any, v: Any) -> Any:
        compare.t_s = loop.t_s
        result = originals[(Actuation, "actuate")](actuation, observation, T_theta, q, v)
        twin = compiled_actuation.actuate(observation, T_theta, q, v)
        layer = actuation.feasibility
        split_by_effort = (layer is not None and observation.phase is Phase.DSP
                           and result.feasibility.status != FeasibilityStatus.EXACT)  # fmt: skip
        if split_by_effort:
            plan, problem, *_ = layer._problem("dsp", observation.model, T_theta, None)

            def motion(u: np.ndarray) -> np.ndarray:
                return problem.acceleration.dot(u[plan.free]) + problem.acceleration_0

            compare.close("DSP QP motion", motion(twin.u_command), motion(result.u_command))
            compare.close("DSP QP u", twin.u_command, result.u_command, 1e-8)
        else:
            compare.close("u_command", twin.u_command, result.u_command)
            compare.close("u", twin.u, result.u)
        if result.feasibility is not None:
            assert twin.feasibility is not None
            assert twin.feasibility.status == result.feasibility.status, "layer status"
            assert twin.feasibility.binding == result.feasibility.binding, "binding constraint"
            compare.close("violation", twin.feasibility.violation, result.feasibility.violation)
        return result

    law = loop.controller
    law.use_compiled_core(True)  # the twin a compiled loop's stretches would run
    law_twin = law.compiled_twin()
    law.use_compiled_core(False)  # and the reference for this Python-path run

    def command(stage: Law, observation: Any) -> Any:
        compare.t_s = loop.t_s
        assert law_twin is not None
        law_twin.load()  # the law's state before this sample
        T_theta = originals[(Law, "command")](stage, observation)
        state = observation.model.reduced
        twin_T = law_twin.core.compute(
            observation.phase is Phase.SSP, observation.theta, observation.dtheta,
            observation.theta_d, observation.dtheta_d, observation.ddtheta_d, state.D, state.h,
            state.swing_foot_jacobian, state.swing_foot_drift, observation.dt_s,
        )  # fmt: skip
        assert twin_T is not None, "the law's twin refused a sample the law answered"
        compare.close("law Tθ", twin_T, T_theta)
        internals = [np.ravel(value) for value in law.internals().values()]
        if internals:
            compare.close("law internals", law_twin.core.internals(), np.concatenate(internals))
        return T_theta

    patches = [(cls, "step", step) for cls in plant_types] + [
        (StanceCoordinates, "evaluate", evaluate),
        (StanceCoordinates, "center_of_mass", center_of_mass),
        (Actuation, "actuate", actuate),
    ]
    if law_twin is not None:  # a law with a compiled twin (quiet stretches) is compared too
        patches.append((Law, "command", command))
    for cls, name, function in patches:
        originals[(cls, name)] = getattr(cls, name)
        setattr(cls, name, function)
    try:
        trajectory = simulator.run()
    finally:
        for (cls, name), function in originals.items():
            setattr(cls, name, function)
    return ShadowRun(compare.check(), trajectory, convergence)


FLOOR = [name for name in sorted(bc.shipped_scenarios())
         if bc.load_scenario(name).plant.contact == "frictional"]  # fmt: skip


def test_every_shipped_floor_scenario_is_covered() -> None:
    """The frictional scenarios compared below are all that ship (a new one joins the list)."""
    assert {"paper-walk-physical", "paper-physical", "talos-walk"} <= set(FLOOR)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-walk-physical", "paper-walk"])
def test_the_compiled_core_equals_the_python_path_over_a_step(name: str) -> None:
    """The first 0.8 s: a single support, a touchdown, a double support, a swap."""
    worst = shadow_run(bc.load_scenario(name), seconds=0.8).worst
    assert {"q", "v", "u", "D", "foot forces", "landmarks"} <= set(worst)


@pytest.mark.slow
def test_the_compiled_solver_keeps_the_scenarios_tolerance_and_iteration_limit() -> None:
    """1e-6 N·s in at most 15 iterations: the same steps stop unconverged, counted the same.

    (11 of the 301 steps do; each step's iteration count is compared too.)
    """
    scenario = bc.load_scenario("paper-walk-physical")
    settings = {"tolerance_Ns": 1e-6, "max_iterations": 15}
    plant = dataclasses.replace(scenario.plant, settings=settings)
    convergence = shadow_run(dataclasses.replace(scenario, plant=plant), seconds=0.3).convergence
    assert 0 < convergence.count(False) < len(convergence)


@pytest.mark.slow
@pytest.mark.parametrize("name", FLOOR)
def test_the_compiled_core_equals_the_python_path_on_every_floor_scenario(name: str) -> None:
    shadow_run(bc.load_scenario(name))


IDEAL = [name for name in sorted(bc.shipped_scenarios()) if name not in FLOOR]


def test_every_shipped_ideal_scenario_is_covered() -> None:
    """The ideal-plant scenarios compared below are every other shipped one."""
    assert {"paper", "paper-walk", "rabbit-hzd", "rabbit-walk", "bolt-hzd", "bolt-walk"} <= set(
        IDEAL
    )
    assert all(bc.load_scenario(name).plant.contact == "ideal" for name in IDEAL)


@pytest.mark.slow
@pytest.mark.parametrize("name", IDEAL)
def test_the_compiled_core_equals_the_python_path_on_the_ideal_plant(name: str) -> None:
    """Over the scenario's first two steps (its one step, if it walks one).

    The issue asks for whole runs on the floors only. On held feet the later steps
    cross nothing the first two do not: single support on each stance, the impact,
    the double support where the gait has one, the swap, and the paper scenarios'
    torque and payload (a new robot, so a new twin) before the first touchdown; every
    shipped ideal run has no other event, phase or layer status (checked when the runs
    were shortened; the two steps are the whole run's first samples bit for bit).
    """
    scenario = bc.load_scenario(name)
    steps = min(2, scenario.simulation.steps)
    simulation = dataclasses.replace(scenario.simulation, steps=steps)
    trajectory = shadow_run(dataclasses.replace(scenario, simulation=simulation)).trajectory
    kinds = [type(event) for event in trajectory.events]
    assert kinds.count(Touchdown) == kinds.count(Swap) == steps
    assert len(set(trajectory.stance.tolist())) == steps
    has_dsp = scenario.simulation.double_support != "none"
    assert (PHASE_CODES["dsp"] in trajectory.phase) == has_dsp


def test_the_qp_solver_matches_quadprog_on_random_problems(rng: np.random.Generator) -> None:
    """The layer's QP sizes: the same x and multipliers, the same verdict on infeasibility."""
    import quadprog

    assert CORE is not None
    infeasible = 0
    for _ in range(300):
        n = int(rng.integers(2, 7))
        m = int(rng.integers(1, 3 * n + 4))
        root = rng.normal(size=(n, n))
        G = root @ root.T + 1e-3 * np.eye(n)
        a, C, b = rng.normal(size=n), rng.normal(size=(n, m)), rng.normal(size=m)
        status, x, multipliers = CORE.solve_qp(G, a, C, b)
        try:
            x_ref, _, _, _, multipliers_ref, _ = quadprog.solve_qp(G, a, C, b)
        except ValueError:
            infeasible += 1
            assert status == "inconsistent"
            continue
        assert status == "solved"
        scale = max(1.0, float(np.abs(x_ref).max()))
        assert np.abs(x - x_ref).max() <= 1e-9 * scale
        assert np.abs(multipliers - multipliers_ref).max() <= 1e-8 * max(
            1.0, float(np.abs(multipliers_ref).max())
        )
    assert 0 < infeasible < 300


@pytest.fixture(scope="module")
def layer_actuation() -> tuple[Any, Actuation, CompiledActuation]:
    """paper-walk-physical's setup, its actuation stage (layer, servo, limits) and the twin."""
    assert CORE is not None
    setup = bc.Simulator(bc.load_scenario("paper-walk-physical")).loop.setup
    assert setup.feasibility is not None
    coords = {side: CompiledStanceCoordinates(setup.nominal, side, CORE)
              for side in ("left", "right")}  # fmt: skip
    reference = Actuation(dict(setup.coords), setup.feasibility, setup.foot_servo,
                          setup.motor_limits_Nm)  # fmt: skip
    compiled = CompiledActuation(coords, setup.feasibility, setup.foot_servo,
                                 setup.motor_limits_Nm, CORE)  # fmt: skip
    return setup, reference, compiled


def _observation(setup: Any, phase: Phase, theta: np.ndarray, **replaced: Any) -> Any:
    """An observation at (θ, θ̇ = 0) whose reduced model has the ``replaced`` entries."""
    from bipedctl.controllers.observation import Observation
    from bipedctl.model.nominal import NominalModel

    model = NominalModel(setup.coords["left"], theta, np.zeros(5))
    model._reduced = model.reduced._replace(**replaced)
    zero = np.zeros(5)
    return Observation(0.0, phase, "left", theta, zero, theta, zero, zero, model)


@pytest.mark.parametrize("phase", [Phase.SSP, Phase.DSP])
def test_a_singular_inertia_matrix_is_refused_as_the_python_path_refuses_it(
    layer_actuation: tuple[Any, Actuation, CompiledActuation], phase: Phase
) -> None:
    """D = 0 (the layer's D or KKT solve singular): both paths raise LinAlgError."""
    setup, reference, compiled = layer_actuation
    theta = np.array([0.2, -0.3, 0.1, 0.4, -0.2])
    observation = _observation(setup, phase, theta, D=np.zeros((5, 5)))
    q, v = np.zeros(setup.nominal.model.nq), np.zeros(setup.nominal.model.nv)
    for actuation in (reference, compiled):
        with pytest.raises(np.linalg.LinAlgError):
            actuation.actuate(observation, np.ones(5), q, v)
    plan_id = next(entry[0] for key, entry in compiled._plan_ids.items() if key[0] is phase)
    state = observation.model.reduced
    answer = compiled._core.actuate(
        phase is Phase.SSP, 0, plan_id, state.D, state.h, state.swing_foot_jacobian,
        state.swing_foot_drift, theta, np.zeros(5), np.ones(5), q, v,
    )  # fmt: skip
    assert answer[0] is None, "the compiled core answered a singular problem"


def test_the_qp_solver_refuses_a_hessian_that_is_not_positive_definite() -> None:
    """G = −I has no Cholesky factor: quadprog's other ValueError, the core's status."""
    import quadprog

    assert CORE is not None
    G, a, C, b = -np.eye(3), np.ones(3), np.eye(3), np.zeros(3)
    with pytest.raises(ValueError, match="positive definite"):
        quadprog.solve_qp(G, a, C, b)
    assert CORE.solve_qp(G, a, C, b)[0] == "not positive definite"


def test_a_layer_qp_that_is_not_positive_definite_falls_back_as_the_python_path_does(
    layer_actuation: tuple[Any, Actuation, CompiledActuation],
) -> None:
    """D = −I: the same torques, status, binding row and violation on both paths.

    The layer's Hessian GᵀDG is then negative definite: quadprog raises in ``_solve`` and
    the least-violation answer is taken (its second QP failing too).
    """
    setup, reference, compiled = layer_actuation
    theta = np.array([0.2, -0.3, 0.1, 0.4, -0.2])
    observation = _observation(setup, Phase.SSP, theta, D=-np.eye(5))
    q, v = np.zeros(setup.nominal.model.nq), np.zeros(setup.nominal.model.nv)
    T_theta = np.full(5, 400.0)  # beyond the 150 N·m motors: the exact torques are refused
    expected = reference.actuate(observation, T_theta, q, v)
    got = compiled.actuate(observation, T_theta, q, v)
    assert expected.feasibility is not None and got.feasibility is not None
    assert expected.feasibility.status != FeasibilityStatus.EXACT
    compare = Comparisons()
    compare.close("u_command", got.u_command, expected.u_command)
    compare.close("u", got.u, expected.u)
    assert got.feasibility.status == expected.feasibility.status
    assert got.feasibility.binding == expected.feasibility.binding
    compare.close("violation", got.feasibility.violation, expected.feasibility.violation)
    compare.check()


def test_a_wrong_shape_at_the_boundary_raises_value_error_naming_it(
    layer_actuation: tuple[Any, Actuation, CompiledActuation],
) -> None:
    """Out-of-range sizes and rows fail with ValueError, not an out-of-bounds read or write."""
    assert CORE is not None
    setup, _, compiled = layer_actuation
    rooted = CompiledStanceCoordinates(setup.nominal, "left", CORE).rooted_model
    with pytest.raises(ValueError, match=r"theta has shape \(3,\), expected \(5,\)"):
        rooted.evaluate(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="n is 4"):
        CORE.write_row(np.zeros((4, 2)), 4, [np.zeros(2)])
    plan_id, _ = compiled._register(Phase.SSP, "left", ())
    q, v = np.zeros(setup.nominal.model.nq), np.zeros(setup.nominal.model.nv)
    zero5 = np.zeros(5)
    with pytest.raises(ValueError, match=r"D has shape \(3, 3\), expected \(5, 5\)"):
        compiled._core.actuate(True, 0, plan_id, np.eye(3), zero5, np.zeros((2, 5)), np.zeros(2),
                               zero5, zero5, zero5, q, v)  # fmt: skip


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_run_records_what_stepped_its_plant(backend: str) -> None:
    """The frictional plant steps on the path asked for (the core is built here)."""
    scenario = bc.load_scenario("paper-walk-physical")
    simulation = dataclasses.replace(scenario.simulation, backend=backend, max_time_s=0.01)
    traj = bc.Simulator(dataclasses.replace(scenario, simulation=simulation)).run()
    assert traj.record.plant.backend == backend
