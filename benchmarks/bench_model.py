"""Model speed: 10k bedrooms sampled into placed boxes, batched vs recursive speed-ups.

    python benchmarks/bench_model.py [--checkpoint data_samples/checkpoints/bedroom.pt] [--threads 2]
    python benchmarks/bench_model.py --record data_samples/checkpoints/bench.json

Targets: 10,000 bedrooms in about 5 s on 2 cores (under 3 s on one thread); batched vs
recursive at least 20x for sampling and 10x for training; a training epoch at the paper's
widths at most 2.5 ms per room. Prints medians and ratios; the last line is the JSON of
:func:`grains_lite.bench.run_bench`. ``--record FILE`` runs the whole benchmark three times on
one thread and three times on two, and writes FILE (atomically): the last one-thread run's
figures, each headline figure of the three runs under ``repeats_of_the_command``, and the same
for two threads under ``two_threads`` (the README's table quotes their ranges). Run it on an
otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from grains_lite import atomic
from grains_lite.bench import run_bench
from grains_lite.lesson import REPO

TARGETS = {"sample_10k_s": ("<=", 3.0), "sampling_speedup": (">=", 20.0),
           "training_speedup": (">=", 10.0),
           "epoch_paper_widths_ms_per_room": ("<=", 2.5)}  # fmt: skip
# the figures whose spread over the runs --record keeps
REPEATED = ("sampling_speedup", "training_speedup", "sample_10k_s", "guide_1k_s",
            "resolve_10k_s", "epoch_ms_per_room", "epoch_paper_widths_ms_per_room",
            "epoch_paper_widths_first_ms_per_room")  # fmt: skip
RUNS = 3
MACHINE = f"{os.cpu_count()} CPU cores, no GPU, otherwise idle"


def command(checkpoint: str | None, threads: int) -> str:
    line = "grains-lite bench --json"
    line += f" --checkpoint {checkpoint}" if checkpoint else ""
    return line + (f" --threads {threads}" if threads != 1 else "")


def record(checkpoint: str | None, out: Path) -> dict:
    """Three runs on one thread and three on two, as the README's table quotes them."""
    doc: dict = {}
    for threads in (1, 2):
        runs = [run_bench(checkpoint, threads=threads) for _ in range(RUNS)]
        part = {**runs[-1], "command": command(checkpoint, threads)}
        if part["checkpoint"]:  # the repository's own path, not this machine's
            part["checkpoint"] = os.path.relpath(part["checkpoint"], REPO)
        part["repeats_of_the_command"] = {k: [round(r[k], 2) for r in runs] for k in REPEATED}
        if threads == 1:
            doc = {**part, "machine": MACHINE}
        else:
            doc["two_threads"] = part
    atomic.write_text(out, json.dumps(doc, indent=1) + "\n")
    return doc


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--checkpoint")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--record", metavar="FILE", help="three runs per thread count, into FILE")
    args = p.parse_args()
    if args.record:
        res = record(args.checkpoint, Path(args.record))
    else:
        res = run_bench(args.checkpoint, repeats=args.repeats, threads=args.threads)
    for key, (op, target) in TARGETS.items():
        print(f"{key}: {res[key]:.2f} (target {op} {target})")
    print(f"epoch: {res['epoch_s']:.1f} s; peak memory {res['peak_rss_mb']:.0f} MB")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
