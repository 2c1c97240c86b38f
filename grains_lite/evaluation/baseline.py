"""A baseline without hierarchy: every object drawn independently from training statistics.

Taught in ``notebooks/07_evaluation.ipynb``. It answers "what does the hierarchy buy?": the
baseline knows how many objects of each label a room has, how large they are and where in a
room they stand, but nothing about how objects relate to each other.

:func:`sample_baseline` builds a scene as follows (every draw from a seeded generator):

1. **Room.** The floor size (Lx, Ly) and the wall height of a random training scene; floor and
   four walls exactly as the scene geometry contract places them.
2. **Counts.** For each furniture label c independently, a count drawn from the empirical
   distribution of the number of c's per training scene (zeros included). Draws whose total
   falls outside the training range of objects per scene are redrawn (up to
   :data:`MAX_REDRAWS` times, then the last draw is kept).
3. **Objects.** Each object copies one random training *instance* of its label: its size, its
   centre normalised by the room's half lengths (u = x / (Lx / 2), v = y / (Ly / 2)), its yaw
   relative to its nearest wall (the inward normal of the floor edge closest to its
   centre) and its bottom height. In the new room the centre is (u Lx / 2, v Ly / 2), the
   yaw is the new nearest wall's inward normal plus the relative yaw, and the object is then
   shifted (not resized) so that its footprint lies inside the floor when it fits. Raised
   objects keep their training bottom height, with nothing placed under them on purpose.

No collision handling and no support: the metrics (overlap, supported), the co-occurrence
similarity (labels are independent) and the relative positions show what is missing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.geometry import FLOOR_THICKNESS, WALL_THICKNESS, footprints
from grains_lite.scenes.labels import FLOOR, WALL

MAX_REDRAWS = 20
# inward normal yaw of the floor edge at -x, -y, +x, +y (the contract's wall yaws)
EDGE_YAW = (0.0, math.pi / 2, math.pi, -math.pi / 2)


def room_boxes(lx: float, ly: float, height: float) -> list[Box]:
    """Floor and four walls of an lx x ly room, as the scene geometry contract places them."""
    t = WALL_THICKNESS
    return [
        Box(FLOOR, (0.0, 0.0, -FLOOR_THICKNESS / 2), (lx, ly, FLOOR_THICKNESS), 0.0),
        Box(WALL, (-lx / 2 - t / 2, 0.0, height / 2), (t, ly, height), 0.0),
        Box(WALL, (0.0, -ly / 2 - t / 2, height / 2), (t, lx, height), math.pi / 2),
        Box(WALL, (lx / 2 + t / 2, 0.0, height / 2), (t, ly, height), math.pi),
        Box(WALL, (0.0, ly / 2 + t / 2, height / 2), (t, lx, height), -math.pi / 2),
    ]


def nearest_edge(x: float, y: float, lx: float, ly: float) -> int:
    """Index into :data:`EDGE_YAW` of the floor edge closest to (x, y)."""
    d = (x + lx / 2, y + ly / 2, lx / 2 - x, ly / 2 - y)
    return int(np.argmin(d))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class BaselineStats:
    """What the baseline keeps of the training scenes."""

    room_type: str
    rooms: np.ndarray  # (S, 3): Lx, Ly, wall height
    labels: list[str]
    count_hist: dict[str, np.ndarray]  # label -> counts per training scene (S,)
    # label -> (K, 7): front, side, height, u, v, yaw relative to nearest wall, bottom
    instances: dict[str, np.ndarray]
    total_range: tuple[int, int]


def fit_baseline(train: list[Scene]) -> BaselineStats:
    """Counts, rooms and object instances (normalised positions, relative yaws) of ``train``."""
    if not train:
        raise ValueError("fit_baseline: no training scenes")
    room = train[0].room_type
    labels = sorted({o.category for s in train for o in s.furniture})
    rooms, counts = [], {c: np.zeros(len(train), int) for c in labels}
    inst: dict[str, list] = {c: [] for c in labels}
    for k, s in enumerate(train):
        lx, ly = s.floor.size[0], s.floor.size[1]
        rooms.append((lx, ly, max(w.size[2] for w in s.walls) if s.walls else 2.8))
        for o in s.furniture:
            counts[o.category][k] += 1
            x, y = o.center[0], o.center[1]
            rel = _wrap(o.yaw - EDGE_YAW[nearest_edge(x, y, lx, ly)])
            inst[o.category].append((*o.size, x / (lx / 2), y / (ly / 2), rel, o.bottom))
    totals = [len(s.furniture) for s in train]
    return BaselineStats(
        room,
        np.array(rooms),
        labels,
        counts,
        {c: np.array(v) for c, v in inst.items()},
        (min(totals), max(totals)),
    )


def _place(row: np.ndarray, category: str, lx: float, ly: float) -> Box:
    f, s, h, u, v, rel, bottom = row
    x, y = u * lx / 2, v * ly / 2
    yaw = _wrap(EDGE_YAW[nearest_edge(x, y, lx, ly)] + rel)
    box = Box(category, (x, y, bottom + h / 2), (f, s, h), yaw)
    fp = footprints([box])[0]
    dx = dy = 0.0
    for axis, half in ((0, lx / 2), (1, ly / 2)):
        lo, hi = fp[:, axis].min(), fp[:, axis].max()
        shift = 0.0
        if hi - lo <= 2 * half:
            shift = max(0.0, -half - lo) - max(0.0, hi - half)
        if axis == 0:
            dx = shift
        else:
            dy = shift
    return Box(category, (x + dx, y + dy, bottom + h / 2), (f, s, h), yaw)


def sample_baseline(train: list[Scene] | BaselineStats, n: int, seed: int = 0) -> list[Scene]:
    """``n`` baseline scenes (see the module docstring); the same seed gives the same scenes."""
    st = train if isinstance(train, BaselineStats) else fit_baseline(train)
    rng = np.random.default_rng(seed)
    lo, hi = st.total_range
    scenes = []
    for i in range(n):
        lx, ly, height = st.rooms[rng.integers(len(st.rooms))]
        for _ in range(MAX_REDRAWS):
            counts = {c: int(h[rng.integers(len(h))]) for c, h in st.count_hist.items()}
            if lo <= sum(counts.values()) <= hi:
                break
        objects = room_boxes(float(lx), float(ly), float(height))
        for c in st.labels:
            rows = st.instances[c]
            for _ in range(counts[c]):
                objects.append(_place(rows[rng.integers(len(rows))], c, float(lx), float(ly)))
        scenes.append(Scene(st.room_type, f"{st.room_type}_baseline{seed}_{i:06d}", objects))
    return scenes
