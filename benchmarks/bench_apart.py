"""What reading the groups' vectors apart costs: sampling with and without ``GrainsConfig.apart``.

    python benchmarks/bench_apart.py [--checkpoint PATH ...] [-n 1000] [--rounds 5] [--threads 1]

For each checkpoint (default: the four shipped models) it samples the same ``n`` codes without
and with the rule, in turns (which goes first alternates), and prints the medians of ``rounds``
pairs and their ratio. With ``on_floor`` in the checkpoint's config (or ``--on-floor``) both sample
with that rule too.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
from functools import partial
from pathlib import Path

import torch
from common import timed

from grains_lite.lesson import DATA
from grains_lite.model.sample import load_model, sample_scenes

SEED = 12345


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    shipped = [
        DATA / "checkpoints" / f"{r}.pt" for r in ("bedroom", "living_room", "kitchen", "office")
    ]
    p.add_argument("--checkpoint", nargs="+", type=Path, default=shipped)
    p.add_argument("-n", type=int, default=1000)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument(
        "--on-floor", action="store_true", help="both with on_floor (wall_gap neighbour)"
    )
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    print(f"{args.n} rooms, seed {SEED}, {args.threads} thread(s), medians of {args.rounds} pairs")
    for path in args.checkpoint:
        model = load_model(path)
        if args.on_floor:
            model.cfg = dataclasses.replace(model.cfg, on_floor=True)
        plain = dataclasses.replace(model.cfg, apart=False)
        ruled = dataclasses.replace(model.cfg, apart=True)
        sample_scenes(model, 50, SEED)  # warm-up
        times = {False: [], True: []}
        for r in range(args.rounds):
            for flag in (False, True) if r % 2 == 0 else (True, False):
                model.cfg = ruled if flag else plain
                times[flag].append(timed(partial(sample_scenes, model, args.n, SEED), 1)[0])
        ratios = [b / a for a, b in zip(times[False], times[True], strict=True)]
        a, b = statistics.median(times[False]), statistics.median(times[True])
        print(
            f"{path}: without {a:.2f} s, with {b:.2f} s ({(b - a) / args.n * 1e3:.2f} ms per room "
            f"more), ratio {statistics.median(ratios):.2f} (range {min(ratios):.2f}-{max(ratios):.2f})"
        )


if __name__ == "__main__":
    main()
