"""Speed of the synthetic scene generator: median scenes per second per room type (one core).

Target: at least 200 scenes per second per core, each scene checked against the
geometry contract. Run: ``python benchmarks/bench_synth.py [--n 400] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

from grains_lite.scenes.labels import ROOM_TYPES
from grains_lite.scenes.synth import generate_scenes

TARGET = 200.0  # scenes per second per core


def bench(room: str, n: int, repeats: int) -> tuple[float, float]:
    """Median scenes per second over ``repeats`` runs of ``n`` scenes (different seeds), by
    wall-clock time and by this process's CPU time (the per-core figure, which stays fair
    when other jobs share the machine)."""
    wall, cpu = [], []
    for r in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        generate_scenes(room, n, seed=1000 + r)
        wall.append(n / (time.perf_counter() - t))
        cpu.append(n / (time.process_time() - c))
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=400)
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args()
    print(f"{'room type':12s} {'wall /s':>9s} {'CPU /s':>9s} {'CPU x target':>13s}")
    for room in ROOM_TYPES:
        wall, cpu = bench(room, a.n, a.repeats)
        print(f"{room:12s} {wall:9.0f} {cpu:9.0f} {cpu / TARGET:13.2f}")


if __name__ == "__main__":
    main()
