"""The fast hierarchy builder against the readable one: the same trees, bit for bit.

``grains_lite.hierarchy.build_hierarchy`` must give exactly the trees of
``grains_lite.hierarchy_reference.build_hierarchy``: node types, child order, object
indices, group boxes and every float of every vector, on all shipped rooms (train and test,
four room types), on messy rooms, and on crowded rooms (ties everywhere).
"""

import math

import numpy as np
import pytest

from grains_lite import hierarchy, hierarchy_reference
from grains_lite.labels import ROOM_TYPES
from grains_lite.lesson import DATA
from grains_lite.scene import Box, Scene, load_scenes
from grains_lite.synth import generate_scenes

MESSY_N = 300  # messy rooms per type


def signature(node):
    """Everything a tree holds, exactly (vectors as their bytes)."""
    vec = None if node.relpos is None else node.relpos.tobytes()
    kids = tuple(signature(c) for c in node.children)
    return (int(node.type), node.object_index, node.box, vec, kids)


def same_trees(scenes) -> None:
    for s in scenes:
        fast, ref = hierarchy.build_hierarchy(s), hierarchy_reference.build_hierarchy(s)
        assert signature(fast.root) == signature(ref.root), s.id
        assert fast.dropped == ref.dropped, s.id


def crowded(n: int, kind: str, seed: int = 0) -> Scene:
    """``n`` objects in a square room: identical beds in a grid 0.3 m apart (surrounds and
    exact ties everywhere), or random non-overlapping boxes, some carrying a lamp."""
    rng = np.random.default_rng([seed, n])
    k = math.ceil(math.sqrt(n))
    side = k * 2.3 + 1.0
    objs = [Box("floor", (0.0, 0.0, -0.05), (side, side, 0.1), 0.0)]
    for yaw, (x, y) in zip(
        (0.0, math.pi / 2, math.pi, -math.pi / 2),
        ((-side / 2 - 0.05, 0), (0, -side / 2 - 0.05), (side / 2 + 0.05, 0), (0, side / 2 + 0.05)),
        strict=True,
    ):
        objs.append(Box("wall", (x, y, 1.3), (0.1, side, 2.6), yaw))
    if kind == "grid":
        for i in range(n):
            r, c = divmod(i, k)
            x, y = -side / 2 + 0.5 + 2.3 * (c + 0.5), -side / 2 + 0.5 + 1.9 * (r + 0.5)
            objs.append(Box("bed", (x, y, 0.25), (2.0, 1.6, 0.5), 0.0))
        return Scene("bedroom", f"grid_{n}", objs)
    cells = rng.permutation(k * k)[:n]
    for cell in cells:
        r, c = divmod(int(cell), k)
        f, s, h = rng.uniform(0.3, 1.6), rng.uniform(0.3, 1.6), rng.uniform(0.3, 1.0)
        x = -side / 2 + 0.5 + 2.3 * (c + 0.5) + rng.uniform(-0.2, 0.2)
        y = -side / 2 + 0.5 + 2.3 * (r + 0.5) + rng.uniform(-0.2, 0.2)
        yaw = float(rng.choice([0.0, math.pi / 2, rng.uniform(-0.3, 0.3)]))
        cat = str(rng.choice(["stand", "table", "chair"]))
        objs.append(Box(cat, (x, y, h / 2), (f, s, h), yaw))
        if rng.random() < 0.3:
            objs.append(Box("table_lamp", (x, y, h + 0.15), (0.2, 0.2, 0.3), 0.0))
    return Scene("bedroom", f"random_{n}", objs)


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_shipped_rooms(room):
    scenes = []
    for split in ("train", "test"):
        scenes += load_scenes(DATA / room / f"{split}.jsonl", room)
    assert len(scenes) == 3500
    same_trees(scenes)


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_messy_rooms(room):
    same_trees(generate_scenes(room, MESSY_N, 11, messy=True))


def test_crowded_rooms():
    scenes = [crowded(n, kind) for n in (3, 10, 25, 40) for kind in ("grid", "random")]
    assert any(
        n.type.name == "SURROUND" for n in hierarchy.build_hierarchy(scenes[-2]).root.postorder()
    )
    same_trees(scenes)
