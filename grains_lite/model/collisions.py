"""Resolving collisions in a generated room: a greedy clean-up after decoding.

Taught in ``notebooks/11_beyond_the_paper.ipynb``, section 4. The decoder places each wall's group from the root
code on its own path, so nothing stops a bed against one wall and a wardrobe against the next
from meeting in the corner: in 1,000 bedrooms of the shipped model, 43% of the rooms have two
floor-standing objects overlapping by more than 10% of the smaller footprint (median depth of
the worst overlap 36 cm), and 3% of the objects stick out of the floor. This module is a
clean-up step after decoding, like snapping the walls: optional (``grains-lite sample
--resolve``; off by default, so that the metrics score the network's own rooms), deterministic,
and it reports what it changed. Guided sampling (:mod:`grains_lite.model.guide`, ``sample
--guide``) avoids most collisions without editing any box, by asking the decoder at better
codes; the two combine (guide, then resolve what is left).

In the floor's frame, each object is represented by the axis-aligned box around its footprint
(exact for objects at 0/90/180/270 degrees, a little larger for rotated ones):

1. **Order.** Floor-standing objects (bottom at most :data:`RAISED`, rugs aside) are taken
   largest footprint first. Each carries what stands on it (the support relation of
   :func:`grains_lite.scenes.geometry.support_matrix`, followed upwards), so a lamp stays on its
   nightstand.
2. **Into the room.** An object that sticks out of the floor rectangle is shifted in, if it fits.
3. **Clear of the others.** If it then overlaps an object already kept (by more than
   :data:`TOL` on both axes), the candidate shifts put one of its edges against an edge of a
   kept object, on x, on y or both. The cheapest candidate that stays in the room and clear
   of every kept object is taken: cost = distance moved + :data:`WALL_COST` for every wall the
   object stood against and leaves.
4. **Or out.** With no candidate within ``max_shift`` (also for step 2), the object and
   everything it carries are removed.

Rugs may lie under anything, and they, like raised objects that rest on nothing, are only
shifted into the room. The floor and walls never
move. Resolving a resolved room changes nothing. Objects passed as ``fixed`` (the furniture a
user placed, :mod:`grains_lite.applications.completion`) are kept first and never move; the
others make way for them.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, field

import numpy as np

from grains_lite.scenes.format import Scene, box_array, boxes_from_array
from grains_lite.scenes.geometry import RAISED, footprints, support_matrix
from grains_lite.scenes.labels import FLOOR, RUG, WALL

TOL = 0.005  # m: boxes overlapping by at most this on an axis are in contact, not colliding
WALL_COST = 0.3  # m of movement that leaving a wall is worth
AGAINST = 0.02  # m: an object this close to a side of the floor stands against that wall
MAX_SHIFT = 1.0  # m: an object that would move further is removed
MIN_SHIFT = 1e-4  # m: shorter moves (rounding) are not made


@dataclass
class Resolution:
    """What :func:`resolve_scene` changed in one room."""

    moved: int = 0  # objects moved (with what they carry)
    removed: list[str] = field(default_factory=list)  # categories of removed objects
    largest_shift: float = 0.0  # m


def collides(box: np.ndarray, others: np.ndarray, tol: float = TOL) -> np.ndarray:
    """For (..., 4) boxes [xmin, ymin, xmax, ymax] against (n, 4) others: (..., n) overlap by
    more than ``tol`` on both axes."""
    b, o = box[..., None, :], others
    ox = np.minimum(b[..., 2], o[:, 2]) - np.maximum(b[..., 0], o[:, 0])
    oy = np.minimum(b[..., 3], o[:, 3]) - np.maximum(b[..., 1], o[:, 1])
    return (ox > tol) & (oy > tol)


def into_room(box: np.ndarray, room: np.ndarray) -> np.ndarray:
    """The (2,) shift that brings ``box`` inside ``room`` (zero on an axis where it cannot fit)."""
    shift = np.zeros(2)
    for a in range(2):
        if box[a + 2] - box[a] <= room[a + 2] - room[a]:
            shift[a] = np.clip(0.0, room[a] - box[a], room[a + 2] - box[a + 2])
    return shift


def walls_touched(boxes: np.ndarray, room: np.ndarray) -> np.ndarray:
    """(..., 4) whether each box stands against the sides x-, y-, x+, y+ of the room."""
    return np.concatenate(
        [boxes[..., :2] <= room[:2] + AGAINST, boxes[..., 2:] >= room[2:] - AGAINST], axis=-1
    )


def best_shift(
    box: np.ndarray, kept: np.ndarray, room: np.ndarray, max_shift: float = MAX_SHIFT
) -> np.ndarray | None:
    """The cheapest (2,) shift that puts ``box`` in the room and clear of ``kept``, or None."""
    xs = np.unique(np.r_[0.0, kept[:, 2] - box[0], kept[:, 0] - box[2]])
    ys = np.unique(np.r_[0.0, kept[:, 3] - box[1], kept[:, 1] - box[3]])
    shifts = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    moved = box + np.c_[shifts, shifts]
    eps = 1e-9
    ok = np.all(moved[:, :2] >= room[:2] - eps, 1) & np.all(moved[:, 2:] <= room[2:] + eps, 1)
    dist = np.hypot(shifts[:, 0], shifts[:, 1])
    ok &= (dist <= max_shift) & ~collides(moved, kept).any(1)
    if not ok.any():
        return None
    left = walls_touched(box, room)[None, :] & ~walls_touched(moved, room)
    cost = dist + WALL_COST * left.sum(1)
    cost[~ok] = np.inf
    return shifts[int(np.argmin(cost))]


def one_supporter(
    support: np.ndarray, boxes: np.ndarray, raised: np.ndarray, is_rug: np.ndarray
) -> np.ndarray:
    """The support matrix (a, b: a carries b) kept to raised objects on non-rugs, each with
    one carrier: the one with the highest top."""
    support = support & raised[None, :] & ~is_rug[:, None]
    top = np.where(support, (boxes[:, 2] + boxes[:, 5] / 2)[:, None], -np.inf)
    best = np.argmax(top, axis=0)
    out = np.zeros_like(support)
    has = support.any(0)
    out[best[has], np.flatnonzero(has)] = True
    return out


def carried(support: np.ndarray) -> list[list[int]]:
    """For each object, every object standing on it, directly or through others."""
    out = []
    for k in range(len(support)):
        seen: set[int] = set()
        todo = [k]
        while todo:
            for b in np.flatnonzero(support[todo.pop()]):
                if b != k and b not in seen:
                    seen.add(int(b))
                    todo.append(int(b))
        out.append(sorted(seen))
    return out


def pinned_objects(support: np.ndarray, fixed: list[int]) -> np.ndarray:
    """(n,) bool: the ``fixed`` objects and every object that carries one of them, directly or
    through others (``support``: a carries b, one carrier each, as :func:`one_supporter`)."""
    out = np.zeros(len(support), bool)
    todo = list(fixed)
    while todo:
        k = todo.pop()
        if not out[k]:
            out[k] = True
            todo.extend(int(a) for a in np.flatnonzero(support[:, k]))
    return out


def resolve_scene(
    scene: Scene, max_shift: float = MAX_SHIFT, fixed: Collection[int] = ()
) -> tuple[Scene, Resolution]:
    """``scene`` with its floor-standing objects clear of each other and inside the floor
    (see the module docstring), and what changed. The input scene is not modified.

    ``fixed``: indices into ``scene.objects`` of objects that never move and are never removed
    (scene completion's user-placed furniture): they are kept first, as they are, and the
    others make way for them. An object that carries a fixed one is fixed too."""
    cats = [o.category for o in scene.objects]
    furn = [i for i, c in enumerate(cats) if c not in (FLOOR, WALL)]
    report = Resolution()
    if not furn:
        return scene, report
    floor = scene.floor
    c, s = np.cos(floor.yaw), np.sin(floor.yaw)
    to_floor = np.array([[c, s], [-s, c]])  # world -> floor frame
    origin = np.array(floor.center[:2])
    half = np.array(floor.size[:2]) / 2
    room = np.r_[-half, half]
    arr = box_array(scene.objects)
    obj = arr[furn]
    corners = (footprints(obj) - origin) @ to_floor.T
    boxes = np.c_[corners.min(1), corners.max(1)]  # (n, 4) in the floor's frame
    bottom = obj[:, 2] - obj[:, 5] / 2
    is_rug = np.array([cats[i] == RUG for i in furn])
    support = one_supporter(support_matrix(obj), obj, bottom > RAISED, is_rug)
    riders = carried(support)
    pinned = pinned_objects(support, [furn.index(i) for i in fixed])
    standing = np.flatnonzero((bottom <= RAISED) & ~is_rug)
    order = standing[np.argsort(-(obj[standing, 3] * obj[standing, 4]), kind="stable")]
    free = np.flatnonzero(~np.isin(np.arange(len(furn)), standing) & ~support.any(0))
    kept: list[int] = [int(k) for k in order if pinned[k]]
    order = order[~pinned[order]]
    free = free[~pinned[free]]
    shift = np.zeros((len(furn), 2))  # in the floor's frame
    gone: set[int] = set()
    for k in [*order, *free]:
        if k in gone or pinned[k]:
            continue
        move = into_room(boxes[k], room)
        solid = k in standing
        if solid and kept and collides(boxes[k] + np.r_[move, move], boxes[kept]).any():
            move = best_shift(boxes[k], boxes[kept], room, max_shift)
        if move is None or np.hypot(*move) > max_shift:
            gone.update([k, *(r for r in riders[k] if not pinned[r])])
            continue
        if solid:
            kept.append(k)
        if np.hypot(*move) < MIN_SHIFT:
            continue
        for j in [k, *(r for r in riders[k] if not pinned[r])]:
            shift[j] += move
            boxes[j] += np.r_[move, move]
        report.moved += 1
        report.largest_shift = max(report.largest_shift, float(np.hypot(*move)))
    if not report.moved and not gone:
        return scene, report
    obj[:, :2] += shift @ to_floor  # floor frame -> world
    arr[furn] = obj
    removed = {furn[k] for k in gone}
    report.removed = [cats[furn[k]] for k in sorted(gone)]
    keep = [i for i in range(len(cats)) if i not in removed]
    objects = boxes_from_array([cats[i] for i in keep], arr[keep])
    return Scene(scene.room_type, scene.id, objects), report


def resolve_scenes(
    scenes: list[Scene], max_shift: float = MAX_SHIFT
) -> tuple[list[Scene], list[Resolution]]:
    """:func:`resolve_scene` for each scene."""
    out = [resolve_scene(s, max_shift) for s in scenes]
    return [s for s, _ in out], [r for _, r in out]


def summary(reports: list[Resolution]) -> dict:
    """Totals over many rooms: rooms changed, objects moved and removed, the largest shift."""
    return {
        "rooms_changed": sum(bool(r.moved or r.removed) for r in reports),
        "objects_moved": sum(r.moved for r in reports),
        "objects_removed": sum(len(r.removed) for r in reports),
        "largest_shift_m": max((r.largest_shift for r in reports), default=0.0),
    }
