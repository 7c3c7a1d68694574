r"""``bipedctl robots import``: write the planarization spec of a 3-D humanoid.

A thin subcommand over :func:`~bipedctl.robot.importer.import_robot`: it writes the
spec, loads it to check that bipedctl can build the planar robot, and prints every
guess for the user to confirm.

Example::

    bipedctl robots import talos --out talos.toml
    bipedctl robots import path/to/robot.urdf --srdf robot.srdf --posture half_sitting \
        --out robot.toml

The library is imported on first use, inside each command, so that ``bipedctl --help``
and the other subcommands start without it.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from bipedctl.errors import BipedctlError


def add_import_parser(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser],
) -> None:
    """Register ``import`` on the ``robots`` command's nested ``subparsers``."""
    from bipedctl.robot.importer import EXAMPLE_ROBOTS

    parser = subparsers.add_parser(
        "import",
        help="write the planarization spec of a 3-D humanoid URDF",
        description=(
            "Find the legs (hip pitch, knee, ankle pitch), lock every other joint at a"
            " posture, read the soles from the feet's collision geometry, write the robot"
            " spec and list every guess to confirm (docs/robots.md)."
        ),
    )
    parser.add_argument(
        "robot", metavar="NAME|URDF",
        help=f"an example-robot-data biped ({', '.join(EXAMPLE_ROBOTS)}) or a .urdf path",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, required=True, metavar="SPEC.toml",
                        help="the spec to write")  # fmt: skip
    parser.add_argument("--overwrite", action="store_true", help="replace an existing SPEC.toml")
    parser.add_argument("--srdf", type=Path, help="SRDF with named postures")
    parser.add_argument("--posture", help="SRDF posture for the locked joints (default: zero)")
    parser.add_argument("--name", help="the robot's name in the spec (default: NAME or stem)")
    parser.set_defaults(func=robots_import_command)


def _shell_word(word: str) -> str:
    """``word`` quoted for a shell; a ``$VARIABLE/...`` path in double quotes, so it expands."""
    if word.startswith("$") and '"' not in word and "`" not in word:
        return f'"{word}"'
    return shlex.quote(word)


def robots_import_command(args: argparse.Namespace) -> int:
    """Write the spec, load it, print the guesses."""
    from bipedctl.model import load_robot
    from bipedctl.outputs.run_folder import RunFolderError, check_output_file
    from bipedctl.robot.importer import EXAMPLE_ROBOTS, import_robot, portable_path

    out: Path = args.out
    if out.suffix != ".toml":
        raise RunFolderError(f"--out '{out}' is not a .toml file", "give --out NAME.toml")
    if out.exists() and not args.overwrite:
        raise RunFolderError(f"--out '{out}' exists", "pass --overwrite to replace it")
    check_output_file(out, "--out")
    if not out.parent.is_dir():
        raise RunFolderError(
            f"--out '{out}': the folder '{out.parent}' does not exist",
            f"create it first (mkdir -p {shlex.quote(str(out.parent))}), or give another --out",
        )
    imported = import_robot(
        args.robot, srdf=args.srdf, posture=args.posture, name=args.name, spec_folder=out.parent
    )
    # The header's command is run from the spec's folder: paths from there, or the package's.
    robot = (
        args.robot if args.robot in EXAMPLE_ROBOTS else portable_path(Path(args.robot), out.parent)
    )
    words = ["bipedctl", "robots", "import", robot, "--out", out.name]
    if args.srdf is not None:
        words += ["--srdf", portable_path(args.srdf, out.parent)]
    for flag in ("posture", "name"):
        if getattr(args, flag) is not None:
            words += [f"--{flag}", str(getattr(args, flag))]
    partial = out.with_name(f".{out.stem}.partial.toml")
    partial.write_text(imported.toml(" ".join(map(_shell_word, words))))
    try:
        robot = load_robot(partial)
    except BipedctlError as exc:
        partial.unlink()
        problem = exc.problem.replace(str(partial.resolve()), str(out))
        raise type(exc)(f"the imported spec does not load: {problem}", exc.fix) from exc
    except BaseException:
        partial.unlink()
        raise
    partial.replace(out)
    print(f"bipedctl robots import: {args.robot} → {out}")
    print(f"  loads as {robot!r}, {robot.model.nv} DOF, {len(robot.spec.locked_joints)} locked")
    print("  guesses to confirm (also in the file's header):")
    for guess in imported.guesses:
        print(f"    - {guess}")
    return 0
