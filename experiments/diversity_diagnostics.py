"""How much of a model's kernel diversity its collisions make: diversity of equal-size subsets.

    python experiments/diversity_diagnostics.py --room bedroom [--checkpoint PATH ...] [--guide 50]

Diversity (:func:`grains_lite.evaluation.kernel.diversity`) is one minus the mean similarity of each
generated room to its most similar *other* room of the set, so it falls as the set grows and it
rises with anything that makes rooms differ, a bed pushed into a wardrobe included: two rooms
that collide differently have different ``touch`` and ``near`` relations. For each checkpoint
(default: the shipped model of ``--room``) it draws ``-n`` rooms of seed 12345 from N(0, I) and
prints the diversity of

- all of them;
- the ``m`` rooms without an overlapping pair of floor objects
  (:func:`grains_lite.scenes.geometry.overlapping`);
- ``m`` of all of them taken at random (seeded): the same set size, collisions included;

with ``--guide STEPS`` the same for the guided codes, and last the training rooms' own at the
same set sizes (a random subset of ``-n`` and of the first model's ``m``), which is what a model
that draws rooms like its data would score. Taught alongside
``notebooks/13_why_rooms_collide.ipynb``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from grains_lite.evaluation.kernel import diversity
from grains_lite.model.sample import load_model, sample_scenes
from grains_lite.scenes.format import Scene, load_scenes
from grains_lite.scenes.geometry import overlapping

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data_samples"
EVAL_SEED = 12345  # the seed of the shipped models' eval.json
SUBSET_SEED = 0


def subsets(scenes: list[Scene], rng: np.random.Generator) -> dict:
    """Diversity of all, of the overlap-free ones, and of as many taken at random."""
    clean = [s for s in scenes if not overlapping(s)]
    picked = rng.choice(len(scenes), len(clean), replace=False)
    return {
        "n": len(scenes),
        "overlap_scenes": 1 - len(clean) / len(scenes),
        "objects_per_scene": float(np.mean([len(s.furniture) for s in scenes])),
        "diversity": diversity(scenes),
        "clean": len(clean),
        "diversity_clean": diversity(clean),
        "diversity_random_same_size": diversity([scenes[i] for i in picked]),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", default="bedroom")
    p.add_argument("--checkpoint", nargs="+", help="default: the room's shipped model")
    p.add_argument("-n", type=int, default=1000)
    p.add_argument("--guide", type=int, default=0, help="also the guided codes (steps)")
    p.add_argument("--train", help="training rooms (default: data_samples/<room>/train.jsonl)")
    p.add_argument("--device", default="cpu")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    rng = np.random.default_rng(SUBSET_SEED)
    rows = []
    for path in args.checkpoint or [DATA / "checkpoints" / f"{args.room}.pt"]:
        model = load_model(path, device=args.device)
        for guide in sorted({0, args.guide}):
            scenes = sample_scenes(model, args.n, EVAL_SEED, guide=guide)
            rows.append({"checkpoint": str(path), "guide": guide, **subsets(scenes, rng)})
            r = rows[-1]
            print(
                f"{Path(path).name} guide {guide}: overlap {r['overlap_scenes']:.3f}, "
                f"objects {r['objects_per_scene']:.2f}, diversity {r['diversity']:.3f}; "
                f"{r['clean']} without overlap {r['diversity_clean']:.3f}, "
                f"{r['clean']} at random {r['diversity_random_same_size']:.3f}",
                flush=True,
            )
    train = load_scenes(args.train or DATA / args.room / "train.jsonl", args.room)
    ref = {}
    for m in sorted({args.n, rows[0]["clean"]}):
        idx = rng.choice(len(train), min(m, len(train)), replace=False)
        ref[str(m)] = diversity([train[i] for i in idx])
        print(f"training rooms, {m} at random: diversity {ref[str(m)]:.3f}")
    print(json.dumps({"room": args.room, "models": rows, "train": ref}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
