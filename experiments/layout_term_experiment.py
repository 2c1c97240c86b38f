"""Fine-tune a shipped model with the layout term on sampled rooms, and score it as it goes.

    python experiments/layout_term_experiment.py --room bedroom --w-layout 0 100 --epochs 20
    python experiments/layout_term_experiment.py --room bedroom --w-layout 30 --soft 10

For each ``--w-layout`` value it starts again from ``data_samples/checkpoints/<room>.pt``, trains
``--epochs`` epochs on the room's training set with the shipped loss plus ``w_layout`` times
the term of :mod:`grains_lite.model.overlap` (Adam at a constant ``--lr``, batch 100, seed 1;
``--soft`` reads the one-hot blocks softly), and every ``--every`` epochs samples 1,000 rooms
(seed 12345) and scores them against the test split, as ``scripts/train_all.py`` does. It
writes nothing but the table it prints (and ``--json``); the shipped models are not touched.
``w_layout = 0`` is the control: the same fine-tuning without the term.

Measured on bedrooms (``--epochs 20``, scores at epoch 20; the shipped model before: 43.4% of
rooms with an overlap, 0.967 of objects inside, category KL 0.036, 7.03 objects per room):

| w_layout | soft | overlap | inside | supported | KL | objects |
|---|---|---|---|---|---|---|
| 0 (control) | 0 | 0.431 | 0.967 | 1.000 | 0.035 | 7.01 |
| 100 | 0 | 0.384 | 0.974 | 0.999 | 0.037 | 7.07 |
| 30 | 10 | 0.299 | 0.955 | 0.991 | 0.050 | 7.02 |

The term helps, but far from enough for the bar of at most 10%. Read by argmax, the one-hot
blocks give it no gradient, so it can only slide objects along free axes, and many collisions
come from *which* edges touch. Read softly (``--soft``), it can change those blocks and helps
more, but it moves raised objects with their groups and costs objects inside the room. Training
from scratch with the term (``python scripts/train_all.py --rooms bedroom --epochs 60 --set
w_layout=30 --out /tmp/l30``) gave at 60 epochs overlap 0.295 against 0.37 without it, with
fewer objects (5.25) and fewer rooms closed within 5 cm before snapping (96.9% against 98.8%).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import torch

from grains_lite.evaluation.metrics import evaluate
from grains_lite.lesson import DATA
from grains_lite.model.batched import batch_loss, grow_trees
from grains_lite.model.data import flatten_trees, make_batch
from grains_lite.model.overlap import check_layout_config, place_grown, room_penalties
from grains_lite.model.sample import load_model, sample_scenes
from grains_lite.model.train import TERMS, load_training_trees
from grains_lite.scenes.format import load_scenes

COLUMNS = ("overlap_scenes", "inside", "supported", "category_kl", "objects_per_scene")


def layout_loss(model, z: torch.Tensor, soft: float) -> torch.Tensor:
    """The term: the rooms' penalties (grains_lite.model.overlap.room_penalties) averaged over
    the rooms that the codes ``z`` decode to."""
    g = grow_trees(model, z)
    return room_penalties(model, place_grown(model, g, soft), z.shape[0]).sum() / z.shape[0]


def run_epoch(model, flat, optimizer, gen, batch_size: int, w_layout: float, soft: float) -> dict:
    """grains_lite.model.train.run_epoch with ``w_layout`` times the term added to the loss (the
    same random draws: the closure term's codes are those the term decodes)."""
    model.train()
    n = flat.n_trees
    perm = torch.randperm(n, generator=gen).numpy()
    names = (*TERMS, "close", "layout")
    sums = dict.fromkeys(names, 0.0)
    for lo in range(0, n, batch_size):
        ids = perm[lo : lo + batch_size]
        batch = make_batch(flat, ids)
        eps = torch.randn(len(ids), model.cfg.root_code, generator=gen)
        z_prior = torch.randn(len(ids), model.cfg.top_code, generator=gen)
        terms = batch_loss(model, batch, eps, z_prior)
        terms["layout"] = layout_loss(model, z_prior, soft)
        terms["total"] = terms["total"] + w_layout * terms["layout"]
        optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()
        optimizer.step()
        for k in names:
            sums[k] += float(terms[k].detach()) * len(ids)
    return {k: v / n for k, v in sums.items()}


def fine_tune(room: str, w_layout: float, soft: float, epochs: int, lr: float, every: int):
    """Rows (epoch, metrics) of one fine-tuning run."""
    torch.manual_seed(1)
    model = load_model(DATA / "checkpoints" / f"{room}.pt").float()
    check_layout_config(model)
    trees = load_training_trees(DATA / room / "train.jsonl", room)
    flat = flatten_trees(trees, model.labels, model.normalisation())
    test = load_scenes(DATA / room / "test.jsonl", room)
    train = load_scenes(DATA / room / "train.jsonl", room)
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(1)
    rows = []
    for epoch in range(1, epochs + 1):
        t0 = time.perf_counter()
        losses = run_epoch(model, flat, optimizer, gen, 100, w_layout, soft)
        print(f"w_layout={w_layout:g} epoch {epoch}: {losses} ({time.perf_counter() - t0:.1f} s)")
        if epoch % every == 0 or epoch == epochs:
            model.eval()
            scores = evaluate(sample_scenes(model, 1000, seed=12345), test, train)
            rows.append((epoch, {k: scores[k] for k in COLUMNS}))
            print(json.dumps({"w_layout": w_layout, "epoch": epoch, **rows[-1][1]}), flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", default="bedroom")
    p.add_argument("--w-layout", type=float, nargs="+", default=[0.0, 100.0])
    p.add_argument(
        "--soft",
        type=float,
        default=0.0,
        help="read edge classes and attachments softly (place_grown)",
    )
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--every", type=int, default=10)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", help="also write the rows here")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    table = {w: fine_tune(args.room, w, args.soft, args.epochs, args.lr, args.every)
             for w in args.w_layout}  # fmt: skip
    print("| w_layout | soft | epoch | " + " | ".join(COLUMNS) + " |")
    print("|---|---|---|" + "---|" * len(COLUMNS))
    for w, rows in table.items():
        for epoch, scores in rows:
            vals = " | ".join(f"{scores[k]:.3f}" for k in COLUMNS)
            print(f"| {w:g} | {args.soft:g} | {epoch} | {vals} |")
    if args.json:
        out = [{"w_layout": w, "soft": args.soft, "epoch": e, **s}
               for w, rows in table.items() for e, s in rows]  # fmt: skip
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
