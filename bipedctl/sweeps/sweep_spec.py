"""Sweep files: a base scenario, controllers and perturbations drawn from distributions.

A sweep is strict TOML like a scenario (unknown keys rejected with the key
named). Each ``[[parameters]]`` entry sets one or more scenario keys, named as
dotted paths into the scenario (``plant.mass_scale``,
``events.payloads.0.mass_kg``, ``simulation.initial_offset_rad.1``), to values
drawn from a distribution; the pseudo-key ``physical_floor`` (true/false) moves
the run to :meth:`~bipedctl.scenarios.Scenario.on_physical_floor`. Every draw
runs under every controller (paired samples: the controllers meet the same
perturbations), so a sweep is ``samples × len(controllers)`` runs, times the
points of any ``grid`` parameters. Draws depend only on ``seed`` and the sample
index: a resumed or re-run sweep meets the same perturbations.

Every key and its meaning: ``docs/sweeps.md``.

The controllers and the scenarios are imported on first use, when a sweep's draws
are checked: reading a results folder's sweep.toml needs neither.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np

from bipedctl.config import from_mapping, mapping_toml, named_file, read_toml, to_mapping
from bipedctl.errors import BipedctlError
from bipedctl.scenarios.scenario import Scenario, check_scenario, load_scenario

#: The pseudo-key moving a run onto a physical floor (Scenario.on_physical_floor).
PHYSICAL_FLOOR = "physical_floor"
#: The scenario key naming a run's plant (its contact model).
PLANT_KEY = "plant.contact"

#: Scalar metrics a sweep can keep per run (``metrics.headline_figures`` and more), each
#: with its unit: Σ ISE of e, the largest |e|, hip height error, peak and RMS joint
#: torque, chattering, work, least normal force, max |F_x|/F_z, % of samples at a
#: torque limit / changed by the feasibility layer, steps, mean speed, simulated time.
METRIC_UNITS = {
    "ise_total": "rad²·s", "max_error": "rad", "hip_z_error_cm": "cm", "peak_u": "N·m",
    "rms_u": "N·m", "chattering": "N·m/s", "work": "J", "min_normal": "N", "friction": "-",
    "saturated": "%", "changed": "%", "steps": "steps", "mean_speed": "m/s", "sim_time": "s",
}  # fmt: skip
METRICS = tuple(METRIC_UNITS)

#: Columns every row has besides its parameters and metrics (typed in the store).
RUN_COLUMNS = (
    "run_id", "sample", "controller", "outcome", "walked", "fell", "physically_valid",
    "success", "cause", "error", "run_s", "simulate_s",
)  # fmt: skip

#: Most runs one sweep may plan (samples × grid points × controllers). Every run is
#: a Dask task and a stored row, and every draw's scenario is built on the client
#: before the first run (about 2 ms each): 100 000 runs of ``paper`` are 3 to 12
#: CPU-hours and a minute of checks. A larger study is several sweeps (other seeds).
MAX_RUNS = 100_000


class SweepError(BipedctlError):
    """A sweep file is malformed, names something that does not exist, or its DIR conflicts."""


class SweepWarning(UserWarning):
    """Something a sweep worked around and the user should know: a damaged part, run errors."""


@dataclass(frozen=True)
class Parameter:
    """One swept quantity: the scenario keys it sets and the distribution it is drawn from.

    Attributes:
        name: Column name in the results.
        keys: Dotted scenario keys set to the drawn value (e.g. ``plant.mass_scale``
            and ``plant.inertia_scale`` for one scale on both), or ``physical_floor``.
        kind: "uniform" on [low, high), "normal" (mean, std), "choice" (one of
            ``values`` with equal probability) or "grid" (every one of ``values``,
            crossed with the other grids).
        low, high: Bounds of "uniform".
        mean, std: Of "normal".
        values: Of "choice" and "grid": numbers, strings or booleans.
    """

    name: str
    keys: tuple[str, ...]
    kind: Literal["uniform", "normal", "choice", "grid"]
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: Any = None


@dataclass(frozen=True)
class TrajectoryPolicy:
    """Which runs keep their ``trajectory.npz`` (every run keeps its metrics row).

    Attributes:
        falls: Keep the trajectory of every run that fell or failed.
        outliers: Keep the trajectories of this many runs with the largest
            ``outlier_metric`` (re-simulated at the end: runs are deterministic).
        outlier_metric: The metric ranking outliers (one of :data:`METRICS`).
    """

    falls: bool = True
    outliers: int = 5
    outlier_metric: str = "ise_total"


@dataclass(frozen=True)
class SweepSpec:
    """One robustness study.

    Attributes:
        name: Short name.
        seed: Seed of every draw.
        base: The scenario perturbed (a shipped name or a TOML path).
        controllers: Registry names or ``module:Class`` paths; every draw runs under each.
        samples: Number of draws (per grid point).
        description: One line.
        metrics: Which scalar metrics each row keeps (:data:`METRICS`).
        parameters: The swept quantities.
        trajectories: Which trajectories are kept.
    """

    name: str
    seed: int
    base: str
    controllers: tuple[str, ...]
    samples: int = 100
    description: str = ""
    metrics: tuple[str, ...] = METRICS
    parameters: tuple[Parameter, ...] = ()
    trajectories: TrajectoryPolicy = field(default_factory=TrajectoryPolicy)

    @property
    def fingerprint(self) -> str:
        """A hash of everything that decides the runs (not ``samples``: more can be added)."""
        table = to_mapping(dataclasses.replace(self, samples=0, description=""))
        return hashlib.sha256(mapping_toml(table).encode()).hexdigest()[:16]

    @property
    def grid_points(self) -> int:
        """Points of the grid the ``grid`` parameters span (1 without any)."""
        return math.prod(len(p.values) for p in self.parameters if p.kind == "grid")

    @property
    def planned_runs(self) -> int:
        """``samples × grid points × controllers``, computed without listing the runs."""
        return self.samples * self.grid_points * len(self.controllers)

    def with_samples(self, samples: int) -> SweepSpec:
        """A copy with another sample count (``--samples``).

        Raises:
            SweepError: Fewer than 1 sample, or more runs than :data:`MAX_RUNS`.
        """
        if samples < 1:
            raise SweepError(f"--samples {samples}", "give at least 1 sample")
        changed = dataclasses.replace(self, samples=samples)
        _check_run_count(changed, f"--samples {samples}")
        return changed


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its id, draw, controller and parameter values."""

    run_id: int
    sample: int
    controller: str
    values: dict[str, Any]


def shipped_sweeps() -> dict[str, Path]:
    """``{name: path}`` of the sweeps shipped with bipedctl."""
    folder = Path(str(resources.files("bipedctl.sweeps")))
    return {path.stem: path for path in sorted(folder.glob("*.toml"))}


def load_sweep(name_or_path: str | Path) -> SweepSpec:
    """Load a shipped sweep by name, or a sweep TOML file, and check it against its base.

    Raises:
        SweepError: Unknown name or file, malformed TOML, an unknown key or wrong
            type, a parameter naming no scenario key, a distribution without its
            bounds, or bounds the base scenario refuses.
    """
    path = named_file(name_or_path, shipped_sweeps(), "sweep", SweepError)
    spec = from_mapping(SweepSpec, read_toml(path, SweepError), "", SweepError, str(path))
    check_sweep(spec, str(path))
    return spec


def check_sweep(spec: SweepSpec, source: str = "sweep") -> None:
    """Check what the schema cannot: names, distributions, and their bounds on the base.

    Raises:
        SweepError: Naming the key and the fix.
    """
    from bipedctl.controllers import controller_class

    if spec.samples < 1:
        raise SweepError(f"{source}: samples = {spec.samples}", "give at least 1 sample")
    if not spec.controllers:
        raise SweepError(f"{source}: controllers is empty", 'list some, e.g. ["anftsm", "ctc"]')
    for name in spec.controllers:
        controller_class(name)
    unknown = [m for m in spec.metrics if m not in METRICS]
    if unknown:
        raise SweepError(
            f"{source}: metrics names '{unknown[0]}'", f"use some of: {', '.join(METRICS)}"
        )
    if spec.trajectories.outlier_metric not in METRICS:
        raise SweepError(
            f"{source}: trajectories.outlier_metric = '{spec.trajectories.outlier_metric}'",
            f"use one of: {', '.join(METRICS)}",
        )
    base = load_base(spec)
    table = to_mapping(base)
    names = [p.name for p in spec.parameters]
    for index, parameter in enumerate(spec.parameters):
        where = f"{source}: parameters[{index}] ('{parameter.name}')"
        if not parameter.name.strip():
            raise SweepError(f"{where}: the name is empty", 'name its column, e.g. name = "mass"')
        if parameter.name in (*RUN_COLUMNS, *METRICS):
            raise SweepError(
                f"{where}: the name is taken by a result column",
                f"give the parameter another name (not one of: {', '.join(RUN_COLUMNS)}, or a"
                " metric)",
            )
        if names.count(parameter.name) > 1:
            raise SweepError(f"{where}: the name is taken", "give each parameter its own name")
        if not parameter.keys:
            raise SweepError(
                f"{where}: keys is empty",
                'name the scenario keys it sets, e.g. ["plant.mass_scale"]',
            )
        extremes = _extremes(parameter, where)
        for key in parameter.keys:
            _check_key_type(parameter, key, table, where)
        for value in extremes:
            apply_values(base, {parameter.name: value}, spec, where)
    _check_run_count(spec, f"{source}: samples = {spec.samples}")


def _check_run_count(spec: SweepSpec, where: str) -> None:
    """Refuse a sweep planning more than :data:`MAX_RUNS` runs, before any is listed."""
    if spec.planned_runs > MAX_RUNS:
        per_sample = spec.grid_points * len(spec.controllers)
        raise SweepError(
            f"{where}: {spec.planned_runs:,} runs ({spec.samples:,} samples × {per_sample}"
            f" runs each), more than a sweep's maximum of {MAX_RUNS:,}",
            f"give at most {MAX_RUNS // per_sample:,} samples; a larger study is several"
            " sweeps with other seeds, each in its own --out",
        )


#: What a value is, as a sweep file's reader sees it (ints and floats are both numbers).
_VALUE_KINDS: tuple[tuple[type | tuple[type, ...], str], ...] = (
    (bool, "boolean"), ((int, float), "number"), (str, "string"),
)  # fmt: skip


def _value_kind(value: Any) -> str:
    """The value's kind: boolean, number, string, or its type's name (True is an int too)."""
    for kind, label in _VALUE_KINDS:
        if isinstance(value, kind):
            return label
    return type(value).__name__


def _check_key_type(parameter: Parameter, key: str, table: dict[str, Any], where: str) -> None:
    """The values of ``parameter`` are of the one type the scenario key ``key`` holds.

    The scenario's own check (applying each bound) refuses most mismatches; what it
    cannot see is the pseudo-key's type, keys the sweep replaces (the controller),
    and arrays set whole.
    """
    if key == "controller" or key.startswith("controller."):
        raise SweepError(
            f"{where}: key '{key}': the sweep's controllers list sets every run's controller",
            "list the controllers in `controllers`; a controller's parameters are not swept",
        )
    expected = "boolean" if key == PHYSICAL_FLOOR else _value_kind(_lookup(table, key))
    if expected in ("list", "dict"):
        raise SweepError(
            f"{where}: key '{key}' is {'an array' if expected == 'list' else 'a table'} of the"
            " scenario, not one value",
            f"name one entry, e.g. '{key}.0'" if expected == "list" else "name a key inside it",
        )
    levelled = parameter.kind in ("choice", "grid")
    drawn = {_value_kind(v) for v in parameter.values} if levelled else {"number"}
    if expected != "NoneType" and drawn != {expected}:
        raise SweepError(
            f"{where}: key '{key}' holds a {expected}, but the parameter draws"
            f" {' and '.join(sorted(k + 's' for k in drawn))}",
            f"give {expected} values only" + (" (true or false)" if expected == "boolean" else ""),
        )


def _lookup(table: dict[str, Any], key: str) -> Any:
    """The value at dotted ``key`` of a scenario table; None where it has none (yet)."""
    node: Any = table
    for part in key.split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return None
    return node


def load_base(spec: SweepSpec) -> Scenario:
    """The sweep's base scenario.

    Raises:
        ScenarioError: From :func:`~bipedctl.scenarios.scenario.load_scenario`.
    """
    return load_scenario(spec.base)


def apply_values(
    base: Scenario, values: dict[str, Any], spec: SweepSpec, where: str = "sweep"
) -> Scenario:
    """``base`` with every parameter's keys set to its drawn value, checked.

    The scenario is edited as its TOML table (the mechanism of scenario files), so
    a key that does not exist or a value of the wrong type fails as in a file.

    Raises:
        SweepError: A key naming nothing in the scenario, or a value it refuses.
    """
    from bipedctl.scenarios.scenario import ScenarioError

    table = to_mapping(base)
    floor = False
    for parameter in spec.parameters:
        if parameter.name not in values:
            continue
        value = values[parameter.name]
        for key in parameter.keys:
            if key == PHYSICAL_FLOOR:
                floor = bool(value)
            else:
                _set(table, key, _plain(value), f"{where}: key '{key}'")
    try:
        scenario = from_mapping(Scenario, table, "", ScenarioError, where)
        if floor:
            scenario = scenario.on_physical_floor()
        check_scenario(scenario, where)
    except ScenarioError as exc:
        raise SweepError(str(exc.problem), exc.fix) from exc
    return scenario


def runs(spec: SweepSpec) -> list[Run]:
    """Every run of the sweep in id order: sample, then grid point, then controller.

    Random draws come from ``numpy.random.default_rng([seed, sample])`` per sample,
    parameters in file order, so a run's id and values do not depend on the
    number of samples: more samples add runs, they do not move the old ones.
    """
    random = [p for p in spec.parameters if p.kind != "grid"]
    grids = [p for p in spec.parameters if p.kind == "grid"]
    points = list(itertools.product(*[list(p.values) for p in grids])) or [()]
    result: list[Run] = []
    for sample in range(spec.samples):
        rng = np.random.default_rng([spec.seed, sample])
        drawn = {p.name: _draw(p, rng) for p in random}
        for point in points:
            values = {**drawn, **{p.name: _plain(v) for p, v in zip(grids, point, strict=True)}}
            for controller in spec.controllers:
                result.append(Run(len(result), sample, controller, values))
    return result


def draw_values(spec: SweepSpec, rng: np.random.Generator) -> dict[str, Any]:
    """One draw of every parameter from ``rng``, in file order; a grid is a choice here.

    What a learning environment's reset draws (:mod:`bipedctl.envs`): one point of
    the sweep's distributions, not the sweep's own sample k.
    """
    return {p.name: _draw(p, rng) for p in spec.parameters}


def _draw(parameter: Parameter, rng: np.random.Generator) -> Any:
    if parameter.kind == "uniform":
        return float(rng.uniform(float(parameter.low), float(parameter.high)))  # type: ignore[arg-type]
    if parameter.kind == "normal":
        return float(rng.normal(float(parameter.mean), float(parameter.std)))  # type: ignore[arg-type]
    return _plain(parameter.values[int(rng.integers(len(parameter.values)))])


def _extremes(parameter: Parameter, where: str) -> list[Any]:
    """The values that bound a distribution (checked on the base before any run)."""
    needs = {"uniform": ("low", "high"), "normal": ("mean", "std"),
             "choice": ("values",), "grid": ("values",)}[parameter.kind]  # fmt: skip
    missing = [k for k in needs if getattr(parameter, k) is None]
    if missing:
        raise SweepError(f"{where}: kind = '{parameter.kind}' needs {missing[0]}",
                         f"give {' and '.join(needs)}")  # fmt: skip
    if parameter.kind == "uniform":
        low, high = float(parameter.low), float(parameter.high)  # type: ignore[arg-type]
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise SweepError(f"{where}: low = {low}, high = {high}", "give finite low < high")
        return [low, high]
    if parameter.kind == "normal":
        mean, std = float(parameter.mean), float(parameter.std)  # type: ignore[arg-type]
        if not (math.isfinite(mean) and math.isfinite(std) and std > 0):
            raise SweepError(f"{where}: mean = {mean}, std = {std}", "give a finite mean, std > 0")
        return [mean]
    values = parameter.values
    ok = (
        isinstance(values, list)
        and values
        and all(isinstance(v, bool | int | float | str) for v in values)
    )
    if not ok:
        raise SweepError(
            f"{where}: values = {values!r}",
            "give a non-empty array of numbers, strings or booleans",
        )
    kinds = sorted({_value_kind(v) for v in values})
    if len(kinds) > 1:
        raise SweepError(
            f"{where}: values = {values!r} mix {' and '.join(k + 's' for k in kinds)}",
            "give values of one type (all numbers, all strings or all booleans): they are"
            " one column of the results",
        )
    return list(values)


def _plain(value: Any) -> Any:
    """A value as plain Python (TOML tables hold no numpy scalars)."""
    return value.item() if isinstance(value, np.generic) else value


def _set(table: dict[str, Any], key: str, value: Any, where: str) -> None:
    """Set the dotted ``key`` (integer parts index arrays) in a scenario table.

    A last part that is not a field is caught when the table is read back (the
    scenario's own unknown-key error).
    """
    *parents, last = key.split(".")
    node: Any = table
    for part in parents:
        node = _child(node, part, key, where)
    if isinstance(node, list):
        node[_index(node, last, key, where)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise SweepError(f"{where}: '{key}' goes inside a value", "name a scenario key")


def _child(node: Any, part: str, key: str, where: str) -> Any:
    if isinstance(node, list):
        return node[_index(node, part, key, where)]
    if not isinstance(node, dict) or part not in node:
        raise SweepError(
            f"{where}: '{part}' of '{key}' is not a table of the scenario",
            "name a scenario key as in its TOML, e.g. plant.mass_scale or"
            " events.payloads.0.mass_kg (docs/scenarios.md)",
        )
    return node[part]


def _index(node: list[Any], part: str, key: str, where: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise SweepError(
            f"{where}: '{part}' of '{key}' is not an index into an array of {len(node)}",
            "give an index the base scenario has (its events are listed in its TOML)",
        )
    return int(part)


def spec_toml(spec: SweepSpec) -> str:
    """The sweep as TOML that :func:`load_sweep` reads back equal."""
    return mapping_toml(
        to_mapping(spec), f"Sweep '{spec.name}' as run (fingerprint {spec.fingerprint})"
    )


def read_spec_toml(text: str, source: str) -> SweepSpec:
    """A sweep from :func:`spec_toml` text (a results folder's ``sweep.toml``).

    Raises:
        SweepError: The text is not TOML or not a sweep (a damaged ``sweep.toml``).
    """
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(
            f"{source}: not valid TOML ({exc}): the results folder's record of its sweep is"
            " damaged",
            "restore it from a copy, or give another --out (or --overwrite to start afresh)",
        ) from exc
    return from_mapping(SweepSpec, table, "", SweepError, source)
