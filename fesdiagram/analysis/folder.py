"""A folder of logs to its report: what ``fesdiagram analyze`` does, and a lab session's last step.

:func:`analyze_folder` analyses every log under a folder (``analysis/pipeline.py``) and writes
the report (``analysis/report.py``); it warns about chunk folders of runs cut short that were
never recovered, and refuses (``UserInputError``) a folder with no usable gait cycle. The
caller prints :meth:`FolderReport.lines`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fesdiagram.analysis.pipeline import AnalysisOptions, AnalysisResult, analyze
from fesdiagram.analysis.report import ReportFiles, write_report
from fesdiagram.errors import UserInputError


@dataclass(frozen=True)
class FolderReport:
    """The analysis of a folder and the report files written."""

    result: AnalysisResult
    files: ReportFiles

    def lines(self) -> list[str]:
        """What the analysis says when it is done: logs and cycles per group, skipped logs,
        where the report is."""
        result = self.result
        counts = result.cycles.counts()
        lines = [
            f"analysed {len(result.runs)} logs, {result.cycles.num_cycles} cycles "
            f"({', '.join(f'{g} {n}' for g, n in counts.items())})"
        ]
        if result.skipped_incomplete:
            lines.append(f"skipped {len(result.skipped_incomplete)} incomplete logs")
        lines.append(f"report: {self.files.index}")
        lines.append(f"summary: {self.files.summary}")
        return lines


def analyze_folder(
    folder: str | Path,
    out: str | Path,
    options: AnalysisOptions,
    *,
    warn: Callable[[str], None] | None = None,
) -> FolderReport:
    """Analyse every log under ``folder`` and write the report into ``out``.

    warn: told (``"warning: ..."``) about unrecovered chunk folders under ``folder``, before
    the analysis. Raises ``UserInputError`` when no log gives a usable gait cycle (naming the
    skipped incomplete logs and the unrecovered chunks)."""
    from fesdiagram.logs import unrecovered_chunk_dirs

    pending = unrecovered_chunk_dirs(folder)
    hint = ""
    if pending:
        hint = (
            f"{len(pending)} unrecovered chunk folder(s) (runs cut short): "
            f"{', '.join(str(p) for p in pending)}; run 'fesdiagram recover {folder}' first"
        )
        if warn is not None:
            warn(f"warning: {hint}")
    try:
        result = analyze(folder, options)
    except UserInputError as exc:
        raise UserInputError(f"{exc}; {hint}" if hint else str(exc)) from exc
    if result.cycles.num_cycles == 0:
        skipped = len(result.skipped_incomplete)
        raise UserInputError(
            f"{folder}: no usable gait cycles in {len(result.runs)} logs"
            + (f"; {skipped} incomplete (recovered) logs skipped, --include-incomplete "
               "analyses them" if skipped else "")
        )
    return FolderReport(result, write_report(result, out))
