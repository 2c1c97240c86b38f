"""The fast hierarchy builder against the readable one: the same trees, bit for bit.

``grains_lite.structure.hierarchy.build_hierarchy`` must give exactly the trees of
``grains_lite.structure.hierarchy_reference.build_hierarchy``: node types, child order, object
indices, group boxes and every float of every vector, on all shipped rooms (train and test,
four room types), on messy rooms, and on crowded rooms (ties everywhere).
"""

import pytest

from grains_lite.lesson import DATA
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.labels import ROOM_TYPES
from grains_lite.scenes.synth import CROWDED_LAYOUTS, crowded_scene, generate_scenes
from grains_lite.structure import hierarchy, hierarchy_reference

MESSY_N = 300  # messy rooms per type


def signature(node):
    """Everything a tree holds, exactly (vectors as their bytes)."""
    vec = None if node.relpos is None else node.relpos.tobytes()
    kids = tuple(signature(c) for c in node.children)
    return (int(node.type), node.object_index, node.box, vec, kids)


def same_trees(scenes, keep_floating: bool = True) -> None:
    for s in scenes:
        fast = hierarchy.build_hierarchy(s, keep_floating)
        ref = hierarchy_reference.build_hierarchy(s, keep_floating)
        assert signature(fast.root) == signature(ref.root), s.id
        assert fast.dropped == ref.dropped and fast.floating == ref.floating, s.id


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_shipped_rooms(room):
    scenes = []
    for split in ("train", "test"):
        scenes += load_scenes(DATA / room / f"{split}.jsonl", room)
    assert len(scenes) == 3500
    same_trees(scenes)


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_messy_rooms(room):
    scenes = generate_scenes(room, MESSY_N, 11, messy=True)
    same_trees(scenes)
    same_trees(scenes[: MESSY_N // 3], keep_floating=False)


def test_crowded_rooms():
    scenes = [crowded_scene(n, layout) for n in (3, 10, 25, 40) for layout in CROWDED_LAYOUTS]
    assert any(
        n.type.name == "SURROUND" for n in hierarchy.build_hierarchy(scenes[-2]).root.postorder()
    )
    same_trees(scenes)
