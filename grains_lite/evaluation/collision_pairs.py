"""Which node of a decoded hierarchy relates two colliding objects.

Taught in ``notebooks/13_why_rooms_collide.ipynb``; the ROOT-decoder experiments count with it.
A room decoded from a code is a tree; two floor-standing objects that overlap (as
:func:`grains_lite.evaluation.metrics.overlapping` counts them) meet at their *lowest common
ancestor*, the deepest node that holds both. Its type says which decoder placed the two apart:
``ROOT`` means two different wall groups, decoded by the ROOT decoder from separate child codes
(:func:`root_pair_walls` says whether they stand against neighbouring walls or opposite ones);
``COOC``, ``SUPPORT`` or ``SURROUND`` mean one group, whose own decoder placed both. Such a pair
lies under two children of the ancestor, and when one of them is its first child, one 28-D
vector placed the other against it: :func:`vector_kind` says whether that vector keeps the two
apart.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from grains_lite.scenes.format import Scene
from grains_lite.scenes.geometry import overlapping_pairs
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure.reconstruct import reconstruct
from grains_lite.structure.relpos import ATTACH, EDGE_CLASS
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


def _pairs_in(
    tree: Node, room: str, scene: Scene | None
) -> tuple[list[tuple[CollidingPair, Node]], list[Node], dict[int, Node]]:
    """The colliding pairs of one tree, each with the node where the two meet, and the tree's
    object leaves and parent map (built once)."""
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
        out.append((CollidingPair(lca.type.name, a, b, i, j), lca))
    return out, leaves, parent


def colliding_pairs(tree: Node, room: str, scene: Scene | None = None) -> list[CollidingPair]:
    """Every pair of floor-standing objects that overlap in ``scene``, the room built from
    ``tree`` (by default built here, walls as decoded; a sampled room with its walls snapped
    has the same objects in the same order), with the node where the two meet."""
    return [p for p, _ in _pairs_in(tree, room, scene)[0]]


def _tally(per_tree, trees: Iterable[Node], room: str, scenes: Iterable[Scene] | None) -> Counter:
    """``Counter`` of ``per_tree(tree, room, scene)`` over all the trees (scenes: default None)."""
    trees = list(trees)
    rooms = [None] * len(trees) if scenes is None else list(scenes)
    return Counter(k for t, s in zip(trees, rooms, strict=True) for k in per_tree(t, room, s))


def pairs_by_node(
    trees: Iterable[Node], room: str, scenes: Iterable[Scene] | None = None
) -> Counter:
    """How many colliding pairs of all the trees meet at each node type (``scenes``: the rooms
    built from them, e.g. sampled rooms with their walls snapped; default: built here)."""
    return _tally(lambda t, r, s: [p.node for p in colliding_pairs(t, r, s)], trees, room, scenes)


# edge-pair classes (grains_lite.structure.relpos.edge_gaps) that put the target wholly before
# (class 0) or after (class 3) its reference on an axis, with the sign their gap must have
SEPARATING = {0: 1.0, 3: -1.0}
VECTOR_KINDS = ("separating", "gap against pair", "overlapping pairs", "between later children")


def vector_kind(vec: np.ndarray) -> str:
    """What one 28-D vector says of the footprints of its reference and target (read as
    decoding reads it: one-hot blocks by argmax).

    ``separating``: on some axis an edge pair that puts the target wholly before or after its
    reference, with a gap of that pair's sign (or attached there): the two cannot overlap.
    ``gap against pair``: such a pair, but a gap of the other sign, which pushes the target
    back into its reference. ``overlapping pairs``: on both axes a pair of aligned edges, so
    the two share both ranges (right for a group box over a rug, a collision for two beds).
    """
    e = int(np.argmax(vec[EDGE_CLASS]))
    att = int(np.argmax(vec[ATTACH]))
    kinds = []
    for axis, cls in ((1, e % 4), (2, e // 4)):
        if cls not in SEPARATING:
            kinds.append("overlapping pairs")
        elif att in (axis, 3) or SEPARATING[cls] * vec[axis] >= 0:
            return "separating"
        else:
            kinds.append("gap against pair")
    return "gap against pair" if "gap against pair" in kinds else "overlapping pairs"


def _slots(parent: dict[int, Node], lca: Node, x: Node, y: Node) -> tuple[int, int]:
    """The indices (sorted) of the children of ``lca`` that hold ``x`` and ``y``."""
    slots = []
    for node in (x, y):
        while parent[id(node)] is not lca:
            node = parent[id(node)]
        slots.append(next(k for k, c in enumerate(lca.children) if c is node))
    a, b = sorted(slots)
    return a, b


# where the two groups of a pair that meets at the ROOT stand (root_pair_walls)
WALL_PAIR_KINDS = ("neighbouring walls", "opposite walls", "with the floor")


def root_pair_slots(
    tree: Node, room: str, scene: Scene | None = None
) -> list[tuple[CollidingPair, int, int]]:
    """Every colliding pair of the room built from ``tree`` that meets at the ROOT, with the
    two ROOT children (sorted: 0 the floor, 1-4 the walls in order around the room) whose
    groups hold its two objects."""
    pairs, leaves, parent = _pairs_in(tree, room, scene)
    out = []
    for p, lca in pairs:
        if p.node == "ROOT":
            out.append((p, *_slots(parent, lca, leaves[p.i], leaves[p.j])))
    return out


def _wall_kind(a: int, b: int) -> str:
    if a == 0:
        return "with the floor"
    return "opposite walls" if b - a == 2 else "neighbouring walls"


def root_pair_walls(tree: Node, room: str, scene: Scene | None = None) -> list[str]:
    """For each colliding pair of the room built from ``tree`` that meets at the ROOT, where
    its two wall groups stand: the ROOT's children after the floor are the four walls in order
    around the room, so two groups are under ``neighbouring walls`` (meeting in a corner) or
    ``opposite walls`` (reaching each other across the room); ``with the floor`` when one
    object is under the ROOT's first child."""
    return [_wall_kind(a, b) for _, a, b in root_pair_slots(tree, room, scene)]


def root_pair_kinds(
    trees: Iterable[Node], room: str, scenes: Iterable[Scene] | None = None
) -> Counter:
    """How many of the pairs of :func:`root_pair_walls`, over all the trees, are of each kind."""
    return _tally(root_pair_walls, trees, room, scenes)


def only_in_corners(tree: Node, room: str, scene: Scene | None = None) -> bool:
    """Whether the room built from ``tree`` collides, and only between wall groups on
    neighbouring walls (:func:`root_pair_walls`): a room that a decoder keeping the groups of
    each corner apart would leave without an overlap."""
    pairs, leaves, parent = _pairs_in(tree, room, scene)
    return bool(pairs) and all(
        p.node == "ROOT"
        and _wall_kind(*_slots(parent, lca, leaves[p.i], leaves[p.j])) == "neighbouring walls"
        for p, lca in pairs
    )


class GroupPair(NamedTuple):
    """A colliding pair that one group's decoder placed: the pair, the :func:`vector_kind` of
    the vector that placed it, and that vector (None for ``between later children``)."""

    pair: CollidingPair
    kind: str
    vector: np.ndarray | None


def within_group_pairs(tree: Node, room: str, scene: Scene | None = None) -> list[GroupPair]:
    """Every colliding pair of the room built from ``tree`` whose lowest common ancestor is not
    the ROOT, with the vector that placed the ancestor's child holding one object against its
    first child, which holds the other; ``between later children`` when neither is under the
    first child (a SURROUND's two sides, each placed from the centre, not from each other)."""
    pairs, leaves, parent = _pairs_in(tree, room, scene)
    out = []
    for p, lca in pairs:
        if p.node == "ROOT":
            continue
        a, b = _slots(parent, lca, leaves[p.i], leaves[p.j])
        if a != 0:
            out.append(GroupPair(p, "between later children", None))
            continue
        vec = np.asarray(lca.relpos, dtype=float)[b - 1]
        out.append(GroupPair(p, vector_kind(vec), vec))
    return out


def within_group_kinds(
    trees: Iterable[Node], room: str, scenes: Iterable[Scene] | None = None
) -> Counter:
    """How many of the pairs of :func:`within_group_pairs`, over all the trees (``scenes``:
    the rooms built from them; default: built here), are of each kind."""
    return _tally(
        lambda t, r, s: [g.kind for g in within_group_pairs(t, r, s)], trees, room, scenes
    )
