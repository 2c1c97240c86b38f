"""Guidance distilled into the decoder: prior codes taught to decode to the rooms guidance finds.

    python experiments/distill_experiment.py --room bedroom --start CKPT.full.pt --out DIR
        [--codes 3000] [--epochs 60] [--weight 1.0] [--lr 3e-4]

Guided sampling (:mod:`grains_lite.model.guide`) moves each prior code until its room keeps its
floor objects apart, at about 80 times the cost of sampling, and leaves the decoder as it was.
Here its work is distilled into the decoder instead:

1. ``--codes`` codes z ~ N(0, I) (seed 777, not the evaluation's 12345) are guided
   (``GUIDE_STEPS``); the rooms of the guided codes are decoded, snapped, and turned into
   hierarchies by the builder of lesson 03;
2. the model of ``--start`` (a full-precision checkpoint of the shipped recipe) trains on for
   ``--epochs`` epochs, each batch of training rooms with its usual loss, plus ``--weight`` times
   the reconstruction terms (teacher forcing, no encoder, no KL) of decoding one batch of the
   guided rooms from their *original* codes z;
3. the result is scored as the shipped models are: 1,000 rooms of seed 12345 against the test
   split, drawn and guided, with the real-versus-generated classifier and the kernel's diversity.

So a draw from the prior is asked to decode to the room that guidance would have found for it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import torch

from grains_lite.atomic import atomic_write
from grains_lite.evaluation.metrics import evaluate
from grains_lite.evaluation.report import make_report
from grains_lite.model.batched import batch_loss, decode_terms
from grains_lite.model.checkpoint import model_from_checkpoint, read_checkpoint, save_checkpoint
from grains_lite.model.config import SHIPPED_EVAL_SAMPLES, SHIPPED_EVAL_SEED
from grains_lite.model.data import flatten_trees, make_batch
from grains_lite.model.guide import GUIDE_STEPS, guide_codes
from grains_lite.model.prior import draw
from grains_lite.model.sample import decode_codes, sample_scenes
from grains_lite.model.train import load_training_trees, make_optimizer
from grains_lite.scenes.format import load_scenes
from grains_lite.structure.hierarchy import build_hierarchy

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data_samples"
DISTILL_SEED = 777
BATCH = 100
FINAL_LR = 1e-5


def targets(model, n: int, seed: int):
    """Prior codes, and the hierarchies of the rooms their guided codes decode to."""
    z = draw(model, n, seed, "standard")
    zg, guidance = guide_codes(model, z, steps=GUIDE_STEPS, progress=True)
    scenes, _, _ = decode_codes(model, zg, [f"d{i}" for i in range(n)])
    keep, trees = [], []
    for i, s in enumerate(scenes):
        try:
            trees.append(build_hierarchy(s, convention=model.cfg.root_convention).root)
            keep.append(i)
        except Exception:  # a decoded room the builder cannot read: left out (counted)
            pass
    return z[keep], trees, guidance.summary(), n - len(keep)


def fine_tune(model, train_trees, z_d, d_trees, epochs: int, weight: float, lr0: float, seed: int):
    """The usual loss on the training rooms, plus ``weight`` x the decoding terms of the guided
    rooms from their original codes; Adam, cosine decay from ``lr0``; returns the log."""
    cfg = model.cfg
    flat = flatten_trees(train_trees, model.labels, model.normalisation())
    flat_d = flatten_trees(d_trees, model.labels, model.normalisation())
    opt = make_optimizer(model)
    gen = torch.Generator().manual_seed(seed)
    log = []
    from tqdm.auto import tqdm

    for epoch in tqdm(range(epochs), desc="distilling", unit="epoch"):
        t = epoch / max(epochs - 1, 1)
        lr = FINAL_LR + 0.5 * (lr0 - FINAL_LR) * (1 + math.cos(math.pi * t))
        for g in opt.param_groups:
            g["lr"] = lr
        model.train()
        perm = torch.randperm(flat.n_trees, generator=gen).numpy()
        perm_d = torch.randperm(flat_d.n_trees, generator=gen).numpy()
        sums = {"total": 0.0, "distill": 0.0}
        nb = 0
        for b, lo in enumerate(range(0, flat.n_trees, BATCH)):
            ids = perm[lo : lo + BATCH]
            eps = torch.randn(len(ids), cfg.root_code, generator=gen)
            z_prior = torch.randn(len(ids), cfg.top_code, generator=gen) if cfg.w_close else None
            terms = batch_loss(model, make_batch(flat, ids), eps, z_prior)
            dl = (b * BATCH) % flat_d.n_trees
            ids_d = perm_d[dl : dl + BATCH]
            d = decode_terms(model, make_batch(flat_d, ids_d), z_d[ids_d])
            dist = (
                cfg.w_leaf * d["leaf"] + cfg.w_relpos * d["relpos"] + cfg.w_class * d["class"]
            ) / len(ids_d)
            loss = terms["total"] + weight * dist
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sums["total"] += float(terms["total"])
            sums["distill"] += float(dist)
            nb += 1
        log.append({"epoch": epoch + 1, "lr": lr, **{k: v / nb for k, v in sums.items()}})
    model.eval()
    return log


def score(model, room: str, out: Path, name: str) -> dict:
    test = load_scenes(DATA / room / "test.jsonl", room)
    train = load_scenes(DATA / room / "train.jsonl", room)
    res = {}
    for mode, steps in (("drawn", 0), ("guided", GUIDE_STEPS)):
        t0 = time.perf_counter()
        scenes, _, rep = sample_scenes(
            model, SHIPPED_EVAL_SAMPLES, SHIPPED_EVAL_SEED, with_report=True, guide=steps
        )
        secs = time.perf_counter() - t0
        m = evaluate(scenes, test, train)
        m.update(
            {k: v for k, v in rep.summary().items() if k in ("closed_within_5cm_before_snap",)}
        )
        report = make_report(scenes, test, train, out / f"{name}_{mode}_report", figures=False)
        res[mode] = {
            "metrics": m,
            "real_vs_fake": report["real_vs_fake"]["accuracy_mean"],
            "diversity": report["kernel"]["diversity_mean"],
            "novelty": report["kernel"]["novelty_mean"],
            "seconds": round(secs, 2),
        }
    return res


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", default="bedroom")
    p.add_argument("--start", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--codes", type=int, default=3000)
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--weight", type=float, default=1.0)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--score-start", action="store_true", help="also score the starting model")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    model = model_from_checkpoint(args.start, read_checkpoint(args.start)).eval()
    result = {"args": {k: str(v) for k, v in vars(args).items()}}
    if args.score_start:
        result["start"] = score(model, args.room, args.out, "start")
    t0 = time.perf_counter()
    z_d, d_trees, guidance, dropped = targets(model, args.codes, DISTILL_SEED)
    result["targets"] = {
        "guidance": guidance,
        "dropped": dropped,
        "seconds": time.perf_counter() - t0,
    }
    train_trees = load_training_trees(
        DATA / args.room / "train.jsonl", args.room, model.cfg.root_convention
    )
    t0 = time.perf_counter()
    result["log"] = fine_tune(
        model, train_trees, z_d, d_trees, args.epochs, args.weight, args.lr, args.seed
    )
    result["train_seconds"] = time.perf_counter() - t0
    save_checkpoint(args.out / f"{args.room}.full.pt", model)
    result["distilled"] = score(model, args.room, args.out, "distilled")
    text = json.dumps(result, indent=1)
    atomic_write(args.out / "result.json", lambda tmp: Path(tmp).write_text(text + "\n"))
    for k in ("start", "distilled"):
        if k in result:
            for mode, r in result[k].items():
                m = r["metrics"]
                print(
                    f"{k:9s} {mode:6s} overlap {m['overlap_scenes']:.3f} inside {m['inside']:.3f} "
                    f"closed {m['closed_within_5cm_before_snap']:.3f} KL {m['category_kl']:.3f} "
                    f"copies {m['copies']:.3f} realfake {r['real_vs_fake']:.3f} div {r['diversity']:.3f} "
                    f"objects {m['objects_per_scene']:.2f}",
                    file=sys.stdout,
                )


if __name__ == "__main__":
    main()
