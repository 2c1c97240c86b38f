"""Objects of one group kept apart: each group's vectors read with the best edge pair that
leaves its children's objects apart.

This repository's, not the paper's (``GrainsConfig.apart``, ``grains-lite sample --apart``;
taught in ``notebooks/13_why_rooms_collide.ipynb``). A 28-D vector names one of 16 edge pairs
(Section 4.2 of the paper), and sampling reads the most probable one. Where a decoder is unsure
of the pair, that one may stack two chairs or a chair and a desk: the commonest collisions
within a group. In the training rooms no COOC or SURROUND vector puts one object of its children
onto another. So, bottom-up, each such vector is read with its most probable pair under which
the child it places does not overlap the children placed before it (floor-standing objects of
the same level, rugs aside, by more than the overlap test's share of the smaller footprint);
where no pair does, with the most probable one. The vector's offsets are those of the pair read
(with ``rel_offsets="per_class"``, the decoder's own offsets for that pair).

A rule at sampling time, like ``on_floor``: the decoder is trained without it, and it reads a
tree that decodes without collisions within its groups exactly as the argmax does, so every
training room comes back unchanged. :func:`keep_apart` works on the flat arrays of a sampled
batch, one tree at a time, with the readable placement of
:mod:`grains_lite.structure.reconstruct`. It reads again only the nodes :func:`stacked_nodes`
finds in the batch placed as decoded (two of their objects' bounding rectangles overlap) and
those above them: every other node would be read as it is, so the rooms are those of reading
every node (tested bit for bit), at a fraction of the cost.
"""

from __future__ import annotations

import numpy as np
import torch

from grains_lite.model.batched import SampledTrees
from grains_lite.model.data import denormalise_rel, normalise_rel
from grains_lite.model.network import GrainsVAE, mask_rel, pick_offsets
from grains_lite.scenes.geometry import OVERLAP_FRAC, RAISED, clip_convex, footprints, polygon_area
from grains_lite.scenes.labels import RUG
from grains_lite.structure import relpos
from grains_lite.structure.placement import unflatten
from grains_lite.structure.reconstruct import Layout, layout
from grains_lite.structure.tree import Node, NodeType

KEPT_APART = (NodeType.COOC, NodeType.SURROUND)  # the node types whose children never overlap
N_PAIRS = relpos.EDGE_CLASS.stop - relpos.EDGE_CLASS.start  # 16 edge pairs


def standing_feet(node: Node, lay: dict[int, Layout]) -> np.ndarray:
    """(K, 7) boxes, in ``node``'s box frame (height 0), of the objects under ``node`` that
    stand at its bottom, rugs aside: those a collision between its children can involve."""
    if node.is_leaf:
        size = lay[id(node)].size
        if node.box.category == RUG:
            return np.zeros((0, 7))
        return np.array([[0.0, 0.0, 0.0, size[0], size[1], size[2], 0.0]])
    lo = lay[id(node)]
    out = []
    for child, local, base in zip(node.children, lo.poses, lo.bases, strict=True):
        if base > RAISED:
            continue
        feet = standing_feet(child, lay)
        out.append(moved(feet, local))
    return np.concatenate(out) if out else np.zeros((0, 7))


def moved(boxes: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(K, 7) boxes given in a frame, in the frame where that frame stands at ``pose``."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    out = boxes.copy()
    out[:, 0] = pose[0] + c * boxes[:, 0] - s * boxes[:, 1]
    out[:, 1] = pose[1] + s * boxes[:, 0] + c * boxes[:, 1]
    out[:, 6] = boxes[:, 6] + pose[2]
    return out


def collide(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether a box of ``a`` and one of ``b`` overlap by more than ``OVERLAP_FRAC`` of the
    smaller footprint (the test of :func:`grains_lite.scenes.geometry.overlapping_pairs`).
    Only pairs whose footprints' bounding boxes overlap are clipped: the others share no area."""
    if not len(a) or not len(b):
        return False
    fa, fb = footprints(a), footprints(b)
    lo_a, hi_a, lo_b, hi_b = fa.min(1), fa.max(1), fb.min(1), fb.max(1)
    near = np.all((lo_a[:, None] < hi_b[None]) & (lo_b[None] < hi_a[:, None]), axis=-1)
    area_a, area_b = a[:, 3] * a[:, 4], b[:, 3] * b[:, 4]
    for i, j in zip(*np.nonzero(near), strict=True):
        shared = polygon_area(clip_convex(fa[i], fb[j]))
        if shared > OVERLAP_FRAC * min(area_a[i], area_b[j]):
            return True
    return False


def candidates(model: GrainsVAE, rel: np.ndarray, head: np.ndarray | None) -> np.ndarray:
    """(16, 28) one vector (metres) per edge pair, most probable first: ``rel`` (network
    units) itself, then ``rel`` with its pair block set to each other pair, and that pair's offsets (``head``: the
    decoder's output before one offset was picked, for ``rel_offsets="per_class"``)."""
    order = np.argsort(-rel[relpos.EDGE_CLASS], kind="stable")
    onehot = np.zeros((N_PAIRS, relpos.DIM), dtype=np.float32)
    onehot[np.arange(N_PAIRS), relpos.EDGE_CLASS.start + order] = 1.0
    if head is None:
        out = np.repeat(rel[None].astype(np.float64), N_PAIRS, axis=0)
    else:
        heads = torch.from_numpy(np.repeat(head[None], N_PAIRS, axis=0))
        picked = pick_offsets(model.cfg, heads, torch.from_numpy(onehot))
        out = mask_rel(model.cfg, picked).numpy().astype(np.float64)
    out[:, relpos.EDGE_CLASS] = onehot[:, relpos.EDGE_CLASS]
    out[0] = rel  # the pair decoded: the vector as decoded
    return denormalise_rel(out, model.normalisation())


def read_apart(
    model: GrainsVAE, node: Node, lay: dict[int, Layout], rows: np.ndarray, heads, stats: dict
) -> np.ndarray:
    """The vectors (k - 1, 28; metres) ``node`` is read with: for each later child in turn the
    first of its :func:`candidates` under which its standing objects meet none of the children
    before it, else the most probable. ``rows``: (k - 1, 28) the decoded vectors (network
    units); ``heads``: their outputs before the offsets were picked, or None; ``stats``: the
    model's normalisation. The other candidates are built only for a child whose decoded
    vector (the first) collides."""
    sizes = np.array([lay[id(c)].size for c in node.children])
    ref = np.array([[0.0, 0.0, 0.0, *sizes[0], 0.0]])
    placed = [standing_feet(node.children[0], lay)]
    chosen = []
    for j, child in enumerate(node.children[1:]):
        feet = standing_feet(child, lay)
        before = np.concatenate(placed)
        option = denormalise_rel(rows[j][None], stats)[0]  # candidates(...)[0], the decoded one
        pose = relpos.decode_many(ref, sizes[j + 1, None, :2], option[None])[0]
        if collide(moved(feet, pose), before):  # rarely: the other pairs, most probable first
            options = candidates(model, rows[j], None if heads is None else heads[j])[1:]
            n = len(options)
            poses = relpos.decode_many(ref.repeat(n, 0), sizes[[j + 1] * n, :2], options)
            for other, at in zip(options, poses, strict=True):
                if not collide(moved(feet, at), before):
                    option, pose = other, at
                    break
        chosen.append(option)
        placed.append(moved(feet, pose))
    return np.array(chosen)


def ancestors(parent: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """(M, D + 1) every node's ancestor at each depth (itself at its own, -1 below it)."""
    out = np.full((len(parent), int(depth.max(initial=0)) + 1), -1)
    for d in range(out.shape[1]):  # parents first: a level at a time
        ids = np.flatnonzero(depth == d)
        if d:
            out[ids] = out[parent[ids]]
        out[ids, d] = ids
    return out


def stacked_nodes(st: SampledTrees, rows: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """The COOC and SURROUND nodes of ``st`` whose children the rule may read apart (sorted
    rows): the nearest common ancestors of two objects, node rows ``rows`` placed as decoded
    at ``boxes`` (L, 7; rugs left out), whose bottoms are within the deepest node's depth
    times ``RAISED`` of each other and whose footprints' bounding rectangles share more than
    half the test's share of the smaller footprint.

    The rule compares objects under two children of such a node that stand at its bottom, each
    at most ``RAISED`` above its parent's bottom at each level, and two footprints share no
    more than their bounding rectangles do. So every other node whose subtree the rule leaves
    as it is keeps its children apart already, and is read as it is too (by a margin far
    above the rounding between the batch's placement and the one tree's)."""
    if not len(rows):
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(st.tree[rows], kind="stable")
    rows, b = rows[order], boxes[order]
    t = st.tree[rows]
    at = np.arange(len(t)) - np.searchsorted(t, np.arange(st.n_trees))[t]  # place in its tree
    n, k, depth = st.n_trees, int(at.max()) + 1, int(st.depth.max())
    corners = footprints(b)
    rect = np.full((n, k, 4), np.nan)  # x_lo, y_lo, x_hi, y_hi
    rect[t, at] = np.concatenate([corners.min(1), corners.max(1)], 1)
    area, bottom = np.full((n, k), np.nan), np.full((n, k), np.nan)
    area[t, at], bottom[t, at] = b[:, 3] * b[:, 4], b[:, 2] - b[:, 5] / 2
    anc = np.full((n, k, depth + 1), -1)
    anc[t, at] = ancestors(st.parent, st.depth)[rows]
    same = (anc[:, :, None] == anc[:, None, :]) & (anc[:, :, None] >= 0)
    common = np.maximum(same.sum(-1) - 1, 0)  # the common ancestor's depth (paths share a prefix)
    lca = np.take_along_axis(anc, common, axis=2)  # (N, K, K): object i's ancestor there
    kept = np.isin(st.type, [int(x) for x in KEPT_APART])[np.maximum(lca, 0)] & (lca >= 0)
    lo = np.maximum(rect[:, :, None, :2], rect[:, None, :, :2])
    hi = np.minimum(rect[:, :, None, 2:], rect[:, None, :, 2:])
    shared = np.prod(np.clip(hi - lo, 0.0, None), axis=-1)  # (N, K, K), NaN beside padding
    smaller = np.minimum(area[:, :, None], area[:, None, :])
    with np.errstate(invalid="ignore"):
        level = np.abs(bottom[:, :, None] - bottom[:, None, :]) <= RAISED * (depth + 1)
        near = (shared > OVERLAP_FRAC / 2 * smaller) & level & kept & ~np.eye(k, dtype=bool)
    return np.unique(lca[near])


def keep_apart(
    model: GrainsVAE,
    st: SampledTrees,
    labels: np.ndarray,
    sizes: np.ndarray,
    nodes: np.ndarray | None = None,
) -> None:
    """Re-read, in place, every COOC and SURROUND vector of ``st`` with :func:`read_apart`,
    bottom-up (``labels``, ``sizes``: every node's label index and leaf size in metres, as
    :func:`grains_lite.model.place.place_samples` reads them); ``nodes``: only those nodes and
    their ancestors (:func:`stacked_nodes`: the others would be read as they are), default
    all of them."""
    stats = model.normalisation()
    todo = np.ones(len(st.type), dtype=bool)
    if nodes is not None:  # the nodes, the nodes above them, and the trees they are in
        todo[:] = False
        above = ancestors(st.parent, st.depth)[nodes]
        todo[above[above >= 0]] = True
    rows = np.flatnonzero(np.isin(st.tree, st.tree[todo]))
    index = np.full(len(st.type), -1)
    index[rows] = np.arange(len(rows))  # a row's place among the rows kept
    parent = st.parent[rows]
    parent = np.where(parent >= 0, index[np.maximum(parent, 0)], -1)
    names = np.asarray(model.labels, dtype=object)[labels[rows]]
    rel = denormalise_rel(st.rel[rows], stats)
    tree = unflatten(st.type[rows], parent, st.slot[rows], names, sizes[rows], rel)
    lay: dict[int, Layout] = {}
    for i in reversed(range(len(tree))):  # children are created after their parents
        node, row = tree[i], rows[i]
        if node.type not in KEPT_APART or not todo[row]:
            continue
        for child in node.children:  # subtrees below were read already: their layouts hold
            layout(child, out=lay, reuse=True)
        k = len(node.children) - 1
        heads = None if st.rel_head is None else st.rel_head[row, :k]
        vecs = read_apart(model, node, lay, st.rel[row, :k], heads, stats)
        node.relpos = vecs
        st.rel[row, :k] = normalise_rel(vecs, stats)
