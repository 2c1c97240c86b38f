"""Where a shipped model loses its rooms: reconstructions against samples, part by part.

    python experiments/model_diagnostics.py --room bedroom [--checkpoint PATH] [-n 300] [--fit-prior]

For the first ``-n`` test scenes it encodes each room (mu, no noise), decodes it again and
scores the result like samples (:func:`grains_lite.evaluation.metrics.evaluate`), next to ``-n`` samples
from the prior (the model's own, and N(0, I) as well for a fitted prior). A metric that is poor on reconstructions is the autoencoder's fault (training,
capacity, loss weights); one that is fine on reconstructions but poor on samples is the
prior's (codes where the decoder has not been). It also prints the decoded room's own errors
(floor sizes, wall lengths, the ROOT's edge-pair classes and offsets), in metres, which is
what the wall closure depends on. Taught alongside ``notebooks/06_sampling.ipynb``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from grains_lite.evaluation.metrics import evaluate
from grains_lite.model.data import denormalise_rel, denormalise_size, flatten_trees
from grains_lite.model.prior import with_fitted_prior
from grains_lite.model.roles import FLOOR_ROLE, WALL_LEAF, WALL_SLOT
from grains_lite.model.sample import decode_codes, encode_scene, latent, load_model
from grains_lite.model.stepwise import sample_trees
from grains_lite.model.train import trees_of_scenes
from grains_lite.scenes.format import load_scenes
from grains_lite.structure import relpos
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.tree import NodeType, wall_leaf

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data_samples"


def root_codes(rel: np.ndarray) -> list[tuple]:
    """The discrete part of ROOT vectors (n, 4, 28): edge class, attachment and alignment of
    each of the four, as one tuple per room."""
    blocks = (relpos.EDGE_CLASS, relpos.ATTACH, relpos.ALIGN)
    return [tuple(int(r[:, b].argmax(1)[j]) for j in range(4) for b in blocks) for r in rel]


def training_root_codes(trees) -> set[tuple]:
    """Every combination of ROOT codes that some training room (its tree) has."""
    return set(root_codes(np.array([np.asarray(t.relpos) for t in trees])))


def scored(model, z: torch.Tensor, test, train, seen: set[tuple] | None = None) -> dict:
    """Decode codes, score the scenes; closure before snapping from the sampler's report.

    ``seen``: the training rooms' ROOT code combinations; the share of decoded rooms whose
    four ROOT vectors form one of them is reported. With the chain convention, a room whose
    vectors mix two combinations cannot close, however well its walls' lengths agree.
    """
    ids = [f"d{i:06d}" for i in range(len(z))]
    scenes, trees, rep = decode_codes(model, z, ids, trees=seen is not None)
    e = evaluate(scenes, test, train)
    s = rep.summary()
    keep = ("inside", "overlap_scenes", "supported", "category_kl", "objects_per_scene")
    out = {k: e[k] for k in keep}
    out["closed_within_5cm_before_snap"] = s["closed_within_5cm_before_snap"]
    out["closure_before_snap_median_m"] = s["closure_before_snap_median_m"]
    if seen is not None:
        rel = np.array([t.relpos for t in trees])  # in metres, as trees_from_samples gives
        ok = np.array([c in seen for c in root_codes(rel)])
        gaps = np.asarray(rep.closure_before_snap)
        out["root_codes_seen"] = float(ok.mean())
        out["closed_when_root_codes_seen"] = float(np.mean(gaps[ok] <= 0.05)) if ok.any() else 0.0
    return out


def root_slot(st, k: int) -> int:
    """The ROOT slot above node k of a sampled tree."""
    while st.parent[k] >= 0 and st.parent[st.parent[k]] >= 0:
        k = st.parent[k]
    return int(st.slot[k])


def room_errors(model, scenes, mus: torch.Tensor) -> dict:
    """Median and 90th-percentile errors (m) of the decoded floor, walls and ROOT vectors."""
    st = sample_trees(model, mus)
    stats = model.normalisation()
    floor, wall, offset, wrong_class = [], [], [], []
    for i, s in enumerate(scenes):
        root = build_hierarchy(s).root
        true_rel = np.asarray(root.relpos)
        got_rel = denormalise_rel(st.rel[i], stats)[:4]
        wrong_class += list(true_rel[:, 3:19].argmax(1) != got_rel[:, 3:19].argmax(1))
        offset += list(np.abs(true_rel[:, 1:3] - got_rel[:, 1:3]))
        mine = st.tree == i
        f = np.flatnonzero(mine & (st.role == FLOOR_ROLE))[0]
        got = denormalise_size(st.leaf[f, :3], stats, model.floor_label)
        floor.append(np.abs(np.asarray(root.children[0].box.size) - got))
        is_wall = (st.role == WALL_LEAF) | ((st.role == WALL_SLOT) & (st.type == NodeType.BOX))
        rows = np.flatnonzero(mine & is_wall)
        if len(rows) != 4:
            continue
        rows = rows[np.argsort([root_slot(st, k) for k in rows])]
        for c, k in zip(root.children[1:], rows, strict=True):
            true = wall_leaf(c).box.size
            got = denormalise_size(st.leaf[k, :3], stats, model.wall_label)
            wall.append(abs(true[1] - got[1]))  # the wall's length

    def q(a) -> list[float]:
        a = np.asarray(a, dtype=float)
        return [round(float(v), 4) for v in (np.median(a, 0), np.percentile(a, 90, 0))]

    return {
        "floor_front_m": q(np.asarray(floor)[:, 0]),
        "floor_side_m": q(np.asarray(floor)[:, 1]),
        "wall_length_m": q(wall),
        "root_offsets_m": q(np.asarray(offset).ravel()),
        "root_edge_class_wrong": float(np.mean(wrong_class)),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", default="bedroom")
    p.add_argument("--checkpoint", help="default: data_samples/checkpoints/<room>.pt")
    p.add_argument("-n", type=int, default=300)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--fit-prior",
        action="store_true",
        help="for a model trained with the standard prior: fit a Gaussian to its training codes "
        "first (grains_lite.model.prior) and score both",
    )
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    model = load_model(args.checkpoint or DATA / "checkpoints" / f"{args.room}.pt")
    test = load_scenes(DATA / args.room / "test.jsonl", args.room)[: args.n]
    train = load_scenes(DATA / args.room / "train.jsonl", args.room)
    train_trees = trees_of_scenes(train)
    if args.fit_prior and model.cfg.prior != "fitted":
        flat = flatten_trees(train_trees, model.labels, model.normalisation())
        model = with_fitted_prior(model, flat)
    seen = training_root_codes(train_trees)
    with torch.no_grad():
        mus = torch.stack([encode_scene(model, s) for s in test])
    out = {
        "room_type": args.room,
        "n": len(test),
        "reconstructed": scored(model, mus, test, train, seen),
        "sampled": scored(model, latent(model, len(test), args.seed), test, train, seen),
    }
    if model.cfg.prior == "fitted":  # the same noise through N(0, I), for comparison
        z = latent(model, len(test), args.seed, prior="standard")
        out["sampled_standard_prior"] = scored(model, z, test, train, seen)
    out["room_errors_of_reconstructions"] = room_errors(model, test, mus)
    for k in ("reconstructed", "sampled", "sampled_standard_prior"):
        if k not in out:
            continue
        print(f"{k:13s}", "  ".join(f"{m}={v:.3f}" for m, v in out[k].items()))
    print("room errors (median, 90%):", out["room_errors_of_reconstructions"])
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
