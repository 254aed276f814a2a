"""A large cohort's protocol: wall time and memory on the process pool and on a local Ray instance.

1. The cohort: ``fesdiagram cohort N --seed S --out DIR --jobs J`` (the virtual cohort,
   ``docs/plant.md``), timed (every draw checked: its identification and its swing fitted at
   both speeds and three slopes), or an existing folder (``--cohort DIR``).
2. ``fesdiagram protocol --participants DIR/*.yaml --jobs J`` from the command line, twice per
   executor (the process pool, then with ``--ray`` a local Ray instance of J CPUs): at
   ``--overhead-scale`` of every recording's length (the simulation negligible: the start-up,
   validation with every swing fitted, builds and log saves), then at ``--duration-scale``
   (the swing fits stored by the first run). While each runs, the resident memory of the whole
   process tree (the protocol, its workers, Ray's processes) is sampled every 0.5 s.
3. The full-length estimate: ``wall(scale) = fixed + scale * simulation`` from the two runs
   (``fixed`` the overhead run's wall), so ``full = fixed + (wall - fixed) / scale``; and what K
   nodes of J cores would take, from the measured simulation cost per recording.

Usage: ``python benchmarks/cohort.py [--participants 100] [--seed 1] [--jobs 2]
[--duration-scale 0.1] [--overhead-scale 0.001] [--batch N] [--no-ray] [--keep DIR]
[--cohort DIR]``.
Target (issue 27): the 100-participant protocol (1 800 recordings, 324 000 simulated s) in
<= 10 min on two cores, Ray within 10 % of the pool, all of it within 8 GiB.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

SIMULATED_S_PER_PARTICIPANT = 3240.0
"""18 recordings: 6 x 60 s FES OFF, 6 x 180 s FD, 6 x 180 s OL + CL."""


def make_cohort(count: int, seed: int, jobs: int, out: Path) -> float:
    """``fesdiagram cohort COUNT --seed SEED --jobs JOBS --out OUT``; its wall time [s]."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fesdiagram.cli", "cohort", str(count), "--seed",
                    str(seed), "--jobs", str(jobs), "--out", str(out), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def _tree_rss_mb(root: int) -> float:
    """Resident memory [MB] of ``root`` and all its descendants (``/proc``)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, float] = {}
    page = os.sysconf("SC_PAGE_SIZE")
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            parent = int(stat.rsplit(")", 1)[1].split()[1])
            rss[int(entry.name)] = int((entry / "statm").read_text().split()[1]) * page / 1e6
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(parent, []).append(int(entry.name))
    total, todo = 0.0, [root]
    while todo:
        pid = todo.pop()
        total += rss.get(pid, 0.0)
        todo += children.get(pid, [])
    return total


def protocol(participants: list[Path], out: Path, scale: float, args: argparse.Namespace,
             ray: bool) -> tuple[float, float]:
    """(wall s, peak memory of the process tree MB) of one protocol run."""
    command = [sys.executable, "-m", "fesdiagram.cli", "protocol", "--jobs", str(args.jobs),
               "--duration-scale", repr(scale), "--out", str(out), "--quiet",
               "--participants", *map(str, participants)]
    if args.batch is not None:
        command += ["--batch", str(args.batch)]
    if ray:
        command += ["--ray", "local"]
    env = dict(os.environ)
    if not args.stored_fits:  # a fresh swing-fit store: the overhead run fits every swing
        env["FESDIAGRAM_CACHE_DIR"] = str(out.parent / "fit_cache")
    peak = [0.0]
    start = time.perf_counter()
    process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL)

    def sample() -> None:
        while process.poll() is None:
            peak[0] = max(peak[0], _tree_rss_mb(process.pid))
            time.sleep(0.5)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    code = process.wait()
    wall = time.perf_counter() - start
    sampler.join()
    if code != 0:
        raise SystemExit(f"protocol exited with {code}: {' '.join(command[:12])} ...")
    return wall, peak[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--participants", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--duration-scale", type=float, default=0.1)
    parser.add_argument("--overhead-scale", type=float, default=0.001)
    parser.add_argument("--batch", type=int, default=None, help="default: the protocol's")
    parser.add_argument("--no-ray", action="store_true", help="the process pool only")
    parser.add_argument("--keep", type=Path, help="work in this folder (kept) instead of a temp")
    parser.add_argument("--stored-fits", action="store_true",
                        help="use this machine's swing-fit store (where 'fesdiagram cohort' "
                             "left its fits) instead of a fresh one per executor")
    parser.add_argument("--cohort", type=Path,
                        help="an existing cohort folder (default: make one with --participants "
                             "and --seed)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        work = args.keep or Path(folder)
        cohort = args.cohort
        if cohort is None:
            cohort = work / "cohort"
            made = make_cohort(args.participants, args.seed, args.jobs, cohort)
            kind = (f"fesdiagram cohort {args.participants} --seed {args.seed} --jobs "
                    f"{args.jobs}: {made:.1f} s wall")
        else:
            kind = f"from {cohort}"
        people = sorted(p for p in cohort.glob("*.yaml") if p.name != "cohort.yaml")
        recordings = 18 * len(people)
        print(f"cohort: {len(people)} participants ({kind}), {recordings} recordings, "
              f"{SIMULATED_S_PER_PARTICIPANT * len(people):.0f} simulated s at full length; "
              f"load {os.getloadavg()[0]:.1f}", flush=True)
        for name, ray in (("pool", False), ("ray", True))[: 1 if args.no_ray else 2]:
            run = work / name
            fixed, mem0 = protocol(people, run / "overhead", args.overhead_scale, args, ray)
            fits = "swing fits stored" if args.stored_fits else "every swing fitted"
            print(f"{name}: at {args.overhead_scale:g} of the length ({fits}): "
                  f"{fixed:.1f} s wall, peak memory {mem0 / 1024:.2f} GiB", flush=True)
            wall, mem = protocol(people, run / "scaled", args.duration_scale, args, ray)
            simulation = (wall - fixed) / args.duration_scale
            full = fixed + simulation
            per_recording = simulation * args.jobs / recordings
            print(f"{name}: at {args.duration_scale:g} of the length: {wall:.1f} s wall "
                  f"({len(list((run / 'scaled').glob('*/*.npz')))} logs), peak memory "
                  f"{mem / 1024:.2f} GiB; full length estimated {full:.0f} s = "
                  f"{full / 60:.1f} min ({fixed:.0f} s fixed + {simulation:.0f} s simulating, "
                  f"{per_recording:.2f} core-s per recording); K nodes of {args.jobs} cores: "
                  f"about {fixed:.0f} + {simulation:.0f} / K s; load {os.getloadavg()[0]:.1f}",
                  flush=True)


if __name__ == "__main__":
    main()
