"""Plausibility metrics of generated scenes against a reference set (``grains-lite evaluate``).

Taught in ``notebooks/01_scenes_and_data.ipynb`` (on our own data) and used on model samples
in ``notebooks/06_sampling.ipynb``. :func:`evaluate` returns a flat dict; the command prints
it as JSON on its last line. Every metric, precisely:

- ``valid``: fraction of sample lines (scenes) that pass the format check of
  :func:`grains_lite.scenes.format.check_scene_dict` (JSON, exactly one floor and four walls, finite
  numbers, positive sizes, categories in the room type's label set). All other metrics are
  computed on the valid scenes only.
- ``wall_gap_max`` / ``wall_gap_mean``: per scene, the *closure gap* is the largest distance,
  over the four pairs of adjacent walls, between the closest end points of the two walls'
  inner faces (the face on the wall's front side, ``thickness / 2`` from its centre, as long
  as its side extent). Walls are ordered by the angle of their centre around the floor
  centre; adjacent = consecutive in that order. A closed rectangle has gap 0. A scene without
  exactly four walls has an infinite gap. ``walls_closed`` is the fraction of scenes with a
  gap of at most :data:`CLOSED_TOL` (5 cm).
- ``inside``: fraction of furniture objects whose four footprint corners lie inside the floor
  rectangle enlarged by :data:`INSIDE_TOL` (1 cm).
- ``overlap_scenes``: fraction of scenes in which two floor-standing objects (bottom at most
  :data:`RAISED` above the floor, rugs excepted) overlap by more than :data:`OVERLAP_FRAC`
  (10%) of the smaller footprint's area (exact polygon intersection).
- ``supported``: fraction of raised objects (bottom above :data:`RAISED` = 1 cm) that rest on
  a supporter by the contract's relation (footprint overlap above 5 cm on both of the
  supporter's axes, bottom within 1 cm of its top). 1.0 when there are no raised objects.
- ``category_kl``: KL(reference || samples) of the furniture category frequencies (floor and
  walls excluded) over the room type's label set. Both distributions are smoothed with
  :data:`KL_EPS` pseudo-counts per category: p_c = (n_c + eps) / (N + eps K), so a category
  that the samples never produce costs a finite amount. In nats.
- ``copies``: fraction of samples that copy a training scene. Sample S copies training scene
  T when (1) both have the same multiset of categories (floor included, walls excluded), and
  (2) after matching the objects of each category one to one (Hungarian assignment on centre
  distance), every matched pair has centres within :data:`COPY_DIST` (5 cm), every size
  component within 5 cm and yaws within :data:`COPY_ANGLE` (5 degrees, modulo 360). The
  training set defaults to the reference set.
- ``objects_per_scene``: mean number of objects besides floor and walls (``reference_objects``
  for the reference set).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from grains_lite.scenes.format import (
    Scene,
    SceneFormatError,
    check_file,
    check_scene_dict,
    load_scenes,
    scene_from_dict,
)

# The collision and closure measures are geometric predicates (scenes.geometry, where the
# sampler and the clean-up use them too); evaluate() scores with them, and here they are named.
from grains_lite.scenes.geometry import (  # noqa: F401
    OVERLAP_FRAC,
    RAISED,
    inside_room,
    overlapping,
    overlapping_pairs,
    supports,
    wall_gap,
)
from grains_lite.scenes.labels import FLOOR, WALL, labels_for

CLOSED_TOL = 0.05  # m
INSIDE_TOL = 0.01  # m
KL_EPS = 0.5  # pseudo-counts per category
COPY_DIST = 0.05  # m
COPY_ANGLE = math.radians(5.0)


def _load(scenes: str | os.PathLike | list[Scene], room: str | None = None):
    """(valid scenes, number of scenes read) from a path or a list of scenes."""
    if isinstance(scenes, (str, os.PathLike)):
        good, problems = check_file(Path(scenes), room)
        bad_lines = {p.line for p in problems}
        return good, len(good) + len(bad_lines)
    good = []
    for s in scenes:
        d = s.to_dict()
        if not check_scene_dict(d, room):
            good.append(scene_from_dict(d))
    return good, len(scenes)


def supported_counts(scene: Scene) -> tuple[int, int]:
    """(raised objects resting on a supporter, raised objects)."""
    furn = scene.furniture
    raised = [b for b in furn if b.bottom > RAISED]
    ok = sum(any(a is not b and supports(a, b) for a in furn) for b in raised)
    return ok, len(raised)


def category_frequencies(scenes: list[Scene], labels: list[str], eps: float = KL_EPS):
    """Smoothed furniture category distribution over ``labels``."""
    index = {c: i for i, c in enumerate(labels)}
    n = np.zeros(len(labels))
    for s in scenes:
        for o in s.furniture:
            if o.category in index:
                n[index[o.category]] += 1
    return (n + eps) / (n.sum() + eps * len(labels))


def category_kl(samples: list[Scene], reference: list[Scene], eps: float = KL_EPS) -> float:
    """KL(reference || samples) of smoothed category frequencies, in nats."""
    room = reference[0].room_type
    labels = [c for c in labels_for(room) if c not in (FLOOR, WALL)]
    p = category_frequencies(reference, labels, eps)
    q = category_frequencies(samples, labels, eps)
    return float(np.sum(p * np.log(p / q)))


def _objects(scene: Scene) -> list:
    return [o for o in scene.objects if o.category != WALL]


def _signature(scene: Scene) -> tuple:
    return tuple(sorted(o.category for o in _objects(scene)))


def is_copy(a: Scene, b: Scene, dist: float = COPY_DIST, angle: float = COPY_ANGLE) -> bool:
    """Whether ``a`` copies ``b`` (see the module docstring)."""
    if _signature(a) != _signature(b):
        return False
    by_cat: dict[str, tuple[list, list]] = {}
    for o in _objects(a):
        by_cat.setdefault(o.category, ([], []))[0].append(o)
    for o in _objects(b):
        by_cat[o.category][1].append(o)
    for xs, ys in by_cat.values():
        ca = np.array([o.center for o in xs])
        cb = np.array([o.center for o in ys])
        cost = np.linalg.norm(ca[:, None] - cb[None], axis=-1)
        rows, cols = linear_sum_assignment(cost)
        for i, j in zip(rows, cols, strict=True):
            u, v = xs[i], ys[j]
            if cost[i, j] > dist:
                return False
            if max(abs(p - q) for p, q in zip(u.size, v.size, strict=True)) > dist:
                return False
            d = (u.yaw - v.yaw + math.pi) % (2 * math.pi) - math.pi
            if abs(d) > angle:
                return False
    return True


def copy_fraction(samples: list[Scene], train: list[Scene]) -> float:
    """Fraction of ``samples`` that copy some scene of ``train``."""
    index: dict[tuple, list[Scene]] = {}
    for t in train:
        index.setdefault(_signature(t), []).append(t)
    hits = 0
    for s in samples:
        fs = s.floor.size
        for t in index.get(_signature(s), []):
            ft = t.floor.size
            if (
                abs(fs[0] - ft[0]) <= COPY_DIST
                and abs(fs[1] - ft[1]) <= COPY_DIST
                and is_copy(s, t)
            ):
                hits += 1
                break
    return hits / len(samples) if samples else 0.0


def evaluate(samples, reference, train=None) -> dict:
    """All metrics of the module docstring; arguments are paths or lists of scenes."""
    ref, _ = _load(reference)
    if not ref:
        raise ValueError("evaluate: the reference set has no valid scene")
    room = ref[0].room_type
    good, total = _load(samples, room)
    tr = ref if train is None else _load(train, room)[0]
    out: dict = {"room_type": room, "samples": total, "valid": len(good) / total if total else 0.0}
    if not good:
        return out
    gaps = np.array([wall_gap(s) for s in good])
    finite = gaps[np.isfinite(gaps)]
    inside = np.concatenate([inside_room(s, tol=INSIDE_TOL) for s in good] + [np.ones(0, bool)])
    sup = np.array([supported_counts(s) for s in good]).sum(0)
    out.update(
        walls_closed=float(np.mean(gaps <= CLOSED_TOL)),
        wall_gap_max=float(gaps.max()) if np.all(np.isfinite(gaps)) else None,
        wall_gap_mean=float(finite.mean()) if len(finite) else None,
        inside=float(inside.mean()) if len(inside) else 1.0,
        overlap_scenes=float(np.mean([overlapping(s) for s in good])),
        supported=float(sup[0] / sup[1]) if sup[1] else 1.0,
        category_kl=category_kl(good, ref),
        copies=copy_fraction(good, tr),
        objects_per_scene=float(np.mean([len(s.furniture) for s in good])),
        reference_objects=float(np.mean([len(s.furniture) for s in ref])),
    )
    return out


def read_reference(path: str | os.PathLike, room: str | None = None) -> list[Scene]:
    """The scenes of a reference (or training) file: at least one, every one valid, all of
    one room type (``room`` when given); anything else is an error naming the file."""
    scenes = load_scenes(path, room)
    if not scenes:
        raise ValueError(f"{path}: no scene to compare with")
    rooms = sorted({s.room_type for s in scenes})
    if len(rooms) > 1:
        raise ValueError(f"{path}: scenes of several room types {rooms}; expected one")
    return scenes


def check_samples(path: str | os.PathLike, room: str) -> str | None:
    """Refuse a samples file that cannot be scored: unreadable, empty, of another room type,
    or with no valid scene. Returns a warning when some (not all) scenes are invalid."""
    good, problems = check_file(path)
    for p in problems:
        if p.field == "file":
            raise SceneFormatError([p])
    total = len(good) + len({p.line for p in problems})
    if total == 0:
        raise ValueError(f"{path}: no scene to score")
    for s in good:
        if s.room_type != room:
            raise ValueError(
                f"{path}: scene {s.id!r} is a {s.room_type}, the reference holds {room} scenes"
            )
    if not good:
        raise ValueError(f"{path}: none of the {total} scene(s) is valid (first: {problems[0]})")
    if problems:
        bad = len({p.line for p in problems})
        return f"{path}: {bad} of {total} scene(s) invalid, scored as such (first: {problems[0]})"
    return None
