"""A prior made of guided codes: how far do the clean codes of guided sampling reach?

    python experiments/guided_prior_experiment.py [--room bedroom] [--codes 3000]

Guided sampling (:mod:`grains_lite.model.guide`) finds, for most prior codes, a nearby code whose
room keeps its floor objects apart. If those clean codes filled regions of the code space, a
prior built from them (a mixture: a guided code picked at random, plus Gaussian noise of scale
``sigma``) would draw clean rooms without any guidance at sampling time. This script guides
``--codes`` prior codes (seed 777), then draws 1,000 codes of seed 12345 from that mixture for a
few ``sigma`` and scores their rooms against the test split (and the kernel's diversity, with the
share of rooms that are near-duplicates of another generated room).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from grains_lite.evaluation.kernel import nearest
from grains_lite.evaluation.metrics import evaluate
from grains_lite.model.guide import guide_codes
from grains_lite.model.prior import draw
from grains_lite.model.sample import decode_codes, load_model
from grains_lite.scenes.format import load_scenes

DATA = Path(__file__).resolve().parent.parent / "data_samples"
SIGMAS = (0.0, 0.2, 0.4, 0.7)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", default="bedroom")
    p.add_argument("--codes", type=int, default=3000)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    model = load_model(DATA / "checkpoints" / f"{args.room}.pt")
    test = load_scenes(DATA / args.room / "test.jsonl")
    train = load_scenes(DATA / args.room / "train.jsonl")
    guided, info = guide_codes(model, draw(model, args.codes, 777, "standard"), progress=True)
    print(f"{args.codes} codes guided: clean rooms {info.summary()['clean_after']:.3f}")
    gen = torch.Generator().manual_seed(12345)
    print(
        "| sigma | overlapping rooms | inside | closed 5 cm | category KL | diversity | near-duplicates |"
    )
    print("|---|---|---|---|---|---|---|")
    for sigma in SIGMAS:
        pick = torch.randint(0, len(guided), (1000,), generator=gen)
        z = guided[pick] + sigma * torch.randn(1000, guided.shape[1], generator=gen)
        rooms, _, report = decode_codes(model, z, [f"g{i}" for i in range(1000)])
        q = evaluate(rooms, test, train)
        closed = float(np.mean(np.array(report.closure_before_snap) <= 0.05))
        nn = nearest(rooms, train, max_train=1000).summary()
        print(
            f"| {sigma} | {q['overlap_scenes']:.3f} | {q['inside']:.3f} | {closed:.3f} | "
            f"{q['category_kl']:.3f} | {nn['diversity_mean']:.3f} | "
            f"{nn['near_duplicates_within_generated']:.3f} |"
        )


if __name__ == "__main__":
    main()
