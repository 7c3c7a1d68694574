"""``bipedctl urdf from-table``: write a planar biped URDF and its spec from a parameter table.

A thin subcommand over :func:`~bipedctl.robot.urdf_table.table_to_urdf`.
:func:`add_urdf_parser` registers ``urdf`` on the ``add_subparsers()`` object of
the ``bipedctl`` parser, with the nested subcommand ``from-table``
(``func=urdf_from_table_command``); ``main`` dispatches ``args.func(args)``. A bad
table raises :class:`~bipedctl.robot.urdf_table.TableError`, which ``main`` prints.

Example::

    bipedctl urdf from-table urdf/tables/rabbit.table.toml -o urdf/rabbit.urdf

The library is imported on first use, inside each command, so that ``bipedctl --help``
and the other subcommands start without it.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_urdf_parser(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser],
) -> argparse.ArgumentParser:
    """Register the ``urdf`` subcommand (and ``urdf from-table``) on ``subparsers``.

    Returns:
        The ``urdf`` parser; without a nested command it prints its help.
    """
    parser = subparsers.add_parser(
        "urdf",
        help="generate robot descriptions (URDF + spec) from parameter tables",
        description="Generate planar biped URDFs and their robot specs.",
    )
    parser.set_defaults(func=lambda args: _print_help(parser))
    nested = parser.add_subparsers(title="urdf commands", metavar="COMMAND")
    table = nested.add_parser(
        "from-table",
        help="write a URDF and its spec from a Table-1-style parameter table",
        description=(
            "Read a robot parameter table (masses, lengths, COM distances, inertias,"
            " limits; keys in bipedctl/robot/urdf_table.py, examples in urdf/tables/),"
            " write the URDF and the spec beside it, and load the result to check it."
        ),
    )
    table.add_argument("table", type=Path, metavar="TABLE.toml", help="the parameter table")
    table.add_argument(
        "-o", "--output", type=Path, required=True, metavar="ROBOT.urdf", help="URDF to write"
    )
    table.add_argument(
        "--spec", type=Path, metavar="ROBOT.toml", help="spec to write (default: URDF path, .toml)"
    )
    table.set_defaults(func=urdf_from_table_command)
    return parser


def _print_help(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def urdf_from_table_command(args: argparse.Namespace) -> int:
    """``bipedctl urdf from-table``: write the URDF and spec, load them, print what was written."""
    from bipedctl.model import load_robot
    from bipedctl.outputs.run_folder import check_output_file
    from bipedctl.robot.urdf_table import table_to_urdf

    check_output_file(args.output, "-o")
    check_output_file(args.spec or args.output.with_suffix(".toml"), "--spec")
    urdf_path, spec_path = table_to_urdf(args.table, args.output, args.spec)
    robot = load_robot(spec_path)
    print(f"bipedctl urdf from-table: {args.table}")
    print(f"  wrote URDF {urdf_path}")
    print(f"  wrote spec {spec_path}")
    print(f"  loads as {robot!r}")
    return 0
