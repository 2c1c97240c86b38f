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

The figures are in ``experiments/results.md`` ("The corners").
"""

from __future__ import annotations

import argparse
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

from grains_lite.evaluation.collision_pairs import only_in_corners, root_pair_slots  # noqa: E402
from grains_lite.evaluation.metrics import overlapping  # noqa: E402
from grains_lite.model import stepwise  # noqa: E402
from grains_lite.model.config import SHIPPED_EVAL_SEED  # noqa: E402
from grains_lite.model.occupancy import needs_occupancy  # noqa: E402
from grains_lite.model.sample import load_model, sample_scenes  # noqa: E402
from grains_lite.scenes.geometry import penetration  # noqa: E402
from grains_lite.structure.tree import NodeType  # noqa: E402

QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)
MAPS = ("own", "empty", "shuffled")
SHUFFLE_SEED = 0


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


def corner_figures(model, room: str, n: int, rules: bool, maps: str = "own") -> dict:
    """The figures of the module docstring for ``n`` rooms of seed ``SHIPPED_EVAL_SEED``."""
    every = set(NodeType) - {NodeType.BOX}
    with gse.rules(every, True) if rules else nullcontext(), maps_of(maps):
        scenes, trees, _ = sample_scenes(model, n, SHIPPED_EVAL_SEED, with_report=True)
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
        "overlap_scenes": float(np.mean([overlapping(s) for s in scenes])),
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
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, help="also write the results as JSON here")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    result = {"room": args.room, "rooms": args.n, "rules": args.rules, "models": []}
    for ck in args.checkpoint:
        model = load_model(ck)
        modes = MAPS if needs_occupancy(model.cfg) else MAPS[:1]
        rows = [corner_figures(model, args.room, args.n, args.rules, m) for m in modes]
        for row in rows:
            print(
                f"{args.room} {Path(ck).name} ({row['maps']} maps): overlap "
                f"{row['overlap_scenes']:.3f}, only in corners {row['only_in_corners']:.3f}, "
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
