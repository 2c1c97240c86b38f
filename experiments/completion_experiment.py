"""Scene completion measured on held-out rooms: the latent search against a nearest-room baseline.

    python experiments/completion_experiment.py --out experiments/completion_results.json
    python experiments/completion_experiment.py --rooms bedroom -n 20 --out /tmp/c.json

For each room type it takes the first ``-n`` test rooms of ``data_samples/<room>/test.jsonl``,
keeps one to three of their floor-standing objects (how many and which: seeded) and removes the
rest, then completes each partial room ``-k`` times with the shipped model
(:func:`grains_lite.applications.completion.complete`) and with the baseline (the ``-k`` training
rooms that fit the fixed objects best, with the fixed objects pasted in,
:func:`grains_lite.applications.completion.nearest_room_baseline`). Per method and room type:

- ``fixed_exact``: completions that hold every fixed object exactly (its file line, byte for byte);
- the figures of ``evaluate`` on all completions against the test split (overlapping rooms,
  objects inside, supported, category KL), with the training split for copies;
- ``diversity_k``: 1 - the mean kernel similarity between the K completions of one partial room
  (:func:`grains_lite.evaluation.kernel.kernel_matrix`), averaged over the partial rooms;
- closeness to the removed furniture: ``label_recall`` (the removed objects whose label the
  completion adds, counted as multisets) and ``position_error_m`` (the median centre distance of
  removed and added objects of the same label, paired by the Hungarian method);
- ``seconds_per_room``: wall time per completed room (one torch thread).

A fourth row adds to the pool the codes (the encoder's means) of the :data:`RETRIEVED` training
rooms that fit the partial room best (the baseline's ranking;
:func:`grains_lite.applications.completion.retrieved_codes`): retrieval and generation together.
A third row, ``pool only``, skips the optimisation (``steps=0``: the best codes of the pool,
pasted and resolved), to show what the optimisation adds; the first row also says how often a
fixed object found a decoded partner of its label, how far that partner stood from it before
pasting, and how many objects the collision clean-up moved and removed per room.

``--messy`` takes ``-n`` real-looking rooms instead (``grains-lite synth --messy``, seed 202:
off-grid, walls cut short, small overlaps, degenerate boxes), scored against themselves; partial
rooms that ``complete`` would refuse (a kept object sticking out of the floor, or two overlapping)
are counted and left out.

``--constraints`` also completes the first partial rooms under a count constraint per room type
(:data:`CONSTRAINTS`) and reports how many partial rooms got their K rooms (a crowded partial room
may leave no space for two desks: :class:`CompletionError`), the acceptance rates, and that every
room returned satisfies the constraint.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment

from grains_lite.applications.completion import (
    RETRIEVED,
    CompletionError,
    as_partials,
    complete,
    nearest_room_baseline,
    parse_counts,
    partial_problems,
    retrieved_codes,
)
from grains_lite.atomic import atomic_write
from grains_lite.evaluation.kernel import kernel_matrix
from grains_lite.evaluation.metrics import evaluate
from grains_lite.model.sample import load_model
from grains_lite.scenes.format import Scene, load_scenes
from grains_lite.scenes.geometry import RAISED
from grains_lite.scenes.labels import FLOOR, ROOM_TYPES, WALL
from grains_lite.scenes.synth import generate_scenes

REPO = Path(__file__).resolve().parent.parent
MESSY_SEED = 202
CONSTRAINTS = {  # room type -> (--require, --forbid)
    "bedroom": ("desk,chair", "television"),
    "living_room": ("sofa,table:2", "television"),
    "kitchen": ("table,chair:2", None),
    "office": ("desk:2,chair:2", "sofa"),
}


def make_partial(scene: Scene, rng: np.random.Generator) -> tuple[Scene, list, list]:
    """A partial room: the floor, the walls and 1-3 floor-standing objects; and the kept and
    removed objects."""
    furn = scene.furniture
    standing = [i for i, o in enumerate(furn) if o.bottom <= RAISED]
    m = min(len(standing), int(rng.integers(1, 4)))
    keep = sorted(rng.choice(standing, size=m, replace=False).tolist()) if m else []
    room = [o for o in scene.objects if o.category in (FLOOR, WALL)]
    kept = [furn[i] for i in keep]
    removed = [o for i, o in enumerate(furn) if i not in keep]
    return Scene(scene.room_type, scene.id, room + kept), kept, removed


def closeness(room: Scene, kept: list, removed: list) -> tuple[float, list[float]]:
    """Label recall of the removed objects among the added ones, and the centre distances of
    removed and added objects of one label, paired by the Hungarian method."""
    fixed = {json.dumps(o.to_dict()) for o in kept}
    added = [o for o in room.furniture if json.dumps(o.to_dict()) not in fixed]
    a, r = Counter(o.category for o in added), Counter(o.category for o in removed)
    recall = sum((a & r).values()) / max(sum(r.values()), 1)
    dists = []
    for label in set(a) & set(r):
        p = [o for o in removed if o.category == label]
        q = [o for o in added if o.category == label]
        d = np.array([[math.dist(u.center[:2], v.center[:2]) for v in q] for u in p])
        i, j = linear_sum_assignment(d)
        dists += d[i, j].tolist()
    return recall, dists


def diversity(rooms: list[Scene]) -> float:
    """1 - the mean kernel similarity of distinct pairs of ``rooms``."""
    k = kernel_matrix(rooms)
    off = k[~np.eye(len(rooms), dtype=bool)]
    return float(1 - off.mean())


def score(
    method: str, groups: list[list[Scene]], cases: list, room: str, seconds: float, reference
) -> dict:
    """The figures of the module docstring for one method's completions of every partial room
    (``reference``: the held-out rooms they are scored against)."""
    flat = [s for g in groups for s in g]
    ev = evaluate(flat, reference, REPO / f"data_samples/{room}/train.jsonl")
    exact, recalls, dists = 0, [], []
    for g, (_, kept, removed) in zip(groups, cases, strict=True):
        for s in g:
            lines = {json.dumps(o.to_dict()) for o in s.objects}
            exact += all(json.dumps(o.to_dict()) in lines for o in kept)
            if removed:
                rec, d = closeness(s, kept, removed)
                recalls.append(rec)
                dists += d
    return {
        "method": method,
        "room_type": room,
        "partial_rooms": len(groups),
        "rooms": len(flat),
        "fixed_exact": exact / len(flat),
        "overlap_scenes": ev["overlap_scenes"],
        "inside": ev["inside"],
        "supported": ev["supported"],
        "category_kl": ev["category_kl"],
        "copies": ev["copies"],
        "objects_per_scene": ev["objects_per_scene"],
        "diversity_k": float(np.mean([diversity(g) for g in groups])),
        "label_recall": float(np.mean(recalls)),
        "position_error_m": float(np.median(dists)) if dists else None,
        "seconds_per_room": seconds / len(flat),
    }


def run_room(
    room: str, n: int, k: int, seed: int, constraints: int, messy: bool = False
) -> list[dict]:
    model = load_model(REPO / f"data_samples/checkpoints/{room}.pt")
    if messy:  # real-looking held-out rooms (scenes/messy.py), seed 202 as in results.md
        test = reference = generate_scenes(room, n, seed=MESSY_SEED, messy=True)
    else:  # the first n rooms of the test split, scored against all of it
        reference = load_scenes(REPO / f"data_samples/{room}/test.jsonl")
        test = reference[:n]
    train = as_partials(load_scenes(REPO / f"data_samples/{room}/train.jsonl"))
    rng = np.random.default_rng([seed, ROOM_TYPES.index(room)])
    cases = [make_partial(s, rng) for s in test]
    refused = [c for c in cases if partial_problems(c[0], room)]  # outside, overlapping
    cases = [c for c in cases if not partial_problems(c[0], room)]
    ours, pool_only, base, t_ours, t_pool, t_base = [], [], [], 0.0, 0.0, 0.0
    hybrid, t_hybrid = [], 0.0
    extra: dict[str, list] = {"partner": [], "distance": [], "moved": [], "removed": []}
    for i, (partial, _, _) in enumerate(cases):
        t0 = time.perf_counter()
        res = complete(model, partial, k, seed + i)
        ours.append(res.rooms)
        t1 = time.perf_counter()
        pool_only.append(complete(model, partial, k, seed + i, steps=0).rooms)
        t2 = time.perf_counter()
        base.append(nearest_room_baseline(partial, train, k))
        t3 = time.perf_counter()
        codes = retrieved_codes(model, partial, train, RETRIEVED)
        hybrid.append(complete(model, partial, k, seed + i, extra_codes=codes).rooms)
        t_ours, t_pool = t_ours + t1 - t0, t_pool + t2 - t1
        t_base += t3 - t2
        t_hybrid += time.perf_counter() - t3
        s = res.summary()
        extra["partner"].append(s["fixed_with_partner"])
        if s["partner_distance_median_m"] is not None:
            extra["distance"].append(s["partner_distance_median_m"])
        extra["moved"].append(s["objects_moved"] / len(res.rooms))
        extra["removed"].append(s["objects_removed"] / len(res.rooms))
        print(f"{room}: {i + 1}/{len(cases)}", file=sys.stderr, end="\r")
    rows = [
        score("latent completion", ours, cases, room, t_ours, reference),
        score("latent completion, pool only (0 steps)", pool_only, cases, room, t_pool, reference),
        score("nearest training room", base, cases, room, t_base, reference),
        score(
            f"latent completion, pool + {RETRIEVED} retrieved codes",
            hybrid,
            cases,
            room,
            t_hybrid,
            reference,
        ),
    ]
    for r in rows:
        r["partial_rooms_refused"] = len(refused)
        if messy:
            r["room_type"] += " (messy)"
    rows[0].update(
        fixed_with_decoded_partner=float(np.mean(extra["partner"])),
        partner_distance_median_m=float(np.median(extra["distance"])),
        resolve_moved_per_room=float(np.mean(extra["moved"])),
        resolve_removed_per_room=float(np.mean(extra["removed"])),
    )
    fixed = sum(len(kept) for _, kept, _ in cases) / len(cases)
    for r in rows:
        r["fixed_objects_per_room"] = fixed
    if constraints:
        require, forbid = CONSTRAINTS[room]
        counts = parse_counts(require, forbid)
        pool, fin, ok, secs, done, failed = [], [], 0, 0.0, 0, 0
        for i, (partial, _, _) in enumerate(cases[:constraints]):
            if counts.forbid & {o.category for o in partial.furniture}:
                continue  # a partial room that holds a forbidden object is refused
            try:
                res = complete(model, partial, k, seed + i, counts)
            except CompletionError:  # fewer than K finished rooms met the counts
                failed += 1
                continue
            s = res.summary()
            pool.append(s["pool_acceptance"])
            fin.append(s["finished_acceptance"])
            ok += sum(counts.satisfied([o.category for o in r.furniture]) for r in res.rooms)
            secs += res.seconds
            done += len(res.rooms)
        rows.append(
            {
                "method": "latent completion, constrained",
                "room_type": room,
                "constraints": counts.describe(),
                "partial_rooms": len(pool) + failed,
                "completed": len(pool) / max(len(pool) + failed, 1),
                "rooms": done,
                "satisfied": ok / max(done, 1),
                "pool_acceptance": float(np.mean(pool)) if pool else 0.0,
                "finished_acceptance": float(np.mean(fin)) if fin else 0.0,
                "seconds_per_room": secs / max(done, 1),
            }
        )
    return rows


def markdown(rows: list[dict]) -> str:
    cols = [
        ("room", "room_type"),
        ("method", "method"),
        ("fixed exact", "fixed_exact"),
        ("overlapping rooms", "overlap_scenes"),
        ("inside", "inside"),
        ("supported", "supported"),
        ("category KL", "category_kl"),
        ("diversity across K", "diversity_k"),
        ("label recall", "label_recall"),
        ("position error (m)", "position_error_m"),
        ("objects", "objects_per_scene"),
        ("s per room", "seconds_per_room"),
    ]
    out = ["| " + " | ".join(c for c, _ in cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        if "fixed_exact" not in r:
            continue
        cells = [
            f"{r[k]:.3f}" if isinstance(r[k], float) else str(r[k]).replace("_", " ")
            for _, k in cols
        ]
        out.append("| " + " | ".join(cells) + " |")
    cons = [r for r in rows if "satisfied" in r]
    if cons:
        out += [
            "",
            "| room | constraints | partial rooms | completed (K rooms found) | rooms | satisfied "
            "| pool acceptance | finished acceptance | s per room |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in cons:
            out.append(
                f"| {r['room_type'].replace('_', ' ')} | {r['constraints']} | "
                f"{r['partial_rooms']} | {r['completed']:.2f} | {r['rooms']} | "
                f"{r['satisfied']:.3f} | {r['pool_acceptance']:.3f} | "
                f"{r['finished_acceptance']:.3f} | {r['seconds_per_room']:.3f} |"
            )
    return "\n".join(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rooms", nargs="+", default=list(ROOM_TYPES), choices=ROOM_TYPES)
    p.add_argument("-n", type=int, default=50, help="held-out rooms per room type")
    p.add_argument("-k", type=int, default=4, help="completions per partial room")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--constraints", type=int, default=20, help="partial rooms under a count rule")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument(
        "--messy",
        action="store_true",
        help=f"held-out messy rooms (synth --messy, seed {MESSY_SEED}) instead of the test split",
    )
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    rows = []
    for room in args.rooms:
        rows += run_room(room, args.n, args.k, args.seed, args.constraints, args.messy)
    text = json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "rows": rows}, indent=1)
    atomic_write(args.out, lambda tmp: Path(tmp).write_text(text + "\n"))
    print(markdown(rows))


if __name__ == "__main__":
    main()
