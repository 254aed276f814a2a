"""Errors a user can fix: shown as one clear message (no traceback), exit code 2."""

from __future__ import annotations


class UserInputError(ValueError):
    """Bad input from a file or the command line.

    The message names the file, the field, the value and the allowed range, so that a person who
    knows gait but not Python can fix it.
    """
