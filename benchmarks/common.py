"""Helpers shared by the benchmark scripts: the shipped data and median timings.

The scripts run as ``python benchmarks/bench_x.py``, so this folder is on ``sys.path``.
"""

from __future__ import annotations

import statistics
import time

from grains_lite.lesson import DATA
from grains_lite.scenes.format import load_scenes

# The seeds of scripts/make_data.py, for rebuilding the training sets when they are absent.
SHIPPED_SEEDS = {"bedroom": 101, "living_room": 102, "kitchen": 103, "office": 104}


def training_set(room: str, n: int):
    """The shipped training scenes of ``room`` (first ``n``), or the same ones generated."""
    for name in ("train.jsonl", "train.jsonl.gz"):
        path = DATA / room / name
        if path.exists():
            return load_scenes(path, room)[:n], str(path)
    from grains_lite.scenes.synth import generate_scenes

    return generate_scenes(room, n, SHIPPED_SEEDS[room]), f"generated (seed {SHIPPED_SEEDS[room]})"


def timed(fn, repeats: int = 3) -> tuple[float, object]:
    """Median wall time of ``repeats`` calls, and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def cpu_timed(fn, repeats: int) -> float:
    """Median CPU time of this process over ``repeats`` calls (steady on a busy machine)."""
    times = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return statistics.median(times)
