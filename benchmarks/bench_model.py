"""Model speed: 10k bedrooms sampled into placed boxes, batched vs recursive speed-ups.

    python benchmarks/bench_model.py [--checkpoint data_samples/checkpoints/bedroom.pt] [--threads 2]

Targets: 10,000 bedrooms in about 5 s on 2 cores; batched vs recursive at
least 20x for sampling and 10x for training. Prints medians and ratios; the last line is
the JSON of :func:`grains_lite.bench.run_bench`.
"""

from __future__ import annotations

import argparse
import json

from grains_lite.bench import run_bench

TARGETS = {"sample_10k_s": ("<=", 5.0), "sampling_speedup": (">=", 20.0),
           "training_speedup": (">=", 10.0)}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--checkpoint")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    res = run_bench(args.checkpoint, repeats=args.repeats, threads=args.threads)
    for key, (op, target) in TARGETS.items():
        print(f"{key}: {res[key]:.2f} (target {op} {target})")
    print(f"epoch: {res['epoch_s']:.1f} s; peak memory {res['peak_rss_mb']:.0f} MB")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
