"""Which node of a decoded hierarchy relates two colliding objects.

Taught in ``notebooks/13_why_rooms_collide.ipynb``; the ROOT-decoder experiments count with it. A room decoded from a code is a tree; two floor-standing
objects that overlap (as :func:`grains_lite.evaluation.metrics.overlapping` counts them) meet at
their *lowest common ancestor*, the deepest node that holds both. Its type says which decoder
placed the two apart: ``ROOT`` means two different wall groups, decoded by the ROOT decoder from
separate child codes; ``COOC``, ``SUPPORT`` or ``SURROUND`` mean one group, whose own decoder
placed both.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from typing import NamedTuple

from grains_lite.scenes.format import Scene
from grains_lite.scenes.geometry import overlapping_pairs
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure.reconstruct import reconstruct
from grains_lite.structure.tree import Node


def object_leaves(tree: Node) -> list[Node]:
    """The leaves of a tree's furniture (floor and walls aside), in the order of the built
    room's ``scene.furniture``."""
    return [n for n in tree.leaves() if n.box.category not in (FLOOR, WALL)]


def _parents(tree: Node) -> dict[int, Node]:
    return {id(c): n for n in tree.postorder() for c in n.children}


def _ancestors(parent: dict[int, Node], n: Node) -> list[Node]:
    out = [n]
    while id(out[-1]) in parent:
        out.append(parent[id(out[-1])])
    return out


def _lca(parent: dict[int, Node], a: Node, b: Node) -> Node:
    above_b = {id(n) for n in _ancestors(parent, b)}
    return next(n for n in _ancestors(parent, a) if id(n) in above_b)


def lowest_common_ancestor(tree: Node, a: Node, b: Node) -> Node:
    """The deepest node of ``tree`` that has both ``a`` and ``b`` below it (or is one of them)."""
    return _lca(_parents(tree), a, b)


class CollidingPair(NamedTuple):
    """Two overlapping objects: the type of the node where they meet, their labels (sorted)
    and their indices into ``scene.furniture``."""

    node: str
    label_a: str
    label_b: str
    i: int
    j: int


def colliding_pairs(tree: Node, room: str, scene: Scene | None = None) -> list[CollidingPair]:
    """Every pair of floor-standing objects that overlap in ``scene``, the room built from
    ``tree`` (by default built here, walls as decoded; a sampled room with its walls snapped
    has the same objects in the same order), with the node where the two meet."""
    scene = reconstruct(tree, room, "pairs") if scene is None else scene
    leaves = object_leaves(tree)
    if len(leaves) != len(scene.furniture):
        raise ValueError(
            f"{room} {scene.id}: {len(leaves)} object leaves but {len(scene.furniture)} objects"
        )
    parent = _parents(tree)  # once per tree, not once per pair
    out = []
    for i, j in overlapping_pairs(scene):
        lca = _lca(parent, leaves[i], leaves[j])
        a, b = sorted((scene.furniture[i].category, scene.furniture[j].category))
        out.append(CollidingPair(lca.type.name, a, b, i, j))
    return out


def pairs_by_node(
    trees: Iterable[Node], room: str, scenes: Iterable[Scene] | None = None
) -> Counter:
    """How many colliding pairs of all the trees meet at each node type (``scenes``: the rooms
    built from them, e.g. sampled rooms with their walls snapped; default: built here)."""
    trees = list(trees)
    rooms = [None] * len(trees) if scenes is None else list(scenes)
    return Counter(
        p.node for t, s in zip(trees, rooms, strict=True) for p in colliding_pairs(t, room, s)
    )
