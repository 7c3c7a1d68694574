"""The ``bipedctl`` command line: thin subcommands over the library.

Each subcommand is a plain function ``(args) -> exit code``; :func:`main` parses
and dispatches. Errors bipedctl raises on purpose (bad scenario, unknown
controller, infeasible gait ...) print their message and return 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from bipedctl.errors import BipedctlError

if TYPE_CHECKING:
    from bipedctl.hybrid.trajectory import Trajectory
    from bipedctl.scenario import Scenario


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except BipedctlError as exc:
        print(f"bipedctl: error: {exc}", file=sys.stderr)
        return 2


def _parser() -> argparse.ArgumentParser:
    from bipedctl import __version__

    parser = argparse.ArgumentParser(
        prog="bipedctl",
        description="Simulate and control planar bipedal robots (Pinocchio-backed).",
    )
    parser.add_argument("--version", action="version", version=f"bipedctl {__version__}")
    sub = parser.add_subparsers(title="commands", metavar="COMMAND")

    run = sub.add_parser("run", help="run a scenario and write metrics, figures, report")
    run.add_argument("scenario", nargs="?", default="paper", help="shipped name or TOML path")
    run.add_argument("--out", type=Path, help="output folder (default: runs/<scenario>-<time>)")
    run.add_argument("--controller", help="override the scenario's controller (name or mod:Class)")
    run.add_argument("--robot", help="override the scenario's robot (name or spec path)")
    run.add_argument("--steps", type=int, help="override the number of steps")
    run.add_argument("--plant", choices=("ideal", "frictional"),
                     help="contact model: ideal (bilateral feet, the paper's) or frictional (a"
                     " real floor: soles, Coulomb friction, torque limits)")  # fmt: skip
    run.add_argument("--no-figures", action="store_true", help="skip figures/*.png")
    run.add_argument("--no-animation", action="store_true", help="skip animation.html")
    run.set_defaults(func=run_command)

    compare = sub.add_parser("compare", help="run one scenario under several controllers")
    compare.add_argument("scenario", nargs="?", default="paper")
    compare.add_argument("--controllers", default="anftsm,nftsm,smc,ctc,pd",
                         help="comma-separated names (default: %(default)s)")  # fmt: skip
    compare.add_argument("--out", type=Path, help="output folder (default: runs/compare-...)")
    compare.add_argument("--plant", choices=("ideal", "frictional"),
                         help="contact model for every run (default: the scenario's)")  # fmt: skip
    compare.set_defaults(func=compare_command)

    controllers = sub.add_parser("controllers", help="list registered controllers")
    controllers.add_argument(
        "--entry-points", action="store_true", help="also load the bipedctl.controllers group"
    )
    controllers.set_defaults(func=controllers_command)

    robots = sub.add_parser("robots", help="list shipped robots")
    robots.set_defaults(func=robots_command)

    scenarios = sub.add_parser("scenarios", help="list shipped scenarios")
    scenarios.set_defaults(func=scenarios_command)

    view = sub.add_parser("view", help="play a run or a scenario in a live Meshcat viewer")
    view.add_argument(
        "target", nargs="?", default="paper", help="run folder, trajectory .npz, or scenario"
    )
    view.add_argument("--open", action="store_true", help="open the viewer in the browser")
    view.add_argument("--loop", action="store_true", help="replay until Ctrl-C")
    view.add_argument("--rate", type=float, default=30.0, help="frames per second [Hz]")
    view.add_argument("--no-ghost", action="store_true", help="hide the reference posture")
    view.set_defaults(func=view_command)

    from bipedctl.gait.gait_cli import add_gait_parser

    add_gait_parser(sub)

    from bipedctl.robot.table_cli import add_urdf_parser

    add_urdf_parser(sub)
    return parser


# -- run ------------------------------------------------------------------------------


def _load_with_overrides(args: argparse.Namespace) -> Scenario:
    from dataclasses import replace

    from bipedctl.scenario import ControllerConfig, check_scenario, load_scenario

    scenario = load_scenario(args.scenario)
    if getattr(args, "controller", None):
        scenario = replace(scenario, controller=ControllerConfig(name=args.controller))
    if getattr(args, "robot", None):
        scenario = _on_robot(scenario, args.robot)
    if getattr(args, "steps", None) is not None:
        scenario = replace(scenario, simulation=replace(scenario.simulation, steps=args.steps))
    if getattr(args, "plant", None):
        scenario = on_plant(scenario, args.plant)
    check_scenario(scenario, f"scenario '{scenario.name}' with the command-line options")
    return scenario


def _on_robot(scenario: Scenario, robot_name: str) -> Scenario:
    """The scenario on another robot: its gait from the robot's legs, its ankles as needed."""
    from dataclasses import replace

    from bipedctl.gait import GaitParameters
    from bipedctl.robot import load_robot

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


def on_plant(scenario: Scenario, contact: Literal["ideal", "frictional"]) -> Scenario:
    """``scenario.on_plant(contact)``, saying so when that turns the torque limits on."""
    moved = scenario.on_plant(contact)
    if moved.plant.torque_limits and not scenario.plant.torque_limits:
        print("note: frictional plant: torque limits on (the robot's motors, docs/robots.md)")
    return moved


def _default_out(label: str) -> Path:
    """runs/<label>-<date>-<time>, with a counter if that folder exists (nothing is overwritten)."""
    base = Path("runs") / f"{label}-{time.strftime('%Y%m%d-%H%M%S')}"
    out, count = base, 1
    while out.exists():
        count += 1
        out = base.with_name(f"{base.name}-{count}")
    return out


def _progress(t_s: float, t_end_s: float) -> None:
    print(f"\r  simulated {t_s:6.2f} s (limit {t_end_s:.2f} s)", end="", file=sys.stderr)


def run_command(args: argparse.Namespace) -> int:
    """``bipedctl run``: simulate, then write metrics.json, trajectory.npz, figures, report."""
    from bipedctl.artifacts import write_run
    from bipedctl.hybrid import simulate

    scenario = _load_with_overrides(args)
    out = args.out or _default_out(scenario.name)
    print(f"bipedctl run: scenario '{scenario.name}' → {out}")
    interactive = sys.stderr.isatty()
    traj = simulate(scenario, progress=_progress if interactive else None)
    if interactive:
        print(file=sys.stderr)
    outputs = scenario.outputs
    physical = _physical_companion(scenario) if outputs.physical_floor else None
    written = write_run(
        traj,
        out,
        figures=outputs.figures and not args.no_figures,
        animation=outputs.animation and not args.no_animation,
        animation_rate_hz=outputs.animation_rate_hz,
        physical=physical,
    )
    summary = json.loads((out / "metrics.json").read_text())
    print(_summary_table(summary))
    print("wrote: " + ", ".join(str(p.relative_to(out)) for p in written))
    return 0 if summary["outcome"] == "walked" else 1


def _physical_companion(scenario: Scenario) -> Trajectory | str | None:
    """An ideal-plant scenario, again on a physical floor (or why it cannot run there)."""
    from bipedctl.hybrid import simulate

    if scenario.plant.contact != "ideal":
        return None
    print("  and on a physical floor (Scenario.on_physical_floor) ...", file=sys.stderr)
    try:
        return simulate(scenario.on_physical_floor())
    except BipedctlError as exc:
        return str(exc).replace("\n", " ")


def _summary_table(summary: dict[str, Any]) -> str:
    def vec(values: list[float]) -> str:
        return " ".join(f"{v:9.3g}" for v in values)

    lines = [
        physics_verdict(summary),
        f"  outcome           {summary['outcome']}"
        + (f" ({summary['fall_reason']})" if summary["fell"] else ""),
        f"  steps completed   {summary['steps_completed']}",
        f"  sim / wall time   {summary['sim_time']:.3f} s / {summary['wall_time']:.3f} s",
        f"  mean speed        {summary['mean_speed']:.3f} m/s",
        f"  ISE e [rad²·s]    {vec(summary['ise_error'])}",
        f"  max |e| [rad]     {vec(summary['max_abs_error'])}",
        f"  max hip z error   {summary['max_hip_height_error_m'] * 100:.2f} cm",
        f"  peak |u| [N·m]    {vec(summary['peak_joint_torque'])}",
        f"  chattering [N·m/s]{vec(summary['chattering'])}",
        f"  min normal force  {_number(summary['min_normal_force'], '.1f')} N,"
        f" max friction ratio {_number(summary['max_friction_ratio'], '.3g')}",
        f"  at limit [%]      {vec([100 * f for f in summary['saturation_fraction']])}",
    ]
    return "\n".join(lines)


def physics_verdict(summary: dict[str, Any]) -> str:
    """One line: physically valid or not on this contact model, and why not."""
    from bipedctl.metrics import validity_verdict

    verdict = validity_verdict(summary).replace("no: ", "NO: ", 1)
    answer, _, reasons = verdict.partition(": ")
    return f"physically valid: {answer} ({summary['contact_model']} plant)" + (
        f": {reasons}" if reasons else ""
    )


def _number(value: float | None, spec: str) -> str:
    return "—" if value is None else format(value, spec)


# -- compare --------------------------------------------------------------------------


def compare_command(args: argparse.Namespace) -> int:
    """``bipedctl compare``: the same scenario per controller, one table, overlay plots."""
    from dataclasses import replace

    from bipedctl.artifacts import write_comparison
    from bipedctl.controllers import controller_class
    from bipedctl.hybrid import simulate
    from bipedctl.scenario import ControllerConfig, load_scenario

    scenario = load_scenario(args.scenario)
    if args.plant:
        scenario = on_plant(scenario, args.plant)
    names = [name.strip() for name in args.controllers.split(",") if name.strip()]
    for name in names:  # every name checked before any run starts
        controller_class(name)
    out = args.out or _default_out(f"compare-{scenario.name}")
    print(f"bipedctl compare: scenario '{scenario.name}', controllers {names} → {out}")
    trajectories = {}
    for index, name in enumerate(names, start=1):
        print(f"  [{index}/{len(names)}] {name} ...", end="", flush=True)
        started = time.perf_counter()
        trajectories[name] = simulate(replace(scenario, controller=ControllerConfig(name=name)))
        print(f" {time.perf_counter() - started:.1f} s")
    table = write_comparison(trajectories, out)
    print(table)
    return 0


# -- listings -------------------------------------------------------------------------


def controllers_command(args: argparse.Namespace) -> int:
    """``bipedctl controllers``: registered controllers with one line each."""
    from bipedctl.controllers import (
        available_controllers,
        controller_class,
        load_entry_point_controllers,
    )

    if args.entry_points:
        load_entry_point_controllers()
    for name in available_controllers():
        doc = (controller_class(name).__doc__ or "").strip().splitlines()
        print(f"{name:10s} {doc[0] if doc else ''}")
    return 0


def robots_command(args: argparse.Namespace) -> int:
    """``bipedctl robots``: shipped robots with mass, leg segment lengths and DOF."""
    from bipedctl.robot import load_robot, shipped_robot_specs

    print(f"{'name':12s} {'mass [kg]':>9s} {'thigh [m]':>9s} {'shank [m]':>9s} {'DOF':>4s}"
          "  description")  # fmt: skip
    for name in shipped_robot_specs():
        robot = load_robot(name)
        leg = robot.leg("left")
        print(
            f"{name:12s} {robot.total_mass_kg:9.3f} {leg.thigh_length_m:9.4f} "
            f"{leg.shank_length_m:9.4f} {robot.model.nv:4d}  {robot.spec.description}"
        )
    return 0


def scenarios_command(args: argparse.Namespace) -> int:
    """``bipedctl scenarios``: shipped scenarios with their descriptions."""
    from bipedctl.scenario import load_scenario, shipped_scenarios

    for name in shipped_scenarios():
        print(f"{name:12s} {load_scenario(name).description}")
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


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
