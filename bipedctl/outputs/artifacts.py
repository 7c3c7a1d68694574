"""Run directories: what ``bipedctl run`` and ``bipedctl compare`` write.

A run directory holds ``metrics.json`` (:func:`bipedctl.outputs.metrics.summarize`),
``trajectory.npz``, ``scenario.toml`` (the resolved scenario, headed by the
software versions: ``bipedctl run DIR/scenario.toml`` repeats the run),
``report.md``, ``figures/*.png`` and ``animation.html``. A comparison directory
holds ``comparison.md``, ``comparison.json``, one ``metrics-<controller>.json``
and ``scenario-<controller>.toml`` per controller (its name as a file name:
:func:`file_label`) and overlay figures. Both are
written atomically (:mod:`bipedctl.outputs.run_folder`).

The figures (matplotlib) and the animation (meshcat) are imported on first use:
a run folder written without them does not load them.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from bipedctl.hybrid.trajectory import Trajectory, run_robot
from bipedctl.outputs import metrics, report
from bipedctl.outputs.run_folder import atomic_folder
from bipedctl.outputs.summary import Summary
from bipedctl.provenance import versions


def strict_json(value: Any) -> str:
    """``value`` as indented, standard JSON: a non-finite number becomes null.

    JSON has no Infinity or NaN (Python's json writes them, most readers refuse
    them): a virtual ankle's unbounded torque limit is written as null.
    """

    def finite(item: Any) -> Any:
        if isinstance(item, float) and not math.isfinite(item):
            return None
        if isinstance(item, Mapping):  # a dict, or a record (Summary) that reads as one
            return {key: finite(x) for key, x in item.items()}
        if isinstance(item, list | tuple):
            return [finite(x) for x in item]
        return item

    return json.dumps(finite(value), indent=2, allow_nan=False) + "\n"


def write_run(
    traj: Trajectory,
    out: Path,
    *,
    overwrite: bool = False,
    figures: bool = True,
    animation: bool = True,
    animation_rate_hz: float = 30.0,
    physical: Trajectory | str | None = None,
) -> list[Path]:
    """Write the run directory ``out``; returns the files written.

    Args:
        traj: The run.
        out: Its folder: written atomically, it must not exist or be empty.
        overwrite: Replace an existing non-empty ``out``.
        figures: Write figures/*.png (not for a run with fewer than two samples).
        animation: Write animation.html.
        animation_rate_hz: The animation's frame rate [Hz].
        physical: The same scenario on a physical floor (written to ``physical/`` and
            compared in the report), or why it could not run.

    Raises:
        RunFolderError: ``out`` is a file, not empty (without ``overwrite``) or not
            writable.
        BipedctlError: From the visualization when its dependency is missing.
    """
    with atomic_folder(out, overwrite=overwrite) as partial:
        written = _write_run_files(traj, partial, figures, animation, animation_rate_hz, physical)
    return [out / path.relative_to(partial) for path in written]


def _write_run_files(
    traj: Trajectory,
    out: Path,
    figures: bool,
    animation: bool,
    animation_rate_hz: float,
    physical: Trajectory | str | None,
) -> list[Path]:
    traj = stamped(traj)
    summary = _summary(traj)
    written = [traj.save(out / "trajectory.npz"), *_write_scenario(traj, out / "scenario.toml")]
    metrics_path = out / "metrics.json"
    metrics_path.write_text(strict_json(summary))
    written.append(metrics_path)
    physical_run: tuple[Summary, Trajectory] | str | None = None
    if isinstance(physical, Trajectory):
        physical = stamped(physical)
        (out / "physical").mkdir(exist_ok=True)
        physical_summary = _summary(physical)
        written.append(physical.save(out / "physical" / "trajectory.npz"))
        written += _write_scenario(physical, out / "physical" / "scenario.toml")
        physical_metrics = out / "physical" / "metrics.json"
        physical_metrics.write_text(strict_json(physical_summary))
        written.append(physical_metrics)
        physical_run = (physical_summary, physical)
    elif isinstance(physical, str):
        physical_run = physical
    robot = run_robot(traj)
    figure_names: list[str] = []
    drawable = len(traj) >= 2
    if figures and drawable:
        from bipedctl.outputs import plots

        paths = plots.write_all(traj, robot, out / "figures")
        written += paths
        figure_names = [p.name for p in paths]
    if animation and drawable:
        from bipedctl.visualization import write_html

        written.append(write_html(robot, traj, out / "animation.html", rate_hz=animation_rate_hz))
    report_path = out / "report.md"
    report_path.write_text(report.render(summary, traj, figure_names, physical=physical_run))
    written.append(report_path)
    return written


def stamped(traj: Trajectory) -> Trajectory:
    """``traj`` with the software it is written by in its record (``record.versions``)."""
    return replace(traj, record=replace(traj.record, versions=versions()))


def _summary(traj: Trajectory) -> Summary:
    """metrics.json: the run's metrics and the versions of the software writing them."""
    return replace(metrics.summarize(traj), versions=versions())


def _write_scenario(traj: Trajectory, path: Path) -> list[Path]:
    """The run's resolved scenario (``record.scenario_toml``) headed by the software versions."""
    text = traj.record.scenario_toml
    if not text:
        return []
    stamp = ", ".join(f"{name} {value}" for name, value in versions().items())
    path.write_text(f"# Run with {stamp}\n{text}", encoding="utf-8")
    return [path]


COMPARISON_COLUMNS = (
    ("outcome", "outcome"),
    ("steps", "steps"),
    ("physically valid", "valid"),
    ("ISE e [rad²·s]", "ise_total"),
    ("max abs e [rad]", "max_error"),
    ("peak abs u [N·m]", "peak_u"),
    ("RMS u [N·m]", "rms_u"),
    ("chattering [N·m/s]", "chattering"),
    ("work [J]", "work"),
    ("min F_z [N]", "min_normal"),
    ("max F_x/F_z", "friction"),
    ("at torque limit [%]", "saturated"),
    ("layer changed [%]", "changed"),
)


def write_comparison(
    trajectories: dict[str, Trajectory], out: Path, *, overwrite: bool = False
) -> str:
    """Write the comparison directory; returns the Markdown table and, below it, why runs failed.

    A run a controller failed (outcome "controller failed") has its row
    and its reason like any other. The folder is written atomically (see
    :func:`write_run`).
    """
    with atomic_folder(out, overwrite=overwrite) as partial:
        return _write_comparison_files(trajectories, partial)


def _write_comparison_files(trajectories: dict[str, Trajectory], out: Path) -> str:
    from bipedctl.outputs import plots

    rows, whys = {}, []
    labels: set[str] = set()
    for name, traj in trajectories.items():
        traj = stamped(traj)
        summary = _summary(traj)
        label = file_label(name, labels)
        (out / f"metrics-{label}.json").write_text(strict_json(summary))
        _write_scenario(traj, out / f"scenario-{label}.toml")
        rows[name] = metrics.headline_figures(summary)
        whys += report.failure_lines(name, summary, traj)
    header = "| controller | " + " | ".join(label for label, _ in COMPARISON_COLUMNS) + " |"
    lines = [header, "|" + "---|" * (len(COMPARISON_COLUMNS) + 1)]
    for name, row in rows.items():
        cells = [_cell(row[key]) for _, key in COMPARISON_COLUMNS]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    if whys:
        table += "\n\nWhy runs failed (which constraint, when):\n\n" + "\n".join(whys)
    (out / "comparison.json").write_text(strict_json(rows))
    (out / "comparison.md").write_text(
        "# Controller comparison\n\nSums over the five θ_i (ISE), maxima over joints or "
        "actuators (errors, peaks), RMS over actuators, chattering summed over actuators;"
        " physically valid, friction and saturation as in metrics.json.\n\n"
        + table
        + "\n\n![errors](overlay_errors.png)\n\n![torques](overlay_torques.png)\n"
    )
    drawable = {name: traj for name, traj in trajectories.items() if len(traj) >= 2}
    plots.overlay(drawable, out / "overlay_errors.png", "error")
    plots.overlay(drawable, out / "overlay_torques.png", "torque")
    return table


def file_label(name: str, taken: set[str]) -> str:
    """A controller's name as a file name part, not in ``taken`` (added to it).

    ``policy:runs/a/walk.json`` → ``policy_walk``, ``path/law.py:Law`` →
    ``path_law.py_Law``: a referenced file keeps its stem, and every character but
    letters, digits, ``.``, ``-`` and ``_`` becomes ``_``; a label already taken gets
    ``-2``, ``-3`` ...
    """
    head, colon, rest = name.partition(":")
    text = f"{head}_{Path(rest).stem}" if colon else name
    label = re.sub(r"[^\w.-]", "_", text)
    unique, count = label, 1
    while unique in taken:
        count += 1
        unique = f"{label}-{count}"
    taken.add(unique)
    return unique


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None or isinstance(value, str):
        return str(value)
    if isinstance(value, int):
        return str(value)
    return f"{value:.4g}"
