"""``fesdiagram cohort``: N virtual participants drawn from the documented population, each
checked as P01-P06 are, written as participant files for ``protocol --participants DIR`` and
sweeps."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "cohort",
        help="draw a virtual cohort: N participant files from the documented population",
        description=(
            "Draw N participants (height and mass, leg proportions, swing targets, strengths, "
            "u_thr/u_max, stride variability, the response to assistance) from the population "
            "of docs/plant.md ('A virtual cohort'), check each as the default participants are "
            "(its ranges, the simulated identification, the protocol's validation at every "
            "speed and slope; a draw that fails is drawn again and counted), and write "
            "OUT/V001.yaml ... and OUT/cohort.yaml (seed, redraws by reason, the cohort's "
            "statistics against the population's). Same N and seed: the same files, byte for "
            "byte. Run the protocol on them: fesdiagram protocol --participants OUT."
        ),
    )
    parser.add_argument("n", type=int, metavar="N", help="number of participants (1-10000)")
    parser.add_argument("--seed", type=int, required=True, help="the cohort's seed (0-2^32-1)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (new or empty)")
    parser.add_argument("--jobs", type=int, default=None,
                        help="parallel processes (default: all cores)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.studies.cohort import make_cohort

    try:
        result = make_cohort(args.n, args.seed, args.out, jobs=args.jobs,
                             progress=not args.quiet)
    except KeyboardInterrupt:
        print("cohort: interrupted; nothing written (the swing fits made are kept on disk, so "
              "the same command starts faster)", file=sys.stderr)
        return 130
    except RuntimeError as exc:
        print(f"fesdiagram cohort: {exc}", file=sys.stderr)
        return 1
    reasons = result.redraws_by_reason()
    redrawn = "; ".join(f"{count} {reason}" for reason, count in reasons.items())
    print(f"cohort: {len(result.files)} participants in {args.out} (seed {args.seed}), "
          f"{len(result.files) + len(result.redraws)} draws, {len(result.redraws)} redrawn"
          + (f" ({redrawn})" if redrawn else "") + f", in {result.wall_s:.1f} s")
    print(f"summary: {result.summary}; run them: fesdiagram protocol --participants {args.out}")
    return 0
