"""Gaps of the other sign: how much of the collisions a decoded gap that contradicts its edge pair
explains, in sampled rooms and in the training rooms.

    python experiments/gap_sign_experiment.py --room bedroom [--checkpoint PATH ...] [-n 1000]

An edge-pair class 0 (rmin - tmax) puts the target before its reference on that axis and class 3
(rmax - tmin) after it, when the gap has the sign the pair implies (:data:`SEPARATING` of
:mod:`grains_lite.evaluation.collision_pairs`); with the other sign the target reaches into the
reference's extent on that axis. The closest edge pair of the paper's vector (Section 4.2) has
the other sign wherever two boxes overlap on one axis by less than every other pair's gap, so
the training rooms have such gaps too, legitimately (a night stand reaching past the bed's head
on one axis, beside it on the other).

The script counts, per node type, how many separating-class gaps have the other sign (by more
than 1 mm) in the training rooms' vectors and in the vectors decoded from ``-n`` codes of seed
12345, then samples the same codes again with those gaps set to zero (the target touching its
reference instead of reaching into it): first in COOC vectors only, then in every node type,
last with every wall group also held within its wall's length (:func:`keep_in_span`; the
training rooms' wall groups are, all but a few). It prints the rooms with overlapping floor
objects, the objects inside, the walls closed within 5 cm before snapping and the colliding
pairs by the node that relates them; ``--score`` scores the rooms drawn with every rule as
``root_decoder_experiment.py`` scores a variant. Rules applied at sampling time on models
trained without them: they bound what such constraints could buy, and are not shipped. The
script carries on the analysis of ``notebooks/13_why_rooms_collide.ipynb`` (colliding pairs by
the node that relates them); the figures are in ``experiments/results.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

from grains_lite.evaluation.collision_pairs import SEPARATING, only_in_corners, pairs_by_node
from grains_lite.evaluation.metrics import CLOSED_TOL, INSIDE_TOL, overlapping
from grains_lite.model import sample
from grains_lite.model.config import SHIPPED_EVAL_SEED
from grains_lite.model.data import denormalise_rel, normalise_rel
from grains_lite.model.sample import load_model, sample_scenes
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.geometry import inside_room
from grains_lite.structure import relpos
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.tree import Node, NodeType

ROOT = Path(__file__).resolve().parent.parent
WRONG_TOL = 1e-3  # m: a gap this far on the other side of zero counts as the other sign
TRAIN_ROOMS = 2000
EVERY = frozenset(NodeType) - {NodeType.BOX}  # every internal node type


def against_pair(cls: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """Whether each gap (metres) has the other sign than its separating class implies."""
    out = np.zeros(np.shape(gap), dtype=bool)
    for c, sign in SEPARATING.items():
        out |= (cls == c) & (sign * gap < -WRONG_TOL)
    return out


def vectors_of(node: Node) -> Iterable[tuple[NodeType, np.ndarray]]:
    """(node type, 28-D vector in metres) of every internal node of a tree."""
    if node.relpos is not None:
        for vec in node.relpos:
            yield node.type, vec
    for child in node.children:
        yield from vectors_of(child)


def sign_counts(pairs: Iterable[tuple[NodeType, np.ndarray]]) -> dict[str, list[int]]:
    """Node type -> [separating-class gaps of the other sign, separating-class gaps]."""
    out: dict[str, list[int]] = {}
    for typ, vec in pairs:
        cls = int(np.argmax(vec[relpos.EDGE_CLASS]))
        axes = np.array([cls % 4, cls // 4])
        sep = np.isin(axes, list(SEPARATING))
        wrong = against_pair(axes, vec[relpos.OFFSETS])
        row = out.setdefault(typ.name, [0, 0])
        row[0] += int(wrong.sum())
        row[1] += int(sep.sum())
    return out


def _zero_metres(model, st, wrong: np.ndarray) -> None:
    """Set the two offsets of ``st.rel`` (network units) where ``wrong`` (..., 2) to zero
    metres, in place."""
    zero = normalise_rel(np.zeros(relpos.DIM), model.normalisation())[relpos.OFFSETS]
    st.rel[..., relpos.OFFSETS] = np.where(wrong, zero, st.rel[..., relpos.OFFSETS])


def keep_signs(model, st, types: set[NodeType]) -> None:
    """Set the gaps of ``st.rel`` of nodes of ``types`` that contradict their separating edge
    pair to zero metres, in place."""
    cls = st.rel[..., relpos.EDGE_CLASS].argmax(-1)
    axes = np.stack([cls % 4, cls // 4], -1)
    metres = denormalise_rel(st.rel, model.normalisation())[..., relpos.OFFSETS]
    rows = np.isin(st.type, [int(t) for t in types])[:, None, None]
    _zero_metres(model, st, rows & against_pair(axes, metres))


def keep_in_span(model, st) -> None:
    """Hold every wall group within its wall's length, in place: on the wall's side axis
    (axis 2 of a WALL vector, the wall the reference) an edge pair that aligns the group with
    the wall's low end (class 1) must not put it before that end, one that aligns it with the
    high end (class 2) not past it; such a gap is set to zero metres."""
    cls = st.rel[..., relpos.EDGE_CLASS].argmax(-1) // 4
    side = denormalise_rel(st.rel, model.normalisation())[..., 2]
    wall = (st.type == int(NodeType.WALL))[:, None]
    beyond = wall & (((cls == 1) & (side > WRONG_TOL)) | ((cls == 2) & (side < -WRONG_TOL)))
    _zero_metres(model, st, np.stack([np.zeros_like(beyond), beyond], -1))


@contextmanager
def rules(types: set[NodeType], span: bool) -> Iterator[None]:
    """Within the block, every sampling of ``grains_lite.model.sample`` keeps the gaps of
    ``types`` to their sign and, with ``span``, the wall groups within their walls."""
    draw = sample.sample_trees

    def trees_kept(m, z):
        st = draw(m, z)
        keep_signs(m, st, types)
        if span:
            keep_in_span(m, st)
        return st

    sample.sample_trees = trees_kept
    try:
        yield
    finally:
        sample.sample_trees = draw


def sampled(model, room: str, n: int, types: set[NodeType], span: bool = False) -> dict:
    """Score ``n`` rooms of seed ``SHIPPED_EVAL_SEED`` with the gaps of ``types`` kept to their
    sign (``span``: and the wall groups within their walls' lengths)."""
    with rules(types, span):
        scenes, trees, report = sample_scenes(model, n, SHIPPED_EVAL_SEED, with_report=True)
    inside = np.concatenate([inside_room(s, tol=INSIDE_TOL) for s in scenes])
    return {
        "kept to their sign": sorted(t.name for t in types) or "none",
        "wall groups within their walls": span,
        "overlap_scenes": float(np.mean([overlapping(s) for s in scenes])),
        "inside": float(inside.mean()),
        "closed_within_5cm_before_snap": float(
            np.mean(np.array(report.closure_before_snap) <= CLOSED_TOL)
        ),
        "pairs_by_node": dict(pairs_by_node(trees, room, scenes)),
        "overlap_but_corners": float(
            np.mean(
                [
                    overlapping(s) and not only_in_corners(t, room, s)
                    for t, s in zip(trees, scenes, strict=True)
                ]
            )
        ),
        "other_sign": sign_counts(v for t in trees for v in vectors_of(t)),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--room", default="bedroom")
    p.add_argument("--checkpoint", nargs="+", help="default: the shipped model of the room")
    p.add_argument("--train", help="default: data_samples/<room>/train.jsonl")
    p.add_argument("-n", type=int, default=1000)
    p.add_argument("--test", help="default: data_samples/<room>/test.jsonl")
    score_help = "also score the rooms of every rule as root_decoder_experiment.py (VARIANT.pt)"
    p.add_argument("--score", action="store_true", help=score_help)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, help="also write the results as JSON here")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    train = args.train or ROOT / "data_samples" / args.room / "train.jsonl"
    test = args.test or ROOT / "data_samples" / args.room / "test.jsonl"
    rooms = load_scenes(train)[:TRAIN_ROOMS]
    data = sign_counts(v for s in rooms for v in vectors_of(build_hierarchy(s).root))
    result = {"room": args.room, "training_rooms": {"rooms": len(rooms), "other_sign": data}}
    print(f"{args.room}: training rooms ({len(rooms)}), gaps of the other sign:", data)
    checkpoints = args.checkpoint or [
        str(ROOT / "data_samples" / "checkpoints" / f"{args.room}.pt")
    ]
    result["models"] = []
    for ck in checkpoints:
        model = load_model(ck)
        rows = []
        for types, span in (
            (set(), False),
            ({NodeType.COOC}, False),
            (set(EVERY), False),
            (set(EVERY), True),
        ):
            row = sampled(model, args.room, args.n, types, span)
            rows.append(row)
            print(
                f"{Path(ck).name}: kept {row['kept to their sign']}, in span {span}: overlap "
                f"{row['overlap_scenes']:.3f} ({row['overlap_but_corners']:.3f} but corners), inside {row['inside']:.3f}, closed "
                f"{row['closed_within_5cm_before_snap']:.3f}, pairs {row['pairs_by_node']}, "
                f"other sign {row['other_sign']}",
                flush=True,
            )
        entry = {"checkpoint": ck, "rows": rows}
        if args.score:  # the full scoring of root_decoder_experiment.py, with every rule on
            import root_decoder_experiment as rde

            name = Path(ck).name.removesuffix(".pt").removesuffix(".full")
            with rules(set(EVERY), True):
                entry["scored"] = rde.score_variant(
                    args.room, name, Path(ck).parent, args.threads, Path(train), Path(test)
                )
            sc = entry["scored"]
            figures = ", ".join(
                f"{k} {v['value']:.3f}{'' if v['pass'] else ' (missed)'}"
                for k, v in rde.targets_of(sc).items()
            )
            print(
                f"{name} with every rule: {figures}, diversity {sc['kernel']['diversity_mean']:.3f}"
            )
        result["models"].append(entry)
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
