"""Messy rooms: the generator's clean rooms perturbed the way real rooms are untidy.

The synthetic rooms of :mod:`grains_lite.scenes.synth` keep the scene geometry contract exactly:
millimetre grid, walls spanning the floor, no interpenetration, exact contacts. Real scans and
hand-made scenes do not, and the hierarchy builder has to cope with them. :func:`messy_scene`
takes a clean room and, with the rates of :data:`MESSY` (each field says what it models),
moves centres off the grid, jitters sizes, cuts walls short to the objects against them,
pushes neighbours a few centimetres into each other, tucks chairs under desks, stands objects
on rugs, lifts a few objects off what they rest on, and makes a few boxes degenerate. Every
supported object follows its supporter and rests on its top (within a few millimetres), as in
real files. A messy room does not satisfy the contract; that is the point.

Every draw comes from the generator passed in, in a fixed order, so the same seed gives the
same rooms (:func:`grains_lite.scenes.synth.generate_scenes` with ``messy=True``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grains_lite.scenes.format import Box, Scene, box_array
from grains_lite.scenes.geometry import (
    SUPPORT_OVERLAP,
    axis_overlaps,
    box_axes,
    footprints,
    penetration,
    support_matrix,
)
from grains_lite.scenes.labels import FLOOR, WALL


@dataclass(frozen=True)
class MessyRates:
    """How untidy a messy room is; lengths in metres."""

    # Centres are drawn off the millimetre grid: objects placed by hand or scanned sit a few
    # millimetres from where a tidy layout would put them (normal, standard deviation).
    position_sd: float = 0.004
    # Modelled objects are not exactly their catalogue sizes: each side scaled by a factor
    # uniform in 1 +- this.
    size_jitter: float = 0.03
    # Real walls often stop short of the floor's corners: each wall, with this probability,
    # spans only the objects standing within ``wall_reach`` of it plus a margin up to
    # ``wall_margin`` at each end (or a random 40-90 % of its length if nothing is near).
    wall_cut: float = 0.5
    wall_reach: float = 0.6
    wall_margin: float = 0.3
    # Neighbours touching or nearly touching (gap below ``neighbour_gap``) are pushed into
    # each other, with this probability per object, by up to ``overlap_depth``.
    overlap: float = 0.3
    neighbour_gap: float = 0.1
    overlap_depth: float = 0.04
    # A chair within ``tuck_reach`` of a desk or table is, with this probability, pushed
    # under it by 0.1-0.25 m (its footprint overlaps the desk's).
    tuck: float = 0.5
    tuck_reach: float = 0.6
    # An object standing on a rug's area stands on the rug (bottom at the rug's top, so the
    # rug supports it) with this probability, instead of sinking through it.
    on_rug: float = 0.5
    # Contacts are not exact: a supported object's bottom is off its supporter's top by a
    # uniform amount up to this (inside the support relation's 0.01 tolerance).
    contact_noise: float = 0.004
    # Objects resting on nothing (a television or mirror hung on a wall, a bed whose box
    # starts at its frame, a lamp floating above its stand): with this probability per
    # object, lifted 0.02-0.3 m above what it stood on (real bedrooms: about 0.6 % of objects).
    hover: float = 0.006
    # Degenerate boxes: with this probability per room, one object carrying nothing becomes
    # as thin as a file can write (0.1 mm deep) or tiny (every side 2-20 mm), half each.
    degenerate: float = 0.15
    thin: float = 1e-4


MESSY = MessyRates()
RUG = "rug"
TUCK_UNDER = ("desk", "table", "dressing_table")


def _supporters(arr: np.ndarray) -> list[int]:
    """For each box, the box it rests on exactly (closest top), or -1."""
    sup = support_matrix(arr)
    top, bottom = arr[:, 2] + arr[:, 5] / 2, arr[:, 2] - arr[:, 5] / 2
    out = []
    for b in range(len(arr)):
        cands = [a for a in np.flatnonzero(sup[:, b]) if abs(bottom[b] - top[a]) < 1e-6]
        out.append(int(min(cands, key=lambda a: (abs(bottom[b] - top[a]), a))) if cands else -1)
    return out


def _descendants(parent: list[int], i: int) -> list[int]:
    """``i`` and everything resting on it, directly or not."""
    out, todo = [], [i]
    while todo:
        k = todo.pop()
        out.append(k)
        todo += [j for j, p in enumerate(parent) if p == k]
    return out


def _move(arr: np.ndarray, parent: list[int], i: int, dx: float, dy: float) -> None:
    for k in _descendants(parent, i):
        arr[k, 0] += dx
        arr[k, 1] += dy


def _gap_push(arr: np.ndarray, i: int, j: int, depth: np.ndarray) -> tuple[float, float]:
    """A move of box i towards box j along the dominant axis between their centres, by their
    gap plus ``depth`` (so they overlap by about ``depth``)."""
    d = arr[j, :2] - arr[i, :2]
    gap = max(0.0, -float(penetration(arr[[i, j]])[0, 1]))
    axis = int(np.argmax(np.abs(d)))
    step = np.zeros(2)
    step[axis] = np.sign(d[axis]) * (gap + float(depth))
    return float(step[0]), float(step[1])


def _standing(arr: np.ndarray, cats: list[str], parent: list[int]) -> list[int]:
    return [i for i in range(len(arr)) if parent[i] < 0 and cats[i] != RUG]


def _cut_wall(wall: Box, furn: np.ndarray, rng: np.random.Generator, rates: MessyRates) -> Box:
    """The wall shortened along its length to the objects near it (see :class:`MessyRates`)."""
    w = box_array([wall])[0]
    axes = box_axes(w[None])[0]
    half = w[4] / 2
    if len(furn):
        rel = footprints(furn) - w[:2]  # (N, 4, 2)
        u, v = rel @ axes[0], rel @ axes[1]  # along the wall's front (into the room), its length
        near = (u.min(1) < rates.wall_reach + w[3] / 2) & (u.max(1) > 0)
    else:
        near = np.zeros(0, dtype=bool)
    m1, m2 = rng.uniform(0, rates.wall_margin, 2)
    if near.any():
        lo = max(-half, float(v[near].min()) - m1)
        hi = min(half, float(v[near].max()) + m2)
    else:
        length = 2 * half * rng.uniform(0.4, 0.9)
        lo = -half + (2 * half - length) * float(rng.random())
        hi = lo + length
    mid = (lo + hi) / 2
    cx, cy = w[:2] + mid * axes[1]
    return Box(
        wall.category, (float(cx), float(cy), wall.center[2]), (w[3], hi - lo, w[5]), wall.yaw
    )


def messy_scene(scene: Scene, rng: np.random.Generator, rates: MessyRates = MESSY) -> Scene:
    """``scene`` made untidy as :class:`MessyRates` says (floor kept, walls possibly cut)."""
    furn = [o for o in scene.objects if o.category not in (FLOOR, WALL)]
    cats = [o.category for o in furn]
    arr = box_array(furn)
    n = len(arr)
    parent = _supporters(arr) if n else []
    # sizes, then centres off the grid (supported objects move with their supporter)
    arr[:, 3:6] *= 1 + rng.uniform(-rates.size_jitter, rates.size_jitter, (n, 3))
    for i in range(n):
        if parent[i] < 0:
            _move(arr, parent, i, *rng.normal(0, rates.position_sd, 2))
    for i in range(n):
        if parent[i] >= 0:
            _move(arr, parent, i, *rng.normal(0, rates.position_sd, 2))
    # chairs under desks, then neighbours into each other
    for i in _standing(arr, cats, parent):
        if cats[i] != "chair" or rng.random() >= rates.tuck:
            continue
        desks = [j for j in _standing(arr, cats, parent) if cats[j] in TUCK_UNDER]
        if desks:
            gaps = -penetration(arr[[i, *desks]])[0, 1:]
            k = int(np.argmin(gaps))
            if gaps[k] < rates.tuck_reach:
                _move(arr, parent, i, *_gap_push(arr, i, desks[k], rng.uniform(0.1, 0.25)))
    standing = _standing(arr, cats, parent)
    for i in standing:
        if rng.random() >= rates.overlap or len(standing) < 2:
            continue
        others = [j for j in standing if j != i]
        gaps = -penetration(arr[[i, *others]])[0, 1:]
        k = int(np.argmin(gaps))
        if 0 <= gaps[k] < rates.neighbour_gap:
            depth = rng.uniform(0.005, rates.overlap_depth)
            _move(arr, parent, i, *_gap_push(arr, i, others[k], depth))
    # objects standing on rugs
    for r in [i for i in range(n) if cats[i] == RUG and parent[i] < 0]:
        for i in _standing(arr, cats, parent):
            on = axis_overlaps(_box(RUG, arr[r]), _box(cats[i], arr[i])) > SUPPORT_OVERLAP
            if rng.random() < rates.on_rug and np.all(on):
                parent[i] = r
    # lifted objects, degenerate boxes, then every bottom from its supporter's top
    lift = np.where(rng.random(n) < rates.hover, rng.uniform(0.02, 0.3, n), 0.0)
    if n and rng.random() < rates.degenerate:
        leaves = [i for i in range(n) if i not in parent]
        if leaves:
            i = leaves[int(rng.integers(len(leaves)))]
            if rng.random() < 0.5:
                arr[i, 3] = rates.thin
            else:
                arr[i, 3:6] = rng.uniform(0.002, 0.02, 3)
    noise = rng.uniform(-rates.contact_noise, rates.contact_noise, n)
    bottom = np.zeros(n)
    for i in sorted(range(n), key=lambda k: len(_chain(parent, k))):
        p = parent[i]
        bottom[i] = (0.0 if p < 0 else bottom[p] + arr[p, 5] + noise[i]) + lift[i]
    arr[:, 2] = bottom + arr[:, 5] / 2
    walls = [o for o in scene.objects if o.category == WALL]
    walls = [_cut_wall(w, arr, rng, rates) if rng.random() < rates.wall_cut else w for w in walls]
    boxes = [_box(c, r) for c, r in zip(cats, arr, strict=True)]
    return Scene(scene.room_type, scene.id, [scene.floor, *walls, *boxes])


def _box(category: str, row: np.ndarray) -> Box:
    return Box(category, tuple(map(float, row[:3])), tuple(map(float, row[3:6])), float(row[6]))


def _chain(parent: list[int], i: int) -> list[int]:
    """``i``'s supporters, nearest first."""
    out = []
    while parent[i] >= 0:
        i = parent[i]
        out.append(i)
    return out
