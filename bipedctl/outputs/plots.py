"""Figures of a run: the paper's Figs. 2–9 and the checks the paper only asserts.

Each figure function takes a Trajectory (and the nominal Robot where kinematics
are needed) and returns a matplotlib :class:`~matplotlib.figure.Figure`;
:func:`figures` yields them all with their file names and :func:`write_all` saves
them as PNG. Double-support intervals are shaded grey on time plots.

What a screen can show, not every sample: a line of more than
:data:`MAX_POINTS_PER_LINE` samples is drawn through the extremes of each run of
consecutive samples (:func:`decimate`), so every peak the full line reaches is
still drawn. The layout is fixed in inches (:data:`MARGINS_IN`) rather than
recomputed from the drawn text (docs/simulation.md, Speed).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Collection, Iterator, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.collections import PolyCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from bipedctl.controllers import controller_class
from bipedctl.errors import BipedctlError
from bipedctl.gait.zmp import support_interval_m
from bipedctl.hybrid.trajectory import PHASE_CODES, Trajectory
from bipedctl.model import SIDES, Robot
from bipedctl.outputs import metrics, verdict


def coordinate_labels(symbol: str) -> list[str]:
    """Panel labels of a quantity per paper coordinate: ``symbol`` 1..5 (e1, S1, ...)."""
    return [f"{symbol}{i}" for i in range(1, 6)]


THETA_LABELS = coordinate_labels("θ")
#: The adaptive estimates ANFTSM logs, by the paper's symbol: δ̂ of (31) adapts in
#: single support, μ̂ of (50) in double support.
ESTIMATES = {"delta_hat_ssp": "δ̂", "delta_hat_dsp": "μ̂"}
#: Resolution of the PNG files [dots per inch].
DPI = 110
#: A line keeps about this many points (:func:`decimate`): two (a minimum and a
#: maximum) per pixel column of the widest panel (10 in at 110 dpi).
MAX_POINTS_PER_LINE = 2200
#: Fixed figure margins [in]: left (room for tick labels and a y label), right,
#: bottom (x tick labels and label), top (title), between rows, between columns.
MARGINS_IN = {"left": 1.15, "right": 0.15, "bottom": 0.6, "top": 0.4, "row_gap": 0.25,
              "column_gap": 1.15}  # fmt: skip
#: zlib level of the PNG files: 1 writes in 3/4 of the time of the default 6 for
#: files 10 % larger.
PNG_COMPRESS_LEVEL = 1


class FigurePool:
    """Figures kept for reuse, one per layout: the next figure of that layout redraws it.

    Axes and their ticks cost more to create than to draw; a figure taken from
    the pool has its data artists, legends, titles and labels removed and its
    colour cycle and autoscaling reset, so it draws exactly as a new figure of the
    same layout would (a test compares the pixels). A Figure taken from the pool
    is valid until the next figure of its layout is taken.
    """

    def __init__(self) -> None:
        """An empty pool."""
        self._figures: dict[tuple[int, int, float, float], tuple[Figure, np.ndarray]] = {}

    def take(self, rows: int, columns: int, width_in: float, height_in: float
             ) -> tuple[Figure, np.ndarray]:  # fmt: skip
        """A cleared figure of this layout and its (rows, columns) axes."""
        key = (rows, columns, width_in, height_in)
        if key not in self._figures:
            self._figures[key] = _figure(rows, columns, width_in, height_in)
            return self._figures[key]
        fig, axes = self._figures[key]
        for ax in axes.reshape(-1):
            for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts]:
                artist.remove()
            if ax.legend_ is not None:
                ax.legend_.remove()
            ax.set_prop_cycle(None)
            for loc in ("left", "center", "right"):
                ax.set_title("", loc=loc)
            ax.set_xlabel("")
            ax.set_ylabel("")
            ax.relim()
            ax.autoscale()
        return fig, axes


#: The figures a forked process writes beside this one (:func:`write_all`): the
#: five-panel time series, which share one pooled Figure, about half of the work.
FORKED_FIGURES = ("fig2_joint_angles.png", "fig3_tracking_errors.png",
                  "fig4_angular_velocities.png", "fig8_sliding_surfaces.png")  # fmt: skip


def _builders(traj: Trajectory, robot: Robot, pool: FigurePool | None
              ) -> list[tuple[str, Callable[[], Figure]]]:  # fmt: skip
    """(file name, function drawing it) of every figure of the run.

    A law that tracks the gait's θ_d gets the tracking figures (θ against θ_d, the
    errors, the hip and swing-foot targets); a law with its own outputs (internals
    ``y`` and ``dy``: the hzd law) gets those outputs instead
    (:func:`bipedctl.outputs.metrics.tracks_reference`).
    """
    tracked = metrics.tracks_reference(traj)
    builders: list[tuple[str, Callable[[], Figure]]] = [
        ("fig2_joint_angles.png", lambda: series(
            traj, traj.theta, traj.theta_d if tracked else None,
            "joint angles θ" + (" and references θ_d" if tracked else "")
            + " (paper coordinates)", "rad", pool=pool)),
        ("fig4_angular_velocities.png", lambda: series(
            traj, traj.dtheta, traj.dtheta_d if tracked else None,
            "angular velocities θ̇" + (" and references" if tracked else ""), "rad/s",
            coordinate_labels("θ̇"), pool=pool)),
        ("fig9_torques.png", lambda: torques(traj, pool)),
        ("fig5_stick_figure.png", lambda: stick_figures(traj, robot)),
        ("contact_forces.png", lambda: contact_forces(traj, pool)),
        ("zmp.png", lambda: zmp(traj, pool)),
    ]  # fmt: skip
    if tracked:
        builders += [
            ("fig3_tracking_errors.png", lambda: series(
                traj, traj.error, None, "tracking errors e = θ − θ_d", "rad",
                coordinate_labels("e"), pool=pool)),
            ("fig6_hip_tracking.png", lambda: hip_tracking(traj, pool)),
            ("fig7_swing_foot_tracking.png", lambda: swing_foot_tracking(traj, pool)),
        ]  # fmt: skip
    else:
        builders += [
            ("outputs.png", lambda: series(
                traj, np.asarray(traj.internals["y"]), None,
                "the law's outputs y (virtual constraints)", "rad",
                [f"y{i}" for i in range(1, np.shape(traj.internals["y"])[1] + 1)], pool)),
            ("output_rates.png", lambda: series(
                traj, np.asarray(traj.internals["dy"]), None, "the law's output rates ẏ",
                "rad/s", [f"ẏ{i}" for i in range(1, np.shape(traj.internals["dy"])[1] + 1)],
                pool)),
        ]  # fmt: skip
    if "S" in traj.internals:
        builders.append(("fig8_sliding_surfaces.png", lambda: sliding_surfaces(traj, pool)))
    estimates = {k: v for k, v in traj.internals.items() if k in ESTIMATES}
    if estimates:
        builders.append(
            ("adaptive_estimates.png", lambda: adaptive_estimates(traj, estimates, pool))
        )
    return builders


def figures(
    traj: Trajectory,
    robot: Robot,
    pool: FigurePool | None = None,
    only: Collection[str] | None = None,
) -> Iterator[tuple[str, Figure]]:
    """Every figure of a run (or those named in ``only``) as (file name, Figure), one at a time.

    With a ``pool``, figures of one layout reuse one Figure: use (save) each before
    asking for the next.
    """
    for name, build in _builders(traj, robot, pool):
        if only is None or name in only:
            yield name, build()


def figure_count(traj: Trajectory, robot: Robot) -> int:
    """How many figures :func:`write_all` writes for this run."""
    return len(_builders(traj, robot, None))


def write_all(traj: Trajectory, robot: Robot, folder: Path, parallel: bool = True) -> list[Path]:
    """Write every figure of a run into ``folder``; returns the paths.

    With ``parallel``, on Linux with a CPU to spare (two or more available, the
    load average at least one below their number) and no other thread running
    here, a forked process writes
    :data:`FORKED_FIGURES` while this one writes the others: the same figures,
    byte for byte, in about 0.6 of the wall time for a tenth more CPU time; on a
    busy host the two would only take turns, so the figures are written here.
    Should the forked process fail, this one writes its figures as well.
    """
    folder.mkdir(parents=True, exist_ok=True)
    names = [name for name, _ in _builders(traj, robot, None)]
    forked = [name for name in names if name in FORKED_FIGURES]
    if not (parallel and forked and _can_fork() and _cpu_to_spare()):
        _write(traj, robot, folder, names)
        return [folder / name for name in names]
    sys.stdout.flush()
    sys.stderr.flush()
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:  # the forked process: write its figures, never return into the caller
        code = 1
        try:
            die_with_parent(parent)
            _write(traj, robot, folder, forked)
            code = 0
        except BaseException:
            traceback.print_exc()
        finally:
            os._exit(code)
    _write(traj, robot, folder, [name for name in names if name not in forked])
    _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        _write(traj, robot, folder, forked)
    return [folder / name for name in names]


def _can_fork() -> bool:
    """Whether a forked figure writer can run beside this process.

    Linux, two or more CPUs, and no other thread of this process: a fork copies
    only the calling thread, and a lock another thread holds would stay held in
    the copy.
    """
    return (
        sys.platform.startswith("linux")
        and len(os.sched_getaffinity(0)) > 1
        and threading.active_count() == 1
    )


def die_with_parent(parent_pid: int) -> None:
    """End this (forked) process when its parent ends, however it ends (SIGKILL too).

    Linux's parent-death signal (``prctl(PR_SET_PDEATHSIG, SIGKILL)``): without it a
    figure writer whose parent was killed would go on writing into a folder nobody
    will publish. A parent already gone before the call ends this process at once.
    """
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
    if os.getppid() != parent_pid:
        os._exit(1)


_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _cpu_to_spare() -> bool:
    """Whether a CPU is idle: the last minute's load average is below the CPUs minus one."""
    return os.getloadavg()[0] <= len(os.sched_getaffinity(0)) - 1


def _write(traj: Trajectory, robot: Robot, folder: Path, names: Collection[str]) -> None:
    for name, figure in figures(traj, robot, FigurePool(), only=set(names)):
        save(figure, folder / name)


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI`; returns ``path``."""
    fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return path


def decimate(t_s: np.ndarray, values: np.ndarray, max_points: int = MAX_POINTS_PER_LINE
             ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The samples of one line a screen can show: (t, values) unchanged if short enough.

    Rule (min/max decimation): with N > ``max_points`` samples, split them into
    runs of k = ⌈2N / max_points⌉ consecutive samples and keep, from each run, the
    sample of its smallest and of its largest value (NaN ignored), and its first
    NaN if it has one (a gap in the line stays a gap, however short), in time
    order, plus the first and last sample. Every kept point is a sample of the
    line, every run's extremes are kept (so the line's minimum and maximum are),
    and at most 1.5 ``max_points`` (+2) points remain, ``max_points`` (+2) without
    gaps.
    """
    n = len(t_s)
    if n <= max_points:
        return t_s, values
    k = -(-2 * n // max_points)
    runs = -(-n // k)
    padded = np.concatenate([values, np.full(runs * k - n, np.nan)]).reshape(runs, k)
    finite = ~np.isnan(padded)
    low = np.argmin(np.where(finite, padded, np.inf), axis=1)
    high = np.argmax(np.where(finite, padded, -np.inf), axis=1)
    start = np.arange(runs) * k
    gap = start + np.argmin(finite, axis=1)  # the first NaN (padding past n included)
    gaps = gap[~finite.all(axis=1)]
    keep = np.unique(np.concatenate([start + low, start + high, gaps, [0, n - 1]]))
    keep = keep[keep < n]
    return t_s[keep], values[keep]


def _plot(ax: Axes, t_s: np.ndarray, values: np.ndarray, *args: str, **kwargs: object) -> None:
    """``ax.plot`` of one line, decimated to what the panel shows."""
    ax.plot(*decimate(t_s, values), *args, **kwargs)  # type: ignore[arg-type]


def _figure(rows: int, columns: int, width_in: float, height_in: float
            ) -> tuple[Figure, np.ndarray]:  # fmt: skip
    """A figure of rows × columns panels sharing x, with the fixed :data:`MARGINS_IN`."""
    m = MARGINS_IN
    panel_w = (width_in - m["left"] - m["right"] - (columns - 1) * m["column_gap"]) / columns
    panel_h = (height_in - m["bottom"] - m["top"] - (rows - 1) * m["row_gap"]) / rows
    fig = Figure(figsize=(width_in, height_in), dpi=DPI)  # savefig then keeps its dpi
    axes = fig.subplots(rows, columns, sharex=True, squeeze=False, gridspec_kw={
        "left": m["left"] / width_in, "right": 1 - m["right"] / width_in,
        "bottom": m["bottom"] / height_in, "top": 1 - m["top"] / height_in,
        "hspace": m["row_gap"] / panel_h, "wspace": m["column_gap"] / panel_w})  # fmt: skip
    return fig, axes


def _take(pool: FigurePool | None, rows: int, columns: int, width_in: float, height_in: float
          ) -> tuple[Figure, np.ndarray]:  # fmt: skip
    if pool is None:
        return _figure(rows, columns, width_in, height_in)
    return pool.take(rows, columns, width_in, height_in)


def dsp_intervals(traj: Trajectory) -> list[tuple[float, float]]:
    """(start, end) [s] of each double support: its first sample to the next phase's first."""
    in_dsp = traj.phase == PHASE_CODES["dsp"]
    if not in_dsp.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], in_dsp.astype(int), [0]])))
    end = traj.t_s[-1]
    return [(float(traj.t_s[start]), float(traj.t_s[stop] if stop < len(traj) else end))
            for start, stop in zip(edges[::2], edges[1::2], strict=True)]  # fmt: skip


def _shade_dsp(ax: Axes, traj: Trajectory) -> None:
    """Grey bands over the double supports: one artist for all of them."""
    spans = dsp_intervals(traj)
    if spans:
        bands = [[(a, 0.0), (a, 1.0), (b, 1.0), (b, 0.0)] for a, b in spans]
        transform = ax.get_xaxis_transform()  # x in data, y in axes fractions
        ax.add_collection(
            PolyCollection(bands, color="0.9", zorder=0, gid="dsp", transform=transform),
            autolim=False,
        )


def series(
    traj: Trajectory,
    values: np.ndarray,
    reference: np.ndarray | None,
    title: str,
    unit: str,
    labels: Sequence[str] = THETA_LABELS,
    pool: FigurePool | None = None,
) -> Figure:
    """One panel per column of ``values`` against time, the reference dashed."""
    columns = values.shape[1]
    fig, grid = _take(pool, columns, 1, 8, 1.6 * columns + 0.6)
    axes = list(grid[:, 0])
    for i, ax in enumerate(axes):
        _shade_dsp(ax, traj)
        _plot(ax, traj.t_s, values[:, i], lw=1.2, label="actual")
        if reference is not None:
            _plot(ax, traj.t_s, reference[:, i], "--", lw=1.0, label="reference")
        ax.set_ylabel(f"{labels[i]} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].set_title(title + " (DSP shaded)")
    if reference is not None:
        axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    return fig


def hip_tracking(traj: Trajectory, pool: FigurePool | None = None) -> Figure:
    """Fig. 6: hip x and z against their references (world)."""
    return series(traj, traj.hip_position_m, traj.hip_reference_m, "hip position", "m",
                  ["hip x", "hip z"], pool)  # fmt: skip


def swing_foot_position_m(traj: Trajectory) -> np.ndarray:
    """World (x, z) of the swing foot per sample (N, 2) [m]; in DSP the front foot."""
    swing = 1 - traj.stance.astype(int)
    return traj.feet_position_m[np.arange(len(traj)), swing]


def swing_foot_tracking(traj: Trajectory, pool: FigurePool | None = None) -> Figure:
    """Fig. 7: swing-foot x and z against their references (world; DSP: the front foot)."""
    return series(traj, swing_foot_position_m(traj), traj.swing_foot_reference_m,
                  "swing-foot position", "m", ["foot x", "foot z"], pool)  # fmt: skip


def torques(traj: Trajectory, pool: FigurePool | None = None) -> Figure:
    """Fig. 9: joint torques u per actuator (column-major over 3×2 panels), limits dashed."""
    names = traj.record.robot.actuator_names
    limits = traj.record.robot.torque_limits_Nm
    fig, axes = _take(pool, 3, 2, 10, 7)
    for i, ax in enumerate(axes.T.reshape(-1)):
        _shade_dsp(ax, traj)
        _plot(ax, traj.t_s, traj.u[:, i], lw=1.0)
        limit = limits[i]
        if limit is not None and limit > 0:
            for sign in (1, -1):
                ax.axhline(sign * limit, color="r", ls="--", lw=0.8)
        ax.set_ylabel(f"{names[i]} [N·m]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title("joint torques u (DSP shaded, limits dashed)")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    return fig


def contact_forces(traj: Trajectory, pool: FigurePool | None = None) -> Figure:
    """The plant's ground forces: normal force with the sensing threshold, friction use.

    Both panels read the plant's contact report on every sample the plant has a
    foot on the ground (:func:`~bipedctl.outputs.verdict.feet_in_contact`: a held
    foot on the ideal plant, a loaded one elsewhere), touchdowns included. The
    normal force F_z [N] is drawn against the foot sensors' touchdown threshold
    (``record.plant.touchdown_force_N``) and 0 (below it the ground would pull);
    the friction use |F_x|/(μ F_z) of each pressing foot
    (:func:`~bipedctl.outputs.verdict.friction_use`, NaN where a foot carries no
    load) against its limit 1, the edge of the floor's friction cone, where a foot
    slides; crosses mark the impulse ratio |p_x|/(μ p_z) of the ideal plant's impacts.
    """
    plant = traj.record.plant
    fig, axes = _take(pool, 2, 1, 8, 5)
    ax_n, ax_u = axes[:, 0]
    normal = np.where(verdict.feet_in_contact(traj), traj.contact_forces_N[..., 1], np.nan)
    use = verdict.friction_use(traj)
    for i, side in enumerate(SIDES):
        _plot(ax_n, traj.t_s, normal[:, i], label=f"{side} foot")
        _plot(ax_u, traj.t_s, use[:, i], label=f"{side} foot")
    impacts = verdict.impact_friction_use(traj)
    if impacts:
        t_s, _, values = zip(*impacts, strict=True)
        ax_u.plot(t_s, values, "kx", ms=7, label="impact |p_x|/(μ p_z)")
    ax_n.axhline(plant.touchdown_force_N, color="0.35", ls="--", lw=0.9,
                 label=f"sensing threshold {plant.touchdown_force_N:.1f} N")  # fmt: skip
    ax_n.axhline(0.0, color="r", lw=0.8, label="0 N: below, the ground pulls")
    ax_u.axhline(1.0, color="r", ls="--", lw=0.9, label="limit |F_x| = μ F_z")
    ax_u.set_ylim(bottom=0.0)
    for ax in (ax_n, ax_u):
        _shade_dsp(ax, traj)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax_n.set_ylabel("normal force F_z [N]")
    ax_u.set_ylabel("friction use |F_x|/(μ F_z) [-]")
    ax_u.set_xlabel("t [s]")
    ax_n.set_title(f"ground forces on the {plant.contact_model} plant, μ = "
                   f"{plant.friction_coefficient:g} (DSP shaded)")  # fmt: skip
    return fig


def zmp(traj: Trajectory, pool: FigurePool | None = None) -> Figure:
    """ZMP x against the support interval of the soles on the ground."""
    sole = traj.record.robot.sole
    lower, upper = support_interval_m(traj.feet_position_m[..., 0], traj.in_contact, sole)
    fig, axes = _take(pool, 1, 1, 8, 3.5)
    ax = axes[0, 0]
    _shade_dsp(ax, traj)
    ax.fill_between(traj.t_s, lower, upper, color="tab:green", alpha=0.2, label="support")
    _plot(ax, traj.t_s, metrics.zmp(traj), lw=1.0, label="ZMP")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x [m]")
    ax.set_title(f"ZMP (sole {sole.length_m} m, ankle {sole.heel_to_ankle_m} m from the heel)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def adaptive_estimates(
    traj: Trajectory, estimates: dict[str, np.ndarray], pool: FigurePool | None = None
) -> Figure:
    """The adaptive estimates of (31) and (50) against time, in the law's units.

    One column per phase's estimate (``estimates``: :data:`ESTIMATES` keys → (N, 3, 5)),
    one panel per term δ̂_k of the switching gain δ̂₁ + δ̂₂|θ| + δ̂₃|θ̇|², one line
    per coordinate θ1..θ5 (the legend, above the right column). Each panel is drawn
    in its unit times the power of ten of its largest value (:func:`scaled`), which
    its label states.
    """
    terms = next(iter(estimates.values())).shape[1]
    fig, axes = _take(pool, terms, len(estimates), 10, 7)
    for column, (key, values) in enumerate(estimates.items()):
        symbol = ESTIMATES[key]
        units = internal_units(traj, key) or ("?",) * terms
        for k in range(terms):
            ax = axes[k, column]
            _shade_dsp(ax, traj)
            drawn, unit = scaled(values[:, k], units[k])
            for i, label in enumerate(THETA_LABELS):
                _plot(ax, traj.t_s, drawn[:, i], lw=1.0, label=label)
            ax.set_ylabel(f"{symbol}{'₁₂₃₄₅₆₇₈₉'[k]} [{unit}]")
            ax.grid(alpha=0.3)
        axes[-1, column].set_xlabel("t [s]")
    axes[0, 0].set_title("adaptive estimates: δ̂ of (31) in single support, μ̂ of (50) in"
                         " double support", fontsize=10, loc="left")  # fmt: skip
    axes[0, -1].legend(fontsize=8, ncol=len(THETA_LABELS), loc="lower right",
                       bbox_to_anchor=(1.0, 1.0), borderaxespad=0.2, frameon=False)  # fmt: skip
    return fig


def scaled(values: np.ndarray, unit: str) -> tuple[np.ndarray, str]:
    """``values`` in units of 10^k ``unit``, k the exponent of their largest magnitude.

    (values / 10^k, "10^k unit"): tick labels stay between 1 and 10 without an offset
    text above the panel; k = 0 leaves both unchanged.
    """
    largest = float(np.nanmax(np.abs(values))) if np.isfinite(values).any() else 0.0
    exponent = int(np.floor(np.log10(largest))) if largest > 0 else 0
    if exponent == 0:
        return values, unit
    power = "10" + str(exponent).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))
    return values / 10.0**exponent, power + (unit[1:] if unit.startswith("1/") else " " + unit)


def internal_units(traj: Trajectory, key: str) -> tuple[str, ...] | None:
    """The units the run's controller declares for its internal ``key``, one per row.

    From the controller class's ``internal_units``; None when it declares none for
    ``key`` or its class cannot be found here (a plug-in not on the path).
    """
    try:
        declared = controller_class(traj.record.controller.name).internal_units
    except BipedctlError:
        return None
    return declared.get(key)


def sliding_surfaces(traj: Trajectory, pool: FigurePool | None = None) -> Figure:
    """Fig. 8: the sliding surfaces S1..S5, in the unit the law defines S in."""
    units = internal_units(traj, "S")
    return series(traj, traj.internals["S"], None,
                  f"sliding surfaces S of the {traj.record.controller.name} law",
                  units[0] if units else "?", coordinate_labels("S"), pool)  # fmt: skip


def skeleton_points(robot: Robot, q: np.ndarray) -> dict[str, np.ndarray]:
    """World (x, z) of torso top, hip, knees and feet for configuration q."""
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    hip = data.oMi[robot.leg("left").hip_joint_id].translation
    torso_joint = model.frames[robot.torso_frame_id].parentJoint
    com = data.oMi[torso_joint].act(model.inertias[torso_joint].lever)
    points = {"hip": hip[[0, 2]], "torso": (hip + 2.0 * (com - hip))[[0, 2]]}
    for side in SIDES:
        leg = robot.leg(side)
        points[f"{side}_knee"] = data.oMi[leg.knee_joint_id].translation[[0, 2]]
        points[f"{side}_foot"] = data.oMf[leg.foot_frame_id].translation[[0, 2]]
    return points


def stick_frame_indices(traj: Trajectory, frames: int = 12) -> list[int]:
    """Sample indices of the stick figures: ``frames`` evenly spaced over the run."""
    return np.linspace(0, len(traj) - 1, frames).astype(int).tolist() if len(traj) else []


#: Largest stick-figure panel [in] (width, height): the walk's extent is drawn at the
#: largest scale that fits, the same in x and z.
STICK_PANEL_MAX_IN = (8.5, 4.5)
#: Narrowest stick-figure panel [in]: a short walk's x limits widen to it (the title fits).
STICK_PANEL_MIN_WIDTH_IN = 2.8
#: Stick-figure margins [in]: left, bottom, top (two title lines), the gap before the
#: colour bar, its width, and right of it (tick labels and its label).
STICK_MARGINS_IN = {"left": 0.8, "bottom": 0.55, "top": 0.6, "gap": 0.15, "bar": 0.15,
                    "right": 0.75}  # fmt: skip


def stick_figures(traj: Trajectory, robot: Robot, frames: int = 12) -> Figure:
    """Fig. 5: the walk as stick figures at evenly spaced instants, coloured by time.

    x and z share one scale (equal aspect) and the panel is sized to the walked
    extent (every drawn point and the ground, a 3 % border each way), up to
    :data:`STICK_PANEL_MAX_IN`, so the walk fills it; a colour bar gives the time
    [s] of each colour.
    """
    indices = stick_frame_indices(traj, frames)
    poses = [skeleton_points(robot, traj.q[index]) for index in indices]
    drawn = np.array([point for pose in poses for point in pose.values()])
    low = np.minimum(drawn.min(axis=0), [np.inf, 0.0])  # the ground line is drawn too
    high = drawn.max(axis=0)
    border = 0.03 * (high - low)
    low, high = low - border, high + border
    scale_in_per_m = min(limit / size for limit, size in zip(STICK_PANEL_MAX_IN, high - low,
                                                               strict=True))  # fmt: skip
    width_m = max(high[0] - low[0], STICK_PANEL_MIN_WIDTH_IN / scale_in_per_m)
    centre = 0.5 * (low[0] + high[0])
    low[0], high[0] = centre - 0.5 * width_m, centre + 0.5 * width_m
    panel_w, panel_h = scale_in_per_m * (high - low)
    m = STICK_MARGINS_IN
    width_in = m["left"] + panel_w + m["gap"] + m["bar"] + m["right"]
    height_in = m["bottom"] + panel_h + m["top"]
    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    bottom, height = m["bottom"] / height_in, panel_h / height_in
    ax = fig.add_axes((m["left"] / width_in, bottom, panel_w / width_in, height))
    bar = fig.add_axes(((m["left"] + panel_w + m["gap"]) / width_in, bottom,
                        m["bar"] / width_in, height))  # fmt: skip
    time = ScalarMappable(Normalize(float(traj.t_s[0]), float(traj.t_s[-1])), "viridis")
    for index, p in zip(indices, poses, strict=True):
        color = time.to_rgba(traj.t_s[index])
        for side, style in (("left", "-"), ("right", ":")):
            chain = np.array([p["hip"], p[f"{side}_knee"], p[f"{side}_foot"]])
            ax.plot(chain[:, 0], chain[:, 1], style, color=color, lw=1.5)
        torso = np.array([p["hip"], p["torso"]])
        ax.plot(torso[:, 0], torso[:, 1], "-", color=color, lw=2.5)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal")  # the panel already has the limits' proportions
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(f"stick figures at {len(indices)} instants\n(left leg solid, right dotted)",
                 fontsize=10)  # fmt: skip
    fig.colorbar(time, cax=bar, label="t [s]")
    return fig


def overlay_figure(trajectories: dict[str, Trajectory], quantity: str = "error") -> Figure:
    """Compare controllers: one panel per θ_i, one line per controller."""
    fig, grid = _figure(5, 1, 8, 8.5)
    axes = list(grid[:, 0])
    for name, traj in trajectories.items():
        values = traj.error if quantity == "error" else traj.T_theta
        for i, ax in enumerate(axes):
            _plot(ax, traj.t_s, values[:, i], lw=1.0, label=name)
    unit = "rad" if quantity == "error" else "N·m"
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"{'e' if quantity == 'error' else 'Tθ'}{i + 1} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=len(trajectories))
    axes[0].set_title("tracking errors by controller" if quantity == "error"
                      else "generalized torques by controller")  # fmt: skip
    axes[-1].set_xlabel("t [s]")
    return fig


def overlay(trajectories: dict[str, Trajectory], path: Path, quantity: str = "error") -> Path:
    """Write :func:`overlay_figure` to ``path``; returns it."""
    return save(overlay_figure(trajectories, quantity), path)
