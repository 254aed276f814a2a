"""Wall time of the whole protocol, batched and unbatched, and its per-recording overhead.

For each variant in this one run, from the command line exactly as a user runs it
(``python -m fesdiagram.cli protocol --jobs J --quiet``, start-up included): this checkout with
``--batch 1`` (each recording alone, the unbatched protocol), this checkout batched (its default
``--batch``, or each of ``--batch N ...``), and with ``--base DIR`` a checkout of the code
before a change (its own default):

1. **per-recording overhead**: the protocol at ``--overhead-scale`` of its length (default
   0.001: 0.06-0.18 s simulated per recording, so the simulation itself is negligible): its wall
   time, and that wall time x jobs / recordings = the core-seconds each recording costs besides
   simulating (start-up, validation and swing fits, scenario load, diagram build, log save);
2. **the full protocol** (``--duration-scale``, default 1: the default cohort's 6 participants x
   18 recordings = 15 120 simulated seconds): its wall time and simulated seconds per wall
   second;
3. the ratio of each figure to ``--batch 1``'s, and whether every log of each variant is
   identical to ``--batch 1``'s (every key, bit for bit; NaN equal to NaN).

Usage: ``python benchmarks/protocol.py [--batch 18 36] [--base /tmp/base] [--jobs 2]
[--participants P01 P02 | --participants DIR/*.yaml] [--duration-scale 1]
[--overhead-scale 0.001] [--no-full] [--no-unbatched] [--ray local]``
(a base: ``git worktree add /tmp/base <commit>``). Each version first runs one short
simulation so that its compiled kernels are in numba's cache (the first import after a checkout
compiles them, about 20 s). The target (issue 27) is the full protocol in <= 30 s wall with
``--jobs 2``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[1]


def _cli(code: Path, args: list[str], cwd: Path) -> float:
    """Run ``python -m fesdiagram.cli ARGS`` with ``code`` first on the path; wall time [s].

    ``FESDIAGRAM_CACHE_DIR`` points at ``cwd``'s ``fit_cache`` folder (new for each code
    version): the swing-fit store starts empty, so the first protocol run (the overhead run)
    fits every swing as on a fresh machine, and the full run finds them stored, as any later
    protocol or sweep on the same machine does. Code older than the store ignores it."""
    env = dict(os.environ, PYTHONPATH=str(code), FESDIAGRAM_CACHE_DIR=str(cwd / "fit_cache"))
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fesdiagram.cli", *args], cwd=cwd, env=env,
                   check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def _protocol(
    code: Path, out: Path, scale: float, batch: int | None, args: argparse.Namespace
) -> tuple[float, int]:
    """(wall s, recordings) of one protocol run of ``code`` into ``out`` (``batch`` None: the
    code's default; a base older than ``--batch`` has no such flag)."""
    command = ["protocol", "--jobs", str(args.jobs), "--duration-scale", repr(scale),
               "--out", str(out), "--quiet"]
    if batch is not None:
        command += ["--batch", str(batch)]
    if args.ray:
        command += ["--ray", args.ray]
    if args.participants:
        command += ["--participants", *args.participants]
    wall = _cli(code, command, out.parent)
    return wall, len(list(out.glob("*/*.npz")))


ENVIRONMENT_KEYS: frozenset[str] = frozenset({"software_versions"})
"""Keys that record where a log was written, not what the run computed: left out of the
comparison (a base older than the key lacks it; two stacks name different versions)."""


def _same_logs(a: Path, b: Path) -> tuple[int, int, list[str]]:
    """(identical logs, logs, first differences) between two protocol output folders: every key
    but :data:`ENVIRONMENT_KEYS`, bit for bit."""
    names = sorted(p.relative_to(a) for p in a.glob("*/*.npz"))
    same, notes = 0, []
    for name in names:
        other = b / name
        if not other.is_file():
            notes.append(f"{name}: missing in {b}")
            continue
        with np.load(a / name) as x, np.load(other) as y:
            keys_x, keys_y = set(x.files) - ENVIRONMENT_KEYS, set(y.files) - ENVIRONMENT_KEYS
            diff = sorted(keys_x ^ keys_y)
            for key in sorted(keys_x & keys_y):
                u, v = x[key], y[key]
                equal = (u.shape == v.shape and u.dtype == v.dtype and (
                    np.array_equal(u, v, equal_nan=True) if u.dtype.kind in "fc"
                    else np.array_equal(u, v)))
                if not equal:
                    diff.append(key)
        if diff:
            notes.append(f"{name}: {', '.join(diff[:5])}")
        else:
            same += 1
    return same, len(names), notes


def measure(code: Path, tmp: Path, label: str, batch: int | None,
            args: argparse.Namespace) -> dict[str, float]:
    """The figures of one variant; its logs are left in ``tmp/label/{overhead,full}``."""
    work = tmp / label
    work.mkdir()
    _cli(code, ["simulate", "--duration-scale", "0.01", "--out", str(work / "warm")], work)
    (work / "fit_cache").mkdir(exist_ok=True)
    for entry in (work / "fit_cache").rglob("*.npz"):  # the warm-up's one fit: start empty
        entry.unlink()
    wall0, runs = _protocol(code, work / "overhead", args.overhead_scale, batch, args)
    figures = {"overhead_wall_s": wall0, "runs": runs,
               "overhead_per_run_s": wall0 * args.jobs / max(runs, 1)}
    print(f"{label}: {runs} recordings at {args.overhead_scale:g} of their length in "
          f"{wall0:.1f} s wall = {figures['overhead_per_run_s']:.2f} core-s per recording "
          f"(load {os.getloadavg()[0]:.1f})", flush=True)
    if not args.no_full:
        wall, runs = _protocol(code, work / "full", args.duration_scale, batch, args)
        figures["full_wall_s"] = wall
        print(f"{label}: full protocol, {runs} recordings x {args.duration_scale:g} of their "
              f"length in {wall:.1f} s wall with --jobs {args.jobs} (swing fits stored by the "
              f"overhead run; load {os.getloadavg()[0]:.1f})", flush=True)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, help="a checkout of the code before the change")
    parser.add_argument("--batch", type=int, nargs="+", default=[None],
                        help="batched variants of this checkout (default: its default --batch)")
    parser.add_argument("--no-unbatched", action="store_true",
                        help="leave out this checkout's --batch 1 (the reference otherwise)")
    parser.add_argument("--jobs", type=int, default=2, help="protocol processes (default 2)")
    parser.add_argument("--ray", help="run the protocol on Ray (e.g. local) instead of the pool")
    parser.add_argument("--participants", nargs="+", help="default: the whole cohort")
    parser.add_argument("--duration-scale", type=float, default=1.0,
                        help="the full run's length (default 1: full length)")
    parser.add_argument("--overhead-scale", type=float, default=0.001,
                        help="the overhead run's length (default 0.001)")
    parser.add_argument("--no-full", action="store_true", help="only the overhead run")
    args = parser.parse_args()

    variants: list[tuple[str, Path, int | None]] = []
    if not args.no_unbatched:
        variants.append(("batch_1", HERE, 1))
    variants += [(f"batch_{b or 'default'}", HERE, b) for b in args.batch]
    if args.base:
        variants.append(("base", args.base.resolve(), None))
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        figures = {label: measure(code, tmp, label, batch, args)
                   for label, code, batch in variants}
        reference = variants[0][0]
        kind = "overhead" if args.no_full else "full"
        for label, _, _ in variants[1:]:
            ref, this = figures[reference], figures[label]
            print(f"{label}: per-recording overhead {this['overhead_per_run_s']:.2f} core-s "
                  f"({reference} / this = "
                  f"{ref['overhead_per_run_s'] / this['overhead_per_run_s']:.2f})")
            if not args.no_full:
                simulated = (15120.0 * args.duration_scale if not args.participants
                             else float("nan"))
                print(f"{label}: full protocol wall {this['full_wall_s']:.1f} s ({reference} "
                      f"{ref['full_wall_s']:.1f} s: {reference} / this = "
                      f"{ref['full_wall_s'] / this['full_wall_s']:.2f}); "
                      f"{simulated / this['full_wall_s']:.0f} simulated s per wall s")
            same, total, notes = _same_logs(tmp / label / kind, tmp / reference / kind)
            print(f"{label}: logs identical to {reference}'s: {same} of {total}")
            for note in notes[:10]:
                print(f"  differs: {note}")


if __name__ == "__main__":
    main()
