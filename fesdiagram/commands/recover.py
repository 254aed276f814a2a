"""``fesdiagram recover DIR``: turn the 1 s chunks of a run cut short into its log.

A real-time run writes its log as chunks into ``<run>.partial/`` (``fesdiagram/logs/write.py``,
``LogWriter``) and merges them at its end. A crash, a kill or a power cut leaves the chunks; this
command merges them into ``<run>.npz`` with ``complete=False`` (so ``fesdiagram analyze`` skips
it unless ``--include-incomplete``), losing at most the last second.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "recover",
        help="turn the chunks of a crashed or killed run into its log",
        description=(
            "Merge the 1 s chunks a real-time run left in <run>.partial/ (a crash, a kill, a "
            "power cut) into <run>.npz, flagged complete=False: at most the last second is lost. "
            "DIR is one <run>.partial/ folder, or a folder (a session) searched recursively for "
            "chunk folders that have no log yet. The chunks are kept unless --remove-chunks."
        ),
    )
    p.add_argument("folder", metavar="DIR", help="a <run>.partial/ folder or a folder of runs")
    p.add_argument(
        "--remove-chunks",
        action="store_true",
        help="delete each chunk folder once its log is written and reads back",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram import logs
    from fesdiagram.errors import UserInputError

    folder = Path(args.folder)
    if not folder.is_dir():
        raise UserInputError(f"{folder}: no such folder")
    if folder.name.endswith(logs.PARTIAL_SUFFIX):
        pending = [folder]
    else:
        pending = logs.unrecovered_chunk_dirs(folder)
    if not pending:
        print(f"{folder}: no unrecovered chunk folders (nothing to do)")
        return 0
    for chunk_dir in pending:
        out = logs.recover(chunk_dir)
        log = logs.load(out)
        span = float(log.t[-1] - log.t[0]) if log.num_samples else 0.0
        state = "complete" if log.complete else "incomplete (complete=False)"
        print(f"recovered {out}: {log.num_samples} samples, {span:.2f} s, {state}")
        if args.remove_chunks:
            shutil.rmtree(chunk_dir)
            print(f"  removed {chunk_dir}")
    print("analyse recovered runs with 'fesdiagram analyze DIR --include-incomplete'")
    return 0
