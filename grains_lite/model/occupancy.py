"""What the ROOT has decoded so far, as a picture of the floor: the input of ``OccupancyRootDec``.

This repository's, not the paper's (``GrainsConfig.root_decoder="occupancy"``; taught in
``notebooks/13_why_rooms_collide.ipynb``). The coordinated ROOT decoder knows the *codes* of
the wall groups it has emitted, not where their objects ended up; which objects collide changes
over distances in code space far smaller than those between rooms. The occupancy decoder is told
the result instead: before it emits wall group k, it reads a map of the floor (the floor's frame,
each side scaled to [-1, 1], ``GrainsConfig.occupancy_grid`` cells along each) whose cells hold
the fraction covered by the floor-standing objects (rugs aside, as the overlap metric counts
them) of groups 0..k-1.

- Training (teacher forcing): the maps come from the training room itself
  (:func:`tree_occupancy`, computed once in :func:`grains_lite.model.data.flatten_trees`).
- Sampling: the map of step k needs groups 0..k-1 decoded *and placed*
  (:func:`grains_lite.model.stepwise.decoded_occupancy`, a layer above the placement).

With ``GrainsConfig.occupancy_frame="wall"`` the decoder reads the map before wall k turned so
that wall k is always the same side of it (:func:`wall_frame_order`): what stands at the corner
wall k shares with wall k - 1 falls on the same cells for every wall, where the floor's frame
puts each wall's corners on other cells.
"""

from __future__ import annotations

import functools

import numpy as np

from grains_lite.scenes.geometry import RAISED
from grains_lite.scenes.labels import RUG
from grains_lite.structure.tree import ARITY, Node, NodeType

SUBSAMPLE = 3  # points per cell side, averaged into the cell's covered fraction
STEPS = ARITY[NodeType.ROOT]  # one map per ROOT child: the floor, then the four walls
FEATURES = 64  # the width a map is read into (OccupancyRootDec)


@functools.cache
def cell_points(grid: int) -> np.ndarray:
    """(grid * grid * SUBSAMPLE**2, 2) float32 sample points in the floor's unit square
    [-1, 1]^2: the SUBSAMPLE**2 points of each cell consecutive, the cells row by row (x
    slowest). Cached: treat as read-only."""
    centre = (np.arange(grid) + 0.5) / grid * 2.0 - 1.0
    offset = ((np.arange(SUBSAMPLE) + 0.5) / SUBSAMPLE - 0.5) * (2.0 / grid)
    x = centre[:, None, None, None] + offset[None, None, :, None]
    y = centre[None, :, None, None] + offset[None, None, None, :]
    x, y = np.broadcast_arrays(x, y)
    return np.stack([x, y], -1).reshape(-1, 2).astype(np.float32)


def coverage_reference(boxes: np.ndarray, half: np.ndarray, grid: int) -> np.ndarray:
    """(L, grid * grid) fraction of every cell covered by each box's footprint, in float32 (the
    share of the cell's sample points inside the rotated footprint): every box against every
    point, the readable form of :func:`coverage`.

    ``boxes`` (L, 7): cx, cy, cz, front, side, height, yaw in the floor's frame (metres);
    ``half`` (L, 2): the half-lengths of the floor each box stands in."""
    b, h = boxes.astype(np.float32), half.astype(np.float32)
    pts = cell_points(grid)
    dx = pts[None, :, 0] * h[:, 0:1] - b[:, 0:1]  # (L, P) metres from the box's centre
    dy = pts[None, :, 1] * h[:, 1:2] - b[:, 1:2]
    c, s = np.cos(b[:, 6:7]), np.sin(b[:, 6:7])
    inside = np.abs(c * dx + s * dy) <= b[:, 3:4] / 2  # along the box's front axis
    inside &= np.abs(c * dy - s * dx) <= b[:, 4:5] / 2
    hits = inside.reshape(len(b), grid * grid, SUBSAMPLE**2).sum(2)
    return hits.astype(np.float32) / SUBSAMPLE**2


def coverage(boxes: np.ndarray, half: np.ndarray, grid: int) -> np.ndarray:
    """:func:`coverage_reference`, equal to it bit for bit, testing each box only against the
    points of the cells within one cell of its bounding rectangle (every other point is outside
    it by more than a cell): a window of a few cells where the reference tests all of them.
    Boxes are taken in buckets of the same window size, one array operation per bucket."""
    b, h = boxes.astype(np.float32), half.astype(np.float32)
    out = np.zeros((len(b), grid * grid), dtype=np.float32)
    if not len(b):
        return out
    pts = cell_points(grid).reshape(grid, grid, SUBSAMPLE**2, 2)
    c, s = np.cos(b[:, 6:7]), np.sin(b[:, 6:7])
    reach = (
        np.stack(  # half extents of the bounding rectangle, in the unit square's units
            [
                np.abs(c[:, 0]) * b[:, 3] + np.abs(s[:, 0]) * b[:, 4],
                np.abs(s[:, 0]) * b[:, 3] + np.abs(c[:, 0]) * b[:, 4],
            ],
            -1,
        )
        / 2
        / h
    )
    centre = b[:, :2] / h
    with np.errstate(invalid="ignore"):
        lo = np.floor((centre - reach + 1) / 2 * grid) - 1
        hi = np.floor((centre + reach + 1) / 2 * grid) + 1
    bad = ~np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)  # these take the whole floor
    lo[bad], hi[bad] = 0, grid - 1
    lo = np.clip(lo, 0, grid - 1).astype(np.int64)
    span = np.clip(hi, 0, grid - 1).astype(np.int64) - lo + 1  # cells along x and y, >= 1
    for wx, wy in np.unique(span, axis=0):
        rows = np.flatnonzero((span[:, 0] == wx) & (span[:, 1] == wy))
        ix = (lo[rows, 0:1] + np.arange(wx))[:, :, None]  # (R, wx, 1)
        iy = (lo[rows, 1:2] + np.arange(wy))[:, None, :]  # (R, 1, wy)
        p = pts[ix, iy].reshape(len(rows), -1, 2)  # (R, wx * wy * SUBSAMPLE**2, 2)
        br, hr, cr, sr = b[rows], h[rows], c[rows], s[rows]
        dx = p[:, :, 0] * hr[:, 0:1] - br[:, 0:1]
        dy = p[:, :, 1] * hr[:, 1:2] - br[:, 1:2]
        inside = np.abs(cr * dx + sr * dy) <= br[:, 3:4] / 2
        inside &= np.abs(cr * dy - sr * dx) <= br[:, 4:5] / 2
        hits = inside.reshape(len(rows), wx * wy, SUBSAMPLE**2).sum(2)
        cells = (ix * grid + iy).reshape(len(rows), -1)
        out[rows[:, None], cells] = hits.astype(np.float32) / SUBSAMPLE**2
    return out


def sum_rows(values: np.ndarray, key: np.ndarray, n_keys: int) -> np.ndarray:
    """(n_keys, cells) float64: row j the sum of the rows of ``values`` (L, cells) whose key is j
    (sorted into runs and summed with one reduceat; keys without rows give zeros)."""
    out = np.zeros((n_keys, values.shape[1]))
    if len(values):
        key = np.asarray(key)
        order = np.argsort(key, kind="stable")
        keys, first = np.unique(key[order], return_index=True)
        out[keys] = np.add.reduceat(values[order].astype(np.float64), first, axis=0)
    return out


def step_maps(cover: np.ndarray, tree: np.ndarray, group: np.ndarray, n_trees: int) -> np.ndarray:
    """(n_trees, STEPS, cells) maps from the boxes' coverage (L, cells): row k of tree t, the
    cells covered by the boxes of t in the ROOT groups before k (``group``: 0 the floor, 1-4 a
    wall's), clipped to 1."""
    cells = cover.shape[1]
    key = np.asarray(tree) * STEPS + np.asarray(group)
    per_group = sum_rows(cover, key, n_trees * STEPS).reshape(n_trees, STEPS, cells)
    before = np.zeros_like(per_group)
    before[:, 1:] = np.cumsum(per_group, axis=1)[:, :-1]  # groups strictly before k
    return np.clip(before, 0.0, 1.0).astype(np.float32)


def counted(bottom: np.ndarray, is_rug: np.ndarray) -> np.ndarray:
    """Which objects the maps show: the floor-standing ones, rugs aside."""
    return (bottom <= RAISED) & ~is_rug


def tree_occupancy(root: Node, grid: int) -> np.ndarray:
    """(STEPS, grid * grid) maps of one training hierarchy, from its leaves' boxes, in the frame
    of its floor (the ROOT's first child)."""
    floor = root.children[0].box
    c, s = np.cos(floor.yaw), np.sin(floor.yaw)
    rows, groups, bottoms, rugs = [], [], [], []
    for k, child in enumerate(root.children):
        for leaf in child.leaves():
            b = leaf.box
            if leaf is child or (k > 0 and leaf is child.children[0]):  # floor, wall
                continue
            dx, dy = b.center[0] - floor.center[0], b.center[1] - floor.center[1]
            rows.append([c * dx + s * dy, -s * dx + c * dy, 0.0, *b.size, b.yaw - floor.yaw])
            groups.append(k)
            bottoms.append(b.bottom)
            rugs.append(b.category == RUG)
    keep = counted(np.asarray(bottoms, dtype=float), np.asarray(rugs, dtype=bool))
    half = np.array(floor.size[:2]) / 2
    boxes = np.asarray(rows, dtype=float).reshape(-1, 7)[keep]
    groups = np.asarray(groups, int)[keep]
    cover = coverage(boxes, np.tile(half, (len(boxes), 1)), grid)
    return step_maps(cover, np.zeros(len(boxes), int), groups, 1)[0]


@functools.cache
def wall_frame_order(grid: int) -> np.ndarray:
    """(STEPS, grid * grid) int64 cell indices: ``map[order[k]]`` is the map before ROOT child k
    turned a quarter turn anticlockwise per wall after the first, so that wall k stands where
    wall 1 does (the side x = -1; the walls go anticlockwise from x = -1 to y = -1, x = +1,
    y = +1) and its corner with wall k - 1 where wall 1's with wall 4 is. Row 0 (the floor,
    read before any group) and row 1 are the identity. Cached: treat as read-only."""
    ix, iy = np.meshgrid(np.arange(grid), np.arange(grid), indexing="ij")
    x, y = ix.ravel(), iy.ravel()  # the cells of the turned map
    rows = [x * grid + y, x * grid + y]
    for _ in range(2, STEPS):
        x, y = grid - 1 - y, x  # one more quarter turn: (x, y) -> (-y, x) on cell centres
        rows.append(x * grid + y)
    return np.stack(rows).astype(np.int64)


def needs_occupancy(cfg) -> bool:
    """Whether a model of ``cfg`` reads occupancy maps (its ROOT decoder is the occupancy one)."""
    return cfg.root_decoder == "occupancy"


def grid_of(cfg) -> int | None:
    """The side of the maps a model of ``cfg`` reads (``cfg.occupancy_grid``), None if none."""
    return cfg.occupancy_grid if needs_occupancy(cfg) else None
