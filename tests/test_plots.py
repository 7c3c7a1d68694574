"""Figures: each one plots the trajectory's data (not pixels), decimated only past a screen."""

from __future__ import annotations

import dataclasses
import os
import re

import hand_built
import numpy as np
import pytest
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

import bipedctl as bc
import bipedctl.controllers
import bipedctl.hybrid.events
from bipedctl.hybrid.record import ControllerRecord
from bipedctl.hybrid.trajectory import run_robot
from bipedctl.outputs import metrics, plots

#: With the tests on the shared Dask cluster (conftest), on one xdist worker and before
#: them: Dask leaves threads in its process (its offload executor), and a process with
#: threads writes no figure in a fork (``plots._can_fork``), which two tests here need.
pytestmark = pytest.mark.xdist_group("cluster")


@pytest.fixture(scope="module")
def paper_run(simulated) -> tuple[bc.Trajectory, bc.Robot]:
    traj = simulated(bc.load_scenario("paper"))
    return traj, run_robot(traj)


@pytest.fixture(scope="module")
def new_figures(paper_run) -> dict[str, Figure]:
    """Every figure of the paper run, each a new Figure (no pool), built once.

    The tests read their artists or draw them; drawing changes no artist they read.
    """
    traj, robot = paper_run
    return dict(plots.figures(traj, robot))


@pytest.fixture(scope="module")
def serial_files(paper_run, tmp_path_factory) -> dict[str, bytes]:
    """File name → bytes of the PNG files ``write_all`` writes in this process alone."""
    traj, robot = paper_run
    paths = plots.write_all(traj, robot, tmp_path_factory.mktemp("serial"), parallel=False)
    return {path.name: path.read_bytes() for path in paths}


def _lines(ax):
    return [(line.get_xdata(), line.get_ydata()) for line in ax.get_lines()]


def _data_lines(ax):
    """The lines that plot samples (not the constant limit or zero lines)."""
    return [xy for xy in _lines(ax) if len(xy[0]) > 2]


def _assert_series(fig, traj, values, reference, ylabels, unit):
    axes = fig.axes
    assert len(axes) == values.shape[1]
    for i, ax in enumerate(axes):
        lines = _data_lines(ax)
        assert len(lines) == (1 if reference is None else 2)
        np.testing.assert_array_equal(lines[0][0], traj.t_s)
        np.testing.assert_array_equal(lines[0][1], values[:, i])
        if reference is not None:
            np.testing.assert_array_equal(lines[1][1], reference[:, i])
        assert ax.get_ylabel() == f"{ylabels[i]} [{unit}]"
    _assert_dsp_bands(fig, traj)


def _assert_dsp_bands(fig, traj):
    spans = plots.dsp_intervals(traj)
    assert spans, "paper has a double support"
    for ax in fig.axes:
        bands = [c for c in ax.collections if c.get_gid() == "dsp"]
        assert len(bands) == 1
        xs = [(path.vertices[0, 0], path.vertices[2, 0]) for path in bands[0].get_paths()]
        assert xs == spans


@pytest.mark.slow
def test_every_figure_plots_the_trajectory(paper_run, new_figures):
    traj, robot = paper_run
    assert len(traj) <= plots.MAX_POINTS_PER_LINE  # paper's lines are drawn sample for sample
    figures = new_figures
    assert set(figures) == {
        "fig2_joint_angles.png", "fig3_tracking_errors.png", "fig4_angular_velocities.png",
        "fig6_hip_tracking.png", "fig7_swing_foot_tracking.png", "fig9_torques.png",
        "fig5_stick_figure.png", "contact_forces.png", "zmp.png", "fig8_sliding_surfaces.png",
        "adaptive_estimates.png"}  # fmt: skip
    theta, error, rate, surface = ([f"{symbol}{i}" for i in range(1, 6)]
                                   for symbol in ("θ", "e", "θ̇", "S"))  # fmt: skip
    _assert_series(figures["fig2_joint_angles.png"], traj, traj.theta, traj.theta_d, theta,
                   "rad")  # fmt: skip
    _assert_series(figures["fig3_tracking_errors.png"], traj, traj.error, None, error, "rad")
    _assert_series(figures["fig4_angular_velocities.png"], traj, traj.dtheta, traj.dtheta_d,
                   rate, "rad/s")  # fmt: skip
    _assert_series(figures["fig6_hip_tracking.png"], traj, traj.hip_position_m,
                   traj.hip_reference_m, ["hip x", "hip z"], "m")  # fmt: skip
    swing = traj.feet_position_m[np.arange(len(traj)), 1 - traj.stance.astype(int)]
    _assert_series(figures["fig7_swing_foot_tracking.png"], traj, swing,
                   traj.swing_foot_reference_m, ["foot x", "foot z"], "m")  # fmt: skip
    # ANFTSM's S of (27) is e + w1|e|^α sign(e) + w2|ė|^β sign(ė), in radians.
    _assert_series(figures["fig8_sliding_surfaces.png"], traj, traj.internals["S"], None,
                   surface, "rad")  # fmt: skip

    torque_axes = np.array(figures["fig9_torques.png"].axes).reshape(3, 2).T.reshape(-1)
    for k, ax in enumerate(torque_axes):
        np.testing.assert_array_equal(_data_lines(ax)[0][1], traj.u[:, k])
        assert ax.get_ylabel() == f"{traj.record.robot.actuator_names[k]} [N·m]"

    (zmp_ax,) = figures["zmp.png"].axes
    np.testing.assert_array_equal(_data_lines(zmp_ax)[0][1], metrics.zmp(traj))

    (stick_ax, _) = figures["fig5_stick_figure.png"].axes
    lines = _lines(stick_ax)[:-1]  # the last is the ground line
    indices = plots.stick_frame_indices(traj)
    assert len(lines) == 3 * len(indices)
    for frame, index in enumerate(indices):
        p = plots.skeleton_points(robot, traj.q[index])
        x, z = lines[3 * frame]
        np.testing.assert_array_equal(np.column_stack([x, z]),
                                      [p["hip"], p["left_knee"], p["left_foot"]])  # fmt: skip


def test_contact_forces_show_friction_use_of_loaded_feet_against_the_plants_limits(paper_run):
    """The paper's double support pulls on a foot (F_z < 0): no friction use is drawn there."""
    traj, _ = paper_run
    fig = plots.contact_forces(traj)
    ax_n, ax_u = fig.axes
    plant = traj.record.plant
    forces = traj.contact_forces_N
    assert (forces[..., 1][traj.in_contact] < 0).any()  # what made the old ratio negative
    lines_n, lines_u = _data_lines(ax_n), _data_lines(ax_u)
    for side in range(2):
        on = traj.in_contact[:, side]  # the ideal plant holds these feet, loaded or not
        np.testing.assert_array_equal(lines_n[side][1], np.where(on, forces[:, side, 1], np.nan))
        pressing = on & (forces[:, side, 1] > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            use = np.abs(forces[:, side, 0]) / (plant.friction_coefficient * forces[:, side, 1])
        np.testing.assert_array_equal(lines_u[side][1], np.where(pressing, use, np.nan))
        assert np.nanmin(lines_u[side][1]) >= 0.0
    assert ax_u.get_ylim()[0] == 0.0
    assert "μ F_z" in ax_u.get_ylabel()

    def level(ax, y):
        return [line for line in ax.get_lines() if list(line.get_ydata()) == [y, y]]

    (threshold,) = level(ax_n, plant.touchdown_force_N)
    assert f"{plant.touchdown_force_N:.1f} N" in threshold.get_label()
    assert level(ax_u, 1.0), "the friction limit"
    (touchdown,) = traj.events_of(bc.hybrid.events.Touchdown)
    impacts = [line for line in ax_u.get_lines() if line.get_marker() == "x"]
    p_x, p_z = touchdown.impulses_Ns["right"]
    np.testing.assert_allclose(
        impacts[0].get_xydata(), [[touchdown.t_s, abs(p_x) / (plant.friction_coefficient * p_z)]]
    )
    title = ax_n.get_title()
    assert plant.contact_model in title and f"μ = {plant.friction_coefficient:g}" in title
    legend = [text.get_text() for text in ax_u.get_legend().get_texts()]
    assert legend[:2] == ["left foot", "right foot"]


def _decimal_power(label: str) -> int:
    """The k of a "[10^k unit]" label, k in superscripts; 0 without a power."""
    found = re.search(r"\[10([⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+)", label)
    digits = str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")
    return int(found.group(1).translate(digits)) if found else 0


def test_adaptive_estimates_have_one_panel_per_term_and_one_labelled_line_per_coordinate(
    paper_run,
):
    traj, _ = paper_run
    fig = plots.adaptive_estimates(traj, {k: traj.internals[k] for k in plots.ESTIMATES})
    axes = np.array(fig.axes).reshape(3, 2)
    units = bc.controllers.ANFTSM.internal_units
    for column, (key, symbol) in enumerate((("delta_hat_ssp", "δ̂"), ("delta_hat_dsp", "μ̂"))):
        values = traj.internals[key]
        for k in range(3):
            ax = axes[k, column]
            label = ax.get_ylabel()
            assert label.startswith(f"{symbol}{'₁₂₃'[k]} [") and label.endswith(
                units[key][k].removeprefix("1") + "]"
            )
            lines = _data_lines(ax)
            assert [line.get_label() for line in ax.get_lines()] == [f"θ{i}" for i in range(1, 6)]
            power = _decimal_power(label)
            largest = np.abs(values[:, k]).max()
            assert 10.0**power <= largest < 10.0 ** (power + 1)  # ticks between 1 and 10
            for i, (_, y) in enumerate(lines):
                np.testing.assert_allclose(y * 10.0**power, values[:, k, i], rtol=1e-12)
    legend = axes[0, 1].get_legend()
    assert [text.get_text() for text in legend.get_texts()] == [f"θ{i}" for i in range(1, 6)]


def test_sliding_surfaces_carry_the_unit_of_the_law_that_ran():
    """SMC's S = ė + λe is a rate [rad/s]; a law that declares no unit gets '?'."""
    s = np.outer(np.linspace(0.0, 1.0, 101), np.arange(1, 6))
    smc = hand_built.trajectory(internals={"S": s}, record=dataclasses.replace(
        hand_built.RECORD, controller=ControllerRecord("smc", {}, "paper maps")))  # fmt: skip
    fig = plots.sliding_surfaces(smc)
    assert [ax.get_ylabel() for ax in fig.axes] == [f"S{i} [rad/s]" for i in range(1, 6)]
    unknown = dataclasses.replace(smc, record=dataclasses.replace(
        smc.record, controller=ControllerRecord("NotImportable", {}, "paper maps")))  # fmt: skip
    assert plots.sliding_surfaces(unknown).axes[0].get_ylabel() == "S1 [?]"


def test_stick_figure_fills_its_panel_and_has_a_time_colour_bar(paper_run):
    traj, robot = paper_run
    fig = plots.stick_figures(traj, robot)
    ax, bar = fig.axes
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    assert bar.get_ylabel() == "t [s]"
    np.testing.assert_allclose(bar.get_ylim(), (traj.t_s[0], traj.t_s[-1]))
    indices = plots.stick_frame_indices(traj)
    time = Normalize(traj.t_s[0], traj.t_s[-1])
    for frame, index in enumerate(indices):
        assert ax.get_lines()[3 * frame].get_color() == colormaps["viridis"](time(traj.t_s[index]))
    # Equal aspect without shrinking the panel: the box keeps the size it was given.
    given, drawn = ax.get_position(original=True), ax.get_position(original=False)
    assert drawn.width == pytest.approx(given.width, rel=0.01)
    assert drawn.height == pytest.approx(given.height, rel=0.01)
    points = np.concatenate([line.get_xydata() for line in ax.get_lines()[:-1]])
    (x0, x1), (z0, z1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < points[:, 0].min() and points[:, 0].max() < x1
    assert z0 < min(points[:, 1].min(), 0.0) and points[:, 1].max() < z1
    # The walk's tall extent sets the scale: it spans the panel's height but a border.
    assert np.ptp(np.append(points[:, 1], 0.0)) > 0.9 * (z1 - z0)


def test_overlay_plots_each_controllers_errors(paper_run):
    traj, _ = paper_run
    fig = plots.overlay_figure({"a": traj, "b": traj}, "error")
    for i, ax in enumerate(fig.axes):
        assert [line.get_label() for line in ax.get_lines()] == ["a", "b"]
        for line in ax.get_lines():
            np.testing.assert_array_equal(line.get_ydata(), traj.error[:, i])


@pytest.mark.slow
def test_reused_figures_draw_exactly_as_new_ones(paper_run, new_figures, serial_files, tmp_path):
    """write_all draws from a FigurePool: a Figure it hands out again is written as a new one.

    The figures the pool hands out for the first time are new Figures of their layout;
    those of a layout met before are redrawn ones, each compared with a new Figure
    byte for byte (equal PNG files, equal pixels).
    """
    traj, robot = paper_run
    pool, handed_out, reused = plots.FigurePool(), set(), []
    for name, fig in plots.figures(traj, robot, pool):
        if id(fig) in handed_out:
            reused.append(name)
        handed_out.add(id(fig))
    assert reused, "the paper's figures share layouts"
    for name in reused:
        new = plots.save(new_figures[name], tmp_path / name)
        assert new.read_bytes() == serial_files[name], name


def test_decimation_keeps_samples_and_every_runs_extremes():
    rng = np.random.default_rng(7)
    n, limit = 50_003, 1000
    t = np.linspace(0.0, 50.0, n)
    y = np.cumsum(rng.standard_normal(n))
    y[20_000:21_500] = np.nan  # a foot off the ground: a gap that must stay a gap
    y[40_001] = np.nan  # ... however short
    y[33_333] = 1e3  # a spike no decimation may drop
    t_kept, y_kept = plots.decimate(t, y, limit)
    assert len(t_kept) <= 1.5 * limit + 2
    index = np.searchsorted(t, t_kept)
    np.testing.assert_array_equal(t[index], t_kept)  # every point is a sample ...
    np.testing.assert_array_equal(y[index], y_kept)  # ... with its own value
    assert index[0] == 0 and index[-1] == n - 1
    assert np.nanmax(y_kept) == 1e3 and np.nanmin(y_kept) == np.nanmin(y)
    assert 40_001 in index and np.isnan(y_kept[index == 40_001])
    in_gap = y_kept[(index >= 20_000) & (index < 21_500)]
    assert in_gap.size and np.isnan(in_gap).all()
    k = -(-2 * n // limit)
    for start in range(0, n, k):
        run = y[start : start + k]
        if np.isnan(run).all():
            continue
        kept = y_kept[(index >= start) & (index < start + k)]
        assert np.nanmin(run) in kept and np.nanmax(run) in kept
    short_t, short_y = t[:limit], y[:limit]
    assert plots.decimate(short_t, short_y, limit)[1] is short_y


def test_long_runs_are_drawn_through_their_extremes(paper_run):
    traj, _ = paper_run

    class Long:
        """Enough of a 20 s trajectory at 1 kHz for a time-series figure."""

        t_s = np.linspace(0.0, 20.0, 20_001)
        phase = np.zeros(20_001, dtype=int)

        def __len__(self) -> int:
            return len(self.t_s)

    long = Long()
    values = np.column_stack([np.sin(long.t_s * 40.0), np.cos(long.t_s * 3.0)])
    fig = plots.series(long, values, None, "long", "-", ["a", "b"])  # type: ignore[arg-type]
    for i, ax in enumerate(fig.axes):
        (line,) = ax.get_lines()
        assert len(line.get_xdata()) <= plots.MAX_POINTS_PER_LINE + 2
        assert line.get_ydata().max() == values[:, i].max()
        assert line.get_ydata().min() == values[:, i].min()


@pytest.mark.slow
def test_parallel_writing_gives_the_serial_files(paper_run, serial_files, tmp_path, monkeypatch):
    traj, robot = paper_run
    if not plots._can_fork():
        pytest.skip("no forked writer on this platform")
    monkeypatch.setattr(plots, "_cpu_to_spare", lambda: True)  # fork whatever the load
    written_here = _record_writes(monkeypatch)
    parallel = plots.write_all(traj, robot, tmp_path / "parallel")
    assert written_here and set(plots.FORKED_FIGURES).isdisjoint(written_here)  # the fork did
    assert list(serial_files) == [p.name for p in parallel]
    assert set(plots.FORKED_FIGURES) <= set(serial_files)
    for path in parallel:
        assert path.read_bytes() == serial_files[path.name], path.name


@pytest.mark.slow
def test_figures_a_failed_forked_writer_owed_are_written_here(paper_run, tmp_path, monkeypatch):
    """Which process writes each file is checked, not its drawing: the files are left empty."""
    traj, robot = paper_run
    if not plots._can_fork():
        pytest.skip("no forked writer on this platform")
    monkeypatch.setattr(plots, "_cpu_to_spare", lambda: True)
    parent = os.getpid()

    def save_failing_in_the_child(fig, path):
        if os.getpid() != parent:
            raise RuntimeError("the forked writer fails")
        path.write_bytes(b"")
        return path

    monkeypatch.setattr(plots, "save", save_failing_in_the_child)
    written_here = _record_writes(monkeypatch)
    written = plots.write_all(traj, robot, tmp_path)
    assert all(path.is_file() for path in written)
    names = {p.name for p in written}
    assert set(plots.FORKED_FIGURES) & names <= set(written_here)  # written here after all


def _record_writes(monkeypatch) -> list[str]:
    """The figure names this process (not a forked one) writes from now on."""
    parent, write, names = os.getpid(), plots._write, []

    def recording(traj, robot, folder, which):
        if os.getpid() == parent:
            names.extend(which)
        write(traj, robot, folder, which)

    monkeypatch.setattr(plots, "_write", recording)
    return names


_FORKS_A_WRITER = """
import os, sys, time
from bipedctl.outputs.plots import die_with_parent
parent = os.getpid()
child = os.fork()
if child == 0:  # as write_all's figure writer starts
    if sys.argv[1] == "tied":
        die_with_parent(parent)
    time.sleep(60)
    os._exit(0)
print(child, flush=True)
time.sleep(60)
"""


def _state(pid: int) -> str:
    """The process's state letter (Z: a zombie, its work over), or "gone"."""
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return "gone"


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads /proc (Linux)")
def test_a_forked_figure_writer_ends_when_its_parent_is_killed():
    """SIGKILL of `bipedctl run` ends its figure writer too; without the tie it would live on."""
    import subprocess
    import sys
    import time

    survived = {}
    for mode in ("tied", "untied"):
        process = subprocess.Popen([sys.executable, "-c", _FORKS_A_WRITER, mode],
                                   stdout=subprocess.PIPE, text=True)  # fmt: skip
        assert process.stdout is not None
        child = int(process.stdout.readline())
        process.kill()
        process.wait()
        # The tied writer ends within milliseconds; the untied one is given 0.5 s.
        deadline = time.monotonic() + (10 if mode == "tied" else 0.5)
        while _state(child) not in ("gone", "Z") and time.monotonic() < deadline:
            time.sleep(0.01)
        survived[mode] = _state(child) not in ("gone", "Z")
        if survived[mode]:
            os.kill(child, 9)
    assert survived == {"tied": False, "untied": True}
