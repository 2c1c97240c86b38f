"""Geometric predicates on labelled oriented boxes: footprints, overlaps, support, inside.

Taught in ``notebooks/01_scenes_and_data.ipynb``. These are the checks behind the scene
geometry contract (``docs/geometry_contract.md``): the generator verifies every scene with
:func:`contract_problems` before emitting it, and the plausibility metrics
(:mod:`grains_lite.evaluation.metrics`) use the same predicates on model samples.

Boxes are given either as :class:`grains_lite.scenes.format.Box` objects or as rows of the
``(N, 7)`` array of :func:`grains_lite.scenes.format.box_array`: ``cx, cy, cz, front, side, height,
yaw``. Footprints are convex quadrilaterals (anticlockwise), so overlaps are computed
exactly: the separating-axis test says whether two footprints overlap and by how deep, and
Sutherland-Hodgman clipping gives the area of the intersection.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from grains_lite.scenes.format import Box, Scene, box_array
from grains_lite.scenes.labels import RUG

# Contract thresholds (docs/geometry_contract.md).
SUPPORT_OVERLAP = 0.05  # m: B's footprint overlaps A's by more than this on both of A's axes
SUPPORT_Z_TOL = 0.01  # m: |B.bottom - A.top| at most this
FLOOR_TOL = 1e-6  # m: "bottom at z = 0" for floor-standing objects
AXIS_TOL = 1e-5  # rad: a yaw this close to a multiple of pi/2 counts as axis-aligned
MIN_ROTATION = math.radians(2.0)  # rotated yaws are at least this far from every axis
GRID_SIZE = 0.002  # m: sizes are multiples of this
GRID_CENTER = 0.001  # m: centre coordinates are multiples of this
GRID_ROOM = 0.02  # m: room lengths are multiples of this
WALL_THICKNESS = 0.1  # m: every wall box of the contract
FLOOR_THICKNESS = 0.1  # m: the floor box, its top at z = 0
RAISED = 0.01  # m: an object whose bottom is higher than this is raised
OVERLAP_FRAC = 0.10  # of the smaller footprint: more than this overlapping is a collision


def as_array(boxes: Iterable[Box] | np.ndarray) -> np.ndarray:
    """Boxes as an ``(N, 7)`` float array (arrays pass through)."""
    if isinstance(boxes, np.ndarray):
        return boxes.reshape(-1, 7).astype(float, copy=False)
    return box_array(boxes)


def axis_yaw(yaw: np.ndarray | float, tol: float = AXIS_TOL) -> np.ndarray:
    """``yaw`` snapped to the nearest multiple of pi/2 where within ``tol``, else unchanged.

    Files write axis yaws with 6 decimals (pi/2 as 1.570796), so without snapping an
    axis-aligned box would be rotated by 3e-7 rad and its corners off by 1e-7 m.
    """
    yaw = np.asarray(yaw, dtype=float)
    snapped = np.round(yaw / (np.pi / 2)) * (np.pi / 2)
    return np.where(np.abs(yaw - snapped) <= tol, snapped, yaw)


def footprints(boxes: Iterable[Box] | np.ndarray) -> np.ndarray:
    """Footprint corners of every box, shape ``(N, 4, 2)``, anticlockwise."""
    a = as_array(boxes)
    yaw = axis_yaw(a[:, 6])
    c, s = np.cos(yaw), np.sin(yaw)
    c = np.where(np.abs(c) < 1e-12, 0.0, c)
    s = np.where(np.abs(s) < 1e-12, 0.0, s)
    hf, hs = a[:, 3] / 2, a[:, 4] / 2
    lf = np.array([1.0, -1.0, -1.0, 1.0])[None, :] * hf[:, None]  # (N, 4) local front
    ls = np.array([1.0, 1.0, -1.0, -1.0])[None, :] * hs[:, None]  # (N, 4) local side
    x = a[:, 0:1] + lf * c[:, None] - ls * s[:, None]
    y = a[:, 1:2] + lf * s[:, None] + ls * c[:, None]
    return np.stack([x, y], axis=-1)


def box_axes(boxes: Iterable[Box] | np.ndarray) -> np.ndarray:
    """Unit front and side axes of every box, shape ``(N, 2, 2)``."""
    yaw = axis_yaw(as_array(boxes)[:, 6])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], axis=1)


def polygon_area(poly: np.ndarray) -> float:
    """Area of a simple polygon (shoelace formula); 0 for fewer than three points."""
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2)


def clip_convex(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part of convex polygon ``subject`` inside convex ``clip``.

    Both polygons are ``(K, 2)`` arrays, anticlockwise. Returns the intersection polygon
    (possibly empty, shape ``(0, 2)``).
    """
    out = [tuple(p) for p in subject]
    for i in range(len(clip)):
        if not out:
            break
        ax, ay = clip[i]
        bx, by = clip[(i + 1) % len(clip)]
        ex, ey = bx - ax, by - ay

        def side(p, ax=ax, ay=ay, ex=ex, ey=ey):  # > 0 inside (left of the edge)
            return ex * (p[1] - ay) - ey * (p[0] - ax)

        inp, out = out, []
        for j in range(len(inp)):
            p, q = inp[j], inp[(j + 1) % len(inp)]
            sp, sq = side(p), side(q)
            if sp >= 0:
                out.append(p)
            if (sp >= 0) != (sq >= 0):
                t = sp / (sp - sq)
                out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return np.array(out, dtype=float).reshape(-1, 2)


def overlap_area(a: Box | Sequence[float], b: Box | Sequence[float]) -> float:
    """Exact area of the intersection of two boxes' footprints (m^2)."""
    fa = footprints([a] if isinstance(a, Box) else np.asarray(a, dtype=float))
    fb = footprints([b] if isinstance(b, Box) else np.asarray(b, dtype=float))
    return polygon_area(clip_convex(fa[0], fb[0]))


def support_matrix(
    boxes: Iterable[Box] | np.ndarray,
    min_overlap: float = SUPPORT_OVERLAP,
    z_tol: float = SUPPORT_Z_TOL,
    corners: np.ndarray | None = None,
    axes: np.ndarray | None = None,
) -> np.ndarray:
    """All pairs at once: entry (a, b) is True when box a supports box b (see :func:`supports`).

    ``corners`` and ``axes`` (from :func:`footprints`, :func:`box_axes`) may be passed when
    already computed.
    """
    arr = as_array(boxes)
    corners = footprints(arr) if corners is None else corners  # (N, 4, 2)
    axes = box_axes(arr) if axes is None else axes  # (N, 2, 2)
    rel = corners[None, :, :, :] - arr[:, None, None, 0:2]  # (A, B, 4, 2)
    proj = np.einsum("abkd,aed->abke", rel, axes)  # (A, B, 4, 2): b's corners on a's axes
    half = arr[:, None, 3:5] / 2  # (A, 1, 2)
    ov = np.minimum(proj.max(2), half) - np.maximum(proj.min(2), -half)  # (A, B, 2)
    top = arr[:, 2] + arr[:, 5] / 2
    bottom = arr[:, 2] - arr[:, 5] / 2
    touch = np.abs(bottom[None, :] - top[:, None]) <= z_tol
    out = touch & np.all(ov > min_overlap, axis=-1)
    np.fill_diagonal(out, False)
    return out


def penetration(
    boxes: Iterable[Box] | np.ndarray,
    corners: np.ndarray | None = None,
    axes: np.ndarray | None = None,
) -> np.ndarray:
    """Pairwise overlap depth of footprints by the separating-axis test, shape ``(N, N)``.

    Entry (i, j) is the smallest overlap of the two footprints' projections over the four
    candidate axes (both boxes' front and side axes): positive when the interiors overlap,
    zero when they touch, negative (minus the gap along the best separating axis) when
    they are apart. The diagonal is meaningless and set to ``-inf``.
    """
    corners = footprints(boxes) if corners is None else corners  # (N, 4, 2)
    axes = box_axes(boxes) if axes is None else axes  # (N, 2, 2)
    n = len(corners)
    if n == 0:
        return np.zeros((0, 0))
    proj = np.einsum("iad,jkd->iajk", axes, corners)  # (N, 2, N, 4): j's corners on i's axes
    lo, hi = proj.min(-1), proj.max(-1)  # (N, 2, N)
    own_lo = lo[np.arange(n), :, np.arange(n)]  # (N, 2): i's own interval on its axes
    own_hi = hi[np.arange(n), :, np.arange(n)]
    ov = np.minimum(hi, own_hi[:, :, None]) - np.maximum(lo, own_lo[:, :, None])  # (N, 2, N)
    d = ov.min(1)  # (N, N): on i's axes
    depth = np.minimum(d, d.T)
    np.fill_diagonal(depth, -np.inf)
    return depth


def overlap_lengths(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Overlap lengths (..., 2) of the ``upper`` footprints with the ``lower`` ones on the lower
    boxes' front and side axes, for (..., 7) box arrays that broadcast against each other.

    Each upper box is turned into its lower box's frame: its centre there, and the half
    extents of its rotated footprint on the frame's axes; the overlap on an axis is that of
    the two intervals (negative: the gap between them).
    """
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    rel = np.mod(upper[..., 6] - lower[..., 6], 2 * math.pi)
    rel = np.where(rel >= 2 * math.pi, 0.0, rel)
    c, s = np.cos(lower[..., 6]), np.sin(lower[..., 6])
    dx, dy = upper[..., 0] - lower[..., 0], upper[..., 1] - lower[..., 1]
    u, v = c * dx + s * dy, -s * dx + c * dy
    rc, rs = np.abs(np.cos(rel)), np.abs(np.sin(rel))
    hu = (rc * upper[..., 3] + rs * upper[..., 4]) / 2
    hv = (rs * upper[..., 3] + rc * upper[..., 4]) / 2
    ru, rv = lower[..., 3] / 2, lower[..., 4] / 2
    ou = np.minimum(u + hu, ru) - np.maximum(u - hu, -ru)
    ov = np.minimum(v + hv, rv) - np.maximum(v - hv, -rv)
    return np.stack([ou, ov], -1)


def axis_overlaps(a: Box, b: Box) -> np.ndarray:
    """Overlap lengths of B's footprint with A's on A's front and side axes, shape ``(2,)``."""
    return overlap_lengths(as_array([a])[0], as_array([b])[0])


def supports(
    a: Box, b: Box, min_overlap: float = SUPPORT_OVERLAP, z_tol: float = SUPPORT_Z_TOL
) -> bool:
    """True when A supports B (the contract's relation): B's footprint overlaps A's by more
    than ``min_overlap`` on both of A's axes and ``|B.bottom - A.top| <= z_tol``."""
    if abs(b.bottom - a.top) > z_tol:
        return False
    return bool(np.all(axis_overlaps(a, b) > min_overlap))


def find_supporters(boxes: list[Box], furniture: list[int]) -> dict[int, int]:
    """For each supported object, its supporter (object indices into ``boxes``, among
    ``furniture``): the relation of :func:`supports` for all pairs at once (a supporter's
    bottom is below the object's), then the nearest candidate: smallest height gap, then
    closest centre, then lowest index. The hierarchy builder's first step (lesson 03)."""
    if not furniture:
        return {}
    arr = as_array([boxes[i] for i in furniture])
    ov = overlap_lengths(arr[:, None, :], arr[None, :, :])  # (lower, upper, 2)
    bottom, top = arr[:, 2] - arr[:, 5] / 2, arr[:, 2] + arr[:, 5] / 2
    rel = (bottom[:, None] < bottom[None, :]) & (
        np.abs(bottom[None, :] - top[:, None]) <= SUPPORT_Z_TOL
    )
    rel &= (ov[..., 0] > SUPPORT_OVERLAP) & (ov[..., 1] > SUPPORT_OVERLAP)
    out = {}
    for kb in np.flatnonzero(rel.any(0)):
        b, ub = furniture[kb], boxes[furniture[kb]]
        out[b] = min(
            (furniture[ka] for ka in np.flatnonzero(rel[:, kb])),
            key=lambda a: (
                abs(ub.bottom - boxes[a].top),
                math.dist(ub.center[:2], boxes[a].center[:2]),
                a,
            ),
        )
    return out


def supporter_of(scene: Scene, b: Box, **kw) -> Box | None:
    """The object (not floor or wall) that supports ``b``: among those :func:`supports` says
    do (``kw``: its thresholds), the one with the closest top, then the closest centre."""
    cands = [a for a in scene.furniture if a is not b and supports(a, b, **kw)]
    if not cands:
        return None
    return min(cands, key=lambda a: (abs(b.bottom - a.top), math.dist(b.center[:2], a.center[:2])))


def is_floor_standing(box: Box, tol: float = FLOOR_TOL) -> bool:
    """Bottom at z = 0 (within ``tol``)."""
    return abs(box.bottom) <= tol


def room_extent(scene: Scene) -> tuple[float, float]:
    """Half lengths (X, Y) of the floor rectangle."""
    f = scene.floor
    return f.size[0] / 2, f.size[1] / 2


def inside_room(scene: Scene, boxes: Iterable[Box] | None = None, tol: float = 1e-6) -> np.ndarray:
    """For each box (default: the furniture), whether its footprint lies inside the floor.

    The floor is taken as an oriented box too, so a rotated room works as well.
    """
    boxes = list(scene.furniture if boxes is None else boxes)
    if not boxes:
        return np.zeros(0, dtype=bool)
    f = scene.floor
    axes = box_axes([f])[0]
    corners = footprints(boxes)  # (N, 4, 2)
    local = (corners - np.array(f.center[:2])) @ axes.T  # (N, 4, 2)
    half = np.array(f.size[:2]) / 2 + tol
    return np.all(np.abs(local) <= half, axis=(1, 2))


def wall_gap(scene: Scene) -> float:
    """Largest gap (m) between the inner-face end points of adjacent walls; inf without 4."""
    walls = scene.walls
    if len(walls) != 4:
        return math.inf
    fc = np.array(scene.floor.center[:2])
    ends, angles = [], []
    for w in walls:
        c, s = math.cos(w.yaw), math.sin(w.yaw)
        mid = np.array(w.center[:2]) + w.size[0] / 2 * np.array([c, s])
        side = w.size[1] / 2 * np.array([-s, c])
        ends.append((mid - side, mid + side))
        angles.append(math.atan2(w.center[1] - fc[1], w.center[0] - fc[0]))
    order = np.argsort(angles)
    gap = 0.0
    for i in range(4):
        a, b = ends[order[i]], ends[order[(i + 1) % 4]]
        gap = max(gap, min(float(np.linalg.norm(p - q)) for p in a for q in b))
    return gap


def overlapping_pairs(
    scene: Scene, frac: float = OVERLAP_FRAC, first: bool = False
) -> list[tuple[int, int]]:
    """Pairs (i, j) of indices into ``scene.furniture`` of floor-standing non-rug objects that
    overlap by more than ``frac`` of the smaller footprint (``first``: stop at the first)."""
    idx = [k for k, o in enumerate(scene.furniture) if o.bottom <= RAISED and o.category != RUG]
    objs = [scene.furniture[k] for k in idx]
    if len(objs) < 2:
        return []
    depth = penetration(objs)
    fp = footprints(objs)
    out = []
    for i, j in np.argwhere(np.triu(depth > 0, 1)):
        smaller = min(objs[i].size[0] * objs[i].size[1], objs[j].size[0] * objs[j].size[1])
        if polygon_area(clip_convex(fp[i], fp[j])) > frac * smaller:
            out.append((idx[i], idx[j]))
            if first:
                break
    return out


def overlapping(scene: Scene, frac: float = OVERLAP_FRAC) -> bool:
    """Whether two floor-standing non-rug objects overlap by more than ``frac`` of the smaller
    footprint."""
    return bool(overlapping_pairs(scene, frac, first=True))


def _on_grid(values: np.ndarray, step: float) -> bool:
    k = np.asarray(values, dtype=float) / step
    return bool(np.all(np.abs(k - np.round(k)) < 1e-4))


def contract_problems(scene: Scene, min_objects: int = 3, max_objects: int = 10) -> list[str]:
    """Every way ``scene`` breaks the scene geometry contract (empty list: it holds).

    Checks: object count, floor and walls as specified, the grid, yaws (axis or at least
    2 degrees away), every footprint inside the floor, floor-standing objects (rugs
    excepted) with disjoint footprints, every other object resting exactly on a supporter.
    """
    probs: list[str] = []
    furn = scene.furniture
    if not min_objects <= len(furn) <= max_objects:
        probs.append(f"{len(furn)} objects besides floor and walls")
    f = scene.floor
    lx, ly = f.size[0], f.size[1]
    if f.center != (0.0, 0.0, -0.05) or f.size[2] != 0.1 or f.yaw != 0.0:
        probs.append("floor not at (0, 0, -0.05) with height 0.1 and yaw 0")
    if not _on_grid([lx, ly], GRID_ROOM):
        probs.append("room lengths not multiples of 0.02 m")
    walls = scene.walls
    expect = {
        0: ((-lx / 2 - 0.05, 0.0), ly),
        1: ((0.0, -ly / 2 - 0.05), lx),
        2: ((lx / 2 + 0.05, 0.0), ly),
        3: ((0.0, ly / 2 + 0.05), lx),
    }
    seen = set()
    for w in walls:
        q = int(round(float(axis_yaw(w.yaw)) / (np.pi / 2))) % 4
        (cx, cy), side = expect[q]
        ok = (
            abs(w.center[0] - cx) < 1e-6
            and abs(w.center[1] - cy) < 1e-6
            and abs(w.center[2] - w.size[2] / 2) < 1e-6
            and abs(w.size[0] - 0.1) < 1e-9
            and abs(w.size[1] - side) < 1e-6
            and 2.6 - 1e-9 <= w.size[2] <= 3.0 + 1e-9
        )
        if not ok or q in seen:
            probs.append(f"wall with yaw {w.yaw} not as the contract places it")
        seen.add(q)
    if not furn:
        return probs
    arr = as_array(furn)
    if not _on_grid(arr[:, 3:6], GRID_SIZE) or not _on_grid(arr[:, 0:3], GRID_CENTER):
        probs.append("sizes or centres off the grid")
    yaw = arr[:, 6]
    snapped = np.round(yaw / (np.pi / 2)) * (np.pi / 2)
    dev = np.abs(yaw - snapped)
    if np.any((dev > AXIS_TOL) & (dev < MIN_ROTATION - 1e-6)):
        probs.append("a yaw within 2 degrees of an axis but not on it")
    corners, axes = footprints(arr), box_axes(arr)
    out = np.any(np.abs(corners) > np.array([lx / 2, ly / 2]) + 1e-6, axis=(1, 2))
    for i in np.flatnonzero(out):
        probs.append(f"{furn[i].category} #{i} not inside the room")
    standing = [i for i, b in enumerate(furn) if is_floor_standing(b)]
    solid = [i for i in standing if furn[i].category != "rug"]
    if solid:
        depth = penetration(arr[solid], corners[solid], axes[solid])
        for a, b in np.argwhere(np.triu(depth > 1e-6, 1)):
            probs.append(f"{furn[solid[a]].category} and {furn[solid[b]].category} overlap")
    sup = support_matrix(arr, corners=corners, axes=axes)
    top = arr[:, 2] + arr[:, 5] / 2
    for i, b in enumerate(furn):
        if i in standing:
            continue
        if b.bottom < 0:
            probs.append(f"{b.category} #{i} below the floor")
        elif not np.any(sup[:, i] & (np.abs(b.bottom - top) < 1e-6)):
            probs.append(f"{b.category} #{i} raised but not resting on a supporter")
    return probs
