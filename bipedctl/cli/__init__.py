"""The ``bipedctl`` command: argparse subcommands, each a thin call into the library."""

from bipedctl.cli.main import main

__all__ = ["main"]
