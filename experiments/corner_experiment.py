"""The collisions between wall groups: which corners, how deep, and whether the maps are read.

    python experiments/corner_experiment.py --room kitchen --checkpoint PATH [PATH ...] [-n 1000]
        [--rules] [--out F]

Most colliding pairs that meet at the ROOT are two groups on neighbouring walls, both reaching
into the corner the walls share (:func:`grains_lite.evaluation.collision_pairs.root_pair_walls`,
``notebooks/13_why_rooms_collide.ipynb``). For each checkpoint, ``-n`` rooms of seed 12345
(``--rules``: with the two sampling rules of ``gap_sign_experiment.py`` on):

- the rooms with an overlap, and those whose every pair is such a corner pair
  (:func:`~grains_lite.evaluation.collision_pairs.only_in_corners`): the rooms a decoder that
  kept the groups of each corner apart would leave clear;
- the pairs between groups by the two ROOT children that hold them (1-2, 2-3, 3-4 and 1-4 the
  corners; 1-3 and 2-4 across the room; 0-k with the floor's group);
- how deep the corner pairs reach into each other (the footprints' overlap depth,
  :func:`grains_lite.scenes.geometry.penetration`, in metres): a few centimetres would be a
  matter of precision, tens a placement that ignores the neighbour;
- for a model whose ROOT decoder reads occupancy maps (``root_decoder="occupancy"``): the same
  codes decoded with their own maps, with empty maps and with the maps of other rooms of the
  batch (a seeded permutation), to see how much the rooms depend on them.

``--shift`` asks whether the corners have room to be kept apart: after placement, the group of
the later wall of each corner (wall 2 against wall 1, 3 against 2, 4 against 3 and against 1:
the order the occupancy ROOT decodes them in) slides along its wall, away from the corner, just
far enough to clear the earlier wall's group, when it then still lies within its wall
(:func:`shift_from_corners`). A rule after sampling, like guided sampling a repair and not a
model: it says how many corners a decoder that placed each group along its wall knowing its
neighbour could clear, and how many need smaller or fewer objects instead.

The figures are in ``experiments/results.md`` ("The corners").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import gap_sign_experiment as gse  # noqa: E402  (its sampling rules, reused as they are)

from grains_lite.evaluation.collision_pairs import (  # noqa: E402
    object_leaves,
    only_in_corners,
    root_pair_slots,
)
from grains_lite.evaluation.metrics import INSIDE_TOL, overlapping  # noqa: E402
from grains_lite.model import stepwise  # noqa: E402
from grains_lite.model.config import SHIPPED_EVAL_SEED  # noqa: E402
from grains_lite.model.occupancy import counted as occupancy_counted  # noqa: E402
from grains_lite.model.occupancy import needs_occupancy  # noqa: E402
from grains_lite.model.sample import load_model, sample_scenes  # noqa: E402
from grains_lite.scenes.format import Scene  # noqa: E402
from grains_lite.scenes.geometry import footprints, inside_room, penetration  # noqa: E402
from grains_lite.scenes.labels import RUG  # noqa: E402
from grains_lite.structure.tree import Node  # noqa: E402

QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)
MAPS = ("own", "empty", "shuffled")
SHUFFLE_SEED = 0
# (later wall, earlier wall, the floor's axis along the later wall, the way away from the
# earlier one): wall 1 at x = -Lx/2, wall 2 at y = -Ly/2, wall 3 at x = +Lx/2 (floor frame)
CORNERS = ((2, 1, 0, 1.0), (3, 2, 1, 1.0), (4, 3, 0, -1.0), (4, 1, 0, 1.0))


def shift_from_corners(scene: Scene, tree: Node) -> Scene:
    """``scene`` (built from ``tree``) with the later group of each corner of :data:`CORNERS`
    slid along its wall just clear of the earlier group's floor-standing objects (rugs aside),
    wherever the slid group's floor-standing objects stay within the wall's length."""
    slot = {id(leaf): k for k, child in enumerate(tree.children) for leaf in child.leaves()}
    group = np.array([slot[id(leaf)] for leaf in object_leaves(tree)])
    objs = list(scene.furniture)
    counted = occupancy_counted(
        np.array([o.bottom for o in objs]), np.array([o.category == RUG for o in objs])
    )
    floor = scene.floor
    c, s = np.cos(floor.yaw), np.sin(floor.yaw)
    axes = np.array([[c, s], [-s, c]])  # the floor's x and y, in the room's frame
    half = np.array(floor.size[:2]) / 2
    for later, earlier, axis, way in CORNERS:
        mine = np.flatnonzero((group == later) & counted)
        theirs = np.flatnonzero((group == earlier) & counted)
        if not len(mine) or not len(theirs):
            continue
        both = np.concatenate([mine, theirs])
        boxes = [objs[i] for i in both]
        along = (footprints(boxes) - np.array(floor.center[:2])) @ axes[axis]  # (n, 4)
        lo, hi = along.min(1), along.max(1)
        deep = penetration(boxes)[: len(mine), len(mine) :] > 0
        if not deep.any():
            continue
        a, b = np.nonzero(deep)
        b = b + len(mine)
        need = float(np.max(hi[b] - lo[a] if way > 0 else hi[a] - lo[b]))
        moved_lo, moved_hi = lo[: len(mine)] + way * need, hi[: len(mine)] + way * need
        if moved_lo.min() < -half[axis] - INSIDE_TOL or moved_hi.max() > half[axis] + INSIDE_TOL:
            continue
        step = way * need * axes[axis]
        for i in np.flatnonzero(group == later):  # the whole group, what stands on it too
            o = objs[i]
            objs[i] = dataclasses.replace(
                o, center=(o.center[0] + step[0], o.center[1] + step[1], o.center[2])
            )
    return dataclasses.replace(scene, objects=[floor, *scene.walls, *objs])


@contextmanager
def maps_of(mode: str) -> Iterator[None]:
    """Within the block, an occupancy model's rooms are decoded with their ``own`` maps (as
    always), ``empty`` maps or the maps of other rooms of the batch (``shuffled``); any rule
    of ``gap_sign_experiment.rules`` still applies."""
    own = stepwise.maps_for

    def maps_for(m, z):
        maps = own(m, z)
        if maps is None or mode == "own":
            return maps
        if mode == "empty":
            return torch.zeros_like(maps)
        perm = np.random.default_rng(SHUFFLE_SEED).permutation(len(z))
        return maps[torch.from_numpy(perm)]

    stepwise.maps_for = maps_for
    try:
        yield
    finally:
        stepwise.maps_for = own


def corner_figures(
    model, room: str, n: int, rules: bool, maps: str = "own", shift: bool = False
) -> dict:
    """The figures of the module docstring for ``n`` rooms of seed ``SHIPPED_EVAL_SEED``."""
    with gse.rules(set(gse.EVERY), True) if rules else nullcontext(), maps_of(maps):
        scenes, trees, _ = sample_scenes(model, n, SHIPPED_EVAL_SEED, with_report=True)
    if shift:
        scenes = [shift_from_corners(s, t) for s, t in zip(scenes, trees, strict=True)]
    slots: Counter = Counter()
    depths = []
    for tree, scene in zip(trees, scenes, strict=True):
        for p, a, b in root_pair_slots(tree, room, scene):
            slots[f"{a}-{b}"] += 1
            if a > 0 and b - a != 2:  # two walls' groups meeting in their corner
                pair = [scene.furniture[p.i], scene.furniture[p.j]]
                depths.append(float(penetration(pair)[0, 1]))
    depths = np.array(depths)
    return {
        "maps": maps,
        "shifted from the corners": shift,
        "overlap_scenes": float(np.mean([overlapping(s) for s in scenes])),
        "inside": float(np.concatenate([inside_room(s, tol=INSIDE_TOL) for s in scenes]).mean()),
        "only_in_corners": float(
            np.mean([only_in_corners(t, room, s) for t, s in zip(trees, scenes, strict=True)])
        ),
        "root_pairs_by_slots": dict(sorted(slots.items())),
        "corner_pairs": len(depths),
        "corner_depth_quantiles_m": dict(
            zip(map(str, QUANTILES), np.quantile(depths, QUANTILES).round(3).tolist(), strict=True)
        )
        if len(depths)
        else {},
        "corner_depth_under_10cm": float(np.mean(depths <= 0.10)) if len(depths) else None,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--room", default="bedroom")
    p.add_argument("--checkpoint", nargs="+", required=True)
    p.add_argument("-n", type=int, default=1000)
    p.add_argument("--rules", action="store_true", help="with gap_sign_experiment's two rules")
    p.add_argument("--shift", action="store_true", help="also slide later groups from corners")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, help="also write the results as JSON here")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    result = {"room": args.room, "rooms": args.n, "rules": args.rules, "models": []}
    for ck in args.checkpoint:
        model = load_model(ck)
        modes = MAPS if needs_occupancy(model.cfg) else MAPS[:1]
        rows = [corner_figures(model, args.room, args.n, args.rules, m) for m in modes]
        if args.shift:
            rows.append(corner_figures(model, args.room, args.n, args.rules, shift=True))
        for row in rows:
            print(
                f"{args.room} {Path(ck).name} ({row['maps']} maps"
                f"{', shifted' if row['shifted from the corners'] else ''}): overlap "
                f"{row['overlap_scenes']:.3f}, inside {row['inside']:.3f}, only in corners {row['only_in_corners']:.3f}, "
                f"ROOT pairs by slots {row['root_pairs_by_slots']}, corner depth (m) "
                f"{row['corner_depth_quantiles_m']}",
                flush=True,
            )
        result["models"].append({"checkpoint": ck, "rows": rows})
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
