"""``bipedctl gait``: check a gait, and report its speed, ZMP and ground forces.

A thin subcommand over :func:`~bipedctl.gait.reference_analysis.analyze_reference`.
:func:`add_gait_parser` registers it on the ``add_subparsers()`` object of the
``bipedctl`` parser, with ``func=gait_command``; ``main`` dispatches
``args.func(args)``. Exit codes: 0 feasible, 1 infeasible (the
:class:`~bipedctl.errors.GaitInfeasible` message is printed); any other
:class:`~bipedctl.errors.BipedctlError` (unknown robot, bad parameter) propagates
to ``main``.

Example::

    bipedctl gait --step-length 0.6 --plot gait.png

The library is imported on first use, inside each command, so that ``bipedctl --help``
and the other subcommands start without it.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bipedctl.errors import GaitInfeasible
from bipedctl.model.phase import Phase

if TYPE_CHECKING:
    from bipedctl.gait.reference_analysis import ReferenceAnalysis
    from bipedctl.model import Robot

#: (option, GaitParameters field, metavar, help) of the gait parameters the CLI exposes.
_PARAMETERS = (
    ("--step-length", "step_length_m", "M", "step length S_L [m]"),
    ("--hip-height", "hip_height_m", "M", "hip height H_h [m]"),
    ("--ssp-duration", "ssp_duration_s", "S", "single-support duration T_S [s]"),
    ("--dsp-duration", "dsp_duration_s", "S", "double-support duration T_D [s]"),
    ("--clearance", "clearance_m", "M", "swing-foot clearance H_m [m]"),
)
#: Number of stick figures drawn over the step.
_STICK_FIGURES = 8


def add_gait_parser(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser],
) -> argparse.ArgumentParser:
    """Register the ``gait`` subcommand on ``subparsers`` (``parser.add_subparsers()``).

    Omitted gait options keep the reading-R1 defaults of
    :class:`~bipedctl.gait.paper_gait.GaitParameters`.

    Returns:
        The subcommand's parser (``func`` is set to :func:`gait_command`).
    """
    parser = subparsers.add_parser(
        "gait",
        help="check a gait; report speed, ZMP vs the sole, margins and ground forces",
        description=(
            "Check the paper's gait (reading R1 unless overridden) on a robot and run the"
            " nominal inverse dynamics along one step: walking speed, ZMP against the"
            " spec's sole, reach and joint-limit margins, normal forces and friction ratios."
        ),
    )
    for option, field, metavar, text in _PARAMETERS:
        parser.add_argument(option, dest=field, type=float, metavar=metavar,
                            help=f"{text} (default: reading R1)")  # fmt: skip
    parser.add_argument("--robot", default="five_link", metavar="NAME",
                        help="shipped robot name or spec path (default: %(default)s)")  # fmt: skip
    parser.add_argument("--plot", type=Path, metavar="FILE",
                        help="write a PNG of paths, sticks, θ_d, ZMP, forces")  # fmt: skip
    parser.add_argument("--leg-length-rule", action="store_true",
                        help="start from the leg-length rule for this robot instead of R1"
                             " (docs/robots.md); options above still override")  # fmt: skip
    parser.set_defaults(func=gait_command)
    return parser


def gait_command(args: argparse.Namespace) -> int:
    """Run ``bipedctl gait``: print feasibility, speed, ZMP, margins, forces; 1 if infeasible."""
    from bipedctl.gait.paper_gait import PaperGait
    from bipedctl.gait.reference_analysis import analyze_reference
    from bipedctl.model import load_robot

    robot = load_robot(args.robot)
    given: dict[str, object] = {}
    if getattr(args, "leg_length_rule", False):
        from bipedctl.gait.scaling import gait_parameters_for

        given = {k: v for k, v in asdict(gait_parameters_for(robot)).items() if v is not None}
    given.update(
        {
            field: getattr(args, field)
            for _, field, _, _ in _PARAMETERS
            if getattr(args, field, None) is not None
        }
    )
    if not robot.spec.ankle_actuated:
        print(
            f"note: '{robot.name}' has no ankle motors; the inverse dynamics below use the"
            " virtual-ankle assumption (docs/robots.md) and report the ankle torque it needs"
        )
        robot = robot.with_virtual_ankles()
    gait = PaperGait(robot, **given)
    if args.plot is not None:
        from bipedctl.outputs.run_folder import check_output_file

        check_output_file(args.plot, "--plot")
    print(f"bipedctl gait: {gait!r}")
    try:
        analysis = analyze_reference(gait)
    except GaitInfeasible as exc:
        print("feasibility: INFEASIBLE")
        print(exc)
        return 1
    print("feasibility: OK")
    print(analysis.summary())
    if args.plot is not None:
        print(f"wrote: {plot_reference(analysis, robot, args.plot)}")
    return 0


def plot_reference(analysis: ReferenceAnalysis, robot: Robot, path: Path) -> Path:
    """Write a figure of the analysed step to ``path`` (PNG, matplotlib Agg).

    Panels: the Cartesian hip and foot paths with stick figures at
    :data:`_STICK_FIGURES` instants and the soles; θ_d over the step; the ZMP in
    its support interval; the normal forces. Double support is shaded.

    Returns:
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pinocchio as pin

    from bipedctl.model import SIDES, other_side

    model, data = robot.model, robot.model.createData()
    stance = robot.leg(analysis.stance)
    swing = robot.leg(other_side(analysis.stance))
    torso_joint = model.frames[robot.torso_frame_id].parentJoint

    def points(q: np.ndarray) -> np.ndarray:
        """(x, z) of stance foot, knee, hip, torso COM, hip, swing knee, foot."""
        pin.framesForwardKinematics(model, data, q)
        hip = data.oMi[stance.hip_joint_id].translation
        torso = data.oMi[torso_joint].act(model.inertias[torso_joint].lever)
        chain = [
            data.oMf[stance.foot_frame_id].translation,
            data.oMi[stance.knee_joint_id].translation,
            hip,
            torso,
            hip,
            data.oMi[swing.knee_joint_id].translation,
            data.oMf[swing.foot_frame_id].translation,
        ]
        return np.array([p[[0, 2]] for p in chain])

    t = analysis.time_s
    figures = np.array([points(q) for q in analysis.q])
    dsp = analysis.mask(Phase.DSP)
    fig, axes = plt.subplots(2, 2, figsize=(13, 8.5), constrained_layout=True)
    ax = axes[0, 0]
    for index in np.linspace(0, len(t) - 1, _STICK_FIGURES).round().astype(int):
        shade = plt.cm.viridis(index / max(len(t) - 1, 1))
        ax.plot(*figures[index].T, "-o", color=shade, lw=1.5, ms=2.5,
                label=f"τ = {t[index]:.2f} s")  # fmt: skip
    ax.plot(*figures[:, 2].T, "k-", lw=1, label="hip path")
    ax.plot(*figures[:, 6].T, "r-", lw=1, label="swing/front foot path")
    sole = analysis.sole
    feet_x = [0.0, float(analysis.feet_position_m[-1, SIDES.index(swing.side), 0])]
    for x in feet_x:
        heel, toe = sole.support_interval_m(x)
        ax.plot([heel, toe], [0.0, 0.0], color="tab:brown", lw=5, solid_capstyle="butt")
    ax.axhline(0.0, color="grey", lw=0.5)
    ax.set(xlabel="x [m] (stance foot at 0)", ylabel="z [m]", aspect="equal",
           title="Cartesian paths and stick figures (soles brown)")  # fmt: skip
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))

    ax = axes[0, 1]
    for i in range(5):
        ax.plot(t, analysis.theta_rad[:, i], label=f"θ{i + 1}")
    ax.set(xlabel="τ [s]", ylabel="θ_d [rad]", title="reference θ_d (paper coordinates)")
    ax.legend(fontsize=8)

    ax = axes[1, 0]
    ax.fill_between(t, analysis.support_lower_m, analysis.support_upper_m, color="tab:brown",
                    alpha=0.25, step="mid", label="support interval (soles)")  # fmt: skip
    ax.plot(t, analysis.zmp_x_m, "b-", label="ZMP (contact forces)")
    ax.plot(t, analysis.whole_body_zmp_x_m, "c--", label="ZMP (whole body)")
    ax.set(xlabel="τ [s]", ylabel="x [m]", title="ZMP vs the support interval")
    ax.legend(fontsize=8)

    ax = axes[1, 1]
    for side, column in zip(SIDES, analysis.normal_forces_N.T, strict=True):
        ax.plot(t, column, label=f"F_z {side}")
    ax.set(xlabel="τ [s]", ylabel="normal force [N]",
           title="normal forces (nominal inverse dynamics)")  # fmt: skip
    ax.legend(fontsize=8)
    for ax in axes.flat[1:]:
        if dsp.any():
            ax.axvspan(t[dsp][0], t[dsp][-1], color="grey", alpha=0.15, lw=0)
    fig.suptitle(f"{analysis.gait}; walking speed {analysis.walking_speed_mps:.3f} m/s",
                 fontsize=9)  # fmt: skip
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
