"""Why decoded rooms collide: the discrete and the continuous parts of the decoded positions.

    python experiments/overlap_diagnostics.py --room bedroom [--checkpoint PATH] [-n 500]
    python experiments/overlap_diagnostics.py --room bedroom --pairs -n 1000 [--guide 50]

For the first ``-n`` test rooms it encodes each room (mu, no noise) and decodes it along its own
tree (teacher forcing: the true node types, so only the decoded numbers differ; an occupancy
model's ROOT reads the room's own maps; ``--split train`` takes the training rooms), then builds
the room five times (:func:`grains_lite.structure.reconstruct.reconstruct`), each time taking some parts
of every relative position and leaf from the decoder and the rest from the true tree:

- ``decoded``: everything decoded (sizes, angle codes, offsets, one-hot blocks);
- ``true blocks``: the decoded numbers, but the true one-hot blocks (edge pairs, attachment,
  alignment): what is left is the error of the continuous outputs;
- ``true numbers``: the decoded one-hot blocks, but the true angle codes and offsets: what is
  left is the error of the discrete choices;
- ``true positions``: every 28-D vector true, the decoded sizes;
- ``true``: the room itself (0 by construction of the data).

Labels are always the true ones, so that only geometry differs. It prints, for each, the
fraction of rooms whose floor-standing objects overlap (:func:`grains_lite.evaluation.metrics.overlapping`)
and the fraction of objects inside the floor, and how often each one-hot block is decoded wrong.
Taught alongside ``notebooks/11_beyond_the_paper.ipynb``, section 4.

Measured on the shipped models (``-n 500``): fraction of rooms with an overlap, and how often a
decoded one-hot block is wrong:

| room | decoded | true blocks | true numbers | true positions | edge pair | attachment | alignment |
|---|---|---|---|---|---|---|---|
| bedroom | 0.204 | 0.158 | 0.182 | 0.062 | 8.9% | 2.1% | 5.4% |
| living_room | 0.284 | 0.250 | 0.296 | 0.060 | 13.1% | 2.6% | 9.5% |
| kitchen | 0.268 | 0.220 | 0.246 | 0.150 | 14.3% | 3.0% | 9.9% |
| office | 0.160 | 0.130 | 0.174 | 0.036 | 10.1% | 1.5% | 10.7% |

So the autoencoder already collides in 16-28% of the rooms it reconstructs (samples: 35-46%),
and no single part is to blame. Correcting only the discrete choices, or only the numbers,
removes a few points; correcting both leaves the size errors (4-15%).

``--pairs`` asks the other question, on sampled rooms: ``-n`` codes of seed 12345 (``--guide
STEPS`` guides them first, :mod:`grains_lite.model.guide`) decoded, built, and every pair of
floor objects that :func:`grains_lite.evaluation.metrics.overlapping` counts tallied by the node that
relates the two (their lowest common ancestor). ROOT means two different wall groups (and
:func:`grains_lite.evaluation.collision_pairs.root_pair_walls` says whether those stand against
neighbouring walls or opposite ones):

| room (``-n 1000``) | pairs | ROOT | COOC | SURROUND | most frequent |
|---|---|---|---|---|---|
| bedroom | 691 | 66% | 34% | 0% | bed/chair 133, bed/stand 65 |
| living_room | 689 | 65% | 32% | 2% | sofa/table 119, chair/sofa 78 |
| kitchen | 831 | 91% | 7% | 1% | kitchen_cabinet/kitchen_cabinet 337 |
| office | 601 | 92% | 7% | 0% | chair/workplace 103, chair/chair 79 |

Most collisions are between groups that the ROOT decoder decodes from separate codes; with
``--guide 50`` the bedrooms keep 35 such pairs of 691.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from grains_lite.evaluation.collision_pairs import (
    colliding_pairs,
    only_in_corners,
    root_pair_kinds,
    within_group_kinds,
)
from grains_lite.evaluation.metrics import overlapping
from grains_lite.model import losses
from grains_lite.model.data import MIN_SIZE, denormalise_rel, denormalise_size, prepare_trees
from grains_lite.model.encode import decode_children, encode_tree, tree_maps
from grains_lite.model.network import pick_offsets
from grains_lite.model.occupancy import needs_occupancy
from grains_lite.model.sample import load_model, place_trees, sample_scenes
from grains_lite.scenes.format import Box, load_scenes
from grains_lite.scenes.geometry import inside_room
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.tree import Node, NodeType

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data_samples"
BLOCKS = dict(zip(("edge pair", "attachment", "alignment"), losses.BLOCKS, strict=True))
NUMBERS = losses.NUMBERS  # the angle code and the two offsets
MODES = ("decoded", "true blocks", "true numbers", "true positions", "true")
EVAL_SEED = 12345  # the seed of the shipped models' eval.json


def decode_along(
    model, node: Node, code: torch.Tensor, out: dict, maps=None, slot: int = 0
) -> None:
    """Decoded sizes (leaves) and 28-D vectors (internal nodes) along the true tree, in metres,
    keyed by ``id(node)``; a node's vectors twice, with the offsets of the decoded and of the
    true edge pairs (the same unless ``rel_offsets="per_class"``). ``maps``, ``slot``: the
    tree's occupancy maps and the node's slot under the ROOT (models that read them)."""
    stats = model.normalisation()
    if node.is_leaf:
        label = model.labels.index(node.box.category)
        raw = model.box_dec(code)[0].detach().numpy().astype(np.float64)
        out[id(node)] = np.maximum(denormalise_size(raw[:3], stats, [label])[0], MIN_SIZE)
        return
    if node.type == NodeType.ROOT and needs_occupancy(model.cfg):
        maps = tree_maps(model, node, code)  # teacher forcing: the room's own maps
    codes, rel = decode_children(model, node, code, maps, slot)
    true = torch.as_tensor(np.asarray(node.relpos, dtype=np.float32))[None]
    out[id(node)] = tuple(  # offsets per edge pair: the decoded pairs', then the true pairs'
        denormalise_rel(v[0].detach().numpy().astype(np.float64), stats)
        for v in (pick_offsets(model.cfg, rel), pick_offsets(model.cfg, rel, true))
    )
    for k, (child, c) in enumerate(zip(node.children, codes, strict=True)):
        decode_along(model, child, c, out, maps, k)


def mixed(node: Node, decoded: dict, mode: str, wrong: dict) -> Node:
    """A copy of the true tree with the parts that ``mode`` takes from the decoder."""
    new = copy.copy(node)
    if node.is_leaf:
        if mode not in ("true",):
            b = node.box
            new.box = Box(b.category, b.center, tuple(float(v) for v in decoded[id(node)]), b.yaw)
        return new
    true = np.asarray(node.relpos, dtype=float)
    vec = true.copy()
    dec, dec_true_pairs = decoded[id(node)]
    if mode == "decoded":
        vec = dec.copy()
    elif mode == "true blocks":  # with per-class offsets: those of the true edge pairs
        vec[:, NUMBERS] = dec_true_pairs[:, NUMBERS]
    elif mode == "true numbers":
        vec = dec.copy()
        vec[:, NUMBERS] = true[:, NUMBERS]
    if mode == "decoded":
        for name, sl in BLOCKS.items():
            wrong[name][0] += int((dec[:, sl].argmax(1) != true[:, sl].argmax(1)).sum())
            wrong[name][1] += len(true)
    new.relpos = vec
    new.children = [mixed(c, decoded, mode, wrong) for c in node.children]
    return new


def pairs_report(model, room: str, n: int, guide: int) -> dict:
    """Sampled rooms' colliding pairs, by the node that relates them, and what the vectors of
    those within one group say."""
    sampled, trees, _ = sample_scenes(model, n, EVAL_SEED, with_report=True, guide=guide)
    scenes = place_trees(model, trees, [s.id for s in sampled])  # walls as decoded
    pairs = [p for t, s in zip(trees, scenes, strict=True) for p in colliding_pairs(t, room, s)]
    kinds = within_group_kinds(trees, room, scenes)
    walls = root_pair_kinds(trees, room, scenes)
    by_node = Counter(p.node for p in pairs)
    by_cats = Counter((p.label_a, p.label_b) for p in pairs)
    total = max(len(pairs), 1)
    print(f"{room}, {n} sampled rooms (seed {EVAL_SEED}, guide {guide}): {len(pairs)} pairs")
    for node, k in by_node.most_common():
        print(f"  related through {node:9s} {k:5d} ({k / total:.0%})")
    print("  most frequent:", ", ".join(f"{a}/{b} {k}" for (a, b), k in by_cats.most_common(6)))
    print("  within a group, the vector that placed the two:", dict(kinds.most_common()))
    print("  between wall groups, where the two groups stand:", dict(walls.most_common()))
    corners = sum(only_in_corners(t, room, s) for t, s in zip(trees, scenes, strict=True))
    print(f"  rooms that collide only in corners: {corners} of {n}")
    return {
        "room": room,
        "rooms": n,
        "guide": guide,
        "pairs": len(pairs),
        "by_node": dict(by_node),
        "by_categories": {f"{a}/{b}": k for (a, b), k in by_cats.most_common(10)},
        "within_group_vectors": dict(kinds),
        "root_pair_walls": dict(walls),
        "rooms_only_in_corners": corners,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", default="bedroom")
    p.add_argument("--checkpoint")
    p.add_argument("-n", type=int, default=500)
    p.add_argument(
        "--pairs", action="store_true", help="sampled rooms' colliding pairs, by relating node"
    )
    p.add_argument("--guide", type=int, default=0, help="with --pairs: guided sampling steps")
    p.add_argument("--split", default="test", choices=("test", "train"), help="the rooms decoded")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    model = load_model(args.checkpoint or DATA / "checkpoints" / f"{args.room}.pt")
    if args.pairs:
        print(json.dumps(pairs_report(model, args.room, args.n, args.guide)))
        return 0
    scenes = load_scenes(DATA / args.room / f"{args.split}.jsonl", args.room)[: args.n]
    wrong = {k: [0, 0] for k in BLOCKS}
    rooms = {m: [] for m in MODES}
    with torch.no_grad():
        for s in scenes:
            (tree,) = prepare_trees([build_hierarchy(s).root], model.cfg)
            mu, _ = model.sampler(encode_tree(model, tree))
            decoded: dict = {}
            decode_along(model, tree, mu, decoded)
            for mode in MODES:  # placed as sampling places (a wall_gap model's groups slid)
                rooms[mode].append(
                    place_trees(model, [mixed(tree, decoded, mode, wrong)], [s.id])[0]
                )
    result = {"room": args.room, "split": args.split, "rooms": len(scenes)}
    print(f"{args.room}, {len(scenes)} {args.split} rooms decoded from mu along their own trees")
    print(f"{'':16s}{'overlap':>10s}{'inside':>10s}")
    for mode, built in rooms.items():
        ov = float(np.mean([overlapping(r) for r in built]))
        ins = np.concatenate([inside_room(r, tol=0.01) for r in built])
        result[mode] = {"overlap_scenes": ov, "inside": float(ins.mean())}
        print(f"{mode:16s}{ov:10.3f}{ins.mean():10.3f}")
    for name, (bad, total) in wrong.items():
        result[f"wrong_{name.replace(' ', '_')}"] = bad / max(total, 1)
        print(f"decoded {name} wrong in {bad} of {total} vectors ({bad / max(total, 1):.1%})")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
