"""The ``fesdiagram`` command line: ``fesdiagram --help`` lists the subcommands."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from fesdiagram import __version__
from fesdiagram.errors import UserInputError

# Subcommand modules in fesdiagram/commands/, in the order --help lists them.
COMMANDS: tuple[str, ...] = (
    "simulate",
    "protocol",
    "cohort",
    "sweep",
    "validate",
    "conditions",
    "diagram",
    "plot",
    "view",
    "export",
    "analyze",
    "recover",
    "replay",
    "run",
    "session",
    "fake_stimulator",
    "identify",
    "calibrate",
    "sim_lab",
    "fault_campaign",
    "cache",
)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand (each module imports only argparse at the
    top, so ``--help`` stays fast)."""
    parser = argparse.ArgumentParser(
        prog="fesdiagram",
        description=(
            "Assist-as-needed functional electrical stimulation for foot drop, run as a Drake "
            "block diagram: simulate the paper's protocol, replay recordings, drive hardware, "
            "and analyse the logs."
        ),
    )
    parser.add_argument("--version", action="version", version=f"fesdiagram {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"fesdiagram.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the process exit code (2 for input a user can fix)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except UserInputError as exc:
        print(f"fesdiagram {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
