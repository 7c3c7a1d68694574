"""Check: every shipped HZD gait is written again, byte for byte, by the command it records.

Run in CI (too slow for the test suite: one full design per gait, about a minute each)::

    python benchmarks/check_shipped_gaits.py [ROBOT ...]

For each shipped gait (``bipedctl/hzd/gaits/*.toml``, or the robots named), the
``[design] command`` of the file is run as ``bipedctl`` would run it, in a
temporary folder, and the file it writes is compared with the shipped one. A gait
that differs is summarised (SLSQP iterations, cost, max |Δα|). Exit status 1 if
any gait is missing its command or differs, else 0.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import shlex
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from bipedctl.cli.main import main as bipedctl_main
from bipedctl.hzd.hzd_gait import load_gait, shipped_gaits


def regenerate(command: str, folder: Path) -> Path:
    """Run ``command`` (a ``bipedctl hzd design`` line) in ``folder``; the file it wrote."""
    argv = shlex.split(command)
    if argv[:3] != ["bipedctl", "hzd", "design"] or "--out" not in argv:
        raise SystemExit(f"not a `bipedctl hzd design ... --out FILE` command: {command}")
    here = Path.cwd()
    os.chdir(folder)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            status = bipedctl_main(argv[1:])
    finally:
        os.chdir(here)
    if status != 0:
        raise SystemExit(f"`{command}` failed with status {status}")
    return folder / argv[argv.index("--out") + 1]


def difference(shipped: Path, again: Path) -> str:
    """What differs between two gait files: iterations, cost and the largest |Δα|."""
    first, second = load_gait(shipped), load_gait(again)
    alpha = np.abs(first.constraints.bezier.alpha - second.constraints.bezier.alpha).max()
    return (f"iterations {first.design.get('iterations')} → {second.design.get('iterations')},"
            f" cost {first.design.get('torque_cost')} → {second.design.get('torque_cost')},"
            f" max |Δα| {alpha:.3g} rad")  # fmt: skip


def main() -> int:
    """Regenerate the shipped gaits asked for and compare them with the files; 1 if any differ."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", help="shipped gaits to check (default: all)")
    args = parser.parse_args()
    shipped = shipped_gaits()
    failures = 0
    for robot in args.robots or sorted(shipped):
        path = shipped[robot]
        command = tomllib.loads(path.read_text(encoding="utf-8")).get("design", {}).get("command")
        if command is None:
            print(f"{robot}: {path} records no [design] command")
            failures += 1
            continue
        start = time.perf_counter()
        with tempfile.TemporaryDirectory() as folder:
            again = regenerate(command, Path(folder))
            same = again.read_bytes() == path.read_bytes()
            verdict = "byte for byte equal" if same else f"DIFFERS: {difference(path, again)}"
        print(f"{robot}: `{command}`: {verdict} ({time.perf_counter() - start:.0f} s)")
        failures += not same
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
