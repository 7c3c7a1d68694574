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
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from bipedctl.hybrid.trajectory import Trajectory, run_robot
from bipedctl.outputs import metrics, report, tables
from bipedctl.outputs.report.text import table as markdown_table
from bipedctl.outputs.run_folder import atomic_folder
from bipedctl.outputs.summary import Margins, Summary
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
    on_metrics: Callable[[Summary], None] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Write the run directory ``out``; returns the files written.

    The metrics come first: ``on_metrics`` is called with the run's summary as soon
    as it exists (before the figures, the animation and the report, the slow part),
    and ``progress`` with the name of each part as it starts to be written. Neither
    changes what is written.

    Args:
        traj: The run.
        out: Its folder: written atomically, it must not exist or be empty.
        overwrite: Replace an existing non-empty ``out``.
        figures: Write figures/*.png (not for a run with fewer than two samples).
        animation: Write animation.html.
        animation_rate_hz: The animation's frame rate [Hz].
        physical: The same scenario on a physical floor (written to ``physical/`` and
            compared in the report), or why it could not run.
        on_metrics: Told the run's :class:`Summary` (what ``metrics.json`` holds).
        progress: Told each part about to be written ("figures/ (12)",
            "animation.html", "report.md").

    Raises:
        RunFolderError: ``out`` is a file, not empty (without ``overwrite``) or not
            writable.
        BipedctlError: From the visualization when its dependency is missing.
    """
    with atomic_folder(out, overwrite=overwrite) as partial:
        written = _write_run_files(traj, partial, figures, animation, animation_rate_hz, physical,
                                   on_metrics or _ignore, progress or _ignore)  # fmt: skip
    return [out / path.relative_to(partial) for path in written]


def _ignore(_: object) -> None:
    """A callback that is not listened to."""


def _write_run_files(
    traj: Trajectory,
    out: Path,
    figures: bool,
    animation: bool,
    animation_rate_hz: float,
    physical: Trajectory | str | None,
    on_metrics: Callable[[Summary], None],
    progress: Callable[[str], None],
) -> list[Path]:
    traj = stamped(traj)
    summary = _summary(traj)
    on_metrics(summary)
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

        progress(f"figures/ ({plots.figure_count(traj, robot)})")
        paths = plots.write_all(traj, robot, out / "figures")
        written += paths
        figure_names = [p.name for p in paths]
    if animation and drawable:
        from bipedctl.visualization import write_html

        progress("animation.html")
        written.append(write_html(robot, traj, out / "animation.html", rate_hz=animation_rate_hz))
    progress("report.md")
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


#: The comparison's tables: (title, columns), a column (label, key of the row dict
#: :func:`comparison_row`). The verdict (which starts with how the run ended) comes
#: with the margins it rests on; the tracking and effort figures follow.
COMPARISON_TABLES = (
    ("Verdict and margins", (
        ("friction use [of μ]", "friction_use"),
        ("CoP margin [mm]", "cop_margin_mm"),
        ("torque margin [N·m]", "torque_margin_Nm"),
        ("min F_z [N]", "min_normal"),
        ("verdict", "verdict"),
    )),
    ("Tracking and effort", (
        ("ISE e [rad²·s]", "ise_total"),
        ("max abs e [rad]", "max_error"),
        ("peak abs u [N·m]", "peak_u"),
        ("RMS u [N·m]", "rms_u"),
        ("chattering [N·m/s]", "chattering"),
        ("work [J]", "work"),
        ("at torque limit [%]", "saturated"),
        ("layer changed [%]", "changed"),
    )),
)  # fmt: skip


def comparison_row(summary: Summary) -> dict[str, Any]:
    """One controller's row: the headline figures, the verdict line and the margins.

    ``verdict`` is ``summary.verdict`` (outcome and steps first, then physics and
    plan), so no cell can contradict how the run ended. A summary read from a
    file older than the three-part verdict has neither: its cells are empty.
    """
    margins = summary.margins or Margins(None, None, None, None)
    return {
        **metrics.headline_figures(summary),
        "verdict": summary.verdict,
        "friction_use": margins.friction_use,
        "cop_margin_mm": None if margins.cop_margin_m is None else 1e3 * margins.cop_margin_m,
        "torque_margin_Nm": margins.torque_margin_Nm,
    }


def write_comparison(
    trajectories: dict[str, Trajectory], out: Path, *, overwrite: bool = False
) -> str:
    """Write the comparison directory; returns its tables as plain text for a terminal.

    ``comparison.md`` holds the same tables in Markdown, with why runs failed
    below them; the returned text has them aligned, without Markdown markup. A run
    a controller failed (outcome "controller failed") has its row and its reason
    like any other. The folder is written atomically (see :func:`write_run`).
    """
    with atomic_folder(out, overwrite=overwrite) as partial:
        return _write_comparison_files(trajectories, partial)


def _write_comparison_files(trajectories: dict[str, Trajectory], out: Path) -> str:
    from bipedctl.outputs import plots

    rows, whys, plain_whys = {}, [], []
    labels: set[str] = set()
    for name, traj in trajectories.items():
        traj = stamped(traj)
        summary = _summary(traj)
        label = file_label(name, labels)
        (out / f"metrics-{label}.json").write_text(strict_json(summary))
        _write_scenario(traj, out / f"scenario-{label}.toml")
        rows[name] = comparison_row(summary)
        whys += report.failure_lines(name, summary, traj)
        plain_whys += report.failure_lines(name, summary, traj, markdown=False)
    markdown, text = [], []
    for title, columns in COMPARISON_TABLES:
        header = ["controller", *(label for label, _ in columns)]
        cells = [[name, *(_cell(row[key]) for _, key in columns)] for name, row in rows.items()]
        numbers = [k for k, (_, key) in enumerate(columns, start=1) if key != "verdict"]
        markdown += [f"## {title}", "", *markdown_table(header, cells), ""]
        text += [f"{title}:", tables.text_table(header, cells, right=numbers), ""]
    why = "Why runs failed (which constraint, when):"
    if whys:
        markdown += [why, "", *whys, ""]
        text += [why, *plain_whys, ""]
    (out / "comparison.json").write_text(strict_json(rows))
    (out / "comparison.md").write_text(
        "# Controller comparison\n\nSums over the five θ_i (ISE), maxima over joints or "
        "actuators (errors, peaks), RMS over actuators, chattering summed over actuators;"
        " the verdict, friction use (max |F_t|/(μ F_n)), CoP, torque and load margins as in"
        " metrics.json.\n\n"
        + "\n".join(markdown)
        + "\n![errors](overlay_errors.png)\n\n![torques](overlay_torques.png)\n"
    )
    drawable = {name: traj for name, traj in trajectories.items() if len(traj) >= 2}
    plots.overlay(drawable, out / "overlay_errors.png", "error")
    plots.overlay(drawable, out / "overlay_torques.png", "torque")
    return "\n".join(text).rstrip()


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
    if value is None:
        return "—"
    if isinstance(value, str | int):
        return str(value)
    return f"{value:.4g}"
