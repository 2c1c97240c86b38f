"""Placing many hierarchies at once: :func:`grains_lite.structure.reconstruct.place`, vectorised.

Taught in ``notebooks/06_sampling.ipynb`` (sampled rooms) and ``notebooks/11_beyond_the_paper.ipynb``
(guided sampling). The one placement of the package: importing the authors' trees
(:func:`grains_lite.structure.grains_format.place_many`), sampling
(:func:`grains_lite.model.place.place_samples`) and guidance
(:func:`grains_lite.model.overlap.place_grown`) all call :func:`place_flat`. The two passes are
those of :mod:`grains_lite.structure.reconstruct` (the readable reference; tests check that both
agree), done for every node of one height, then of one depth, of all trees together:

1. bottom-up by height: each internal node's children are decoded from its 28-D vectors in
   the frame of its first child (at the ROOT as the convention says: ``walls`` places each
   wall itself and its group follows, ``chain`` each child relative to the one before) and its
   group box is their bounding box, axis-aligned with the first child;
2. top-down by depth: the first child of the top (the floor) at the origin, every child's
   pose composed with its parent's.

It is written in torch so that guidance can differentiate through it; sampling and import
place in float64 without autograd. The decoding of one 28-D vector is passed in: the hard
reading of :func:`decode_hard` (argmax of every one-hot block, the torch twin of
:func:`grains_lite.structure.relpos.decode_many`), or a soft one (:func:`soft_decoder`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from grains_lite.scenes.format import Box
from grains_lite.scenes.geometry import GRID_SIZE
from grains_lite.structure import relpos
from grains_lite.structure.tree import ARITY, Node, NodeType

MAX_CHILDREN = 5  # the ROOT's floor and four walls: the most children a node has
AXIS_ANGLES = torch.from_numpy(np.nan_to_num(relpos.ALIGN_ANGLES))  # class 0 reads entry 0

Decoder = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]
"""(N, 7) reference boxes, (N, 2) target footprints, (N, 28) vectors in metres -> (N, 3)
target poses (x, y, yaw in [-pi, pi))."""


@dataclass
class FlatTrees:
    """Many trees as flat arrays, one row per node (any order in which parents come first
    is fine; rows of one tree need not be contiguous)."""

    tree: np.ndarray  # (M,) tree index
    parent: np.ndarray  # (M,) parent row, -1 for a top node
    slot: np.ndarray  # (M,) position among the parent's children
    type: np.ndarray  # (M,) NodeType
    depth: np.ndarray  # (M,) 0 for a top node
    size: torch.Tensor  # (M, 3) leaves' sizes in metres (rows of internal nodes are ignored)
    rel: torch.Tensor  # (M, 4, 28) internal nodes' vectors, offsets as off_std * x + off_mean
    off_mean: torch.Tensor | float = 0.0  # metres: the vectors' offsets (entries 1, 2) ...
    off_std: torch.Tensor | float = 1.0  # ... are rel * off_std + off_mean


@dataclass
class Placement:
    """Every node placed: its box is ``pose`` (x, y, yaw; yaw not wrapped), ``size`` and a
    bottom at height ``base``; the floor's top at z = 0 when the top node stands on one."""

    pose: torch.Tensor  # (M, 3)
    base: torch.Tensor  # (M,)
    size: torch.Tensor  # (M, 3) leaves as given, internal nodes their group boxes
    order: np.ndarray  # (L,) the leaf rows, by tree, each tree's left to right
    group: np.ndarray  # (M,) the top node's child each node descends from (0 for the top)

    def leaf_boxes(self) -> torch.Tensor:
        """(L, 7) boxes (cx, cy, cz, front, side, height, yaw in [-pi, pi)) of the leaves in
        :attr:`order`."""
        rows = torch.from_numpy(self.order).to(self.pose.device)
        pose, size = self.pose[rows], self.size[rows]
        cz = self.base[rows] + size[:, 2] / 2
        return torch.cat([pose[:, :2], cz[:, None], size, wrap_pi(pose[:, 2:])], 1)


# ---------------------------------------------------------------- the pieces, in torch


def wrap_pi(a: torch.Tensor) -> torch.Tensor:
    """:func:`grains_lite.structure.relpos.wrap_pi`: angles in [-pi, pi)."""
    return torch.remainder(a + math.pi, relpos.TWO_PI) - math.pi


def code_to_angle(code: torch.Tensor) -> torch.Tensor:
    """:func:`grains_lite.structure.relpos.code_to_angle`: entry 0 as an angle in [0, 2 pi)."""
    out = torch.remainder((code + 1.0) * 180.0 * (math.pi / 180.0), relpos.TWO_PI)
    return torch.where(out >= relpos.TWO_PI, torch.zeros_like(out), out)


def half_extent(size: torch.Tensor, yaw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`grains_lite.structure.relpos.rotated_half_extent`: (..., 2) footprints, (...) angles."""
    c, s = torch.cos(yaw).abs(), torch.sin(yaw).abs()
    return (c * size[..., 0] + s * size[..., 1]) / 2, (s * size[..., 0] + c * size[..., 1]) / 2


def compose(parent: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """World poses (N, 3) of poses given in parent frames (N, 3)
    (:func:`grains_lite.structure.reconstruct.compose`)."""
    c, s = torch.cos(parent[:, 2]), torch.sin(parent[:, 2])
    x = parent[:, 0] + c * local[:, 0] - s * local[:, 1]
    y = parent[:, 1] + s * local[:, 0] + c * local[:, 1]
    return torch.stack([x, y, parent[:, 2] + local[:, 2]], 1)


def on_axis(r: torch.Tensor, cls: torch.Tensor, off: torch.Tensor, half: torch.Tensor):
    """:func:`grains_lite.structure.relpos.place_on_axis` for a reference extent [-r, r]."""
    edge = torch.where(cls < 2, -r, r)  # the reference edge of the pair
    sign = torch.where(cls % 2 == 0, -1.0, 1.0).to(off)  # the target edge: tmax or tmin
    return edge - off + sign * half


def angle_and_offsets(vec: torch.Tensor):
    """The relative angle (snapped when aligned), the attachment class and the offsets
    (zero where attached) of (N, 28) vectors."""
    att = vec[:, relpos.ATTACH].argmax(1)
    align = vec[:, relpos.ALIGN].argmax(1)
    axis_angle = AXIS_ANGLES.to(vec)[align]
    rel = torch.where(align > 0, axis_angle, code_to_angle(vec[:, relpos.ANGLE]))
    zero = torch.zeros_like(vec[:, 1])
    off1 = torch.where((att == 1) | (att == 3), zero, vec[:, 1])
    off2 = torch.where((att == 2) | (att == 3), zero, vec[:, 2])
    return rel, att, off1, off2


def in_world(
    ref: torch.Tensor, u: torch.Tensor, v: torch.Tensor, rel: torch.Tensor
) -> torch.Tensor:
    """Poses (N, 3) of targets at (u, v) in the frames of (N, 7) references, turned by
    ``rel`` from them."""
    c, s = torch.cos(ref[:, 6]), torch.sin(ref[:, 6])
    x = ref[:, 0] + c * u - s * v
    y = ref[:, 1] + s * u + c * v
    return torch.stack([x, y, wrap_pi(ref[:, 6] + rel)], 1)


def decode_hard(ref: torch.Tensor, size: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
    """:func:`grains_lite.structure.relpos.decode_many` in torch: every one-hot block by argmax,
    non-finite numbers as zero (a :data:`Decoder`)."""
    vec = torch.nan_to_num(vec, nan=0.0, posinf=0.0, neginf=0.0)
    rel, _, off1, off2 = angle_and_offsets(vec)
    cls = vec[:, relpos.EDGE_CLASS].argmax(1)
    hu, hv = half_extent(size, rel)
    u = on_axis(ref[:, 3] / 2, cls % 4, off1, hu)
    v = on_axis(ref[:, 4] / 2, cls // 4, off2, hv)
    return in_world(ref, u, v, rel)


def decode_soft(
    ref: torch.Tensor, size: torch.Tensor, vec: torch.Tensor, sharpness: float
) -> torch.Tensor:
    """The expected position over the edge classes and attachments, each block read as
    softmax(``sharpness`` x block): a gradient that can change which edges touch. The angle
    is read as in :func:`decode_hard`."""
    rel, _, _, _ = angle_and_offsets(vec)
    p16 = torch.softmax(sharpness * vec[:, relpos.EDGE_CLASS], 1).reshape(-1, 4, 4)  # [c2, c1]
    pa = torch.softmax(sharpness * vec[:, relpos.ATTACH], 1)
    p1, p2 = p16.sum(1), p16.sum(2)
    off1 = vec[:, 1] * (1 - pa[:, 1] - pa[:, 3])
    off2 = vec[:, 2] * (1 - pa[:, 2] - pa[:, 3])
    hu, hv = half_extent(size, rel)
    k = torch.arange(4, device=vec.device)
    u = (on_axis(ref[:, 3:4] / 2, k, off1[:, None], hu[:, None]) * p1).sum(1)
    v = (on_axis(ref[:, 4:5] / 2, k, off2[:, None], hv[:, None]) * p2).sum(1)
    return in_world(ref, u, v, rel)


def soft_decoder(sharpness: float, straight: bool = False) -> Decoder:
    """A :data:`Decoder` reading the blocks softly (:func:`decode_soft`); ``straight``: the hard
    poses forward, the soft reading's gradient backward (straight-through)."""

    def decode(ref: torch.Tensor, size: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
        relaxed = decode_soft(ref, size, vec, sharpness)
        if not straight:
            return relaxed
        return decode_hard(ref, size, vec) + (relaxed - relaxed.detach())

    return decode


# ---------------------------------------------------------------- the tree arrays


def children_and_heights(
    parent: np.ndarray, slot: np.ndarray, depth: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(M, 5) child rows (-1: none) and (M,) heights (0: leaf) of flat trees."""
    m = len(parent)
    child = np.full((m, MAX_CHILDREN), -1)
    nonroot = parent >= 0
    child[parent[nonroot], slot[nonroot]] = np.flatnonzero(nonroot)
    height = np.zeros(m, dtype=np.int64)
    for d in range(int(depth.max()) if m else 0, 0, -1):
        ids = np.flatnonzero(depth == d)
        np.maximum.at(height, parent[ids], height[ids] + 1)
    return child, height


def flatten(roots: Sequence[Node]) -> tuple[FlatTrees, list[Node]]:
    """Trees of :class:`grains_lite.structure.tree.Node` as :class:`FlatTrees` (float64, nodes in
    pre-order, tree after tree) and the nodes row by row. Leaves' sizes are read as
    :func:`grains_lite.structure.reconstruct.layout` reads them (NaN as the size grid, nothing
    below it); vectors as stored."""
    recs: list[tuple[Node, int, int, int, int]] = []  # node, parent, slot, depth, tree
    for t, root in enumerate(roots):
        stack = [(root, -1, 0, 0)]
        while stack:
            n, p, k, d = stack.pop()
            me = len(recs)
            recs.append((n, p, k, d, t))
            ch = n.children
            stack.extend([(ch[i], me, i, d + 1) for i in range(len(ch) - 1, -1, -1)])
    nodes = [r[0] for r in recs]
    parent, slot, depth, tree = (
        np.array([r[j] for r in recs], dtype=np.int64) for j in (1, 2, 3, 4)
    )
    types = np.array([int(n.type) for n in nodes], dtype=np.int64)
    leaf = types == NodeType.BOX
    size = np.zeros((len(nodes), 3))
    size[leaf] = [nodes[i].box.size for i in np.flatnonzero(leaf)]
    size = np.maximum(np.nan_to_num(size, nan=GRID_SIZE), GRID_SIZE)
    rel = np.zeros((len(nodes), MAX_CHILDREN - 1, relpos.DIM))
    for i in np.flatnonzero(~leaf):
        rel[i, : len(nodes[i].children) - 1] = nodes[i].relpos
    flat = FlatTrees(
        tree, parent, slot, types, depth, torch.from_numpy(size), torch.from_numpy(rel)
    )
    return flat, nodes


def unflatten(
    types: np.ndarray,
    parent: np.ndarray,
    slot: np.ndarray,
    categories: Sequence[str],
    sizes: np.ndarray,
    rel: np.ndarray,
) -> list[Node]:
    """The inverse of :func:`flatten`: every row as a :class:`Node` (rows whose parents come
    before them), linked to its parent; leaves get a box of their category and size (metres,
    at the origin), internal nodes the vectors ``rel`` (M, 4, 28) they need. The top nodes are
    the rows whose ``parent`` is -1."""
    nodes: list[Node] = []
    for i in range(len(types)):
        t = NodeType(int(types[i]))
        if t == NodeType.BOX:
            s = (float(sizes[i][0]), float(sizes[i][1]), float(sizes[i][2]))
            node = Node(t, box=Box(str(categories[i]), (0.0, 0.0, 0.0), s))
        else:
            k = ARITY[t]
            node = Node(t, children=[None] * k, relpos=np.array(rel[i, : k - 1], dtype=float))
        nodes.append(node)
        p = int(parent[i])
        if p >= 0:
            nodes[p].children[int(slot[i])] = node
    return nodes


def preorder(flat: FlatTrees, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``rows`` sorted by tree, then in pre-order (by the child slots on the path from the
    top, level by level: no number grows with the depth), and the top node's child each node
    descends from (0 for the top)."""
    m = len(flat.parent)
    top_depth = int(flat.depth.max()) if m else 0
    path = np.zeros((top_depth + 1, m), dtype=np.int8)  # row d: slot + 1 of the ancestor at depth d
    for d in range(1, top_depth + 1):
        ids = np.flatnonzero(flat.depth == d)
        path[:, ids] = path[:, flat.parent[ids]]
        path[d, ids] = flat.slot[ids] + 1
    group = np.maximum(path[1].astype(np.int64) - 1, 0) if top_depth else np.zeros(m, np.int64)
    keys = [path[d, rows] for d in range(top_depth, 0, -1)]  # lexsort: the last key first
    return rows[np.lexsort((*keys, flat.tree[rows]))], group


# ---------------------------------------------------------------- the two passes


def _rows(a: np.ndarray, device: torch.device) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(a)).to(device)


def place_flat(
    flat: FlatTrees,
    convention: str,
    decode: Decoder = decode_hard,
    floors: np.ndarray | None = None,
) -> Placement:
    """Both passes over all trees of ``flat`` at once, in the dtype and on the device of
    ``flat.size``.

    ``convention``: what the ROOT's vectors relate (``"walls"``, ``"chain"``, or ``"floor"``:
    each wall's group relative to the floor like any other node's children);
    ``floors``: (M,) bool, the floor leaves (default: the first child of every ROOT); a top node
    whose first child is a floor stands with that floor's top at z = 0, any other at z = 0.
    """
    typ, parent, slot, depth = flat.type, flat.parent, flat.slot, flat.depth
    dev, dtype = flat.size.device, flat.size.dtype
    m = len(typ)
    leaf = typ == NodeType.BOX
    child, height = children_and_heights(parent, slot, depth)
    size = torch.where(_rows(leaf, dev)[:, None], flat.size, torch.zeros_like(flat.size))
    off_std = torch.as_tensor(flat.off_std).to(dev, dtype)
    off_mean = torch.as_tensor(flat.off_mean).to(dev, dtype)

    def vectors(rows: np.ndarray, k: np.ndarray | int) -> torch.Tensor:
        """Vectors ``k`` of nodes ``rows`` with their offsets in metres."""
        r = flat.rel[_rows(rows, dev), _rows(np.asarray(k), dev)].to(dtype)
        return torch.cat([r[:, :1], r[:, 1:3] * off_std + off_mean, r[:, 3:]], 1)

    def at_origin(front_side_height: torch.Tensor) -> torch.Tensor:
        ref = front_side_height.new_zeros(len(front_side_height), 7)
        ref[:, 3:6] = front_side_height
        return ref

    local = size.new_zeros(m, MAX_CHILDREN, 3)  # children's poses in the node box's frame
    bases = size.new_zeros(m, MAX_CHILDREN)  # children's bottoms above the node's bottom
    offset = size.new_zeros(m, 2)  # the node box's centre in its first child's frame
    later = np.arange(MAX_CHILDREN) >= 1
    inf = torch.tensor(math.inf, dtype=dtype, device=dev)
    for h in range(1, int(height.max()) + 1 if m else 1):
        nodes = np.flatnonzero((height == h) & ~leaf)
        c = child[nodes]
        valid = c >= 0
        valid_t = _rows(valid, dev)
        cs = torch.where(valid_t[..., None], size[_rows(np.maximum(c, 0), dev)], 0.0)
        poses = size.new_zeros(len(nodes), MAX_CHILDREN, 3)  # in the first child's frame
        is_root = typ[nodes] == NodeType.ROOT
        own = is_root if convention in ("chain", "walls") else np.zeros_like(is_root)
        a, j = np.nonzero(valid & ~own[:, None] & later)  # relative to the first child
        if len(a):
            ref = at_origin(cs[a, 0])
            poses[a, j] = decode(ref, cs[a, j, :2], vectors(nodes[a], j - 1))
        a, j = np.nonzero(valid & own[:, None] & later)
        if convention == "walls" and len(a):  # each vector places the wall; its group follows
            group = child[nodes[a], j]
            alone = leaf[group]
            wall = np.where(alone, group, child[group, 0])
            at = decode(at_origin(cs[a, 0]), size[wall, :2], vectors(nodes[a], j - 1))
            back = torch.where(_rows(alone, dev)[:, None], 0.0, -local[group, 0])  # group centre
            poses[a, j] = compose(at, back)
        if convention == "chain" and own.any():
            r = np.flatnonzero(own)
            for j in range(1, MAX_CHILDREN):  # floor -> wall 1 -> wall 2 -> ...
                z = poses.new_zeros(len(r), 1)
                ref = torch.cat([poses[r, j - 1, :2], z, cs[r, j - 1], poses[r, j - 1, 2:]], 1)
                poses[r, j] = decode(ref, cs[r, j, :2], vectors(nodes[r], j - 1))
        hu, hv = half_extent(cs[..., :2], poses[..., 2])
        lo_u = torch.where(valid_t, poses[..., 0] - hu, inf).min(1).values
        lo_v = torch.where(valid_t, poses[..., 1] - hv, inf).min(1).values
        hi_u = torch.where(valid_t, poses[..., 0] + hu, -inf).max(1).values
        hi_v = torch.where(valid_t, poses[..., 1] + hv, -inf).max(1).values
        centre = torch.stack([(lo_u + hi_u) / 2, (lo_v + hi_v) / 2], 1)
        stands = (typ[nodes] == NodeType.SUPPORT) | is_root  # on the first child's top
        on_first = _rows(stands[:, None] & valid & later, dev)
        b = torch.where(on_first, cs[:, :1, 2], 0.0)
        top = torch.where(valid_t, b + cs[..., 2], -inf).max(1).values
        rows = _rows(nodes, dev)  # in place: no backward step reads these tensors themselves
        size[rows] = torch.stack([hi_u - lo_u, hi_v - lo_v, top], 1)
        offset[rows] = centre
        local[rows] = torch.cat([poses[..., :2] - centre[:, None, :], poses[..., 2:]], -1)
        bases[rows] = b

    pose = size.new_zeros(m, 3)
    base = size.new_zeros(m)
    tops = np.flatnonzero(parent < 0)
    pose[tops, :2] = offset[tops]
    first = child[tops, 0]
    if floors is None:
        on_floor = (typ[tops] == NodeType.ROOT) & (first >= 0)
    else:
        on_floor = (first >= 0) & floors[np.maximum(first, 0)]
    below = tops[on_floor]
    base[below] = -size[child[below, 0], 2]
    for d in range(1, int(depth.max()) + 1 if m else 1):
        ids = np.flatnonzero(depth == d)
        p, k = parent[ids], slot[ids]
        rows = _rows(ids, dev)
        pose[rows] = compose(pose[p], local[p, k])
        base[rows] = base[p] + bases[p, k]
    order, group = preorder(flat, np.flatnonzero(leaf))
    return Placement(pose, base, size, order, group)
