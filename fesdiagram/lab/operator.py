"""The operator at the console, as the lab procedures meet them: report lines and questions.

A lab procedure (``fesdiagram/lab/``) prints nothing and reads nothing itself: it takes a
:class:`Console` and says what happens through it, so the commands decide where the lines go
(the results on stdout, reports and warnings on stderr) and a script or a test can answer the
questions. ``ask`` is None when every question is answered yes already (``--yes``).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass


def _print(text: str) -> None:
    print(text, flush=True)


def _print_err(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Console:
    """How a lab procedure talks to the operator.

    say: a progress or result line (the commands: stdout). note: a report, a banner or a
    warning (the commands: stderr). ask: a question; returns the line typed, or None at the end
    of input or Ctrl-C (None as a whole: no questions, the operator said yes to everything).
    """

    say: Callable[[str], None] = _print
    note: Callable[[str], None] = _print_err
    ask: Callable[[str], str | None] | None = None

    def without_questions(self) -> Console:
        """The same console answering yes to every question (``--yes``)."""
        return Console(self.say, self.note, None)


def ask_stdin(text: str) -> str | None:
    """``input(text)``; None at the end of input or on Ctrl-C."""
    try:
        return input(text)
    except (EOFError, KeyboardInterrupt):
        return None
