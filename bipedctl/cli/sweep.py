"""``bipedctl sweep``: run, resume or report a robustness study.

The library is imported on first use, inside each command, so that ``bipedctl --help``
and the other subcommands start without it.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from bipedctl.interrupts import exit_code, interruption


def add_sweep_parser(sub: Any) -> None:
    """Register ``bipedctl sweep`` on the command line's subparsers."""
    sweep = sub.add_parser("sweep", help="run a robustness study on Dask (docs/sweeps.md)")
    sweep.add_argument("sweep", nargs="?", help="shipped sweep name or sweep TOML path")
    sweep.add_argument("--out", type=Path, help="results folder (default: runs/sweep-<name>)")
    sweep.add_argument("--samples", type=int, help="override the number of draws")
    sweep.add_argument("--workers", type=int, help="local worker processes (default: cores)")
    sweep.add_argument("--scheduler", help="address of a running Dask scheduler, e.g."
                       " tcp://10.0.0.5:8786 (default: a local cluster)")  # fmt: skip
    sweep.add_argument("--overwrite", action="store_true",
                       help="delete results of another sweep in --out")  # fmt: skip
    sweep.add_argument("--report", type=Path, metavar="DIR",
                       help="only rebuild summary.md and figures/ of a results folder")  # fmt: skip
    sweep.add_argument("--map", help="the two parameters of the success maps, e.g. a,b")
    sweep.set_defaults(func=sweep_command)


def sweep_command(args: argparse.Namespace) -> int:
    """Run or resume the sweep, then write its summary; or only the summary (``--report``)."""
    with _printed_warnings():
        return _sweep(args)


@contextmanager
def _printed_warnings() -> Iterator[None]:
    """Print a SweepWarning as one ``bipedctl: warning:`` line (not Python's source line)."""
    from bipedctl.sweeps import SweepWarning

    with warnings.catch_warnings():
        default = warnings.showwarning

        def show(message: Any, category: type[Warning], *where: Any, **options: Any) -> None:
            if issubclass(category, SweepWarning):
                print(f"bipedctl: warning: {message}", file=sys.stderr, flush=True)
            else:
                default(message, category, *where, **options)

        warnings.showwarning = show
        warnings.simplefilter("always", SweepWarning)
        yield


def _sweep(args: argparse.Namespace) -> int:
    from bipedctl.sweeps import SweepError, load_sweep, report_sweep, shipped_sweeps
    from bipedctl.sweeps.runner import execute, plan_sweep
    from bipedctl.sweeps.store import ResultStore
    from bipedctl.sweeps.sweep_report import (
        check_map,
        error_summary,
        rate_text,
        success_rates,
        write_report,
    )

    map_over = _pair(args.map)
    if args.report is not None:
        path = report_sweep(args.report, map_over)
        print(path.read_text().split("\n\n", 2)[2].split("\n\n", 1)[0])
        print(f"wrote {path} and {path.parent / 'figures'}")
        return 0
    if args.sweep is None:
        print("shipped sweeps: " + ", ".join(shipped_sweeps()))
        print("usage: bipedctl sweep SWEEP [--out DIR] [--samples N] [--workers N]"
              " [--scheduler ADDRESS] | bipedctl sweep --report DIR")  # fmt: skip
        return 2
    spec = load_sweep(args.sweep)
    check_map(spec, map_over)
    if args.samples is not None:
        spec = spec.with_samples(args.samples)
    if args.workers is not None and args.workers < 1:
        raise SweepError(f"--workers {args.workers}", "give at least 1 worker process")
    out = args.out or Path("runs") / f"sweep-{spec.name}"
    plan = plan_sweep(spec, out, overwrite=args.overwrite)
    if not plan.tasks:
        print(f"bipedctl sweep: '{spec.name}': all {spec.planned_runs} runs are stored in {out};"
              " nothing left to run", flush=True)  # fmt: skip
    else:
        where = args.scheduler or f"a local cluster ({args.workers or 'one per core'} workers)"
        stored = f" ({plan.stored} stored already)" if plan.stored else ""
        print(f"bipedctl sweep: '{spec.name}', {len(plan.tasks)} runs{stored} on {where} →"
              f" {out}", flush=True)  # fmt: skip
        try:
            execute(spec, out, scheduler=args.scheduler, workers=args.workers,
                    progress=sys.stderr.isatty(), plan=plan)  # fmt: skip
        except KeyboardInterrupt:
            print(f"\nbipedctl sweep: interrupted ({interruption()}); the finished runs are"
                  f" stored in {out}. Run the same command again to resume.",
                  file=sys.stderr)  # fmt: skip
            return exit_code()
    table = ResultStore(out, spec).table()
    write_report(table, spec, out, map_over)
    for row in success_rates(table, spec):
        if "," in row["group"]:
            continue
        apart = f"  errors {row['errors']}" if row["errors"] else ""
        print(
            f"  {row['group']:12s} success {row['success']:5d}/{row['results']:<5d}"
            f" {rate_text(row)}{apart}"
        )
    print(f"wrote {out / 'summary.md'}, {out / 'figures'}, {out / 'runs'}")
    errors = error_summary(table)
    if errors is not None:
        print(f"bipedctl sweep: {errors}\n  fix: remove the cause, then run the same command"
              " again: it retries the runs that ended in an error", file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _pair(text: str | None) -> tuple[str, str] | None:
    from bipedctl.sweeps import SweepError

    if text is None:
        return None
    names = [name.strip() for name in text.split(",")]
    if len(names) != 2 or not all(names):
        raise SweepError(f"--map {text!r}", "give two parameter names, e.g. --map a,b")
    return names[0], names[1]
