"""Building a scene hierarchy from a flat scene by the paper's heuristic (docs/method.md, section 4).

Taught in ``notebooks/03_hierarchies.ipynb``; the tree itself is :mod:`grains_lite.structure.tree`, and
:mod:`grains_lite.structure.reconstruct` turns a hierarchy back into a scene.

The steps, with the authors' thresholds in metres:

1. **Support.** B is supported by A (both furniture) when B's footprint overlaps A's by more
   than 0.05 on both of A's axes and ``|B.bottom - A.top| <= 0.01`` (the scene contract's
   relation). With several supporters B takes the nearest (smallest height gap, then closest
   centre). An object with no supporter whose bottom is more than 0.01 above the floor (a
   hung television, a box lifted off its stand: real rooms have them) stands on the floor in
   the tree and is listed in ``Hierarchy.floating``, so no object is lost, only its height;
   ``keep_floating=False`` *drops* it, and everything it supports, as the paper does.
2. **Wall clustering.** Each floor-standing object goes to its nearest wall (footprint
   distance); when it is within 0.2 of several walls, to the one its footprint projects onto
   most. An object closer to a neighbour than to any wall joins that neighbour's cluster
   (a group of objects that are all closer to each other than to walls goes with the wall
   nearest to any of them). Supported objects follow their supporter.
3. **Inside a cluster** (and among the objects one supporter carries): support first
   (``SUPPORT(supporter, group it carries)``), then surround, then co-occurrence: the two
   closest units (footprint distance between their objects) are merged into a COOC node, the
   larger box first, until one unit is left. (The authors' "touching" relation, gap < 0.15,
   needs no test of its own here: the closest pair, touching ones first, is always merged first.)
4. **WALL** nodes: ``WALL(wall, cluster)``; a wall with nothing against it is a BOX leaf.
   **ROOT**: the floor, then the four walls anticlockwise seen from above.

Surround (the paper's rule: two objects of the same label and similar size on either side of a central
object, distances to it differing by less than 0.35): our reading is that both flankers are
side by side with the centre (footprint distance < 0.5, bottoms within 0.15), lie on
opposite sides of it along one of its two axes (sign of their centre coordinates in its
frame), have the same label and sizes within 0.15 m on every dimension (our threshold), and
their centre distances to the centre differ by less than 0.35. The triple with the smallest
difference is merged first. Children order: the centre, then the two flankers by increasing
angle of their centres around the centre's centre, measured anticlockwise from its front
axis in [0, 2 pi).

ROOT convention (``convention``, default ``tree.ROOT_CONVENTION``), ours **walls**: the ROOT's four vectors are
floor->wall k for the wall *leaves* (not the WALL groups' boxes), so in every room they say
"flush against a floor edge, attached on both axes" and a decoded wall never moves with the
objects decoded in front of it. The others: **floor** (the paper: floor->each child's box) and
**chain** (the authors' files: floor->wall1, wall1->wall2, ... between children's boxes;
:mod:`grains_lite.structure.grains_format` converts). **Wall order**:
wall1 is the wall whose inner normal (its front) points along the floor's front axis (+x for
a floor with yaw 0, i.e. the wall at x = -Lx/2, yaw 0); then anticlockwise: the wall at
y = -Ly/2 (yaw pi/2), x = +Lx/2 (yaw pi), y = +Ly/2 (yaw -pi/2). The order is computed from
the walls' yaws relative to the floor's, so a rotated room keeps it.

Group boxes: an internal node's box is the bounding box of its children's boxes, axis-aligned
with and oriented like the first child, spanning their height range. Relative positions:
children 2..k relative to child 1's box (at the ROOT as above), via
:func:`grains_lite.structure.relpos.encode`.
The builder is deterministic: ties are broken by object index.

Speed: this builder computes every pairwise relation of a scene once (supports, footprint
distances), follows each wall chain once, ranks the surround triples once, and keeps the
distance matrix of the units being merged (updated per merge) with each unit's best partner,
so crowded rooms cost about the square of their object count, not its fourth power.
:mod:`grains_lite.structure.hierarchy_reference` is the same builder written plainly; the tests hold
the two to the same trees, bit for bit.
"""

from __future__ import annotations

import json
import math
import os
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from grains_lite.scenes.format import (
    Box,
    Scene,
    atomic_write,
    box_array,
)
from grains_lite.scenes.geometry import (  # the support relation: step 1
    SUPPORT_Z_TOL,
    find_supporters,
)
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure import relpos
from grains_lite.structure.tree import ROOT_CONVENTION, Node, NodeType, wall_leaf

# The authors' thresholds (metres) and ours where the paper gives none. Support's two
# (overlap on both of the lower box's axes, |bottom - top|, also "standing on the floor") are
# the scene contract's, in grains_lite.scenes.geometry.
SIDE_BY_SIDE = 0.5  # footprint distance for side by side ...
SIDE_BY_SIDE_Z = 0.15  # ... with bottoms this close in height
SURROUND_DIFF = 0.35  # flankers' distances to the centre differ by less than this
SIMILAR_SIZE = 0.15  # ours: flankers' sizes differ by less than this on every dimension
WALL_NEAR = 0.2  # within this of several walls: the wall the footprint projects onto most

RELPOS_DIGITS = 6  # rounding of relpos in JSON trees


@dataclass(frozen=True)
class Dropped:
    """An object the builder could not place, and why."""

    object_index: int
    category: str
    reason: str


@dataclass
class Hierarchy:
    """A scene's hierarchy: the ROOT node and the objects left out of it."""

    root: Node
    dropped: list[Dropped] = field(default_factory=list)
    scene_id: str = ""
    room_type: str = ""
    floating: list[int] = field(default_factory=list)  # raised, unsupported, on the floor here
    convention: str = ROOT_CONVENTION  # what the ROOT's vectors relate (structure.tree)

    @property
    def kept(self) -> list[int]:
        """Object indices of the leaves, left to right."""
        return [n.object_index for n in self.root.leaves()]


# ---------------------------------------------------------------- geometry


def footprint_distances(boxes: list[Box]) -> np.ndarray:
    """Pairwise Euclidean distances between footprints (0 where they overlap), (N, N).

    Separating-axis test for overlap, else the smallest corner-to-edge distance both ways;
    x and y kept apart so every array is (N, N, 4, 4) at most (the same floats as
    :func:`grains_lite.structure.hierarchy_reference.footprint_distances`, a little faster).
    """
    arr = box_array(boxes)
    n = len(arr)
    c, s = np.cos(arr[:, 6])[:, None], np.sin(arr[:, 6])[:, None]
    lf = np.array([1.0, -1.0, -1.0, 1.0]) * (arr[:, 3:4] / 2)
    ls = np.array([1.0, 1.0, -1.0, -1.0]) * (arr[:, 4:5] / 2)
    x = arr[:, 0:1] + lf * c - ls * s  # (N, 4) corners
    y = arr[:, 1:2] + lf * s + ls * c
    # separating-axis test: j's corners on i's front and side axes, against i's own interval
    separated = np.zeros((n, n), dtype=bool)
    for pu in (c[:, :, None] * x + s[:, :, None] * y, -s[:, :, None] * x + c[:, :, None] * y):
        lo, hi = pu.min(-1), pu.max(-1)  # (N, N)
        own_lo, own_hi = np.diag(lo)[:, None], np.diag(hi)[:, None]
        separated |= (lo > own_hi + 1e-12) | (hi < own_lo - 1e-12)
    separated |= separated.T
    # corner k of i to edge m of j
    nxt = [1, 2, 3, 0]
    dx, dy = x[:, nxt] - x, y[:, nxt] - y  # (N, 4) edge vectors
    ax, ay = x[:, None, :, None], y[:, None, :, None]
    px, py, ex, ey = (
        x[None, :, None, :],
        y[None, :, None, :],
        dx[None, :, None, :],
        dy[None, :, None, :],
    )
    t = np.clip(((ax - px) * ex + (ay - py) * ey) / np.maximum(ex * ex + ey * ey, 1e-18), 0, 1)
    rx, ry = ax - (px + t * ex), ay - (py + t * ey)
    dist = np.sqrt(rx * rx + ry * ry).min(axis=(2, 3))
    dist = np.minimum(dist, dist.T)
    out = np.where(separated, dist, 0.0)
    np.fill_diagonal(out, 0.0)
    return out


def group_box(boxes: list[Box], category: str = "group") -> Box:
    """Bounding box of ``boxes``, axis-aligned with and oriented like the first one.

    A child turned by a multiple of 90 degrees (within ``relpos.ALIGN_TOL``) is measured
    with the exact angle, as :func:`grains_lite.structure.relpos.encode` does (files round the yaws).
    Plain floats: these lists are short, and this runs for every internal node.
    """
    first = boxes[0]
    c, s = math.cos(first.yaw), math.sin(first.yaw)
    fx, fy = first.center[0], first.center[1]
    umin = vmin = math.inf
    umax = vmax = -math.inf
    quarter = math.pi / 2
    for b in boxes:
        dx, dy = b.center[0] - fx, b.center[1] - fy
        u, v = c * dx + s * dy, -s * dx + c * dy
        rel = b.yaw - first.yaw
        q = round(rel / quarter)
        if abs(rel - q * quarter) < relpos.ALIGN_TOL:
            rel = q * quarter
        ca, sa = abs(math.cos(rel)), abs(math.sin(rel))
        hu = (ca * b.size[0] + sa * b.size[1]) / 2
        hv = (sa * b.size[0] + ca * b.size[1]) / 2
        umin, umax = min(umin, u - hu), max(umax, u + hu)
        vmin, vmax = min(vmin, v - hv), max(vmax, v + hv)
    mu, mv = (umin + umax) / 2, (vmin + vmax) / 2
    bottom, top = min(b.bottom for b in boxes), max(b.top for b in boxes)
    return Box(
        category,
        (fx + c * mu - s * mv, fy + s * mu + c * mv, (bottom + top) / 2),
        (umax - umin, vmax - vmin, top - bottom),
        first.yaw,
    )


def make_node(ntype: NodeType, children: list[Node]) -> Node:
    """An internal node with its group box; :func:`encode_relpos` fills in the vectors."""
    return Node(ntype, list(children), box=group_box([c.box for c in children], ntype.name.lower()))


def relpos_pairs(node: Node, convention: str = ROOT_CONVENTION) -> list[tuple[Box, Box]]:
    """(reference, target) boxes of an internal node's vectors, in order; at the ROOT as
    ``convention`` says (one of :data:`grains_lite.structure.tree.ROOT_CONVENTIONS`)."""
    boxes = [c.box for c in node.children]
    if node.type == NodeType.ROOT:
        if convention == "chain":
            return list(zip(boxes[:-1], boxes[1:], strict=True))
        if convention == "walls":
            return [(boxes[0], wall_leaf(c).box) for c in node.children[1:]]
    return [(boxes[0], b) for b in boxes[1:]]


def encode_relpos(root: Node, convention: str = ROOT_CONVENTION) -> None:
    """Set ``relpos`` of every internal node from its children's boxes (one vectorised call;
    ``convention``: the ROOT's, as in :func:`relpos_pairs`)."""
    nodes = [n for n in root.postorder() if not n.is_leaf]
    pairs = [p for n in nodes for p in relpos_pairs(n, convention)]
    vecs = relpos.encode_many(box_array([r for r, _ in pairs]), box_array([t for _, t in pairs]))
    start = 0
    for n in nodes:
        k = len(n.children) - 1
        n.relpos = vecs[start : start + k]
        start += k


def base_leaf(node: Node) -> Node:
    """The leaf reached by following first children (the supporter, the centre...)."""
    while not node.is_leaf:
        node = node.children[0]
    return node


def diagonal(box: Box) -> float:
    return math.sqrt(sum(s * s for s in box.size))


# ---------------------------------------------------------------- steps


def order_walls(floor: Box, walls: list[tuple[int, Box]]) -> list[int]:
    """Object indices of the walls: wall1 faces along the floor's front, then anticlockwise."""

    def key(item: tuple[int, Box]) -> tuple[float, int]:
        rel = float(relpos.wrap_angle(item[1].yaw - floor.yaw + math.pi / 4))
        return (rel, item[0])

    return [i for i, _ in sorted(walls, key=key)]


def wall_clusters(
    boxes: list[Box], floor_objects: list[int], walls: list[int], dist: np.ndarray
) -> dict[int, list[int]]:
    """Wall object index -> the floor-standing objects clustered with it (sorted).

    Each object's nearest neighbour in one argmin per row; the chains of "closer to a
    neighbour than to a wall" are followed once each (every object remembers its wall).
    """
    arr = box_array(boxes)
    rows = dist.tolist()

    def nearest_wall(i: int) -> int:
        near = [w for w in walls if rows[i][w] <= WALL_NEAR]
        if len(near) >= 2:
            e = relpos.extent_in_frame(arr[near], np.repeat(arr[i : i + 1], len(near), 0))
            proj = np.minimum(e["v"] + e["hv"], e["rv"]) - np.maximum(e["v"] - e["hv"], -e["rv"])
            return max(
                zip(near, proj, strict=True),
                key=lambda wp: (wp[1], -rows[i][wp[0]], -walls.index(wp[0])),
            )[0]
        return min(walls, key=lambda w: (rows[i][w], walls.index(w)))

    between = dist[np.ix_(floor_objects, floor_objects)]
    np.fill_diagonal(between, np.inf)
    nearest = between.argmin(1).tolist() if len(floor_objects) > 1 else []  # first of ties
    target: dict[int, tuple[str, int]] = {}
    for k, i in enumerate(floor_objects):
        j = floor_objects[nearest[k]] if nearest else -1
        if j >= 0 and rows[i][j] < min(rows[i][w] for w in walls):
            target[i] = ("object", j)
        else:
            target[i] = ("wall", nearest_wall(i))

    wall_of: dict[int, int] = {}

    def resolve(start: int) -> int:
        i, path, seen = start, [], set()
        while target[i][0] == "object" and i not in wall_of:
            if i in seen:  # a group closer to each other than to walls
                cycle = path[path.index(i) :]
                k = min(cycle, key=lambda c: (min(rows[c][w] for w in walls), c))
                target[k] = ("wall", nearest_wall(k))
                return resolve(start)
            path.append(i)
            seen.add(i)
            i = target[i][1]
        w = wall_of[i] if i in wall_of else target[i][1]
        for p in path:
            wall_of[p] = w
        return w

    clusters: dict[int, list[int]] = {w: [] for w in walls}
    for i in floor_objects:
        clusters[resolve(i)].append(i)
    return {w: sorted(c) for w, c in clusters.items()}


def surround_difference(c: Node, x: Node, y: Node, dist: np.ndarray) -> float | None:
    """How much the flankers' distances to the centre differ when (c; x, y) is a surround
    (centre ``c``, flankers ``x`` and ``y``: leaves or SUPPORT units), else None."""
    if x.children and x.type != NodeType.SUPPORT or y.children and y.type != NodeType.SUPPORT:
        return None
    cb, xb, yb = base_leaf(c), base_leaf(x), base_leaf(y)
    C, X, Y = cb.box, xb.box, yb.box
    if X.category != Y.category:
        return None
    if max(abs(a - b) for a, b in zip(X.size, Y.size, strict=True)) >= SIMILAR_SIZE:
        return None
    for o in (xb, yb):
        if dist[cb.object_index, o.object_index] >= SIDE_BY_SIDE:
            return None
        if abs(o.box.bottom - C.bottom) >= SIDE_BY_SIDE_Z:
            return None
    pts = np.array([X.center[:2], Y.center[:2]])
    u, v = relpos.to_frame(np.array(C.center[:2]), C.yaw, pts)
    if not (u[0] * u[1] < 0 or v[0] * v[1] < 0):
        return None
    diff = abs(math.hypot(u[0], v[0]) - math.hypot(u[1], v[1]))
    return diff if diff < SURROUND_DIFF else None


def angle_around(c: Node, x: Node) -> float:
    """Angle of ``x``'s centre around ``c``'s, anticlockwise from ``c``'s front, in [0, 2 pi)."""
    C = base_leaf(c).box
    u, v = relpos.to_frame(np.array(C.center[:2]), C.yaw, np.array(base_leaf(x).box.center[:2]))
    return float(relpos.wrap_angle(math.atan2(v, u)))


def merge_surrounds(
    units: list[Node], dist: np.ndarray, rows: list[list[float]] | None = None
) -> list[Node]:
    """Merge every surround triple among ``units`` (best first) into SURROUND nodes.

    A triple's difference depends only on its objects, and a merge only takes units away
    (the flankers) or makes one unit a centre for good, so the candidate triples are ranked
    once, by (difference, centre, flankers) in the units' order, and taken in that order
    while their units are still free. Candidates: flankers side by side with the centre.
    """
    n = len(units)
    if n < 3:
        return list(units)
    rows = dist.tolist() if rows is None else rows
    base = [base_leaf(u).object_index for u in units]
    boxes = [base_leaf(u).box for u in units]
    bottom = [b.bottom for b in boxes]
    flank = [k for k in range(n) if _flanker(units[k])]
    triples = []
    for c in range(n):
        near, low = rows[base[c]], bottom[c]
        side = [
            k
            for k in flank
            if k != c and near[base[k]] < SIDE_BY_SIDE and abs(bottom[k] - low) < SIDE_BY_SIDE_Z
        ]
        for a, x in enumerate(side):
            for y in side[a + 1 :]:
                if boxes[x].category != boxes[y].category:
                    continue
                diff = surround_difference(units[c], units[x], units[y], dist)
                if diff is not None:
                    triples.append((diff, c, x, y))
    out = list(units)
    free = [True] * n  # not taken as a flanker
    centre = [False] * n  # a SURROUND now: no longer a flanker
    for _, c, x, y in sorted(triples):
        if not (free[c] and free[x] and free[y]) or centre[x] or centre[y]:
            continue
        xs = sorted((out[x], out[y]), key=lambda u: angle_around(out[c], u))
        out[c] = make_node(NodeType.SURROUND, [out[c], *xs])
        centre[c], free[x], free[y] = True, False, False
    return [u for k, u in enumerate(out) if free[k]]


def _flanker(u: Node) -> bool:
    """Whether a unit may flank a surround: a leaf or a SUPPORT unit."""
    return not u.children or u.type == NodeType.SUPPORT


class _Closest:
    """The units being merged, with their closest-object distances and centre distances,
    and each unit's best partner; the greedy co-occurrence merging asks it for the pair with
    the smallest key ``(distance, centre distance, i, j)`` (units in their original order)."""

    def __init__(self, units: list[Node], rows: list[list[float]]):
        self.units = list(units)
        n = len(units)
        leaves = [[v.object_index for v in u.leaves()] for u in units]
        self.near = [[0.0] * n for _ in range(n)]
        self.centre = [[0.0] * n for _ in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                d = min(rows[a][b] for a in leaves[i] for b in leaves[j])
                self.near[i][j] = self.near[j][i] = d
                self.set_centre(i, j)
        self.alive = list(range(n))
        self.best = {i: self.row_best(i) for i in self.alive}

    def set_centre(self, i: int, j: int) -> None:
        a, b = min(i, j), max(i, j)
        d = math.dist(self.units[a].box.center[:2], self.units[b].box.center[:2])
        self.centre[i][j] = self.centre[j][i] = d

    def key(self, i: int, j: int) -> tuple[float, float, int, int]:
        return (self.near[i][j], self.centre[i][j], min(i, j), max(i, j))

    def row_best(self, i: int) -> tuple[float, float, int, int]:
        return min(self.key(i, j) for j in self.alive if j != i)

    def merge_closest(self) -> None:
        """Merge the closest pair into a COOC node (larger box first) in the first's place."""
        _, _, i, j = min(self.best.values())
        a, b = self.units[i], self.units[j]
        if diagonal(b.box) > diagonal(a.box):
            a, b = b, a
        self.units[i] = make_node(NodeType.COOC, [a, b])
        self.alive.remove(j)
        del self.best[j]
        for k in self.alive:
            if k != i:
                self.near[i][k] = self.near[k][i] = min(self.near[i][k], self.near[j][k])
                self.set_centre(i, k)
        if len(self.alive) > 1:
            self.best[i] = self.row_best(i)
        for k in self.alive:
            if k == i:
                continue
            partner = self.best[k][2] if self.best[k][3] == k else self.best[k][3]
            if partner in (i, j):
                self.best[k] = self.row_best(k)
            else:
                self.best[k] = min(self.best[k], self.key(k, i))


def build_group(units: list[Node], dist: np.ndarray, rows: list[list[float]] | None = None) -> Node:
    """One node for a set of units: surround first, then greedy co-occurrence (``rows``:
    ``dist`` as nested lists, when the caller has them)."""
    rows = dist.tolist() if rows is None else rows
    units = merge_surrounds(units, dist, rows)
    if len(units) == 1:
        return units[0]
    closest = _Closest(units, rows)
    while len(closest.alive) > 1:
        closest.merge_closest()
    return closest.units[closest.alive[0]]


# ---------------------------------------------------------------- the builder


def unsupported(
    objs: list[Box], furniture: list[int], supporter: dict[int, int], floor: Box, keep: bool
) -> tuple[list[int], dict[int, str]]:
    """The raised objects supported by nothing (more than ``SUPPORT_Z_TOL`` above the floor,
    no supporter), and the objects dropped with the reason: none when ``keep`` (the floating
    objects then stand on the floor in the tree), else the floating ones and, recursively,
    whatever stands on a dropped object."""
    floating = [
        i for i in furniture if i not in supporter and objs[i].bottom - floor.top > SUPPORT_Z_TOL
    ]
    dropped: dict[int, str] = {}
    if keep:
        return floating, dropped
    for i in floating:
        dropped[i] = (
            f"supported by nothing: bottom {objs[i].bottom:.4f} m above the floor "
            "and no object under it"
        )
    changed = True
    while changed:  # whatever stands on a dropped object goes too
        changed = False
        for i, a in supporter.items():
            if a in dropped and i not in dropped:
                dropped[i] = f"its supporter (object {a}, {objs[a].category}) was dropped"
                changed = True
    return floating, dropped


def _leaf(scene: Scene, i: int) -> Node:
    return Node(NodeType.BOX, box=scene.objects[i], object_index=i)


def build_hierarchy(
    scene: Scene, keep_floating: bool = True, convention: str = ROOT_CONVENTION
) -> Hierarchy:
    """The hierarchy of ``scene`` by the paper's heuristic (see the module docstring);
    ``keep_floating=False``: drop raised objects supported by nothing, as the paper does;
    ``convention``: what the ROOT's vectors relate."""
    objs = scene.objects
    floors = [i for i, o in enumerate(objs) if o.category == FLOOR]
    walls = [i for i, o in enumerate(objs) if o.category == WALL]
    if len(floors) != 1 or len(walls) != 4:
        raise ValueError(
            f"scene {scene.id!r}: objects: expected one floor and four walls, "
            f"found {len(floors)} floor(s) and {len(walls)} wall(s)"
        )
    floor = objs[floors[0]]
    walls = order_walls(floor, [(i, objs[i]) for i in walls])
    furniture = [i for i, o in enumerate(objs) if o.category not in (FLOOR, WALL)]
    supporter = find_supporters(objs, furniture)

    floating, dropped = unsupported(objs, furniture, supporter, floor, keep_floating)
    kept = [i for i in furniture if i not in dropped]
    carried: dict[int, list[int]] = {i: [] for i in kept}
    for i in kept:
        if i in supporter:
            carried[supporter[i]].append(i)
    floor_objects = [i for i in kept if i not in supporter]

    dist = footprint_distances(objs)
    rows = dist.tolist()

    def unit(i: int) -> Node:
        if not carried[i]:
            return _leaf(scene, i)
        group = build_group([unit(j) for j in carried[i]], dist, rows)
        return make_node(NodeType.SUPPORT, [_leaf(scene, i), group])

    clusters = wall_clusters(objs, floor_objects, walls, dist)
    root_children = [_leaf(scene, floors[0])]
    for w in walls:
        if clusters[w]:
            group = build_group([unit(i) for i in clusters[w]], dist, rows)
            root_children.append(make_node(NodeType.WALL, [_leaf(scene, w), group]))
        else:
            root_children.append(_leaf(scene, w))
    root = make_node(NodeType.ROOT, root_children)
    encode_relpos(root, convention)
    gone = [Dropped(i, objs[i].category, r) for i, r in sorted(dropped.items())]
    return Hierarchy(root, gone, scene.id, scene.room_type, floating, convention)


# ---------------------------------------------------------------- JSON trees


def node_to_dict(node: Node) -> dict:
    if node.is_leaf:
        return {
            "type": node.type.name,
            "category": node.box.category,
            "size": [round(float(s), 4) for s in node.box.size],
            "object_index": node.object_index,
        }
    return {
        "type": node.type.name,
        "children": [node_to_dict(c) for c in node.children],
        "relpos": [[round(float(v), RELPOS_DIGITS) for v in row] for row in node.relpos],
    }


def node_from_dict(d: dict) -> Node:
    """A node from :func:`node_to_dict`; leaf boxes get their size, centre (0, 0, 0), yaw 0
    (positions are not stored: :func:`grains_lite.structure.reconstruct.reconstruct` computes them)."""
    try:
        ntype = NodeType[d["type"]]
    except KeyError:
        raise ValueError(f"tree node: unknown type {d.get('type')!r}") from None
    if ntype == NodeType.BOX:
        box = Box(d["category"], (0.0, 0.0, 0.0), tuple(float(s) for s in d["size"]), 0.0)
        return Node(ntype, box=box, object_index=d.get("object_index"))
    children = [node_from_dict(c) for c in d["children"]]
    vec = np.asarray(d["relpos"], dtype=float).reshape(len(children) - 1, relpos.DIM)
    return Node(ntype, children, relpos=vec)


def hierarchy_to_dict(h: Hierarchy) -> dict:
    return {
        "scene_id": h.scene_id,
        "room_type": h.room_type,
        "root_convention": h.convention,
        "dropped": [
            {"object_index": d.object_index, "category": d.category, "reason": d.reason}
            for d in h.dropped
        ],
        "root": node_to_dict(h.root),
    }


def hierarchy_from_dict(d: dict) -> Hierarchy:
    dropped = [Dropped(x["object_index"], x["category"], x["reason"]) for x in d.get("dropped", [])]
    return Hierarchy(
        node_from_dict(d["root"]), dropped, d.get("scene_id", ""), d.get("room_type", "")
    )


def save_trees(path: str | os.PathLike, hierarchies: list[Hierarchy]) -> None:
    """Write hierarchies as one JSON list, atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump([hierarchy_to_dict(h) for h in hierarchies], f, separators=(",", ":"))

    atomic_write(path, write)


def load_trees(path: str | os.PathLike) -> list[Hierarchy]:
    with open(path, encoding="utf-8") as f:
        return [hierarchy_from_dict(d) for d in json.load(f)]


# ---------------------------------------------------------------- statistics and the command


def node_type_counts(hierarchies: list[Hierarchy]) -> dict[str, int]:
    total: Counter = Counter()
    for h in hierarchies:
        total.update(h.root.count())
    return {t.name: total[t.name] for t in NodeType}


def refresh(root: Node, convention: str = ROOT_CONVENTION) -> Node:
    """Group boxes and 28-D vectors of a placed tree computed again from its leaf boxes, and
    ``object_index`` set to each leaf's place in the rebuilt scene (in place; returns root)."""
    for node in root.postorder():
        if not node.is_leaf:
            node.box = group_box([c.box for c in node.children], node.type.name.lower())
    encode_relpos(root, convention)
    for i, leaf in enumerate(root.leaves()):
        leaf.object_index = i
    return root
