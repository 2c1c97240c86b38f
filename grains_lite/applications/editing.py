"""Hierarchy-guided scene editing: delete, move or replace a subtree (Section 6.4 of the paper).

Taught in ``notebooks/08_editing.ipynb``. The paper lets a user pick a node of a generated
scene's hierarchy and delete it, move it, or replace it by a subtree of another generated
hierarchy whose *siblings* look like the selected node's siblings. This module is that, as a
plain Python API on :class:`grains_lite.structure.tree.Node` trees; the lesson puts widgets on top.

**Paths.** A node is addressed by its path: the tuple of child indices from the root, so
``()`` is the ROOT, ``(0,)`` the floor, ``(1,)`` .. ``(4,)`` the four walls (a bare wall BOX
leaf, or a WALL node), ``(2, 1)`` the group standing against wall 2, and so on.
:func:`nodes` lists them in pre-order with a readable description.

**How an edit keeps everything else in place.** Every edit works on *placed* boxes:

1. the tree is placed once (:func:`grains_lite.structure.reconstruct.place`), so every node carries
   its box in the room (group boxes for internal nodes);
2. the edit changes the tree's structure and/or moves the boxes of one subtree rigidly;
3. group boxes and all 28-D vectors are computed again from the boxes
   (:func:`grains_lite.structure.hierarchy.group_box`, :func:`grains_lite.structure.hierarchy.encode_relpos`),
   so the new tree describes exactly the edited room;
4. the scene is rebuilt from the new tree with :func:`grains_lite.structure.reconstruct.reconstruct`
   (node types, leaf sizes and relative positions only) and checked by :func:`problems`.

Objects outside the edited subtree keep their places (to float precision; an offset that
becomes smaller than the attachment tolerance, 1e-4 m, snaps to contact). Heights follow
the structure, as always: what a SUPPORT node's first child carries stands on its top.

**The edits.**

- :func:`delete`: removes a subtree from its parent. A binary parent (SUPPORT, COOC)
  collapses into its remaining child; a SURROUND that loses a flanker or its centre becomes
  a COOC of the two remaining children (larger diagonal first, as the builder orders COOC);
  deleting the *supporter* (first child of a SUPPORT) deletes the whole SUPPORT node: what
  it carried would float. The floor and the walls cannot be deleted; deleting the group on
  a wall (or the WALL node itself) turns the WALL node into a bare wall BOX leaf.
- :func:`move`: translates a subtree by (dx, dy) metres in the room's frame; everything else
  stays (the parent's and siblings' vectors are encoded again, which is the relpos edit).
  **Repair:** a move that would make the scene invalid (pushing an object through a wall, into
  another object, or a lamp off its nightstand) is *clipped* to the largest valid fraction
  of the step (found by walking the step in 5 cm pieces, then bisecting, rounded down to
  1 mm); if not even 1 mm is possible, :class:`EditError` is raised.
- :func:`replace`: puts a donor subtree (from another hierarchy) in place of the selected
  node. The donor keeps its own internal layout and is placed where the selected node was:
  its group box takes the selected node's 28-D vector with respect to the parent's first
  child (for a first child: with respect to the second child), i.e. the same orientation,
  the same edge pair and the same gaps, e.g. flush against the same wall.
  **Refusal:** a replacement that makes the scene invalid raises :class:`EditError` with the
  problems; :func:`replace_best` is the repair: it tries the ranked candidates in order and
  takes the first that gives a valid scene.
- :func:`rank_candidates`: subtrees of other hierarchies ranked by the similarity of their
  sibling context to the selected node's (see :func:`context_distance`).

**Valid** (:func:`problems`, with the thresholds of :mod:`grains_lite.evaluation.metrics`): exactly one
floor and four walls closed within 5 cm, every object inside the floor rectangle (1 cm
tolerance), no two floor-standing objects (rugs excepted) overlapping by more than 10 % of
the smaller footprint, every raised object resting on a supporter. Moves and replacements are
stricter about what they touch (:func:`intrusions`): the moved or new floor-standing objects
may touch the rest of the room but not go into it by more than 1 mm (so a move stops at the
first contact instead of sliding 10 % under a neighbour). Only editable nodes can
be edited: never the ROOT, the floor or a wall leaf.

Edits never mutate their input; each returns an :class:`Edit` (new tree, rebuilt scene, a
note saying what was done). Trees are treated as immutable: the placement of trees made by
an edit and the sibling contexts of donor trees are remembered per tree object, so do not
change a tree in place after handing it to this module (edit it, or copy it with
:func:`copy_tree`). Everything is deterministic.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from grains_lite.evaluation.metrics import (
    CLOSED_TOL,
    INSIDE_TOL,
    OVERLAP_FRAC,
    RAISED,
    overlapping,
    supported_counts,
    wall_gap,
)
from grains_lite.model.sample import snap_walls
from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.geometry import inside_room, penetration
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure import relpos
from grains_lite.structure.hierarchy import refresh
from grains_lite.structure.reconstruct import layout, place, placed_copy, reconstruct
from grains_lite.structure.tree import Node, NodeType, copy_tree

Path = tuple[int, ...]

CACHE_TREES = 512  # trees whose placement and candidate contexts are remembered

MOVE_PIECE = 0.05  # m: a move is checked in pieces of this length (thinner than any object)
MOVE_RESOLUTION = 0.001  # m: ... and a clipped move is rounded down to this
INTRUSION_TOL = 1e-3  # m: edited objects may go this deep into others' footprints, no more

# Weights of the sibling-context distance (see context_distance).
W_PARENT = 1.0  # parent type differs
W_SLOT = 0.5  # the node sits in another slot of its parent
W_MISSING = 2.0  # per sibling the other context lacks
W_TYPE = 1.0  # a sibling's node type differs
W_LABELS = 1.0  # times half the L1 distance of the siblings' label distributions (0..1)
W_SIZE = 1.0  # times the summed relative differences of the siblings' box sizes (0..3)
SIZE_FLOOR = 0.1  # m: sizes below this count as this in the relative difference


class EditError(ValueError):
    """An edit that cannot be done (a protected node, or a result that would be invalid)."""


@dataclass
class Edit:
    """The result of an edit: the new tree, the scene rebuilt from it, what was done."""

    root: Node
    scene: Scene
    note: str


# ---------------------------------------------------------------- paths and descriptions


def get(root: Node, path: Path) -> Node:
    """The node at ``path`` (child indices from the root)."""
    node = root
    for depth, i in enumerate(path):
        if not 0 <= i < len(node.children):
            raise EditError(
                f"path {tuple(path)}: step {depth} asks for child {i} of a "
                f"{node.type.name} node with {len(node.children)} children"
            )
        node = node.children[i]
    return node


def nodes(root: Node) -> list[tuple[Path, Node]]:
    """Every node with its path, in pre-order (parents first, left to right)."""
    out: list[tuple[Path, Node]] = []

    def visit(node: Node, path: Path) -> None:
        out.append((path, node))
        for i, c in enumerate(node.children):
            visit(c, (*path, i))

    visit(root, ())
    return out


def leaf_labels(node: Node) -> str:
    """The subtree's leaf categories, in leaf order, repeats counted: 'bed, nightstand x2'."""
    counts = Counter(leaf.box.category for leaf in node.leaves())
    return ", ".join(c if n == 1 else f"{c} x{n}" for c, n in counts.items())


def describe(path: Path, node: Node) -> str:
    """One line for a node: its path, type and leaf labels, e.g. '(2, 1) cooc: bed, nightstand'."""
    return f"{tuple(path)} {node.type.name.lower()}: {leaf_labels(node)}"


def editable(root: Node, path: Path) -> bool:
    """Whether the node at ``path`` may be deleted, moved or replaced (not the ROOT, not the
    floor, not a wall leaf, not a WALL node: those carry the room itself)."""
    node = get(root, path)
    if not path or node.type in (NodeType.ROOT, NodeType.WALL):
        return False
    return not any(leaf.box.category in (FLOOR, WALL) for leaf in node.leaves())


def choices(root: Node) -> list[tuple[str, Path]]:
    """(description, path) of every editable node, for a selection widget."""
    return [(describe(p, n), p) for p, n in nodes(root) if editable(root, p)]


# ---------------------------------------------------------------- validity


def problems(scene: Scene) -> list[str]:
    """Why ``scene`` is not valid after an edit (empty: valid); see the module docstring."""
    out: list[str] = []
    floors = sum(o.category == FLOOR for o in scene.objects)
    walls = len(scene.walls)
    if floors != 1 or walls != 4:
        return [f"{floors} floor(s) and {walls} wall(s), not one and four"]
    gap = wall_gap(scene)
    if gap > CLOSED_TOL:
        out.append(f"walls not closed (gap {gap:.3f} m)")
    furn = scene.furniture
    inside = inside_room(scene, tol=INSIDE_TOL)
    out += [f"{furn[i].category} outside the room" for i in np.flatnonzero(~inside)]
    if overlapping(scene, OVERLAP_FRAC):
        out.append(f"floor-standing objects overlap by more than {OVERLAP_FRAC:.0%}")
    ok, raised = supported_counts(scene)
    if ok < raised:
        out.append(f"{raised - ok} raised object(s) not resting on a supporter")
    return out


def is_valid(scene: Scene) -> bool:
    return not problems(scene)


def intrusions(
    scene: Scene, edited: list[bool], tol: float = INTRUSION_TOL
) -> set[tuple[int, int]]:
    """Pairs (i, j) of floor-standing objects (rugs excepted), ``edited[i]`` and not
    ``edited[j]``, whose footprints interpenetrate by more than ``tol`` (separating-axis
    depth). Edits are stricter than :func:`problems` here: what they move or bring in may
    touch the rest of the room but not go into it (pairs that were already there are kept)."""
    objs = scene.objects
    idx = [
        i
        for i, o in enumerate(objs)
        if o.category not in (FLOOR, WALL, "rug") and o.bottom <= RAISED
    ]
    if len(idx) < 2:
        return set()
    depth = penetration([objs[i] for i in idx])
    return {
        (idx[a], idx[b])
        for a, b in np.argwhere(depth > tol)
        if edited[idx[a]] and not edited[idx[b]]
    }


# ---------------------------------------------------------------- placed trees


_PLACED: dict[int, Node] = {}  # trees made by rebuild(): their boxes are already placed


def placed_tree(root: Node) -> Node:
    """A copy of ``root`` in which every node's ``box`` is its box placed in the room."""
    if _PLACED.get(id(root)) is root:
        return copy_tree(root)
    return placed_copy(root)


def rebuild(
    placed: Node,
    room_type: str,
    scene_id: str,
    note: str,
    edited: Node | None = None,
    allowed: frozenset = frozenset(),
) -> Edit:
    """Refresh a placed tree, rebuild its scene and check it (:class:`EditError` if invalid).

    ``edited``: the subtree the edit moved or brought in; it may not intrude into the rest
    (:func:`intrusions`, apart from the pairs in ``allowed``). The scene is
    :func:`grains_lite.structure.reconstruct.reconstruct`'s (one object per leaf, left to right), and
    every node of the returned tree carries its rebuilt box.
    """
    refresh(placed)
    boxes = []
    for node, box in place(placed, scene_id=scene_id):
        node.box = box
        if node.is_leaf:
            boxes.append(box)
    scene = Scene(room_type, scene_id, boxes)
    bad = problems(scene)
    if edited is not None:
        new = intrusions(scene, _flags(placed, edited)) - allowed
        bad += [
            f"{scene.objects[i].category} would go into {scene.objects[j].category}"
            for i, j in sorted(new)
        ]
    if bad:
        raise EditError(
            f"scene {scene_id!r}: {note} would make the scene invalid: {'; '.join(bad)}"
        )
    if len(_PLACED) >= CACHE_TREES:
        _PLACED.clear()
    _PLACED[id(placed)] = placed
    return Edit(placed, scene, note)


def _flags(tree: Node, sub: Node) -> list[bool]:
    """For each leaf of ``tree``, whether it belongs to the subtree ``sub``."""
    ids = {id(n) for n in sub.postorder()}
    return [id(leaf) in ids for leaf in tree.leaves()]


def prepare(root: Node, room_type: str = "", scene_id: str = "edited", snap: bool = False) -> Edit:
    """The starting point of a series of edits: the tree placed, refreshed (leaves numbered
    as the rebuilt scene's objects) and checked. ``snap`` moves the floor and walls onto the
    exact rectangle first (as sampling does: :func:`grains_lite.model.sample.snap_walls`),
    for decoded trees whose walls do not quite close; each object moves with its wall.
    :class:`EditError` when the scene is not valid."""
    tree = placed_tree(root)
    if snap:
        snapped = snap_walls(reconstruct(tree, room_type, scene_id), tree)
        for leaf, box in zip(tree.leaves(), snapped.objects, strict=True):
            leaf.box = box
    return rebuild(tree, room_type, scene_id, "start")


def transform(node: Node, dx: float, dy: float, dyaw: float = 0.0, pivot=(0.0, 0.0)) -> None:
    """Move every box of a placed subtree rigidly: rotate by ``dyaw`` about ``pivot``, then
    translate by (dx, dy) (in place)."""
    c, s = math.cos(dyaw), math.sin(dyaw)
    px, py = pivot
    for n in node.postorder():
        b = n.box
        x, y = b.center[0] - px, b.center[1] - py
        center = (px + c * x - s * y + dx, py + s * x + c * y + dy, b.center[2])
        n.box = Box(b.category, center, b.size, float(relpos.wrap_pi(b.yaw + dyaw)))


def _check_editable(root: Node, path: Path, what: str) -> None:
    node = get(root, path)
    if not editable(root, path):
        hint = (
            f" (select the group against the wall: {(*path, 1)})"
            if node.type == NodeType.WALL
            else ""
        )
        raise EditError(
            f"path {tuple(path)}: the ROOT, the floor, the walls and WALL nodes cannot be "
            f"{what}{hint}"
        )


# ---------------------------------------------------------------- delete


def _remove(tree: Node, path: Path) -> str:
    """Remove the node at ``path`` from a placed tree (in place); returns a note."""
    parent = get(tree, path[:-1])
    slot = path[-1]
    gone = parent.children[slot]
    if parent.type == NodeType.ROOT:
        raise EditError(f"path {tuple(path)}: the floor and the walls cannot be deleted")
    if parent.type == NodeType.SUPPORT and slot == 0:
        note = _remove(tree, path[:-1])
        return f"deleted the supporter {gone.box.category} and what it carried ({note})"
    rest = [c for i, c in enumerate(parent.children) if i != slot]
    if parent.type == NodeType.SURROUND:
        rest.sort(key=lambda c: -math.sqrt(sum(v * v for v in c.box.size)))
        new = Node(NodeType.COOC, rest)
        how = "the surround became a co-occurrence"
    elif parent.type == NodeType.WALL:
        new = rest[0]
        how = "the wall is bare now"
    else:
        new = rest[0]
        how = f"the {parent.type.name.lower()} node collapsed into its other child"
    holder = get(tree, path[:-2]) if len(path) > 1 else None
    if holder is None:
        raise EditError(f"path {tuple(path)}: cannot delete a child of the root node")
    holder.children[path[-2]] = new
    return f"deleted {leaf_labels(gone)}; {how}"


def delete(root: Node, path: Path, room_type: str = "", scene_id: str = "edited") -> Edit:
    """The tree without the subtree at ``path`` (see the module docstring for the rules)."""
    path = tuple(path)
    node = get(root, path)
    if len(path) == 2 and get(root, path[:1]).type == NodeType.WALL and path[1] == 1:
        pass  # the group on a wall: allowed
    elif node.type == NodeType.WALL and len(path) == 1:
        path = (*path, 1)  # deleting a WALL node clears the wall
    else:
        _check_editable(root, path, "deleted")
    tree = placed_tree(root)
    note = _remove(tree, path)
    return rebuild(tree, room_type, scene_id, note)


# ---------------------------------------------------------------- move


def _moved_scene(tree: Node, path: Path, dx: float, dy: float, room_type: str) -> Scene:
    """The scene of a placed tree with the subtree at ``path`` translated (no rebuild)."""
    target = {id(n) for n in get(tree, path).postorder()}
    boxes = []
    for leaf in tree.leaves():
        b = leaf.box
        if id(leaf) in target:
            b = Box(b.category, (b.center[0] + dx, b.center[1] + dy, b.center[2]), b.size, b.yaw)
        boxes.append(b)
    return Scene(room_type, "move", boxes)


def move(
    root: Node, path: Path, dx: float, dy: float, room_type: str = "", scene_id: str = "edited"
) -> Edit:
    """The subtree at ``path`` moved by (dx, dy) metres, clipped to the largest valid part of
    the step (:class:`EditError` when no part of it is valid)."""
    path = tuple(path)
    _check_editable(root, path, "moved")
    tree = placed_tree(root)
    if problems(reconstruct(tree, room_type, scene_id)):
        raise EditError(f"scene {scene_id!r}: the scene is not valid before the move")
    length = math.hypot(dx, dy)
    if length == 0:
        return rebuild(tree, room_type, scene_id, "no move")

    flags = _flags(tree, get(tree, path))
    before = frozenset(intrusions(_moved_scene(tree, path, 0.0, 0.0, room_type), flags))

    def ok(t: float) -> bool:
        moved = _moved_scene(tree, path, t * dx, t * dy, room_type)
        return not problems(moved) and intrusions(moved, flags) <= before

    pieces = max(1, math.ceil(length / MOVE_PIECE))
    lo, hi = 0.0, None
    for k in range(1, pieces + 1):
        if not ok(k / pieces):
            hi = k / pieces
            break
        lo = k / pieces
    if hi is not None:
        for _ in range(8):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        lo = math.floor(lo * length / MOVE_RESOLUTION) * MOVE_RESOLUTION / length
    if lo <= 0:
        moved = _moved_scene(tree, path, dx * hi, dy * hi, room_type)
        bad = problems(moved) + [
            f"{moved.objects[i].category} would go into {moved.objects[j].category}"
            for i, j in sorted(intrusions(moved, flags) - before)
        ]
        raise EditError(
            f"scene {scene_id!r}: {describe(path, get(root, path))} cannot move towards "
            f"({dx:+.3f}, {dy:+.3f}) m at all: {'; '.join(bad)}"
        )
    transform(get(tree, path), lo * dx, lo * dy)
    what = leaf_labels(get(tree, path))
    if lo < 1.0:
        note = f"moved {what} by ({lo * dx:+.3f}, {lo * dy:+.3f}) m (clipped to {lo:.0%})"
    else:
        note = f"moved {what} by ({dx:+.3f}, {dy:+.3f}) m"
    return rebuild(tree, room_type, scene_id, note, get(tree, path), before)


# ---------------------------------------------------------------- replace


def _reference_slot(slot: int) -> int:
    """The sibling a replaced node is placed against: the first child, or the second for the
    first child itself."""
    return 1 if slot == 0 else 0


def replace(
    root: Node, path: Path, donor: Node, room_type: str = "", scene_id: str = "edited"
) -> Edit:
    """The tree with the subtree at ``path`` replaced by ``donor`` (any subtree, e.g. of
    another generated hierarchy; only its types, leaf sizes and vectors are used).

    :class:`EditError` when the result would be invalid (see :func:`replace_best`).
    """
    path = tuple(path)
    _check_editable(root, path, "replaced")
    if any(leaf.box.category in (FLOOR, WALL) for leaf in donor.leaves()):
        raise EditError("the donor subtree holds a floor or a wall")
    tree = placed_tree(root)
    parent = get(tree, path[:-1])
    slot = path[-1]
    old = parent.children[slot]
    ref = parent.children[_reference_slot(slot)].box
    vec = relpos.encode(ref, old.box)
    new = placed_tree(donor)  # its own layout, floor-level
    x, y, yaw = relpos.decode(ref, new.box.size, vec)
    transform(
        new, x - new.box.center[0], y - new.box.center[1], yaw - new.box.yaw, new.box.center[:2]
    )
    parent.children[slot] = new
    note = f"replaced {leaf_labels(old)} by {leaf_labels(new)}"
    return rebuild(tree, room_type, scene_id, note, new)


# ---------------------------------------------------------------- ranking candidates


@dataclass(frozen=True)
class Sibling:
    """What the ranking sees of one sibling: its slot, type, leaf labels and box size."""

    slot: int
    type: NodeType
    labels: tuple[tuple[str, float], ...]  # label -> fraction of the sibling's leaves
    size: tuple[float, float, float]  # (longer, shorter horizontal side, height), metres


@dataclass(frozen=True)
class Context:
    """A node's sibling context: its parent's type, its slot and its siblings."""

    parent: NodeType
    slot: int
    siblings: tuple[Sibling, ...]


@dataclass(frozen=True)
class Candidate:
    """A ranked candidate subtree: which donor tree, where in it, how close its context is."""

    donor: int
    path: Path
    node: Node
    distance: float
    similarity: float
    description: str


def _sibling(slot: int, node: Node, size: np.ndarray) -> Sibling:
    counts = Counter(leaf.box.category for leaf in node.leaves())
    total = sum(counts.values())
    labels = tuple(sorted((c, n / total) for c, n in counts.items()))
    horiz = sorted((float(size[0]), float(size[1])), reverse=True)
    return Sibling(slot, node.type, labels, (horiz[0], horiz[1], float(size[2])))


def context(root: Node, path: Path, sizes: dict | None = None) -> Context:
    """The sibling context of the node at ``path`` (``sizes``: :func:`layout` of ``root``)."""
    path = tuple(path)
    if not path:
        raise EditError("the ROOT has no siblings")
    sizes = layout(root) if sizes is None else sizes
    parent = get(root, path[:-1])
    slot = path[-1]
    sibs = tuple(
        _sibling(i, c, sizes[id(c)].size) for i, c in enumerate(parent.children) if i != slot
    )
    return Context(parent.type, slot, sibs)


def _label_distance(a: Sibling, b: Sibling) -> float:
    pa, pb = dict(a.labels), dict(b.labels)
    return 0.5 * sum(abs(pa.get(k, 0.0) - pb.get(k, 0.0)) for k in set(pa) | set(pb))


def context_distance(a: Context, b: Context) -> float:
    """How unlike two sibling contexts are (0: identical).

    ``W_PARENT`` if the parents' types differ, ``W_SLOT`` if the slots differ, then the
    siblings are matched in slot order: ``W_MISSING`` for each one without a partner, and for
    each pair ``W_TYPE`` if their types differ + ``W_LABELS`` x half the L1 distance of
    their leaf label distributions (0 same labels in the same proportions, 1 nothing in
    common) + ``W_SIZE`` x the summed relative differences |a - b| / max(a, b) of their group
    box sizes (longer and shorter horizontal side, height, so a turned box counts as the
    same size; 0 same size, at most 3).
    """
    d = W_PARENT * (a.parent != b.parent) + W_SLOT * (a.slot != b.slot)
    d += W_MISSING * abs(len(a.siblings) - len(b.siblings))
    for s, t in zip(a.siblings, b.siblings, strict=False):
        d += W_TYPE * (s.type != t.type)
        d += W_LABELS * _label_distance(s, t)
        d += W_SIZE * sum(
            abs(u - v) / max(u, v, SIZE_FLOOR) for u, v in zip(s.size, t.size, strict=True)
        )
    return float(d)


_CONTEXTS: dict[int, tuple[Node, list[tuple[Path, Node, Context]]]] = {}


def candidate_contexts(donor: Node) -> list[tuple[Path, Node, Context]]:
    """(path, node, sibling context) of every editable node of a donor tree.

    Remembered per tree object (trees are treated as immutable here: every edit returns a
    new one), so ranking against the same donors again costs little.
    """
    hit = _CONTEXTS.get(id(donor))
    if hit is not None and hit[0] is donor:
        return hit[1]
    sizes = layout(donor)
    found = [(p, n, context(donor, p, sizes)) for p, n in nodes(donor) if editable(donor, p)]
    if len(_CONTEXTS) >= CACHE_TREES:
        _CONTEXTS.clear()
    _CONTEXTS[id(donor)] = (donor, found)
    return found


def rank_candidates(
    root: Node, path: Path, donor_roots: list[Node], k: int = 10
) -> list[Candidate]:
    """The ``k`` subtrees of ``donor_roots`` whose sibling context is closest to that of the
    node at ``path`` (:func:`context_distance`), closest first; similarity = exp(-distance).

    Candidates are the editable nodes of each donor (no floor, wall or WALL node). Ties are
    broken by donor index, then path, so the ranking is deterministic.
    """
    path = tuple(path)
    _check_editable(root, path, "replaced")
    mine = next(ctx for p, _, ctx in candidate_contexts(root) if p == path)
    found = []
    for di, donor in enumerate(donor_roots):
        for p, node, ctx in candidate_contexts(donor):
            found.append((round(context_distance(mine, ctx), 9), di, p, node))
    found.sort(key=lambda t: (t[0], t[1], t[2]))
    return [
        Candidate(di, p, node, d, math.exp(-d), f"tree {di} {describe(p, node)}")
        for d, di, p, node in found[:k]
    ]


def replace_best(
    root: Node,
    path: Path,
    candidates: list[Candidate],
    room_type: str = "",
    scene_id: str = "edited",
) -> tuple[Edit, Candidate]:
    """The repair for replacements: try ``candidates`` in order, keep the first valid result.

    Returns the edit and the candidate used; :class:`EditError` if none fits.
    """
    reasons = []
    for cand in candidates:
        try:
            edit = replace(root, path, cand.node, room_type, scene_id)
        except EditError as e:
            reasons.append(f"{cand.description}: {e}")
            continue
        skipped = f" (skipped {len(reasons)} that did not fit)" if reasons else ""
        return Edit(edit.root, edit.scene, edit.note + skipped), cand
    raise EditError(f"no candidate fits at {tuple(path)}: " + " | ".join(reasons[:3]))
