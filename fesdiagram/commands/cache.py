"""``fesdiagram cache info|clear``: the on-disk cache of the walker's swing fits.

Every process that loads a scenario fits each participant's swing once per speed and slope
(``systems/plant/swing_calibration.py``, 0.5-2 s a fit); the fits are kept on disk
(``systems/plant/swing_fit_store.py``) so the next ``simulate``, ``protocol`` or ``sweep`` reads
them instead. ``info`` says where the cache is, how many fits it holds and their size;
``clear`` deletes them (they are made again when next needed). A fit is keyed on its inputs,
the fit's source code and the library versions, so clearing is never needed for correctness:
only to reclaim the space of fits that older code made.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "cache",
        help="where the swing-fit cache is and how big; clear it",
        description=(
            "The walker's swing fits are kept on disk so a new process need not fit again: in "
            "$FESDIAGRAM_CACHE_DIR/swing_fits/ if set, else $XDG_CACHE_HOME/fesdiagram/"
            "swing_fits/, else ~/.cache/fesdiagram/swing_fits/. FESDIAGRAM_CACHE_DIR=off turns "
            "the cache off. 'info' prints the folder, the number of fits and their size; 'clear' "
            "deletes the fits (made again when next needed)."
        ),
    )
    p.add_argument("action", choices=("info", "clear"), help="info: where and how big; "
                   "clear: delete the stored fits")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.errors import UserInputError
    from systems.plant import swing_fit_store

    state = swing_fit_store.info()
    if state.folder is None:
        print(f"swing-fit cache: off ({swing_fit_store.ENV_DIR}={swing_fit_store.OFF}); "
              "every process fits its swings")
        return 0
    if args.action == "info":
        print(f"swing-fit cache: {state.folder} ({state.chosen_by})")
        print(f"  {state.entries} fit{'s' if state.entries != 1 else ''}, "
              f"{state.size_bytes / 1000:.1f} kB")
        print(f"  '{swing_fit_store.ENV_DIR}=off' turns it off; 'fesdiagram cache clear' "
              "deletes the fits")
        return 0
    try:
        removed = swing_fit_store.clear()
    except OSError as exc:
        raise UserInputError(f"{state.folder}: cannot delete the cached fits ({exc})") from exc
    print(f"swing-fit cache: deleted {removed} fit{'s' if removed != 1 else ''} "
          f"from {state.folder}")
    return 0
