"""The ``bipedctl`` command line: thin subcommands over the library.

Each subcommand is a plain function ``(args) -> exit code``; :func:`main` parses
and dispatches. Errors bipedctl raises on purpose (bad scenario, unknown
controller, infeasible gait ...) print their message and return 2.

The library is imported on first use, inside each command, so that ``bipedctl --help``
and the other subcommands start without it.
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import sys
import time
import traceback
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from bipedctl.errors import BipedctlError, ControllerFailure, RunAborted, RunInterrupted
from bipedctl.interrupts import deferred, exit_code, interruption, sigterm_as_interrupt
from bipedctl.provenance import __version__

if TYPE_CHECKING:
    from bipedctl.hybrid.trajectory import Trajectory
    from bipedctl.outputs.summary import Summary
    from bipedctl.scenarios.scenario import Scenario


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``); return the exit code.

    Exit codes: 0 success, 1 a run that did not walk (a sweep: runs that ended in
    an error), 2 bad input (the error names it and the fix; no traceback), 70 an
    internal error (a bug: the traceback is printed for the report), 74 the disk
    is full, 130 Ctrl-C, 143 SIGTERM (handled as Ctrl-C: :mod:`bipedctl.interrupts`).
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        with sigterm_as_interrupt():
            return int(args.func(args))
    except BipedctlError as exc:
        print(f"bipedctl: error: {exc}", file=sys.stderr)
        return exit_code() if isinstance(exc, RunInterrupted) else 2
    except KeyboardInterrupt:
        print(f"\nbipedctl: interrupted ({interruption()}); nothing half-written was left",
              file=sys.stderr)  # fmt: skip
        return exit_code()
    except BrokenPipeError:  # e.g. `bipedctl gait | head`: the reader left, nothing to say
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except Exception as exc:
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            where = f" {exc.filename!r}" if exc.filename else ""
            print(
                f"bipedctl: error: the disk is full: writing{where} failed ({exc.strerror})\n"
                "  fix: free space on that disk (or write elsewhere), then run the command"
                " again: nothing half-written was left, and a sweep resumes",
                file=sys.stderr,
            )
            return 74
        traceback.print_exc()
        print(
            "bipedctl: internal error: this is a bug in bipedctl, not in your input. Please"
            " report it with the command and the traceback above.",
            file=sys.stderr,
        )
        return 70


def _positive_float(text: str) -> float:
    """A finite number > 0 (an argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text} is not a finite number > 0")
    return value


def _parser() -> argparse.ArgumentParser:

    parser = argparse.ArgumentParser(
        prog="bipedctl",
        description="Simulate and control planar bipedal robots (Pinocchio-backed).",
    )
    parser.add_argument("--version", action="version", version=f"bipedctl {__version__}")
    sub = parser.add_subparsers(title="commands", metavar="COMMAND")

    run = sub.add_parser("run", help="run a scenario and write metrics, figures, report")
    run.add_argument("scenario", nargs="?", default="paper", help="shipped name or TOML path")
    run.add_argument("--out", type=Path, help="output folder (default: runs/<scenario>-<time>)")
    run.add_argument("--overwrite", action="store_true",
                     help="replace a non-empty --out (once the new run is written)")  # fmt: skip
    run.add_argument("--controller", help="override the scenario's controller: a name,"
                     " mod:Class, or policy:FILE (a trained policy, docs/learning.md)")  # fmt: skip
    run.add_argument("--robot", help="override the scenario's robot (name or spec path)")
    run.add_argument("--steps", type=int, help="override the number of steps")
    run.add_argument("--plant", metavar="NAME",
                     help="contact model, a registered plant: ideal (bilateral feet, the"
                     " paper's), frictional (a real floor: soles, Coulomb friction, torque"
                     " limits) or mujoco (MuJoCo's soft contacts, bipedctl[mujoco])")  # fmt: skip
    run.add_argument("--no-figures", action="store_true", help="skip figures/*.png")
    run.add_argument("--no-animation", action="store_true", help="skip animation.html")
    run.set_defaults(func=run_command)

    compare = sub.add_parser("compare", help="run one scenario under several controllers")
    compare.add_argument("scenario", nargs="?", default="paper")
    compare.add_argument("--controllers", default="anftsm,nftsm,smc,ctc,pd",
                         help="comma-separated names (default: %(default)s)")  # fmt: skip
    compare.add_argument("--out", type=Path, help="output folder (default: runs/compare-...)")
    compare.add_argument("--overwrite", action="store_true",
                         help="replace a non-empty --out once written")  # fmt: skip
    compare.add_argument("--plant", metavar="NAME",
                         help="contact model for every run: ideal, frictional, mujoco ..."
                         " (default: the scenario's)")  # fmt: skip
    compare.set_defaults(func=compare_command)

    controllers = sub.add_parser("controllers", help="list registered controllers")
    controllers.add_argument(
        "--entry-points", action="store_true", help="also load the bipedctl.controllers group"
    )
    controllers.set_defaults(func=controllers_command)

    scaffold = sub.add_parser("new-controller", help="write a controller plug-in package")
    scaffold.add_argument("name", help="the controller's name (a lowercase identifier)")
    scaffold.add_argument("--dir", type=Path, default=Path("."),
                          help="where the package folder goes (default: here)")  # fmt: skip
    scaffold.set_defaults(func=new_controller_command)

    from bipedctl.cli.robots import add_import_parser

    robots = sub.add_parser("robots", help="list shipped robots; import a humanoid URDF")
    robots.set_defaults(func=robots_command)
    add_import_parser(robots.add_subparsers(title="robots commands", metavar="COMMAND"))

    scenarios = sub.add_parser("scenarios", help="list shipped scenarios")
    scenarios.set_defaults(func=scenarios_command)

    view = sub.add_parser("view", help="play a run or a scenario in a live Meshcat viewer")
    view.add_argument(
        "target", nargs="?", default="paper", help="run folder, trajectory .npz, or scenario"
    )
    view.add_argument("--open", action="store_true", help="open the viewer in the browser")
    view.add_argument("--loop", action="store_true", help="replay until Ctrl-C")
    view.add_argument("--rate", type=_positive_float, default=30.0,
                      help="frames per second [Hz] (at most the run's control rate)")  # fmt: skip
    view.add_argument("--no-ghost", action="store_true", help="hide the reference posture")
    view.set_defaults(func=view_command)

    from bipedctl.cli.gait import add_gait_parser

    add_gait_parser(sub)

    from bipedctl.cli.urdf import add_urdf_parser

    add_urdf_parser(sub)

    from bipedctl.cli.sweep import add_sweep_parser

    add_sweep_parser(sub)

    from bipedctl.cli.hzd import add_hzd_parser

    add_hzd_parser(sub)
    return parser


# -- run ------------------------------------------------------------------------------


def _load_with_overrides(args: argparse.Namespace) -> Scenario:

    from bipedctl.controllers import controller_class
    from bipedctl.scenarios.scenario import ControllerConfig, check_scenario, load_scenario

    scenario = load_scenario(args.scenario)
    if getattr(args, "controller", None) is not None:
        scenario = replace(scenario, controller=ControllerConfig(name=args.controller))
    if getattr(args, "robot", None):
        scenario = _on_robot(scenario, args.robot)
    if getattr(args, "steps", None) is not None:
        scenario = replace(scenario, simulation=replace(scenario.simulation, steps=args.steps))
    if getattr(args, "plant", None):
        scenario = on_plant(scenario, args.plant)
    check_scenario(scenario, f"scenario '{scenario.name}' with the command-line options")
    controller_class(scenario.controller.name)  # an unknown controller fails before the run
    return scenario


def _on_robot(scenario: Scenario, robot_name: str) -> Scenario:
    """The scenario on another robot: its gait from the robot's legs, its ankles as needed."""
    from bipedctl.gait import GaitParameters
    from bipedctl.model import load_robot

    robot = load_robot(robot_name)
    plant = scenario.plant
    print(f"note: robot '{robot.name}': gait derived from its leg length (gait_rule = "
          "'leg_length', docs/robots.md)")  # fmt: skip
    if not robot.spec.ankle_actuated and not plant.virtual_ankle_torque:
        print(f"note: '{robot.name}' has no ankle motors: running with the virtual-ankle "
              "assumption (virtual_ankle_torque = true, docs/robots.md)")  # fmt: skip
        plant = replace(plant, virtual_ankle_torque=True)
    return replace(scenario, robot=robot_name, gait=GaitParameters(), gait_rule="leg_length",
                   plant=plant)  # fmt: skip


def on_plant(scenario: Scenario, contact: str) -> Scenario:
    """``scenario.on_plant(contact)``, saying so when that turns the torque limits on."""
    moved = scenario.on_plant(contact)
    if moved.plant.torque_limits and not scenario.plant.torque_limits:
        print(f"note: {contact} plant: a floor, so torque limits on (the robot's motors,"
              " docs/robots.md)")  # fmt: skip
    return moved


def _progress(t_s: float, t_end_s: float) -> None:
    print(f"\r  simulated {t_s:6.2f} s (limit {t_end_s:.2f} s)", end="", file=sys.stderr)


def run_command(args: argparse.Namespace) -> int:
    """``bipedctl run``: simulate, then write metrics, trajectory, scenario, figures, report.

    The output folder is checked (or claimed) before the run and written
    atomically after it. A run stopped by its controller or by Ctrl-C is still
    written, marked incomplete, and the command exits 2 or 130.
    """
    from bipedctl.outputs.run_folder import claimed_run_folder

    scenario = _load_with_overrides(args)
    with claimed_run_folder(args.out, scenario.name, overwrite=args.overwrite) as out:
        return _run_into(scenario, out, args)


def _run_into(scenario: Scenario, out: Path, args: argparse.Namespace) -> int:
    from bipedctl.hybrid import simulate
    from bipedctl.outputs.artifacts import write_run
    from bipedctl.outputs.summary import load_summary

    print(f"bipedctl run: scenario '{scenario.name}' → {out}")
    interactive = sys.stderr.isatty()
    stopped: RunAborted | None = None
    try:
        traj = simulate(scenario, progress=_progress if interactive else None)
    except RunAborted as exc:
        stopped, traj = exc, exc.trajectory  # type: ignore[assignment]
    finally:
        if interactive:
            print(file=sys.stderr)
    outputs = scenario.outputs
    physical: Trajectory | str | None = None
    if outputs.physical_floor and stopped is None:
        try:
            physical = _physical_companion(scenario)
        except RunInterrupted as exc:  # the main run is complete: write it, then stop
            stopped, physical = exc, f"interrupted ({interruption()}) before it finished"

    def writing(part: str) -> None:
        if interactive:
            print(f"\r\033[K  writing {part} ...", end="", file=sys.stderr, flush=True)

    with deferred():  # a SIGTERM now waits for the folder to be written
        written = write_run(
            traj,
            out,
            overwrite=args.overwrite,
            figures=outputs.figures and not args.no_figures,
            animation=outputs.animation and not args.no_animation,
            animation_rate_hz=outputs.animation_rate_hz,
            physical=physical,
            on_metrics=lambda summary: print(summary_table(summary), flush=True),
            progress=writing,
        )
    if interactive:
        print("\r\033[K", end="", file=sys.stderr)
    summary = load_summary(out / "metrics.json")
    print("wrote: " + ", ".join(str(p.relative_to(out)) for p in written))
    if stopped is not None:
        raise stopped
    return 0 if summary.outcome == "walked" else 1


def _physical_companion(scenario: Scenario) -> Trajectory | str | None:
    """An ideal-plant scenario, again on a physical floor (or why it cannot run there)."""
    from bipedctl.hybrid import simulate

    if scenario.plant.contact != "ideal":
        return None
    print("  and on a physical floor (Scenario.on_physical_floor) ...", file=sys.stderr)
    try:
        return simulate(scenario.on_physical_floor())
    except RunInterrupted:
        raise  # Ctrl-C is the user's, not the floor's
    except BipedctlError as exc:
        return str(exc).replace("\n", " ")


def summary_table(summary: Summary) -> str:
    """The run's verdict and headline numbers; per-joint and per-actuator rows under headers."""
    coordinates = [f"θ{i}" for i in range(1, len(summary.ise_error) + 1)]
    actuators = summary.actuator_names

    # Columns fit the longest actuator name (a humanoid's joints: "leg_left_3_joint").
    width = max(12, 2 + max(len(name) for name in (*coordinates, *actuators)))

    def row(label: str, values: Sequence[float], scale: float = 1.0) -> str:
        return f"  {label:20s}" + "".join(f"{v * scale:>{width}.4g}" for v in values)

    def header(names: Sequence[str]) -> str:
        return f"  {'':20s}" + "".join(f"{name:>{width}s}" for name in names)

    outcome = summary.outcome + (f" ({summary.fall_reason})" if summary.fell else "")
    if summary.stop_reason:
        outcome += f" ({summary.stop_reason}; incomplete)"
    lines = [
        physics_verdict(summary),
        f"  outcome             {outcome}",
        f"  steps completed     {summary.steps_completed}",
        f"  sim / wall time     {summary.sim_time:.3f} s / {summary.wall_time:.3f} s",
        f"  mean speed          {summary.mean_speed:.3f} m/s",
        f"  max hip z error     {summary.max_hip_height_error_m * 100:.2f} cm",
        f"  min normal force    {_number(summary.min_normal_force, '.1f')} N,"
        f" max friction ratio {_number(summary.max_friction_ratio, '.3g')}",
        header(coordinates),
        row("ISE e [rad²·s]", summary.ise_error),
        row("max |e| [rad]", summary.max_abs_error),
        header(actuators),
        row("peak |u| [N·m]", summary.peak_joint_torque),
        row("chattering [N·m/s]", summary.chattering),
        row("at limit [%]", summary.saturation_fraction, 100.0),
    ]
    return "\n".join(lines)


def physics_verdict(summary: Summary) -> str:
    """The verdict's lines: the outcome, physics and plan on this plant; why not, if not."""
    lines = [f"verdict: {summary.verdict} ({summary.contact_model} plant)"]
    lines += [f"  {reason}" for reason in summary.validity_reasons]
    margins = summary.margins
    if margins is not None:
        cop = "—" if margins.cop_margin_m is None else f"{margins.cop_margin_m * 1e3:.1f} mm"
        lines.append(
            f"  margins: friction use {_number(margins.friction_use, '.3g')}, CoP {cop},"
            f" torque {_number(margins.torque_margin_Nm, '.3g')} N·m, least load"
            f" {_number(margins.min_normal_force_N, '.3g')} N"
        )
    return "\n".join(lines)


def _number(value: float | None, spec: str) -> str:
    return "—" if value is None else format(value, spec)


# -- compare --------------------------------------------------------------------------


def compare_command(args: argparse.Namespace) -> int:
    """``bipedctl compare``: the same scenario per controller, one table, overlay plots.

    A controller that fails mid-run (raises, returns NaN) gets its row and its
    reason; the others still run.
    """
    from bipedctl.controllers import controller_class
    from bipedctl.hybrid import simulate
    from bipedctl.outputs.artifacts import write_comparison
    from bipedctl.outputs.run_folder import claimed_run_folder
    from bipedctl.scenarios.scenario import ControllerConfig, load_scenario

    scenario = load_scenario(args.scenario)
    if args.plant:
        scenario = on_plant(scenario, args.plant)
    names = _controller_names(args.controllers)
    for name in names:  # every name checked before any run starts
        controller_class(name)
    with claimed_run_folder(args.out, f"compare-{scenario.name}", overwrite=args.overwrite) as out:
        print(f"bipedctl compare: scenario '{scenario.name}', controllers {names} → {out}")
        trajectories: dict[str, Trajectory] = {}
        for index, name in enumerate(names, start=1):
            print(f"  [{index}/{len(names)}] {name} ...", end="", flush=True)
            started = time.perf_counter()
            try:
                trajectories[name] = simulate(
                    replace(scenario, controller=ControllerConfig(name=name))
                )
                print(f" {time.perf_counter() - started:.1f} s")
            except ControllerFailure as exc:
                trajectories[name] = exc.trajectory  # type: ignore[assignment]
                print(f" failed: {exc.problem}")
            except RunInterrupted as exc:  # keep the runs done; the rest are not started
                trajectories[name] = exc.trajectory  # type: ignore[assignment]
                print(f" interrupted ({interruption()})")
                with deferred():
                    print(write_comparison(trajectories, out, overwrite=args.overwrite))
                raise
        with deferred():
            print(write_comparison(trajectories, out, overwrite=args.overwrite))
    return 0


def _controller_names(text: str) -> list[str]:
    """The comma-separated controller names of ``--controllers``, each once."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise BipedctlError(
            f"--controllers {text!r} names no controller",
            "give comma-separated names, e.g. --controllers anftsm,ctc (bipedctl controllers)",
        )
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise BipedctlError(
            f"--controllers names {', '.join(repeated)} more than once",
            "give each controller once",
        )
    return names


# -- listings -------------------------------------------------------------------------


def controllers_command(args: argparse.Namespace) -> int:
    """``bipedctl controllers``: registered controllers with one line each."""
    from bipedctl.controllers import (
        available_controllers,
        controller_class,
        load_entry_point_controllers,
    )
    from bipedctl.outputs.tables import text_table

    if args.entry_points:
        load_entry_point_controllers()
    rows = []
    for name in available_controllers():
        doc = (controller_class(name).__doc__ or "").strip().splitlines()
        rows.append([name, doc[0] if doc else ""])
    print(text_table(["name", "description"], rows))
    return 0


def new_controller_command(args: argparse.Namespace) -> int:
    """``bipedctl new-controller NAME``: a plug-in package with its law, entry point and test."""
    from bipedctl.controllers.scaffold import write_plugin

    written = write_plugin(args.name, args.dir)
    root = written[0].parent
    print(f"wrote {root}/: " + ", ".join(str(p.relative_to(root)) for p in written))
    print(f"next: cd {root} && pip install -e '.[test]' && pytest; then"
          f" bipedctl compare paper --controllers anftsm,{args.name}")  # fmt: skip
    return 0


def robots_command(args: argparse.Namespace) -> int:
    """``bipedctl robots``: shipped robots with mass, leg segment lengths and DOF."""
    from bipedctl.model import load_robot, shipped_robot_specs
    from bipedctl.outputs.tables import text_table

    rows = []
    for name in shipped_robot_specs():
        robot = load_robot(name)
        leg = robot.leg("left")
        rows.append([name, f"{robot.total_mass_kg:.3f}", f"{leg.thigh_length_m:.4f}",
                     f"{leg.shank_length_m:.4f}", str(robot.model.nv),
                     robot.spec.description])  # fmt: skip
    header = ["name", "mass [kg]", "thigh [m]", "shank [m]", "DOF", "description"]
    print(text_table(header, rows, right=(1, 2, 3, 4)))
    return 0


def scenarios_command(args: argparse.Namespace) -> int:
    """``bipedctl scenarios``: shipped scenarios with their descriptions."""
    from bipedctl.outputs.tables import text_table
    from bipedctl.scenarios.scenario import load_scenario, shipped_scenarios

    rows = [[name, load_scenario(name).description] for name in shipped_scenarios()]
    print(text_table(["name", "description"], rows))
    return 0


# -- view -----------------------------------------------------------------------------


def view_command(args: argparse.Namespace) -> int:
    """``bipedctl view``: a live Meshcat viewer on localhost until Ctrl-C."""
    from bipedctl.visualization import view_command as view

    return view(
        args.target,
        open_browser=args.open,
        loop=args.loop,
        rate_hz=args.rate,
        ghost=not args.no_ghost,
    )
