"""Sampled trees placed and made into scenes: the model's side of the placement.

Taught in ``notebooks/06_sampling.ipynb``. :func:`place_samples` turns the network's outputs
into metres (sizes, offsets, argmax labels) and places every tree of a batch at once with
:func:`grains_lite.structure.placement.place_flat`, the package's one placement (the
vectorised twin of :mod:`grains_lite.structure.reconstruct`, tested equal; docs/method.md,
section 6); the ablations that change how a vector is read (``position``) bring their own
decoding here.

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
import torch

from grains_lite.model import apart, neighbour_gap
from grains_lite.model.batched import SampledTrees
from grains_lite.model.data import MIN_SIZE, denormalise_rel, denormalise_size
from grains_lite.model.network import GrainsVAE, nearest_size_labels
from grains_lite.model.roles import (
    FLOOR_ROLE,
    OBJECT,
    WALL_GROUP,
    WALL_LEAF,
    WALL_PAIR,
    WALL_SLOT,
)
from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.geometry import FLOOR_THICKNESS, WALL_THICKNESS
from grains_lite.structure import placement, relpos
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
        scores = torch.from_numpy(np.ascontiguousarray(leaf[:, 3 + choices]))
        label = choices[scores.argmax(1).numpy()]  # the first best, as np.argmax (faster)
    else:
        sizes = np.maximum(denormalise_size(leaf[:, :3], model.normalisation()), MIN_SIZE)
        label = nearest_size_labels(model, sizes, choices)
    label = np.where(role == FLOOR_ROLE, model.floor_label, label)
    is_wall = np.isin(role, (WALL_SLOT, WALL_LEAF, WALL_GROUP, WALL_PAIR))
    return np.where(is_wall, model.wall_label, label)


def decode_center(ref: torch.Tensor, size: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
    """``position="center"``: the reference centre plus the translation (entries 1, 2) in its
    frame, the angle as :func:`grains_lite.structure.placement.decode_hard` reads it (a
    :data:`grains_lite.structure.placement.Decoder`). ``"absolute"`` vectors are not relative
    to anything: they are read by :func:`absolute_poses` instead, and placed like centre
    translations only so that group boxes have some size."""
    vec = torch.nan_to_num(vec, nan=0.0, posinf=0.0, neginf=0.0)
    rel = placement.angle_and_offsets(vec)[0]
    return placement.in_world(ref, vec[:, 1], vec[:, 2], rel)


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


def place_samples(model: GrainsVAE, st: SampledTrees) -> PlacedLeaves:
    """Every leaf of the trees of ``st`` placed (:func:`grains_lite.structure.placement.place_flat`,
    in float64), with the rules of the model's configuration."""
    stats = model.normalisation()
    cfg = model.cfg
    labels = leaf_labels(model, st)
    leaf = st.type == NodeType.BOX
    size = np.zeros((len(st.type), 3))
    size[leaf] = np.maximum(denormalise_size(st.leaf[leaf, :3], stats, labels[leaf]), MIN_SIZE)
    flat = placement.FlatTrees(
        st.tree,
        st.parent,
        st.slot,
        st.type,
        st.depth,
        torch.from_numpy(size),
        torch.from_numpy(st.rel),  # st.rel itself, not a copy: the rule below re-reads it
        torch.from_numpy(stats["off_mean"]),
        torch.from_numpy(stats["off_std"]),
    )
    floors = leaf & (labels == model.floor_label)
    decode = placement.decode_hard if cfg.position == "relative" else decode_center
    placed = placement.place_flat(flat, cfg.root_convention, decode, floors)
    if cfg.apart:  # vectors re-read, in place, where two objects may stack; placed again
        order = placed.order
        objects = (st.role[order] == OBJECT) & (labels[order] != model.rug_label)
        boxes = placed.leaf_boxes().numpy()[objects]
        nodes = apart.stacked_nodes(st, order[objects], boxes)
        if nodes is None or len(nodes):  # none: every vector is read as it is, placed already
            apart.keep_apart(model, st, labels, size, nodes)
            placed = placement.place_flat(flat, cfg.root_convention, decode, floors)
    boxes = placed.leaf_boxes().numpy()
    order = placed.order
    if cfg.position == "absolute":  # every object's pose straight from one vector
        pose = absolute_poses(st.parent, st.slot, st.depth, denormalise_rel(st.rel, stats))
        boxes[:, :2] = pose[order, :2]
        boxes[:, 6] = relpos.wrap_pi(pose[order, 2])
    out = PlacedLeaves(st.tree[order], st.role[order], labels[order], boxes, placed.group[order])
    if cfg.wall_gap == "neighbour":
        node_rows = (st.tree, st.parent, st.slot, st.type, st.rel)
        neighbour_gap.slide_decoded(
            out.boxes, out.tree, out.role, out.group, node_rows, st.n_trees, cfg.on_floor
        )
    return out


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
