"""What a sweep's results say: success rates with confidence intervals, quantiles, figures.

Everything here is a pure function of the stored table (``bipedctl sweep
--report DIR`` rebuilds it from the store alone). A run is a **success** when it
walked every requested step and was physically valid on its plant
(``metrics.json``'s ``physically_valid``). A run that ended in an **error**
(outcome "error": no result, e.g. a robot or plug-in a worker could not load, or a
bug) is counted apart and left out of the rates: it says nothing about the
controller. Rates carry Wilson score intervals at
95 %: for k successes in n runs, with z = 1.96,

    p̂ = k/n,  centre = (p̂ + z²/2n) / (1 + z²/n),
    half-width = z √(p̂(1 − p̂)/n + z²/4n²) / (1 + z²/n),

which stays inside [0, 1] and is honest at 0 and n successes (unlike p̂ ± z√(p̂(1−p̂)/n)).

matplotlib is imported on first use, when figures are drawn.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

from bipedctl.errors import BipedctlError
from bipedctl.sweeps.sweep_spec import (
    METRIC_UNITS,
    PHYSICAL_FLOOR,
    PLANT_KEY,
    SweepError,
    SweepSpec,
    load_base,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: z of a two-sided 95 % interval.
Z_95 = 1.959963984540054

#: Quantiles reported per metric.
QUANTILES = (0.05, 0.5, 0.95)


def wilson_interval(successes: int, runs: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval (low, high) of a success probability; (0, 1) for no runs."""
    if runs == 0:
        return 0.0, 1.0
    p = successes / runs
    denominator = 1 + z * z / runs
    centre = (p + z * z / (2 * runs)) / denominator
    half = z * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def groups(table: pa.Table, spec: SweepSpec) -> list[tuple[str, dict[str, Any], np.ndarray]]:
    """(label, {column: value}, row mask) per controller, and per choice/grid level."""
    columns = table.to_pydict()
    controllers = np.array(columns["controller"], dtype=object)
    levelled = [p.name for p in spec.parameters if p.kind in ("choice", "grid")]
    result = []
    for controller in spec.controllers:
        mask = controllers == controller
        result.append((controller, {"controller": controller}, mask))
        for name in levelled:
            values = np.array(columns[name], dtype=object)
            for level in sorted(set(columns[name]), key=str):
                result.append((f"{controller}, {name} = {level}", {"controller": controller,
                               name: level}, mask & (values == level)))  # fmt: skip
    return result


def errored(table: pa.Table) -> np.ndarray:
    """Per row: whether the run ended in an error (no result), not in a walk or a failure."""
    return np.array([outcome == "error" for outcome in table.column("outcome").to_pylist()],
                    dtype=bool)  # fmt: skip


def error_summary(table: pa.Table) -> str | None:
    """One sentence on the runs that ended in an error, naming the first; None if none did."""
    errors = np.flatnonzero(errored(table))
    if not len(errors):
        return None
    first = int(errors[0])
    run_id, error = (table.column(name)[first].as_py() for name in ("run_id", "error"))
    return (
        f"{len(errors)} of {table.num_rows} runs ended in an error, without a result (not"
        f" counted as failures: the success rates leave them out); the first, run {run_id}:"
        f" {error}"
    )


def success_rates(table: pa.Table, spec: SweepSpec) -> list[dict[str, Any]]:
    """Per group: runs, errors, walked and success counts, success rate and its 95 % interval.

    The rate is over the runs with a result (``runs − errors``).
    """
    columns = table.to_pydict()
    success = np.array(columns["success"], dtype=bool)
    walked = np.array(columns["walked"], dtype=bool)
    errors = errored(table)
    rows = []
    for label, _, mask in groups(table, spec):
        results = mask & ~errors
        n, k = int(results.sum()), int(success[results].sum())
        low, high = wilson_interval(k, n)
        rows.append({"group": label, "runs": int(mask.sum()), "results": n,
                     "walked": int(walked[results].sum()), "success": k,
                     "rate": k / n if n else math.nan, "low": low, "high": high,
                     "errors": int(errors[mask].sum())})  # fmt: skip
    return rows


def metric_quantiles(table: pa.Table, spec: SweepSpec) -> dict[str, dict[str, list[float]]]:
    """{controller: {metric: [q05, q50, q95]}} over the runs that produced the metric."""
    columns = table.to_pydict()
    controllers = np.array(columns["controller"], dtype=object)
    result: dict[str, dict[str, list[float]]] = {}
    for controller in spec.controllers:
        mask = controllers == controller
        result[controller] = {}
        for metric in spec.metrics:
            values = _finite(columns[metric], mask)
            result[controller][metric] = (
                [float(q) for q in np.quantile(values, QUANTILES)] if len(values) else []
            )
    return result


def _finite(column: list[Any], mask: np.ndarray) -> np.ndarray:
    values = np.array([np.nan if v is None else float(v) for v in column])[mask]
    return values[np.isfinite(values)]


def summary_markdown(table: pa.Table, spec: SweepSpec, figures: list[str]) -> str:
    """``summary.md``: the success table, the quantiles, the failures and the figures."""
    lines = [
        f"# Sweep {spec.name}: {spec.description}",
        "",
        f"{table.num_rows} runs: {spec.samples} draws (seed {spec.seed}) of base scenario"
        f" '{spec.base}' under {len(spec.controllers)} controllers. A success walked every"
        " step and was physically valid; intervals are Wilson 95 %. Errors are runs that"
        " ended without a result (not failures): the rates leave them out.",
        "",
        "| group | runs | walked | success | success rate [95 % CI] | errors |",
        "|---|---|---|---|---|---|",
    ]
    for row in success_rates(table, spec):
        rate = rate_text(row)
        lines.append(f"| {row['group']} | {row['runs']} | {row['walked']} | {row['success']} |"
                     f" {rate} | {row['errors']} |")  # fmt: skip
    lines += ["", "Metric quantiles (5 %, 50 %, 95 %) per controller, over runs with a value:", ""]
    lines += ["| controller | " + " | ".join(spec.metrics) + " |",
              "|---|" + "---|" * len(spec.metrics)]  # fmt: skip
    for controller, metrics in metric_quantiles(table, spec).items():
        cells = [" / ".join(f"{q:.3g}" for q in metrics[m]) if metrics[m] else "—"
                 for m in spec.metrics]  # fmt: skip
        lines.append(f"| {controller} | " + " | ".join(cells) + " |")
    errors = errored(table)
    causes = _top_causes(table, ~errors)
    if causes:
        lines += ["", "Most frequent reasons a run was not a success:", ""]
        lines += [f"* {count} × {cause}" for cause, count in causes]
    failures = _top_causes(table, errors)
    if failures:
        lines += ["", f"{int(errors.sum())} runs ended in an error, without a result (run the"
                  " sweep again to retry them):", ""]  # fmt: skip
        lines += [f"* {count} × {cause}" for cause, count in failures]
    lines += [""] + [f"![{name}](figures/{name})" for name in figures]
    return "\n".join(lines) + "\n"


def rate_text(row: dict[str, Any]) -> str:
    """A success_rates row as "rate % [low, high]"; "—" without a result."""
    if not row["results"]:
        return "—"
    return f"{100 * row['rate']:.1f} % [{100 * row['low']:.1f}, {100 * row['high']:.1f}]"


def _top_causes(table: pa.Table, rows: np.ndarray, count: int = 8) -> list[tuple[str, int]]:
    """The most frequent causes among ``rows``, numbers stripped so that like causes group."""
    columns = table.to_pydict()
    tally: dict[str, int] = {}
    for success, cause, error, chosen in zip(columns["success"], columns["cause"],
                                             columns["error"], rows, strict=True):  # fmt: skip
        if success or not chosen:
            continue
        text = (error or cause or "unknown").split(";")[0]
        key = re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "#", text)
        tally[key] = tally.get(key, 0) + 1
    return sorted(tally.items(), key=lambda item: -item[1])[:count]


def numeric_parameters(spec: SweepSpec) -> list[str]:
    """Swept parameters with numeric values (those a success map can be drawn over)."""
    return [p.name for p in spec.parameters if p.kind in ("uniform", "normal") or (
        p.kind in ("choice", "grid") and all(isinstance(v, int | float) and not isinstance(
            v, bool) for v in p.values))]  # fmt: skip


def check_map(spec: SweepSpec, map_over: tuple[str, str] | None) -> None:
    """Raise SweepError unless both names of ``map_over`` are numeric swept parameters."""
    numeric = numeric_parameters(spec)
    for name in map_over or ():
        if name not in numeric:
            raise SweepError(
                f"--map names '{name}', not a numeric swept parameter of '{spec.name}'",
                f"use two of: {', '.join(numeric) or 'none (this sweep has none)'}",
            )


def plants(table: pa.Table, spec: SweepSpec) -> np.ndarray:
    """The plant each row ran on, named: "physical floor", or "<contact model> plant".

    Read from the sweep's parameters: ``physical_floor`` true moves a run onto a
    physical floor; ``plant.contact`` names its contact model; otherwise a run is on
    its base scenario's plant (named when the base loads here, else "base plant").
    """
    columns = table.to_pydict()
    rows = table.num_rows
    try:
        base = f"{load_base(spec).plant.contact} plant"
    except BipedctlError:
        base = "base plant"
    names = np.full(rows, base, dtype=object)
    for parameter in spec.parameters:
        if PLANT_KEY in parameter.keys:
            names = np.array([f"{value} plant" for value in columns[parameter.name]],
                             dtype=object)  # fmt: skip
    for parameter in spec.parameters:
        if PHYSICAL_FLOOR in parameter.keys:
            floor = np.array([bool(value) for value in columns[parameter.name]], dtype=bool)
            names = np.where(floor, "physical floor", names)
    return names


def metric_distributions(table: pa.Table, spec: SweepSpec) -> Figure:
    """One panel per kept metric, in its unit: a box per controller and plant (:func:`plants`).

    Runs on different plants are never pooled: each plant's box (quartiles, median,
    whiskers to 1.5 × IQR, outliers) stands beside the other plants' for the same
    controller, a colour per plant (the legend). Runs without a value (an error, a
    metric a run could not give) are left out.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    columns = table.to_pydict()
    controllers = np.array(columns["controller"], dtype=object)
    plant = plants(table, spec)
    levels = sorted(set(plant), key=str)
    colours = [f"C{k}" for k in range(len(levels))]
    width = 0.8 / len(levels)
    metrics = list(spec.metrics)
    cols = min(4, len(metrics))
    rows = math.ceil(len(metrics) / cols)
    figure = Figure(figsize=(4 * cols, 2.8 * rows + 0.4), layout="constrained")
    axes = figure.subplots(rows, cols, squeeze=False)
    for axis, metric in zip(axes.flat, metrics, strict=False):
        for k, (level, colour) in enumerate(zip(levels, colours, strict=True)):
            for position, controller in enumerate(spec.controllers, start=1):
                data = _finite(columns[metric], (controllers == controller) & (plant == level))
                if not len(data):
                    continue
                axis.boxplot(
                    [data], positions=[position + (k - (len(levels) - 1) / 2) * width],
                    widths=0.9 * width, patch_artist=True, manage_ticks=False,
                    boxprops={"facecolor": colour, "alpha": 0.6},
                    medianprops={"color": "k", "gid": f"{controller} | {level}"},
                    flierprops={"markersize": 3, "markeredgecolor": colour},
                )  # fmt: skip
        axis.set_xticks(range(1, len(spec.controllers) + 1), spec.controllers, fontsize=7)
        axis.set_xlim(0.5, len(spec.controllers) + 0.5)
        axis.set_ylabel(f"{metric} [{METRIC_UNITS[metric]}]", fontsize=9)
        axis.grid(alpha=0.3, axis="y")
    for axis in list(axes.flat)[len(metrics) :]:
        axis.set_visible(False)
    handles = [Patch(facecolor=colour, alpha=0.6, label=level)
               for level, colour in zip(levels, colours, strict=True)]  # fmt: skip
    figure.legend(handles=handles, loc="outside upper center", ncol=len(levels), fontsize=9)
    return figure


def write_figures(
    table: pa.Table, spec: SweepSpec, folder: Path, map_over: tuple[str, str] | None = None
) -> list[str]:
    """Success-rate maps over two swept parameters per controller, metric distributions.

    Args:
        table: The results.
        spec: The sweep.
        folder: Where the PNGs go.
        map_over: The two parameters of the maps (default: the first two numeric ones).

    Returns:
        The file names written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    columns = table.to_pydict()
    controllers = np.array(columns["controller"], dtype=object)
    written = []
    numeric = numeric_parameters(spec)
    pair = map_over or (tuple(numeric[:2]) if len(numeric) >= 2 else None)
    if pair is not None and table.num_rows:
        x_name, y_name = pair
        x, y = (np.array(columns[n], dtype=float) for n in pair)
        success = np.array(columns["success"], dtype=float)
        results = ~errored(table)  # an error is no point of the map
        bins = 8
        x_edges = np.linspace(np.nanmin(x), np.nanmax(x), bins + 1)
        y_edges = np.linspace(np.nanmin(y), np.nanmax(y), bins + 1)
        # One row per level of a choice/grid parameter (the plant, say): rates of
        # different floors in one bin would average what should be compared.
        levelled = [p.name for p in spec.parameters if p.kind in ("choice", "grid")
                    and p.name not in pair]  # fmt: skip
        split = levelled[0] if levelled else None
        values = np.array(columns[split], dtype=object) if split else None
        levels = sorted(set(columns[split]), key=str) if split else [None]
        figure, axes = plt.subplots(
            len(levels),
            len(spec.controllers),
            squeeze=False,
            sharex=True,
            sharey=True,
            figsize=(3.0 * len(spec.controllers) + 1.2, 2.8 * len(levels) + 0.6),
            constrained_layout=True,
        )
        for row, level in zip(axes, levels, strict=True):
            for axis, controller in zip(row, spec.controllers, strict=True):
                mask = (controllers == controller) & results
                if values is not None:
                    mask = mask & (values == level)
                total, _, _ = np.histogram2d(x[mask], y[mask], [x_edges, y_edges])
                hits, _, _ = np.histogram2d(x[mask], y[mask], [x_edges, y_edges],
                                            weights=success[mask])  # fmt: skip
                with np.errstate(invalid="ignore", divide="ignore"):
                    rate = np.where(total > 0, hits / total, np.nan)
                image = axis.pcolormesh(x_edges, y_edges, rate.T, vmin=0, vmax=1,
                                        cmap="RdYlGn")  # fmt: skip
                title = controller if split is None else f"{controller}, {split} = {level}"
                axis.set_title(title, fontsize=8)
            row[0].set_ylabel(y_name)
        for axis in axes[-1]:
            axis.set_xlabel(x_name)
        figure.colorbar(image, ax=axes.ravel().tolist(), label="success rate")
        name = f"success_map_{x_name}_{y_name}.png"
        figure.savefig(folder / name, dpi=90)
        plt.close(figure)
        written.append(name)
    if table.num_rows:
        figure = metric_distributions(table, spec)
        figure.savefig(folder / "metric_distributions.png", dpi=80)
        written.append("metric_distributions.png")
    return written


def write_report(
    table: pa.Table, spec: SweepSpec, out: Path, map_over: tuple[str, str] | None = None
) -> Path:
    """Write ``summary.md`` and ``figures/`` of a results folder; returns summary.md's path."""
    check_map(spec, map_over)
    figures = write_figures(table, spec, out / "figures", map_over)
    path = out / "summary.md"
    path.write_text(summary_markdown(table, spec, figures), encoding="utf-8")
    return path
