"""Placing many decoded trees at once: :func:`grains_lite.structure.reconstruct.reconstruct`, vectorised.

Taught in ``notebooks/06_sampling.ipynb``. The same two passes as docs/method.md, section 6 and
:mod:`grains_lite.structure.reconstruct` (which is the reference; a test checks both agree), but on the
flat arrays of :class:`grains_lite.model.batched.SampledTrees`, one numpy call per tree level
instead of Python per node:

1. bottom-up by height: each internal node's children are decoded from its 28-D vectors in
   the frame of its first child (at the ROOT, each wall itself, then its group around it; see
   ``GrainsConfig.root_convention``) and its group box is their bounding box;
2. top-down by depth: the floor at the origin, every child's pose composed with its parent's.

Then the walls are snapped to the floor's rectangle (the closure gap before snapping is
measured like :func:`grains_lite.scenes.geometry.wall_gap`), each wall taking the objects placed
against it along (:func:`move_with_walls`), and scenes are built from the leaves in
left-to-right order.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from grains_lite.model.batched import SampledTrees
from grains_lite.model.data import MIN_SIZE, denormalise_rel, denormalise_size
from grains_lite.model.network import GrainsVAE, nearest_size_labels
from grains_lite.model.roles import FLOOR_ROLE, WALL_GROUP, WALL_LEAF, WALL_PAIR, WALL_SLOT
from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.geometry import FLOOR_THICKNESS, WALL_THICKNESS
from grains_lite.structure import relpos
from grains_lite.structure.tree import NodeType

PERMUTATIONS = np.array(list(itertools.permutations(range(4))))  # (24, 4)


@dataclass
class PlacedLeaves:
    """Every leaf of every tree, placed; rows sorted by tree, then left to right."""

    tree: np.ndarray  # (L,)
    role: np.ndarray  # (L,) FLOOR_ROLE, WALL_SLOT / WALL_LEAF (walls) or OBJECT
    label: np.ndarray  # (L,) label index
    boxes: np.ndarray  # (L, 7) cx, cy, cz, front, side, height, yaw
    group: np.ndarray  # (L,) the ROOT slot above the leaf: 0 the floor, 1-4 a wall's group


def label_indices(model, leaf: np.ndarray, role: np.ndarray) -> np.ndarray:
    """Label indices of raw BoxDec outputs (N, leaf_dim) given the nodes' roles.

    Floor and wall leaves of the fixed structure take their label from the role; any other
    leaf takes the argmax over the object labels (every label for ``wall_root="none"``, where
    walls and floor are ordinary leaves), or with ``labels=False`` the label whose mean size
    is nearest.
    """
    if model.cfg.wall_root == "none":
        choices = np.arange(len(model.labels))
    else:
        choices = np.asarray(model.object_labels())
    if model.cfg.labels:
        label = choices[np.argmax(leaf[:, 3:][:, choices], axis=1)]
    else:
        sizes = np.maximum(denormalise_size(leaf[:, :3], model.normalisation()), MIN_SIZE)
        label = nearest_size_labels(model, sizes, choices)
    label = np.where(role == FLOOR_ROLE, model.floor_label, label)
    is_wall = np.isin(role, (WALL_SLOT, WALL_LEAF, WALL_GROUP, WALL_PAIR))
    return np.where(is_wall, model.wall_label, label)


def decode_local(cfg, ref: np.ndarray, size: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Poses (N, 3) of targets relative to references (N, 7), as ``relpos.decode_many``.

    ``"center"``: the reference centre plus the translation in its frame. ``"absolute"``
    vectors are not relative to anything: they are read by :func:`absolute_poses` instead,
    and here placed like centre translations only so that group boxes have some size.
    """
    if cfg.position == "relative":
        return relpos.decode_many(ref, size, vec)
    vec = np.nan_to_num(np.asarray(vec, dtype=float), posinf=0, neginf=0)
    align = np.argmax(vec[:, relpos.ALIGN], axis=1)
    rel = np.where(align > 0, relpos.ALIGN_ANGLES[align], relpos.code_to_angle(vec[:, 0]))
    x, y = relpos.from_frame(ref[:, :2], ref[:, 6], vec[:, 1], vec[:, 2])
    return np.stack([x, y, relpos.wrap_pi(ref[:, 6] + rel)], axis=1)


def absolute_poses(parent: np.ndarray, slot: np.ndarray, depth: np.ndarray, rel: np.ndarray):
    """``position="absolute"``: every node's reference-object pose (x, y, yaw), (M, 3).

    A node in slot 1.. of its parent reads its pose from the parent's vector; a first child
    inherits its parent's; the top (whose reference object is the floor) is the origin.
    """
    pose = np.zeros((len(parent), 3))
    for d in range(1, int(depth.max()) + 1):
        ids = np.flatnonzero(depth == d)
        p, s = parent[ids], slot[ids]
        vec = np.nan_to_num(rel[p, np.maximum(s - 1, 0)], posinf=0, neginf=0)
        own = np.stack([vec[:, 1], vec[:, 2], relpos.wrap_pi(relpos.code_to_angle(vec[:, 0]))], 1)
        pose[ids] = np.where((s >= 1)[:, None], own, pose[p])
    return pose


def leaf_labels(model: GrainsVAE, st: SampledTrees) -> np.ndarray:
    """Argmax label of every node's BoxDec output: floor/wall by role, objects without them
    (:func:`label_indices`: the ablations' rules too)."""
    return label_indices(model, st.leaf, st.role)


def children_and_heights(
    parent: np.ndarray, slot: np.ndarray, depth: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(M, 5) child node ids (-1: none) and (M,) heights (0: leaf) of flat trees."""
    m = len(parent)
    child = np.full((m, 5), -1)
    nonroot = parent >= 0
    child[parent[nonroot], slot[nonroot]] = np.flatnonzero(nonroot)
    height = np.zeros(m, dtype=np.int64)
    for d in range(int(depth.max()), 0, -1):
        ids = np.flatnonzero(depth == d)
        np.maximum.at(height, parent[ids], height[ids] + 1)
    return child, height


def place_samples(model: GrainsVAE, st: SampledTrees) -> PlacedLeaves:
    """Both passes of the reconstruction over all trees of ``st`` at once."""
    stats = model.normalisation()
    cfg = model.cfg
    labels = leaf_labels(model, st)
    m = len(st.type)
    typ, parent, slot, depth = st.type, st.parent, st.slot, st.depth

    def rel(rows: np.ndarray, k: np.ndarray | int) -> np.ndarray:
        """Vectors ``k`` of nodes ``rows`` in metres (only these: st.rel is mostly padding)."""
        return denormalise_rel(st.rel[rows, k], stats)

    size = np.zeros((m, 3))
    leaf = typ == NodeType.BOX
    size[leaf] = np.maximum(denormalise_size(st.leaf[leaf, :3], stats, labels[leaf]), MIN_SIZE)
    child, height = children_and_heights(parent, slot, depth)
    nonroot = parent >= 0

    offset = np.zeros((m, 2))
    local = np.zeros((m, 5, 3))
    bases = np.zeros((m, 5))
    convention = model.cfg.root_convention
    for h in range(1, int(height.max()) + 1):
        nodes = np.flatnonzero((height == h) & ~leaf)
        c = child[nodes]
        valid = c >= 0
        cs = size[np.where(valid, c, 0)]  # (n, 5, 3)
        poses = np.zeros((len(nodes), 5, 3))
        is_root = typ[nodes] == NodeType.ROOT
        own = is_root if convention in ("chain", "walls") else np.zeros_like(is_root)
        a, j = np.nonzero(valid & ~own[:, None] & (np.arange(5) >= 1))  # vs the first child
        if len(a):
            ref = np.zeros((len(a), 7))
            ref[:, 3:6] = cs[a, 0]
            poses[a, j] = decode_local(cfg, ref, cs[a, j, :2], rel(nodes[a], j - 1))
        a, j = np.nonzero(valid & own[:, None] & (np.arange(5) >= 1))  # ROOTs by their own rule
        if convention == "walls" and len(a):  # each vector places the wall; its group follows
            group = child[nodes[a], j]
            alone = leaf[group]
            wall = np.where(alone, group, child[group, 0])
            ref = np.zeros((len(a), 7))
            ref[:, 3:6] = cs[a, 0]
            at = decode_local(cfg, ref, size[wall, :2], rel(nodes[a], j - 1))
            back = np.where(alone[:, None], 0.0, -local[group, 0])  # the group's centre
            poses[a, j] = _compose(at, back)
        if convention == "chain" and own.any():
            r = np.flatnonzero(own)
            for j in range(1, 5):  # the chain floor -> wall1 -> wall2 -> ...
                ref = np.zeros((len(r), 7))
                ref[:, :2] = poses[r, j - 1, :2]
                ref[:, 3:6] = cs[r, j - 1]
                ref[:, 6] = poses[r, j - 1, 2]
                poses[r, j] = decode_local(cfg, ref, cs[r, j, :2], rel(nodes[r], j - 1))
        hu, hv = relpos.rotated_half_extent(cs[..., 0], cs[..., 1], poses[..., 2])
        lo_u = np.where(valid, poses[..., 0] - hu, np.inf).min(1)
        lo_v = np.where(valid, poses[..., 1] - hv, np.inf).min(1)
        hi_u = np.where(valid, poses[..., 0] + hu, -np.inf).max(1)
        hi_v = np.where(valid, poses[..., 1] + hv, -np.inf).max(1)
        off = np.stack([(lo_u + hi_u) / 2, (lo_v + hi_v) / 2], axis=1)
        b = np.zeros((len(nodes), 5))
        stands = (typ[nodes] == NodeType.SUPPORT) | is_root
        b[stands, 1:] = cs[stands, 0, 2][:, None]
        b = np.where(valid, b, 0.0)
        top = np.where(valid, b + cs[..., 2], -np.inf).max(1)
        size[nodes] = np.stack([hi_u - lo_u, hi_v - lo_v, top], axis=1)
        offset[nodes] = off
        poses[..., :2] -= off[:, None, :]
        local[nodes] = poses
        bases[nodes] = b

    pose = np.zeros((m, 3))
    base = np.zeros(m)
    roots = np.flatnonzero(~nonroot)
    pose[roots] = _compose(np.zeros((len(roots), 3)), np.c_[offset[roots], np.zeros(len(roots))])
    first = child[roots, 0]  # the floor stands below z = 0 (the top's first child, if a floor)
    is_floor = (first >= 0) & (labels[first] == model.floor_label) & leaf[first]
    base[roots] = np.where(is_floor, -size[first, 2], 0.0)
    key = np.zeros(m, dtype=np.int64)  # pre-order key: base-6 digits of the path
    group = np.zeros(m, dtype=np.int64)
    top_depth = int(depth.max())
    for d in range(1, top_depth + 1):
        ids = np.flatnonzero(depth == d)
        p = parent[ids]
        pose[ids] = _compose(pose[p], local[p, slot[ids]])
        base[ids] = base[p] + bases[p, slot[ids]]
        key[ids] = key[p] + (slot[ids] + 1) * 6 ** (top_depth - d)
        group[ids] = slot[ids] if d == 1 else group[p]
    if cfg.position == "absolute":  # every object's pose straight from one vector
        pose = absolute_poses(parent, slot, depth, denormalise_rel(st.rel, stats))
    leaves = np.flatnonzero(leaf)
    leaves = leaves[np.lexsort((key[leaves], st.tree[leaves]))]
    boxes = np.zeros((len(leaves), 7))
    boxes[:, :2] = pose[leaves, :2]
    boxes[:, 2] = base[leaves] + size[leaves, 2] / 2
    boxes[:, 3:6] = size[leaves]
    boxes[:, 6] = relpos.wrap_pi(pose[leaves, 2])
    return PlacedLeaves(st.tree[leaves], st.role[leaves], labels[leaves], boxes, group[leaves])


def _compose(parent: np.ndarray, local: np.ndarray) -> np.ndarray:
    x, y = relpos.from_frame(parent[:, :2], parent[:, 2], local[:, 0], local[:, 1])
    return np.stack([x, y, parent[:, 2] + local[:, 2]], axis=1)


def wall_gaps(walls: np.ndarray, floor_xy: np.ndarray) -> np.ndarray:
    """:func:`grains_lite.scenes.geometry.wall_gap` for (N, 4, 7) walls and (N, 2) floor centres."""
    c, s = np.cos(walls[..., 6]), np.sin(walls[..., 6])
    mid = walls[..., :2] + (walls[..., 3] / 2)[..., None] * np.stack([c, s], -1)
    side = (walls[..., 4] / 2)[..., None] * np.stack([-s, c], -1)
    ends = np.stack([mid - side, mid + side], axis=2)  # (N, 4, 2 ends, 2)
    d = walls[..., :2] - floor_xy[:, None, :]
    order = np.argsort(np.arctan2(d[..., 1], d[..., 0]), axis=1, kind="stable")
    ends = np.take_along_axis(ends, order[:, :, None, None], axis=1)
    nxt = np.roll(ends, -1, axis=1)
    dist = np.linalg.norm(ends[:, :, :, None, :] - nxt[:, :, None, :, :], axis=-1)
    return dist.reshape(len(walls), 4, 4).min(-1).max(-1)


def wall_sides(floor_size: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """The contract walls (N, 4, 7) at x = -Lx/2, y = -Ly/2, x = +Lx/2, y = +Ly/2."""
    lx, ly = floor_size[:, 0], floor_size[:, 1]
    t = WALL_THICKNESS
    out = np.zeros((len(lx), 4, 7))
    out[:, 0, :2] = np.c_[-lx / 2 - t / 2, np.zeros_like(lx)]
    out[:, 1, :2] = np.c_[np.zeros_like(lx), -ly / 2 - t / 2]
    out[:, 2, :2] = np.c_[lx / 2 + t / 2, np.zeros_like(lx)]
    out[:, 3, :2] = np.c_[np.zeros_like(lx), ly / 2 + t / 2]
    out[..., 3] = t
    out[:, [0, 2], 4] = ly[:, None]
    out[:, [1, 3], 4] = lx[:, None]
    out[..., 6] = [0.0, math.pi / 2, math.pi, -math.pi / 2]
    return out


def snap_wall_arrays(floor: np.ndarray, walls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Snap (N, 7) floors and (N, 4, 7) walls: floor at the origin with yaw 0 and thickness
    0.1 (its placement already puts it at the origin), each wall onto one side of the floor
    rectangle, keeping its height; walls go to sides by the assignment (one wall per side)
    that minimises the summed centre distances."""
    floor = floor.copy()
    floor[:, :2] = 0.0
    floor[:, 2] = -FLOOR_THICKNESS / 2
    floor[:, 5] = FLOOR_THICKNESS
    floor[:, 6] = 0.0
    target = wall_sides(floor[:, 3:5], walls[..., 5])
    dist = np.linalg.norm(walls[:, :, None, :2] - target[:, None, :, :2], axis=-1)  # (N, w, s)
    cost = dist[:, np.arange(4)[None, :], PERMUTATIONS].sum(-1)  # (N, 24)
    perm = PERMUTATIONS[np.argmin(cost, axis=1)]  # wall i -> side perm[i]
    snapped = np.take_along_axis(target, perm[:, :, None], axis=1)
    snapped[..., 5] = walls[..., 5]
    snapped[..., 2] = walls[..., 5] / 2
    return floor, snapped


def move_with_walls(
    boxes: np.ndarray,
    tree: np.ndarray,
    group: np.ndarray,
    trees: np.ndarray,
    wall_rows: np.ndarray,
    before: np.ndarray,
) -> None:
    """Move every object with the wall it was placed against (in place).

    ``tree``, ``group``: each box's tree and ROOT slot (as in :class:`PlacedLeaves`);
    ``trees``: the (R,) trees whose (R, 4) ``wall_rows`` were snapped; ``before``: their
    (R, 4, 7) walls before snapping (``boxes[wall_rows]`` holds them after).
    Each object under wall k's group gets the rigid motion (turn, then shift) that took wall k
    to its side of the rectangle, so what stands against a wall still stands against it.
    """
    after = boxes[wall_rows]
    row_of = np.full(tree.max() + 1 if len(tree) else 0, -1)
    row_of[trees] = np.arange(len(trees))
    in_room = row_of[tree] >= 0
    obj = np.flatnonzero(in_room & (group > 0) & ~np.isin(np.arange(len(boxes)), wall_rows))
    if not len(obj):
        return
    k = row_of[tree[obj]], group[obj] - 1
    old, new = before[k], after[k]
    turn = new[:, 6] - old[:, 6]
    c, s = np.cos(turn), np.sin(turn)
    dx, dy = boxes[obj, 0] - old[:, 0], boxes[obj, 1] - old[:, 1]
    boxes[obj, 0] = new[:, 0] + c * dx - s * dy
    boxes[obj, 1] = new[:, 1] + s * dx + c * dy
    boxes[obj, 6] = relpos.wrap_pi(boxes[obj, 6] + turn)


def build_scenes(
    model: GrainsVAE, placed: PlacedLeaves, ids: list[str], snap: bool = True
) -> tuple[list[Scene], np.ndarray]:
    """Scenes (objects left to right) and each scene's closure gap before snapping.

    A scene without exactly one floor and four walls (possible for the ablation
    ``wall_root="none"``) has an infinite gap and is not snapped; it fails the format check
    of :func:`grains_lite.evaluation.metrics.evaluate` (``valid``) but is still a :class:`Scene`.
    """
    n = len(ids)
    boxes = placed.boxes.copy()
    is_floor = placed.label == model.floor_label
    is_wall = placed.label == model.wall_label
    room = (np.bincount(placed.tree[is_floor], minlength=n) == 1) & (
        np.bincount(placed.tree[is_wall], minlength=n) == 4
    )
    floor_rows = np.flatnonzero(is_floor & room[placed.tree])
    wall_rows = np.flatnonzero(is_wall & room[placed.tree]).reshape(-1, 4)
    gaps = np.full(n, np.inf)
    if room.any():
        gaps[room] = wall_gaps(boxes[wall_rows], boxes[floor_rows, :2])
    if snap and room.any():
        before = boxes[wall_rows]
        boxes[floor_rows], boxes[wall_rows] = snap_wall_arrays(boxes[floor_rows], before)
        if model.cfg.wall_root == "full":  # groups are ROOT slots only with a ROOT
            move_with_walls(
                boxes, placed.tree, placed.group, np.flatnonzero(room), wall_rows, before
            )
    names = model.labels
    cats = [names[i] for i in placed.label]
    x, y, z, front, side, up, yaw = boxes.T.tolist()
    centres, sizes = zip(x, y, z, strict=True), zip(front, side, up, strict=True)
    objs = list(map(Box, cats, centres, sizes, yaw))  # every room's boxes
    starts = np.searchsorted(placed.tree, np.arange(n + 1)).tolist()
    room_type = model.room_type
    return [Scene(room_type, ids[t], objs[starts[t] : starts[t + 1]]) for t in range(n)], gaps
