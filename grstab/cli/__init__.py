"""The ``grstab`` command line: one module per subcommand, each with ``register(subparsers)``.

A subcommand module's ``register`` adds its parser and sets ``func`` (``args -> int`` exit code)
as the parser default. Errors meant for the user are raised as :class:`CliError` (or the core's
ValueError subclasses) and printed as one line, never as a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

# One BLAS thread unless the user says otherwise (before numpy is first imported): the analyses run
# many small LAPACK calls, which a threaded OpenBLAS on a busy machine slows down many times over
# (see bench/machine.py).
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

SUBCOMMAND_MODULES = [
    "floquet", "lift_check", "map", "lce", "mu",
    "analyze_bag", "plot", "bag", "fleet", "monte_carlo",
]


class CliError(Exception):
    """A user-facing error: printed as ``grstab: <message>`` with exit code 2."""


def version() -> str:
    """The installed grstab version (the distribution's metadata: pip or colcon)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as distribution_version

    try:
        return distribution_version("grstab")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    from .common import ArgumentParser  # one-line usage errors, for every subcommand's parser too

    parser = ArgumentParser(prog="grstab", description="Ground-resonance stability analysis.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser.add_argument("--version", action="version", version=f"grstab {version()}")
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(f"grstab.cli.{name}").register(subparsers)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)  # usage errors: CliError (common.ArgumentParser.error)
        return int(args.func(args) or 0)
    except SystemExit as exc:  # --help, --version (or an abbreviation, `--v`): printed; usage errors are CliError
        return int(exc.code or 0)
    except BrokenPipeError:  # `grstab ... | head`: the reader left; nothing to report
        sys.stderr.close()
        return 0
    except (CliError, ValueError, OSError) as exc:
        print(f"grstab: {exc}", file=sys.stderr)
        return 2
    except MemoryError:  # the size checks (common.check_budget) should have refused it before
        print("grstab: out of memory: the computation needs more memory than this machine has free "
              "(make it smaller, e.g. fewer points or sub-intervals)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
