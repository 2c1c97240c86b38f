"""The hierarchy builder as first written: readable, and slow on crowded rooms.

:mod:`grains_lite.structure.hierarchy` builds the same trees faster (per scene it computes every pairwise
relation once, keeps a distance matrix between the units being merged and updates it per merge,
and ranks the surround triples once). This module is the specification it is tested against
(``tests/test_hierarchy_equivalence.py``: the same trees, bit for bit, on every shipped room
and on messy ones); read it to see what the builder does, step by step, without the
bookkeeping. The shared pieces (thresholds, predicates, group boxes, vectors) are
:mod:`grains_lite.structure.hierarchy`'s.
"""

from __future__ import annotations

import math

import numpy as np

from grains_lite.scenes.format import Box, Scene, box_array
from grains_lite.scenes.geometry import supports
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure import relpos
from grains_lite.structure.hierarchy import (
    WALL_NEAR,
    Dropped,
    Hierarchy,
    _leaf,
    angle_around,
    diagonal,
    encode_relpos,
    make_node,
    order_walls,
    surround_difference,
    unsupported,
)
from grains_lite.structure.tree import Node, NodeType


def _corners(arr: np.ndarray) -> np.ndarray:
    """Footprint corners (N, 4, 2) of an (N, 7) box array."""
    c, s = np.cos(arr[:, 6]), np.sin(arr[:, 6])
    hf, hs = arr[:, 3:4] / 2, arr[:, 4:5] / 2
    lf = np.array([1.0, -1.0, -1.0, 1.0]) * hf
    ls = np.array([1.0, 1.0, -1.0, -1.0]) * hs
    x = arr[:, 0:1] + lf * c[:, None] - ls * s[:, None]
    y = arr[:, 1:2] + lf * s[:, None] + ls * c[:, None]
    return np.stack([x, y], -1)


def footprint_distances(boxes: list[Box]) -> np.ndarray:
    """Pairwise Euclidean distances between footprints (0 where they overlap), (N, N)."""
    arr = box_array(boxes)
    corners = _corners(arr)  # (N, 4, 2)
    # separating-axis test: overlapping when no box axis separates the two
    c, s = np.cos(arr[:, 6]), np.sin(arr[:, 6])
    axes = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], 1)  # (N, 2, 2)
    proj = np.einsum("iad,jkd->iajk", axes, corners)  # (N, 2, N, 4)
    lo, hi = proj.min(-1), proj.max(-1)
    n = len(arr)
    own_lo, own_hi = lo[np.arange(n), :, np.arange(n)], hi[np.arange(n), :, np.arange(n)]
    sep = (lo > own_hi[:, :, None] + 1e-12) | (hi < own_lo[:, :, None] - 1e-12)  # (N, 2, N)
    separated = sep.any(1)
    separated = separated | separated.T
    # corner-to-edge distances both ways
    a = corners[:, None, :, None, :]  # point: (N, 1, 4, 1, 2)
    p0 = corners[None, :, None, :, :]  # edge start: (1, N, 1, 4, 2)
    p1 = np.roll(corners, -1, axis=1)[None, :, None, :, :]
    d = p1 - p0
    t = np.clip(((a - p0) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-18), 0, 1)
    dist = np.linalg.norm(a - (p0 + t[..., None] * d), axis=-1).min(axis=(2, 3))  # (N, N)
    dist = np.minimum(dist, dist.T)
    out = np.where(separated, dist, 0.0)
    np.fill_diagonal(out, 0.0)
    return out


def find_supporters(boxes: list[Box], furniture: list[int]) -> dict[int, int]:
    """For each supported object, its supporter (object indices)."""
    out = {}
    for b in furniture:
        ub = boxes[b]
        cands = [
            a
            for a in furniture
            if a != b and boxes[a].bottom < ub.bottom and supports(boxes[a], ub)
        ]
        if cands:
            out[b] = min(
                cands,
                key=lambda a: (
                    abs(ub.bottom - boxes[a].top),
                    math.dist(ub.center[:2], boxes[a].center[:2]),
                    a,
                ),
            )
    return out


def wall_clusters(
    boxes: list[Box], floor_objects: list[int], walls: list[int], dist: np.ndarray
) -> dict[int, list[int]]:
    """Wall object index -> the floor-standing objects clustered with it (sorted)."""
    arr = box_array(boxes)

    def nearest_wall(i: int) -> int:
        near = [w for w in walls if dist[i, w] <= WALL_NEAR]
        if len(near) >= 2:
            e = relpos.extent_in_frame(arr[near], np.repeat(arr[i : i + 1], len(near), 0))
            proj = np.minimum(e["v"] + e["hv"], e["rv"]) - np.maximum(e["v"] - e["hv"], -e["rv"])
            return max(
                zip(near, proj, strict=True),
                key=lambda wp: (wp[1], -dist[i, wp[0]], -walls.index(wp[0])),
            )[0]
        return min(walls, key=lambda w: (dist[i, w], walls.index(w)))

    target: dict[int, tuple[str, int]] = {}
    for i in floor_objects:
        d_wall = min(dist[i, w] for w in walls)
        others = [j for j in floor_objects if j != i]
        j = min(others, key=lambda j: (dist[i, j], j)) if others else None
        if j is not None and dist[i, j] < d_wall:
            target[i] = ("object", j)
        else:
            target[i] = ("wall", nearest_wall(i))

    def resolve(i: int) -> int:
        path = []
        while target[i][0] == "object":
            if i in path:  # a group closer to each other than to walls
                cycle = path[path.index(i) :]
                k = min(cycle, key=lambda c: (min(dist[c, w] for w in walls), c))
                target[k] = ("wall", nearest_wall(k))
                return resolve(path[0])
            path.append(i)
            i = target[i][1]
        return target[i][1]

    clusters: dict[int, list[int]] = {w: [] for w in walls}
    for i in floor_objects:
        clusters[resolve(i)].append(i)
    return {w: sorted(c) for w, c in clusters.items()}


def merge_surrounds(units: list[Node], dist: np.ndarray) -> list[Node]:
    """Merge every surround triple among ``units`` (best first) into SURROUND nodes."""
    units = list(units)
    while len(units) >= 3:
        best = None
        for ci, c in enumerate(units):
            for xi in range(len(units)):
                for yi in range(xi + 1, len(units)):
                    if ci in (xi, yi):
                        continue
                    diff = surround_difference(c, units[xi], units[yi], dist)
                    if diff is not None and (best is None or (diff, ci, xi, yi) < best):
                        best = (diff, ci, xi, yi)
        if best is None:
            break
        _, ci, xi, yi = best
        c, x, y = units[ci], units[xi], units[yi]
        x, y = sorted((x, y), key=lambda n: angle_around(c, n))
        units[ci] = make_node(NodeType.SURROUND, [c, x, y])
        units = [u for k, u in enumerate(units) if k not in (xi, yi)]
    return units


def unit_distance(a: Node, b: Node, dist: np.ndarray) -> float:
    """Closest footprint distance between any object of ``a`` and any of ``b``."""
    ia = [n.object_index for n in a.leaves()]
    ib = [n.object_index for n in b.leaves()]
    return float(dist[np.ix_(ia, ib)].min())


def build_group(units: list[Node], dist: np.ndarray) -> Node:
    """One node for a set of units: surround first, then greedy co-occurrence."""
    units = merge_surrounds(units, dist)
    while len(units) > 1:
        best = None
        for i in range(len(units)):
            for j in range(i + 1, len(units)):
                key = (
                    unit_distance(units[i], units[j], dist),
                    math.dist(units[i].box.center[:2], units[j].box.center[:2]),
                    i,
                    j,
                )
                best = key if best is None or key < best else best
        _, _, i, j = best
        a, b = units[i], units[j]
        if diagonal(b.box) > diagonal(a.box):
            a, b = b, a
        units[i] = make_node(NodeType.COOC, [a, b])
        del units[j]
    return units[0]


def build_hierarchy(scene: Scene, keep_floating: bool = True) -> Hierarchy:
    """The hierarchy of ``scene`` by the paper's heuristic (see :mod:`grains_lite.structure.hierarchy`)."""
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

    def unit(i: int) -> Node:
        if not carried[i]:
            return _leaf(scene, i)
        group = build_group([unit(j) for j in carried[i]], dist)
        return make_node(NodeType.SUPPORT, [_leaf(scene, i), group])

    clusters = wall_clusters(objs, floor_objects, walls, dist)
    root_children = [_leaf(scene, floors[0])]
    for w in walls:
        if clusters[w]:
            group = build_group([unit(i) for i in clusters[w]], dist)
            root_children.append(make_node(NodeType.WALL, [_leaf(scene, w), group]))
        else:
            root_children.append(_leaf(scene, w))
    root = make_node(NodeType.ROOT, root_children)
    encode_relpos(root)
    gone = [Dropped(i, objs[i].category, r) for i, r in sorted(dropped.items())]
    return Hierarchy(root, gone, scene.id, scene.room_type, floating)
