"""The confirmation every command that drives a real stimulator asks for (not a subcommand)."""

from __future__ import annotations

import argparse

from fesdiagram.errors import UserInputError


def require_hardware_port(args: argparse.Namespace, refusal: str) -> None:
    """Refuse (``UserInputError``, exit code 2) unless ``--hardware`` confirms that a real
    stimulator is meant and ``--port`` names its serial port: no pulse leaves this machine by
    default. ``refusal``: the command's own message when ``--hardware`` is missing."""
    if not args.hardware:
        raise UserInputError(refusal)
    if not args.port:
        raise UserInputError("--port: missing; name the stimulator's serial port")
