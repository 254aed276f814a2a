"""``fesdiagram sweep``: a grid or random sample over scenario and participant fields, in
parallel (process pool or Ray), resumable, reduced to results.csv, summary.md and figures."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from fesdiagram.commands.protocol import add_batch_option


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sweep",
        help="run a study: a grid or random sample of simulated recordings over a cohort",
        description=(
            "Run every point of SWEEP.yaml (grid and/or seeded random sample over scenario and "
            "participant fields, times the cohort) as one simulated recording each, in a process "
            "pool or on a Ray cluster, and write OUT/results.csv (one row per run), "
            "OUT/summary.md and figures. Runs already done in OUT are skipped, so an interrupted "
            "sweep resumes. Logs are dropped unless --keep-logs (then OUT/logs/<run>.npz, "
            "compressed). Failed runs are listed at the end (exit code 1). See docs/studies.md."
        ),
    )
    parser.add_argument("sweep", type=Path, help="sweep file (e.g. scenarios/sweeps/cl_gains.yaml)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--jobs", type=int, default=None,
                        help="parallel processes on this machine (default: all cores); with "
                             "--ray local, the private Ray instance's CPUs")
    parser.add_argument("--ray", metavar="ADDRESS", default=None,
                        help="run on Ray: 'auto' (the running cluster), HOST:PORT of its head, "
                             "or 'local' (a private instance on this machine, --jobs CPUs); "
                             "needs the extra fesdiagram[cluster]")
    parser.add_argument("--duration-scale", type=float, default=1.0,
                        help="multiply every run's duration (e.g. 0.1 for a quick look)")
    add_batch_option(parser, "runs")
    parser.add_argument("--keep-logs", action="store_true",
                        help="keep every run's log (compressed .npz) in OUT/logs/")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from fesdiagram.errors import UserInputError
    from fesdiagram.studies.sweep import load_sweep, plan_sweep
    from fesdiagram.studies.sweep_report import write_report
    from fesdiagram.studies.sweep_run import run_points

    if args.jobs is not None and args.ray not in (None, "local"):
        raise UserInputError(
            f"--jobs: got {args.jobs} with --ray {args.ray}; a cluster's CPUs are its own "
            "(--jobs goes with the processes of this machine or with --ray local)"
        )
    start = time.perf_counter()
    spec = load_sweep(args.sweep)
    points = plan_sweep(spec, duration_scale=args.duration_scale)
    command = "fesdiagram " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    try:
        result = run_points(points, args.out, jobs=args.jobs, ray_address=args.ray,
                            keep_logs=args.keep_logs, progress=not args.quiet,
                            batch=args.batch)
    except KeyboardInterrupt:
        print(f"sweep: interrupted; finished runs in {args.out} are kept, run the same command "
              "again to resume", file=sys.stderr)
        return 130
    wall = time.perf_counter() - start  # planning (every point checked) and running
    write_report(spec, result.results, args.out, command=command, wall_s=wall,
                 duration_scale=args.duration_scale)
    print(f"sweep {spec.name}: {result.count('done')} run, {result.count('skipped')} skipped "
          f"(done before), {len(result.failed)} failed, in {wall:.1f} s; "
          f"{args.out}/results.csv, {args.out}/summary.md")
    for r in result.failed:
        print(f"FAILED {r.point.run_id} ({r.point.participant}): {r.error}", file=sys.stderr)
    return 1 if result.failed else 0
