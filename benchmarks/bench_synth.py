"""Speed of the synthetic scene generator: median scenes per second per room type (one core).

Target (issue 2): at least 200 scenes per second per core, each scene checked against the
geometry contract. Run: ``python benchmarks/bench_synth.py [--n 400] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

from grains_lite.labels import ROOM_TYPES
from grains_lite.synth import generate_scenes

TARGET = 200.0  # scenes per second per core


def bench(room: str, n: int, repeats: int) -> float:
    """Median scenes per second over ``repeats`` runs of ``n`` scenes (different seeds)."""
    rates = []
    for r in range(repeats):
        t = time.perf_counter()
        generate_scenes(room, n, seed=1000 + r)
        rates.append(n / (time.perf_counter() - t))
    return statistics.median(rates)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=400)
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args()
    print(f"{'room type':12s} {'scenes/s':>9s} {'x target':>9s}")
    for room in ROOM_TYPES:
        rate = bench(room, a.n, a.repeats)
        print(f"{room:12s} {rate:9.0f} {rate / TARGET:9.2f}")


if __name__ == "__main__":
    main()
