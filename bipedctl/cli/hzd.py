"""``bipedctl hzd design`` and ``bipedctl hzd check``: design an HZD gait, check its stability.

Thin subcommands over :func:`~bipedctl.hzd.design.design_gait` and
:func:`~bipedctl.hzd.poincare.stability`; :func:`add_hzd_parser` registers ``hzd``
on the ``add_subparsers()`` object of the ``bipedctl`` parser.

Example::

    bipedctl hzd design rabbit --speed 0.6 --out rabbit-gait.toml
    bipedctl hzd check rabbit-gait.toml

The library is imported on first use, inside each command, so that ``bipedctl --help``
and the other subcommands start without it.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bipedctl.errors import ConfigurationError

if TYPE_CHECKING:
    from bipedctl.hzd.design import DesignSettings
    from bipedctl.hzd.hzd_gait import HZDGait
    from bipedctl.model import Robot


def add_hzd_parser(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser],
) -> argparse.ArgumentParser:
    """Register ``hzd`` (with ``design`` and ``check``) on ``subparsers``.

    Returns:
        The ``hzd`` parser; without a nested command it prints its help.
    """
    parser = subparsers.add_parser(
        "hzd",
        help="hybrid zero dynamics: design a point-foot gait, check its Poincaré map",
        description="Hybrid zero dynamics gaits for robots without ankle motors (docs/hzd.md).",
    )
    parser.set_defaults(func=lambda args: _print_help(parser))
    nested = parser.add_subparsers(title="hzd commands", metavar="COMMAND")
    design = nested.add_parser(
        "design",
        help="optimise a periodic HZD gait and write it as TOML",
        description=(
            "Solve the gait NLP (docs/hzd.md): Bézier virtual constraints invariant"
            " through the impact, a stable periodic orbit at the given speed, forces,"
            " friction, torques, clearance and joint limits within their margins, least"
            " ∫u² dt per metre. Fails, writing nothing, naming the violated constraint."
        ),
    )
    design.add_argument("robot", metavar="ROBOT", help="shipped robot name or spec path")
    design.add_argument("--speed", type=float, required=True, metavar="V",
                        help="average walking speed [m/s]")  # fmt: skip
    design.add_argument("--out", type=Path, required=True, metavar="GAIT.toml",
                        help="gait file to write")  # fmt: skip
    design.add_argument("--step-length", type=float, metavar="M",
                        help="step length target [m] (default: free)")  # fmt: skip
    design.add_argument("--start", metavar="GAIT", help="start from this gait (name or file)")
    design.add_argument("--max-iterations", type=int, default=150, metavar="N",
                        help="SLSQP iterations (default: %(default)s)")  # fmt: skip
    design.add_argument("--passive-ankles", action="store_true",
                        help="design for a robot with ankle motors as if its ankles were"
                        " passive (an HZD gait uses no ankle torque)")  # fmt: skip
    design.set_defaults(func=design_command)
    check = nested.add_parser(
        "check",
        help="orbit, restricted and full-order Poincaré eigenvalues of a gait",
        description=(
            "Recompute a gait's periodic orbit and print its speed, step, cost, peak"
            " torques, forces, and the eigenvalue magnitudes of the restricted (zero"
            " dynamics) and full-order Poincaré maps under the hzd law."
        ),
    )
    check.add_argument("gait", metavar="GAIT", help="gait file, or a shipped robot's name")
    check.add_argument("--robot", metavar="ROBOT",
                       help="robot to check it on (default: the one the gait names)")  # fmt: skip
    check.add_argument("--kp", type=float, default=400.0, help="output K_p [1/s²]")
    check.add_argument("--kd", type=float, default=40.0, help="output K_d [1/s]")
    check.add_argument("--backend", choices=("compiled", "python"), default="compiled",
                       help="the model and the law by the compiled core's twins (default) or"
                       " the Python reference")  # fmt: skip
    check.set_defaults(func=check_command)
    return parser


def _print_help(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def design_command(args: argparse.Namespace) -> int:
    """``bipedctl hzd design``: solve the NLP, write the gait, print its summary."""
    from bipedctl.hzd.design import design_gait
    from bipedctl.hzd.hzd_gait import load_gait
    from bipedctl.model import load_robot

    if not (np.isfinite(args.speed) and args.speed > 0):
        raise ConfigurationError(f"--speed {args.speed} is not a positive speed",
                                 "give the walking speed in m/s, e.g. --speed 0.5")  # fmt: skip
    robot = load_robot(args.robot)
    check_design_request(robot, args.speed, args.step_length, passive_ankles=args.passive_ankles)
    start = None
    if args.start:
        start_gait = load_gait(args.start)
        start_gait.check_robot(robot)
        start = start_gait.constraints
    if args.step_length is not None and not (np.isfinite(args.step_length)
                                             and args.step_length > 0):  # fmt: skip
        raise ConfigurationError(f"--step-length {args.step_length} is not a positive length",
                                 "give the step length in m, e.g. --step-length 0.3")  # fmt: skip
    settings = design_settings(args)
    print(f"bipedctl hzd design: {robot.name} at {args.speed} m/s (SLSQP, docs/hzd.md)")

    def progress(iteration: int, cost: float) -> None:
        if iteration % 10 == 0:
            print(f"  iteration {iteration}: cost {cost:.6g}", flush=True)

    gait = design_gait(robot, settings, start=start, progress=progress)
    gait = dataclasses.replace(gait, design={"command": design_command_line(args), **gait.design})
    gait.save(args.out)
    print(f"  wrote {args.out}")
    _print_orbit(robot, gait)
    return 0


def design_settings(args: argparse.Namespace) -> DesignSettings:
    """The NLP's settings of ``bipedctl hzd design`` arguments (the rest: defaults)."""
    from bipedctl.hzd.design import DesignSettings

    return DesignSettings(speed_mps=args.speed, step_length_m=args.step_length,
                          max_iterations=args.max_iterations)  # fmt: skip


def design_command_line(args: argparse.Namespace) -> str:
    """The ``bipedctl hzd design`` line that writes this gait file again, byte for byte.

    Every option is spelled out (defaults included, floats as their exact repr);
    ``--out`` keeps only the file's name, so the text does not depend on the folder
    it was written to. The other settings (margins, degree, intervals) have no option:
    they are the defaults, recorded under [design.settings].
    """
    words = ["bipedctl", "hzd", "design", args.robot, "--speed", repr(args.speed)]
    if args.step_length is not None:
        words += ["--step-length", repr(args.step_length)]
    if args.start:
        words += ["--start", args.start]
    if args.passive_ankles:
        words += ["--passive-ankles"]
    words += ["--max-iterations", str(args.max_iterations), "--out", args.out.name]
    return shlex.join(words)


def check_design_request(
    robot: Robot,
    speed_mps: float,
    step_length_m: float | None = None,
    *,
    passive_ankles: bool = False,
) -> None:
    r"""Refuse, before any iteration, a design the robot cannot have.

    * **Ankle motors**: an HZD gait walks on passive point-foot ankles; a robot with
      ankle motors is designed for only when told to treat them as passive.
    * **Speed**: walking vaults the body over the stance leg. For a mass on a rigid
      leg of length l the leg can only push, so m v²/l ≤ m g cos φ < m g at every
      instant of the stance: v < √(g l) (Froude number v²/(g l) < 1), and so is the
      average speed. l is the longest leg the robot has, thigh + shank.
    * **Step length**: the feet of a step are at most 2 l apart.

    Raises:
        ConfigurationError: Naming the motors or the bound, with the robot's numbers.
    """
    if robot.spec.ankle_actuated and not passive_ankles:
        raise ConfigurationError(
            f"robot '{robot.name}' has ankle motors (ankle_actuated = true): an HZD gait is"
            " designed for passive point-foot ankles and uses no ankle torque",
            "add --passive-ankles to design for it with its ankles treated as passive, or"
            " use a robot without ankle motors (rabbit, bolt)",
        )
    leg = robot.leg("left")
    length_m = leg.thigh_length_m + leg.shank_length_m
    limit_mps = float(np.sqrt(robot.gravity_mps2 * length_m))
    if speed_mps >= limit_mps:
        raise ConfigurationError(
            f"--speed {speed_mps:g} m/s is beyond walking for '{robot.name}': at √(g l) ="
            f" {limit_mps:.3g} m/s (leg l = {length_m:.3g} m, Froude number 1) the stance leg"
            " would have to pull the body down",
            f"give a speed well below {limit_mps:.3g} m/s (people walk below Froude 0.5:"
            f" {limit_mps * np.sqrt(0.5):.2f} m/s here)",
        )
    if step_length_m is not None and step_length_m >= 2 * length_m:
        raise ConfigurationError(
            f"--step-length {step_length_m:g} m is beyond the reach of two legs of"
            f" {length_m:.3g} m ({2 * length_m:.3g} m apart at most)",
            f"give a step shorter than {2 * length_m:.3g} m (or none: the optimiser picks it)",
        )


def check_command(args: argparse.Namespace) -> int:
    """``bipedctl hzd check``: the orbit and both Poincaré maps; 1 if not stable."""
    from bipedctl.hzd.hzd_gait import load_gait
    from bipedctl.hzd.poincare import stability
    from bipedctl.model import load_robot

    gait = load_gait(args.gait)
    robot = load_robot(args.robot or gait.robot)
    print(f"bipedctl hzd check: gait for '{gait.robot}' on robot '{robot.name}'")
    _print_orbit(robot, gait)
    report = stability(robot, gait, args.kp, args.kd, backend=args.backend)
    magnitudes = np.abs(report.full_order_eigenvalues)
    restricted = abs(report.restricted_eigenvalue)
    print(f"  restricted Poincaré map (zero dynamics): |λ| = {restricted:.6g}")
    print(f"  full-order Poincaré map (K_p = {args.kp:g}, K_d = {args.kd:g}): |λ| = "
          + ", ".join(f"{m:.3g}" for m in magnitudes))  # fmt: skip
    print(f"  fixed-point residual ‖P(x*) − x*‖∞ = {report.fixed_point_residual:.3g}")
    print(f"  {'stable' if report.stable else 'NOT stable'}: largest |λ| = {magnitudes[0]:.6g}")
    return 0 if report.stable else 1


def _print_orbit(robot: Robot, gait: HZDGait) -> None:
    """Speed, step, cost, peak torques, forces and the impact of the gait's orbit."""
    orbit = gait.orbit(robot)
    force = orbit.ground_force_N
    print(f"  speed {orbit.speed_mps:.4g} m/s, step {orbit.step_length_m:.4g} m in"
          f" {orbit.step_duration_s:.4g} s")  # fmt: skip
    cot = orbit.cost_of_transport(robot.total_mass_kg, robot.gravity_mps2)
    print(f"  ∫u² dt / L = {orbit.torque_cost():.4g} N²·m·s, cost of transport {cot:.4g}")
    peaks = ", ".join(f"{p:.3g}" for p in np.abs(orbit.torque_Nm).max(axis=0))
    print(f"  peak |u| (hips, knees in actuator order) [N·m]: {peaks}")
    print(f"  stance foot: min F_z {force[:, 1].min():.4g} N, max |F_x|/F_z"
          f" {np.abs(force[:, 0] / force[:, 1]).max():.3g}; impact: Λ = "
          f"({orbit.front_impulse_Ns[0]:.3g}, {orbit.front_impulse_Ns[1]:.3g}) N·s, rear foot"
          f" lifts at {orbit.rear_foot_velocity_mps[1]:.3g} m/s")  # fmt: skip
    strike = orbit.landing_foot_velocity_mps
    print(f"  the swing foot strikes at ({strike[0]:.3g}, {strike[1]:.3g}) m/s")
