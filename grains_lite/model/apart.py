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
:mod:`grains_lite.structure.reconstruct`.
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
    smaller footprint (the test of :func:`grains_lite.scenes.geometry.overlapping_pairs`)."""
    if not len(a) or not len(b):
        return False
    fa, fb = footprints(a), footprints(b)
    area_a, area_b = a[:, 3] * a[:, 4], b[:, 3] * b[:, 4]
    for i in range(len(a)):
        for j in range(len(b)):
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
    model: GrainsVAE, node: Node, lay: dict[int, Layout], rows: np.ndarray, heads
) -> np.ndarray:
    """The vectors (k - 1, 28; metres) ``node`` is read with: for each later child in turn the
    first of its :func:`candidates` under which its standing objects meet none of the children
    before it, else the most probable. ``rows``: (k - 1, 28) the decoded vectors (network
    units); ``heads``: their outputs before the offsets were picked, or None."""
    sizes = np.array([lay[id(c)].size for c in node.children])
    ref = np.array([[0.0, 0.0, 0.0, *sizes[0], 0.0]])
    placed = [standing_feet(node.children[0], lay)]
    chosen = []
    for j, child in enumerate(node.children[1:]):
        options = candidates(model, rows[j], None if heads is None else heads[j])
        feet = standing_feet(child, lay)
        before = np.concatenate(placed)
        pick, pose = 0, None
        for c, option in enumerate(options):  # mostly the first one already keeps apart
            at = relpos.decode_many(ref, sizes[j + 1, None, :2], option[None])[0]
            pose = at if pose is None else pose
            if not collide(moved(feet, at), before):
                pick, pose = c, at
                break
        chosen.append(options[pick])
        placed.append(moved(feet, pose))
    return np.array(chosen)


def keep_apart(model: GrainsVAE, st: SampledTrees, labels: np.ndarray, sizes: np.ndarray) -> None:
    """Re-read, in place, every COOC and SURROUND vector of ``st`` with :func:`read_apart`,
    bottom-up (``labels``, ``sizes``: every node's label index and leaf size in metres, as
    :func:`grains_lite.model.place.place_samples` reads them)."""
    stats = model.normalisation()
    names = np.asarray(model.labels, dtype=object)[labels]
    nodes = unflatten(st.type, st.parent, st.slot, names, sizes, denormalise_rel(st.rel, stats))
    lay: dict[int, Layout] = {}
    for i in reversed(range(len(nodes))):  # children are created after their parents
        node = nodes[i]
        if node.type not in KEPT_APART:
            continue
        for child in node.children:
            layout(child, out=lay)
        k = len(node.children) - 1
        heads = None if st.rel_head is None else st.rel_head[i, :k]
        vecs = read_apart(model, node, lay, st.rel[i, :k], heads)
        node.relpos = vecs
        st.rel[i, :k] = normalise_rel(vecs, stats)
