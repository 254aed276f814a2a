"""Benchmark: ScienceMode codec cost and RehaMove3Backend.apply() wall time over a pty.

Prints numbers, asserts nothing. Run: ``.venv/bin/python benchmarks/serial_backend.py``.

1. codec: encode + stream-decode of one Ml_update (4 channels, 2 points each) and of an ack;
2. apply() against ``fesdiagram fake-stimulator`` in a separate process (so the fake's thread
   does not compete for this process's GIL), over a real pseudo-terminal, at a 10 ms period:
   (a) an update every call (the command changes every step: worst case),
   (b) the command unchanged (mostly nothing written, a keep-alive every 0.5 s),
   (c) a 100 Hz trapezoid-like pattern (change on about one step in four).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from systems.hardware.rehamove3_backend import RehaMove3Backend  # noqa: E402
from systems.hardware.sciencemode_codec import (  # noqa: E402
    ChannelConfig,
    Command,
    MlUpdate,
    Point,
    ResultAck,
    StreamDecoder,
    decode_message,
    encode,
)


def percentile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def bench_codec(n: int) -> None:
    update = MlUpdate(
        tuple(ChannelConfig(c, 40.0, (Point(250, 25.0), Point(250, -25.0))) for c in range(4))
    )
    ack = ResultAck(Command.ML_UPDATE_ACK)
    decoder = StreamDecoder()
    times = []
    for k in range(n):
        t0 = time.perf_counter()
        encode(update, k % 64)
        times.append(time.perf_counter() - t0)
    print(
        f"codec Ml_update (4 ch)   encode only:   median {statistics.median(times) * 1e6:6.1f} us, "
        f"p99 {percentile(times, 0.99) * 1e6:6.1f} us"
    )
    for label, message in (("Ml_update (4 ch)", update), ("Ml_update_ack", ack)):
        times = []
        for k in range(n):
            t0 = time.perf_counter()
            wire = encode(message, k % 64)
            (packet,) = decoder.feed(wire)
            decode_message(packet)
            times.append(time.perf_counter() - t0)
        print(
            f"codec {label:18s} encode+decode: median {statistics.median(times) * 1e6:6.1f} us, "
            f"p99 {percentile(times, 0.99) * 1e6:6.1f} us  ({len(wire)} bytes)"
        )


def bench_apply(n: int, period_s: float) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "fesdiagram.cli", "fake-stimulator", "--record", "/dev/null",
         "--init-delay-s", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=REPO,
    )  # fmt: skip
    try:
        path = proc.stdout.readline().strip()
        patterns = {
            "update every call": lambda k: [150.0 + (k % 2) * 50.0, 200.0, 250.0, 300.0],
            "unchanged (keep-alive)": lambda k: [300.0, 0.0, 0.0, 0.0],
            "trapezoid-like": lambda k: [150.0 + 50.0 * ((k // 4) % 6), 0.0, 0.0, 0.0],
        }
        for label, pattern in patterns.items():
            with RehaMove3Backend(path) as backend:
                times, writes = [], 0
                next_t = time.perf_counter()
                for k in range(n):
                    pw = pattern(k)
                    t0 = time.perf_counter()
                    result = backend.apply(k * period_s, pw, [25.0] * 4)
                    times.append(time.perf_counter() - t0)
                    writes += result.wrote_at_s == result.wrote_at_s
                    if result.status:
                        print(f"  device fault: {result.status} {backend.last_error}")
                        break
                    next_t += period_s
                    time.sleep(max(0.0, next_t - time.perf_counter()))
            print(
                f"apply() {label:24s}: median {statistics.median(times) * 1e6:6.1f} us, "
                f"p99 {percentile(times, 0.99) * 1e6:6.1f} us, max {max(times) * 1e6:7.1f} us "
                f"over {len(times)} calls, {writes} writes"
            )
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--codec-n", type=int, default=20000)
    parser.add_argument("--apply-n", type=int, default=3000, help="calls per pattern")
    parser.add_argument(
        "--period-s", type=float, default=0.002, help="call period [s] (0.01 is the real rate)"
    )
    args = parser.parse_args()
    bench_codec(args.codec_n)
    bench_apply(args.apply_n, args.period_s)


if __name__ == "__main__":
    main()
