"""Sampled rooms placed in torch, and the penalty of their overlapping and outside objects.

Taught in ``notebooks/11_beyond_the_paper.ipynb``, sections 2 and 5; used by guided sampling
(:mod:`grains_lite.model.guide`). :func:`place_grown` places trees grown by
:func:`grains_lite.model.batched.grow_trees` with the package's one placement
(:func:`grains_lite.structure.placement.place_flat`, as sampling does), in the decoder's float32
and differentiably in the relative positions, in the floor's frame (the floor at the origin,
yaw 0). ``soft`` > 0 reads the edge-class and attachment blocks as a softmax (the expected
position) instead of argmax, so that a gradient can change which edges touch.

:func:`room_penalties`, per room (m^2): for every pair of floor-standing objects (rugs aside)
the depth of their overlap (the smaller of the overlaps of their axis-aligned footprint boxes
on x and on y, through a Huber cost), and for every object how far its footprint box sticks
out of the floor rectangle, squared. Sizes, the floor and the chosen node types are held fixed,
so descending the penalty moves objects rather than shrinking them or growing the room. It
needs the shipped structure: a ROOT with walls, relative positions and the ``walls`` ROOT
convention (:func:`check_layout_config`).
"""

from __future__ import annotations

import numpy as np
import torch

from grains_lite.model.batched import GrownTrees
from grains_lite.model.closure import size_stats
from grains_lite.model.data import MIN_SIZE
from grains_lite.model.neighbour_gap import slide_decoded
from grains_lite.model.network import GrainsVAE
from grains_lite.model.place import label_indices
from grains_lite.model.roles import OBJECT
from grains_lite.structure import placement
from grains_lite.structure.tree import NodeType

HUBER = 0.1  # m


def on_device(a: np.ndarray, device: torch.device) -> torch.Tensor:
    """A numpy index or mask array as a tensor on ``device`` (the placement's tensors')."""
    return torch.from_numpy(a).to(device)


def check_layout_config(model: GrainsVAE) -> None:
    """A clear error when the model's structure is not the one :func:`place_grown` places."""
    cfg = model.cfg
    convention = cfg.root_convention
    if cfg.wall_root != "full" or cfg.position != "relative" or convention != "walls":
        raise ValueError(
            "placing in torch needs wall_root='full', position='relative' and the 'walls' ROOT "
            f"convention; got {cfg.wall_root!r}, {cfg.position!r}, {convention!r}"
        )


def place_grown(
    model: GrainsVAE, g: GrownTrees, soft: float = 0.0, straight: bool = False
) -> dict[str, torch.Tensor | np.ndarray]:
    """Every leaf of every tree placed by :func:`grains_lite.structure.placement.place_flat`, in
    the decoder's dtype: ``boxes`` (L, 7) as in :class:`grains_lite.model.place.PlacedLeaves`
    (differentiable in the relative positions), with ``tree``, ``role``, ``label`` (numpy) and
    ``floor_standing`` (numpy bool) and ``node`` (its row of ``g``, numpy) per leaf. ``soft`` > 0 reads the edge-class and attachment
    blocks softly (:func:`grains_lite.structure.placement.soft_decoder`; ``straight``: the hard
    poses with the soft gradient, i.e. exactly the sampled rooms)."""
    check_layout_config(model)
    typ, parent, slot, depth, tree = (
        x.cpu().numpy() for x in (g.type, g.parent, g.slot, g.depth, g.tree)
    )
    role = g.role.cpu().numpy()
    leaf = typ == NodeType.BOX
    raw = g.leaf.detach()
    labels = label_indices(model, raw.cpu().numpy().astype(np.float64), role)
    mean, std = size_stats(model, labels[leaf])
    size = raw.new_zeros(len(typ), 3)
    size[leaf] = (raw[leaf, :3] * std + mean).clamp_min(MIN_SIZE)
    flat = placement.FlatTrees(
        tree, parent, slot, typ, depth, size, g.rel, model.off_mean, model.off_std
    )
    decode = placement.soft_decoder(soft, straight) if soft > 0 else placement.decode_hard
    placed = placement.place_flat(flat, model.cfg.root_convention, decode)
    order = placed.order
    standing = (placed.base[order].detach().abs() < 1e-6).cpu().numpy()
    boxes = placed.leaf_boxes()
    if model.cfg.wall_gap == "neighbour":  # the slide as a constant: it moves with the group
        slid = boxes.detach().cpu().numpy().astype(np.float64)
        before = slid[:, :2].copy()
        nodes = (tree, parent, slot, typ, g.rel.detach().cpu().numpy())
        groups = placed.group[order]
        slide_decoded(slid, tree[order], role[order], groups, nodes, g.n_trees, model.cfg.on_floor)
        shift = torch.from_numpy(slid[:, :2] - before).to(boxes)
        boxes = torch.cat([boxes[:, :2] + shift, boxes[:, 2:]], 1)
    return {
        "boxes": boxes,
        "tree": tree[order],
        "role": role[order],
        "label": labels[order],
        "floor_standing": standing,
        "node": order,
    }


def cost(d: torch.Tensor) -> torch.Tensor:
    """d^2 up to :data:`HUBER` metres, then growing linearly (a bounded push for far-off
    objects, which early in training would swamp every other term)."""
    return torch.where(d < HUBER, d**2, HUBER * (2 * d - HUBER))


def same_room_pairs(rows: np.ndarray, tree: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pair (i < j) of ``rows`` that belong to the same tree."""
    order = np.argsort(tree, kind="stable")
    rows, tree = rows[order], tree[order]
    starts = np.flatnonzero(np.r_[True, tree[1:] != tree[:-1]])
    ends = np.r_[starts[1:], len(rows)]
    pairs = [np.triu_indices(e - s, 1) for s, e in zip(starts, ends, strict=True)]
    i = np.concatenate([rows[s + a] for s, (a, _) in zip(starts, pairs, strict=True)] or [[]])
    j = np.concatenate([rows[s + b] for s, (_, b) in zip(starts, pairs, strict=True)] or [[]])
    return i.astype(np.int64), j.astype(np.int64)


def room_penalties(
    model: GrainsVAE, placed: dict, n_trees: int, margin: float = 0.0
) -> torch.Tensor:
    """(n_trees,) per room: the :func:`cost` of every overlap depth between two of its
    floor-standing objects and of every distance an object sticks out of the floor (m^2),
    each less ``margin`` metres (objects that touch, or overlap by rounding, cost nothing)."""
    boxes, tree = placed["boxes"], placed["tree"]
    obj = np.flatnonzero(placed["role"] == OBJECT)
    hx, hy = placement.half_extent(boxes[:, 3:5].detach(), boxes[:, 6])
    lo = torch.stack([boxes[:, 0] - hx, boxes[:, 1] - hy], 1)
    hi = torch.stack([boxes[:, 0] + hx, boxes[:, 1] + hy], 1)
    floor_rows = np.flatnonzero(placed["label"] == model.floor_label)
    room = torch.zeros(n_trees, 2).to(boxes)
    room[tree[floor_rows]] = boxes[floor_rows, 3:5].detach() / 2
    r = room[tree[obj]]
    out_lo, out_hi = torch.relu(-r - lo[obj] - margin), torch.relu(hi[obj] - r - margin)
    outside = (cost(out_lo) + cost(out_hi)).sum(1)
    rug = model.rug_label
    solid = obj[placed["floor_standing"][obj] & (placed["label"][obj] != rug)]
    i, j = same_room_pairs(solid, tree[solid])
    ov = torch.minimum(hi[i], hi[j]) - torch.maximum(lo[i], lo[j])  # (P, 2)
    depth = torch.relu(ov.min(1).values - margin)
    out = torch.zeros(n_trees).to(boxes).index_add(0, on_device(tree[obj], boxes.device), outside)
    return out.index_add(0, on_device(tree[i], boxes.device), cost(depth))
