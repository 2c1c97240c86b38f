"""Sampled rooms placed in torch, and the penalty of their overlapping and outside objects.

Taught in ``notebooks/11_beyond_the_paper.ipynb``, sections 2 and 5; used by guided sampling
(:mod:`grains_lite.model.guide`). :func:`place_grown` places trees grown by
:func:`grains_lite.model.batched.grow_trees` exactly as :func:`grains_lite.model.place.place_samples`
places them in numpy (a test checks both agree), differentiably in the relative positions and
in the floor's frame (the floor at the origin, yaw 0). ``soft`` > 0 reads the edge-class and
attachment blocks as a softmax (the expected position) instead of argmax, so that a gradient
can change which edges touch.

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
from grains_lite.model.network import GrainsVAE
from grains_lite.model.place import children_and_heights, label_indices
from grains_lite.model.roles import OBJECT
from grains_lite.scenes.labels import RUG
from grains_lite.structure import relpos
from grains_lite.structure.tree import NodeType

ALIGN_ANGLES = torch.tensor(np.nan_to_num(relpos.ALIGN_ANGLES))  # class 0 reads the angle code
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


def half_extent(size: torch.Tensor, yaw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`grains_lite.structure.relpos.rotated_half_extent` in torch: (..., 2) sizes, (...) angles."""
    c, s = torch.cos(yaw).abs(), torch.sin(yaw).abs()
    return (c * size[..., 0] + s * size[..., 1]) / 2, (s * size[..., 0] + c * size[..., 1]) / 2


def compose(parent: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """Poses (N, 3) given in parent frames (N, 3), in the parents' own frame."""
    c, s = torch.cos(parent[:, 2]), torch.sin(parent[:, 2])
    x = parent[:, 0] + c * local[:, 0] - s * local[:, 1]
    y = parent[:, 1] + s * local[:, 0] + c * local[:, 1]
    return torch.stack([x, y, parent[:, 2] + local[:, 2]], 1)


def decode_at_origin(
    ref_size: torch.Tensor,
    size: torch.Tensor,
    vec: torch.Tensor,
    soft: float = 0.0,
    straight: bool = False,
) -> torch.Tensor:
    """:func:`grains_lite.structure.relpos.decode_many` in torch for references at the origin with yaw 0
    (every reference of the bottom-up pass): (N, 2) reference and target sizes, (N, 28)
    vectors in metres -> (N, 3) poses. One-hot blocks by argmax (no gradient), or with
    ``soft`` > 0 the expected position over the edge classes and attachments, weighted by
    softmax(soft x block) (a gradient that can change which edges touch). ``straight`` (with
    ``soft`` > 0): the argmax poses, with the soft reading's gradient (straight-through)."""
    if straight and soft > 0:
        hard = decode_at_origin(ref_size, size, vec)
        relaxed = decode_at_origin(ref_size, size, vec, soft)
        return hard + (relaxed - relaxed.detach())
    cls = vec[:, relpos.EDGE_CLASS].argmax(1)
    att = vec[:, relpos.ATTACH].argmax(1)
    align = vec[:, relpos.ALIGN].argmax(1)
    code_angle = torch.remainder((vec[:, relpos.ANGLE] + 1.0) * np.pi, 2 * np.pi)
    rel = torch.where(align > 0, ALIGN_ANGLES.to(vec)[align], code_angle)
    off1 = torch.where((att == 1) | (att == 3), torch.zeros_like(vec[:, 1]), vec[:, 1])
    off2 = torch.where((att == 2) | (att == 3), torch.zeros_like(vec[:, 2]), vec[:, 2])
    hu, hv = half_extent(size, rel)

    def on_axis(r: torch.Tensor, c: torch.Tensor, off: torch.Tensor, half: torch.Tensor):
        edge = torch.where(c < 2, -r, r)  # the reference edge of the pair
        sign = torch.where(c % 2 == 0, -1.0, 1.0).to(vec)  # target edge: tmax or tmin
        return edge - off + sign * half

    if soft > 0:
        p16 = torch.softmax(soft * vec[:, relpos.EDGE_CLASS], 1).reshape(-1, 4, 4)  # [c2, c1]
        pa = torch.softmax(soft * vec[:, relpos.ATTACH], 1)
        p1, p2 = p16.sum(1), p16.sum(2)
        off1 = vec[:, 1] * (1 - pa[:, 1] - pa[:, 3])
        off2 = vec[:, 2] * (1 - pa[:, 2] - pa[:, 3])
        k = torch.arange(4, device=vec.device)
        u = (on_axis(ref_size[:, :1] / 2, k, off1[:, None], hu[:, None]) * p1).sum(1)
        v = (on_axis(ref_size[:, 1:2] / 2, k, off2[:, None], hv[:, None]) * p2).sum(1)
    else:
        u = on_axis(ref_size[:, 0] / 2, cls % 4, off1, hu)
        v = on_axis(ref_size[:, 1] / 2, cls // 4, off2, hv)
    yaw = torch.remainder(rel + np.pi, 2 * np.pi) - np.pi
    return torch.stack([u, v, yaw], 1)


def place_grown(
    model: GrainsVAE, g: GrownTrees, soft: float = 0.0, straight: bool = False
) -> dict[str, torch.Tensor | np.ndarray]:
    """Every leaf of every tree placed, in torch: ``boxes`` (L, 7) as in
    :class:`grains_lite.model.place.PlacedLeaves` (differentiable in the relative positions),
    with ``tree``, ``role``, ``label`` (numpy) and ``floor_standing`` (numpy bool) per leaf.
    ``soft``, ``straight``: as in :func:`decode_at_origin` (``soft`` 0, or ``straight``:
    exactly the sampled rooms)."""
    check_layout_config(model)
    typ, parent, slot, depth = (x.cpu().numpy() for x in (g.type, g.parent, g.slot, g.depth))
    role = g.role.cpu().numpy()
    m = len(typ)
    leaf = typ == NodeType.BOX
    raw = g.leaf.detach()
    dev = raw.device
    labels = label_indices(model, raw.cpu().numpy().astype(np.float64), role)
    mean, std = size_stats(model, labels[leaf])
    size = raw.new_zeros(m, 3)
    size[leaf] = (raw[leaf, :3] * std + mean).clamp_min(MIN_SIZE)
    child, height = children_and_heights(parent, slot, depth)
    nonroot = parent >= 0
    off = g.rel[..., 1:3] * model.off_std + model.off_mean
    vecs = torch.cat([g.rel[..., :1], off, g.rel[..., 3:]], -1)  # (M, 4, 28), offsets in metres

    local = raw.new_zeros(m, 5, 3)
    bases = raw.new_zeros(m, 5)
    offset = raw.new_zeros(m, 2)
    for h in range(1, int(height.max()) + 1):
        nodes = np.flatnonzero((height == h) & ~leaf)
        rows = (on_device(nodes, dev),)
        c = child[nodes]
        valid = c >= 0
        cs = size[np.where(valid, c, 0)]  # (n, 5, 3)
        poses = raw.new_zeros(len(nodes), 5, 3)
        is_root = typ[nodes] == NodeType.ROOT
        a, j = np.nonzero(valid & ~is_root[:, None] & (np.arange(5) >= 1))  # vs the first child
        if len(a):
            poses[a, j] = decode_at_origin(
                cs[a, 0, :2], cs[a, j, :2], vecs[nodes[a], j - 1], soft, straight
            )
        a, j = np.nonzero(valid & is_root[:, None] & (np.arange(5) >= 1))  # each wall itself
        if len(a):
            group = child[nodes[a], j]
            alone = leaf[group]
            wall = np.where(alone, group, child[group, 0])
            at = decode_at_origin(
                cs[a, 0, :2], size[wall, :2], vecs[nodes[a], j - 1], soft, straight
            )
            back = torch.where(on_device(alone, dev)[:, None], 0.0, -local[group, 0])
            poses[a, j] = compose(at, back)
        valid_t = on_device(valid, dev)
        hu, hv = half_extent(cs[..., :2], poses[..., 2])
        inf = torch.tensor(float("inf")).to(raw)
        lo_u = torch.where(valid_t, poses[..., 0] - hu, inf).min(1).values
        lo_v = torch.where(valid_t, poses[..., 1] - hv, inf).min(1).values
        hi_u = torch.where(valid_t, poses[..., 0] + hu, -inf).max(1).values
        hi_v = torch.where(valid_t, poses[..., 1] + hv, -inf).max(1).values
        centre = torch.stack([(lo_u + hi_u) / 2, (lo_v + hi_v) / 2], 1)
        stands = (typ[nodes] == NodeType.SUPPORT) | is_root
        b = cs[:, :1, 2].expand(-1, 5) * torch.from_numpy(stands[:, None] & valid).to(raw)
        b = b * (torch.arange(5) >= 1).to(raw)
        top = torch.where(valid_t, b + cs[..., 2], -inf).max(1).values
        size = size.index_put(rows, torch.stack([hi_u - lo_u, hi_v - lo_v, top], 1))
        offset = offset.index_put(rows, centre)
        poses = torch.cat([poses[..., :2] - centre[:, None, :], poses[..., 2:]], -1)
        local = local.index_put(rows, poses)
        bases = bases.index_put(rows, b)

    pose = raw.new_zeros(m, 3)
    base = raw.new_zeros(m)
    roots = np.flatnonzero(~nonroot)
    pose[roots, :2] = offset[roots]
    base[roots] = -size[child[roots, 0], 2]  # the floor's top at z = 0
    for d in range(1, int(depth.max()) + 1):
        ids = np.flatnonzero(depth == d)
        p = parent[ids]
        pose = pose.index_put((on_device(ids, dev),), compose(pose[p], local[p, slot[ids]]))
        base = base.index_put((on_device(ids, dev),), base[p] + bases[p, slot[ids]])
    leaves = np.flatnonzero(leaf)
    boxes = torch.cat(
        [
            pose[leaves, :2],
            (base[leaves] + size[leaves, 2] / 2)[:, None],
            size[leaves],
            torch.remainder(pose[leaves, 2:] + np.pi, 2 * np.pi) - np.pi,
        ],
        1,
    )
    standing = (base[leaves].detach().abs() < 1e-6).cpu().numpy()
    tree = g.tree.cpu().numpy()[leaves]
    return {
        "boxes": boxes,
        "tree": tree,
        "role": role[leaves],
        "label": labels[leaves],
        "floor_standing": standing,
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
    hx, hy = half_extent(boxes[:, 3:5].detach(), boxes[:, 6])
    lo = torch.stack([boxes[:, 0] - hx, boxes[:, 1] - hy], 1)
    hi = torch.stack([boxes[:, 0] + hx, boxes[:, 1] + hy], 1)
    floor_rows = np.flatnonzero(placed["label"] == model.floor_label)
    room = torch.zeros(n_trees, 2).to(boxes)
    room[tree[floor_rows]] = boxes[floor_rows, 3:5].detach() / 2
    r = room[tree[obj]]
    out_lo, out_hi = torch.relu(-r - lo[obj] - margin), torch.relu(hi[obj] - r - margin)
    outside = (cost(out_lo) + cost(out_hi)).sum(1)
    rug = model.labels.index(RUG) if RUG in model.labels else -1
    solid = obj[placed["floor_standing"][obj] & (placed["label"][obj] != rug)]
    i, j = same_room_pairs(solid, tree[solid])
    ov = torch.minimum(hi[i], hi[j]) - torch.maximum(lo[i], lo[j])  # (P, 2)
    depth = torch.relu(ov.min(1).values - margin)
    out = torch.zeros(n_trees).to(boxes).index_add(0, on_device(tree[obj], boxes.device), outside)
    return out.index_add(0, on_device(tree[i], boxes.device), cost(depth))
