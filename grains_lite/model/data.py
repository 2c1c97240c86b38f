"""From hierarchies to tensors: leaf vectors, normalisation, flat trees and minibatch plans.

Taught in ``notebooks/05_training.ipynb``. At load time every tree is flattened once into
arrays (node types, children, heights, depths, leaf vectors, relative positions), so that
an epoch does no Python per node: a minibatch is a handful of numpy operations that group
its nodes by type and height (encoding, leaves first) and by type and depth (decoding, root
first), giving one index tensor per group and one matrix multiply per group.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch

from grains_lite.model.config import describe, rel_mask
from grains_lite.model.neighbour_gap import neighbour_gaps
from grains_lite.model.network import GrainsVAE
from grains_lite.model.occupancy import tree_occupancy
from grains_lite.scenes.format import Box, box_array
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure import hierarchy, relpos
from grains_lite.structure.hierarchy import base_leaf, relpos_pairs
from grains_lite.structure.tree import ARITY, Node, NodeType

INTERNAL_TYPES = (NodeType.SUPPORT, NodeType.COOC, NodeType.SURROUND, NodeType.WALL)
MAX_ARITY = 5
MIN_SIZE_STD = 0.01  # metres: the smallest per-label size std (norm="label")
MIN_SIZE = 0.01  # m: decoded sizes are clipped to at least this


def leaf_vector(node: Node, labels: tuple[str, ...]) -> np.ndarray:
    """[front, side, height] in metres followed by the one-hot label."""
    if node.box is None:
        raise ValueError("a BOX node without a box")
    if node.box.category not in labels:
        raise ValueError(f"category {node.box.category!r} is not in the label set")
    v = np.zeros(3 + len(labels))
    v[:3] = node.box.size
    v[3 + labels.index(node.box.category)] = 1.0
    return v


def node_relpos(node: Node) -> np.ndarray:
    """The (k-1, 28) relative positions of an internal node, checked."""
    k = ARITY[node.type]
    if len(node.children) != k:
        raise ValueError(f"{node.type.name} node with {len(node.children)} children, expected {k}")
    rel = np.asarray(node.relpos, dtype=float) if node.relpos is not None else None
    if rel is None or rel.shape != (k - 1, relpos.DIM):
        shape = None if rel is None else rel.shape
        raise ValueError(f"{node.type.name} node relpos has shape {shape}, expected {(k - 1, 28)}")
    return rel


def fit_normalisation(
    trees: list[Node], norm: str, scale: float, labels: tuple[str, ...] | None = None
) -> dict[str, np.ndarray]:
    """Means and stds of the lengths, by ``norm``.

    - "scale": 0 and ``scale`` metres for everything (the authors' 7 m);
    - "standard": per feature (front, side, height; the two offsets) over all boxes;
    - "label": sizes per feature *and per label* (``labels`` needed): the floor's sizes are
      measured against other floors, not against lamps, so a 20 cm error in a room's width
      counts as much as it should. Offsets as in "standard". Stds are at least 1 cm, and a
      label with fewer than two boxes takes the all-boxes figures.
    """
    if norm == "scale":
        return {
            "size_mean": np.zeros(3),
            "size_std": np.full(3, scale),
            "off_mean": np.zeros(2),
            "off_std": np.full(2, scale),
        }
    if norm not in ("standard", "label"):
        raise ValueError(f"unknown normalisation {norm!r}; expected 'scale', 'standard' or 'label'")
    sizes, cats, offs = [], [], []
    for t in trees:
        for n in t.postorder():
            if n.is_leaf:
                sizes.append(n.box.size)
                cats.append(n.box.category)
            else:
                offs.append(np.asarray(n.relpos)[:, 1:3])
    sizes = np.asarray(sizes, dtype=float)
    offs = np.concatenate(offs).astype(float)
    stats = {
        "size_mean": sizes.mean(0),
        "size_std": sizes.std(0) + 1e-6,
        "off_mean": offs.mean(0),
        "off_std": offs.std(0) + 1e-6,
    }
    if norm == "label":
        if labels is None:
            raise ValueError("norm='label' needs the label set")
        mean = np.tile(stats["size_mean"], (len(labels), 1))
        std = np.tile(stats["size_std"], (len(labels), 1))
        cats = np.asarray(cats)
        for i, name in enumerate(labels):
            rows = sizes[cats == name]
            if len(rows) >= 2:
                mean[i], std[i] = rows.mean(0), np.maximum(rows.std(0), MIN_SIZE_STD)
        stats["size_mean"], stats["size_std"] = mean, std
    return stats


def size_stats(
    stats: dict[str, np.ndarray], weights: np.ndarray | None = None, labels=None
) -> tuple[np.ndarray, np.ndarray]:
    """The size mean and std that apply to some leaves.

    Per-feature stats apply to every leaf. Per-label stats (norm="label", shape (L, 3)) are
    picked by label index (``labels``) or mixed by label weights (``weights``, e.g. a leaf
    vector's label block, which may be soft).
    """
    mean, std = stats["size_mean"], stats["size_std"]
    if mean.ndim == 1:
        return mean, std
    if labels is not None:
        labels = np.asarray(labels, dtype=np.int64)
        return mean[labels], std[labels]
    if weights is None:
        raise ValueError("per-label size statistics need the labels or label weights")
    w = np.asarray(weights, dtype=float)
    w = w / np.maximum(w.sum(-1, keepdims=True), 1e-12)
    return w @ mean, w @ std


def normalise_leaf(v: np.ndarray, stats: dict[str, np.ndarray]) -> np.ndarray:
    """A leaf vector with its sizes standardised (by its own label block under norm="label")."""
    v = np.array(v, dtype=float)
    mean, std = size_stats(stats, weights=v[..., 3:])
    v[..., :3] = (v[..., :3] - mean) / std
    return v


def normalise_rel(r: np.ndarray, stats: dict[str, np.ndarray]) -> np.ndarray:
    r = np.array(r, dtype=float)
    r[..., 1:3] = (r[..., 1:3] - stats["off_mean"]) / stats["off_std"]
    return r


def denormalise_size(s: np.ndarray, stats: dict[str, np.ndarray], labels=None) -> np.ndarray:
    """Sizes in metres from network units (``labels``: label indices, for norm="label")."""
    mean, std = size_stats(stats, labels=labels)
    return np.asarray(s, dtype=float) * std + mean


def denormalise_rel(r: np.ndarray, stats: dict[str, np.ndarray]) -> np.ndarray:
    r = np.array(r, dtype=float)
    r[..., 1:3] = r[..., 1:3] * stats["off_std"] + stats["off_mean"]
    return r


def leaf_box(model: GrainsVAE, out: np.ndarray, label: str | None = None) -> Box:
    """A leaf's box from a raw BoxDec output: sizes in metres, argmax label.

    ``label`` forces the category (floor and walls); otherwise the argmax runs over the
    object labels only (the label set minus floor and wall).
    """
    if label is None:
        objs = model.object_labels()
        label = model.labels[objs[int(np.argmax(out[3:][objs]))]]
    size = denormalise_size(out[:3], model.normalisation(), model.labels.index(label))
    size = np.clip(size, MIN_SIZE, None)
    return Box(label, (0.0, 0.0, 0.0), tuple(float(v) for v in size), 0.0)


@dataclass
class FlatTrees:
    """Many trees as flat arrays; tree i owns nodes ``start[i]:start[i+1]`` (post-order)."""

    type: np.ndarray  # (N,) node types
    child: np.ndarray  # (N, 5) global child indices, -1 padding
    height: np.ndarray  # (N,) 0 for leaves
    depth: np.ndarray  # (N,) 0 for the root
    leaf: np.ndarray  # (N, leaf_dim) normalised leaf vectors (zeros for internal nodes)
    rel: np.ndarray  # (N, 4, 28) normalised relative positions (zeros where unused)
    start: np.ndarray  # (T + 1,) node offsets of the trees
    # (T, 5, cells) each tree's occupancy maps (grains_lite.model.occupancy), for the models that
    # read them; None otherwise
    occupancy: np.ndarray | None = None

    @property
    def n_trees(self) -> int:
        return len(self.start) - 1


def flatten_trees(
    trees: list[Node],
    labels: tuple[str, ...],
    stats: dict[str, np.ndarray],
    occupancy_grid: int | None = None,
) -> FlatTrees:
    """Flatten every tree once (the only Python loop over nodes in training); ``occupancy_grid``:
    also each tree's occupancy maps of that many cells a side
    (:func:`grains_lite.model.occupancy.tree_occupancy`; :func:`~grains_lite.model.occupancy.grid_of`
    gives a model's)."""
    types, child, height, depth, leaf, rel, start = [], [], [], [], [], [], [0]
    for root in trees:
        if (
            root.is_leaf
        ):  # the ablations without ROOT (model.config.ABLATIONS) have another internal node
            raise ValueError("a tree must have a ROOT node (or another internal node) at the top")
        base = start[-1]
        nodes = list(root.postorder())
        index = {id(n): base + i for i, n in enumerate(nodes)}
        dep = {id(root): 0}
        for n in reversed(nodes):  # parents before children
            for c in n.children:
                dep[id(c)] = dep[id(n)] + 1
        hgt: dict[int, int] = {}
        for n in nodes:
            types.append(int(n.type))
            ch = [index[id(c)] for c in n.children]
            child.append(ch + [-1] * (MAX_ARITY - len(ch)))
            hgt[id(n)] = 0 if n.is_leaf else 1 + max(hgt[id(c)] for c in n.children)
            height.append(hgt[id(n)])
            depth.append(dep[id(n)])
            r = np.zeros((MAX_ARITY - 1, relpos.DIM))
            if n.is_leaf:
                leaf.append(normalise_leaf(leaf_vector(n, labels), stats))
            else:
                leaf.append(np.zeros(3 + len(labels)))
                pr = node_relpos(n)
                r[: len(pr)] = normalise_rel(pr, stats)
            rel.append(r)
        start.append(base + len(nodes))
    return FlatTrees(
        type=np.asarray(types, dtype=np.int64),
        child=np.asarray(child, dtype=np.int64).reshape(-1, MAX_ARITY),
        height=np.asarray(height, dtype=np.int64),
        depth=np.asarray(depth, dtype=np.int64),
        leaf=np.asarray(leaf, dtype=np.float32).reshape(len(types), 3 + len(labels)),
        rel=np.asarray(rel, dtype=np.float32).reshape(len(types), MAX_ARITY - 1, relpos.DIM),
        start=np.asarray(start, dtype=np.int64),
        occupancy=None
        if occupancy_grid is None
        else np.stack([tree_occupancy(t, occupancy_grid) for t in trees]),
    )


@dataclass
class Group:
    """Nodes of one type handled by one matrix multiply."""

    type: NodeType
    ids: torch.Tensor  # (m,) batch node indices
    child: torch.Tensor  # (m, k) batch indices of their children
    rel: torch.Tensor  # (m, k-1, 28) relative positions (encoder input, decoder target)
    level: int  # height (encoder groups) or depth (decoder groups): no group reads another of its level


@dataclass
class Batch:
    """Index tensors of one minibatch (nodes renumbered 0..n_nodes-1)."""

    n_nodes: int
    n_trees: int
    leaf_ids: torch.Tensor
    leaf_target: torch.Tensor
    enc_groups: list[Group]  # by height, leaves excluded, roots last
    dec_groups: list[Group]  # by depth, roots first
    root_ids: torch.Tensor  # (n_trees,) the top nodes (ROOTs for the full model)
    class_ids: torch.Tensor  # every node but the roots
    class_target: torch.Tensor
    occupancy: torch.Tensor | None = None  # (n_trees, 5, cells) for OccupancyRootDec

    def to(self, device: str | torch.device) -> Batch:
        def mv(g: Group) -> Group:
            return Group(g.type, g.ids.to(device), g.child.to(device), g.rel.to(device), g.level)

        return Batch(
            self.n_nodes,
            self.n_trees,
            self.leaf_ids.to(device),
            self.leaf_target.to(device),
            [mv(g) for g in self.enc_groups],
            [mv(g) for g in self.dec_groups],
            self.root_ids.to(device),
            self.class_ids.to(device),
            self.class_target.to(device),
            None if self.occupancy is None else self.occupancy.to(device),
        )


def _group(
    flat: FlatTrees, sel: np.ndarray, new_id: np.ndarray, t: NodeType, ids, level: int
) -> Group:
    k = ARITY[t]
    g = sel[ids]
    return Group(
        t,
        torch.from_numpy(new_id[g]),
        torch.from_numpy(new_id[flat.child[g, :k]]),
        torch.from_numpy(flat.rel[g, : k - 1]),
        level,
    )


def make_batch(flat: FlatTrees, tree_ids: np.ndarray) -> Batch:
    """The index tensors of a minibatch of trees, with numpy operations only."""
    tree_ids = np.asarray(tree_ids, dtype=np.int64)
    lo, hi = flat.start[tree_ids], flat.start[tree_ids + 1]
    sizes = hi - lo
    offsets = np.repeat(np.cumsum(sizes) - sizes, sizes)
    sel = np.repeat(lo, sizes) + np.arange(sizes.sum()) - offsets  # global ids, batch order
    new_id = np.full(len(flat.type), -1, dtype=np.int64)
    new_id[sel] = np.arange(len(sel))
    typ, hgt, dep = flat.type[sel], flat.height[sel], flat.depth[sel]

    leaf_ids = np.flatnonzero(typ == NodeType.BOX)
    enc, dec = [], []
    top = int(hgt.max())
    for h in range(1, top + 1):
        for t in INTERNAL_TYPES:
            ids = np.flatnonzero((hgt == h) & (typ == t))
            if len(ids):
                enc.append(_group(flat, sel, new_id, t, ids, h))
    roots = np.flatnonzero(typ == NodeType.ROOT)
    first_depth = 1
    if len(roots):
        # the ROOTs of all heights: one level of their own, last up and first down
        enc.append(_group(flat, sel, new_id, NodeType.ROOT, roots, top + 1))
        dec.append(_group(flat, sel, new_id, NodeType.ROOT, roots, 0))
    else:  # an ablation without ROOT (model.config.ABLATIONS): the top nodes (each tree's last) decode first
        roots, first_depth = new_id[hi - 1], 0
    for d in range(first_depth, int(dep.max()) + 1):
        for t in INTERNAL_TYPES:
            ids = np.flatnonzero((dep == d) & (typ == t))
            if len(ids):
                dec.append(_group(flat, sel, new_id, t, ids, d))
    nonroot = np.flatnonzero(typ != NodeType.ROOT)
    return Batch(
        n_nodes=len(sel),
        n_trees=len(tree_ids),
        leaf_ids=torch.from_numpy(leaf_ids),
        leaf_target=torch.from_numpy(flat.leaf[sel[leaf_ids]]),
        enc_groups=enc,
        dec_groups=dec,
        root_ids=torch.from_numpy(roots),
        class_ids=torch.from_numpy(nonroot),
        class_target=torch.from_numpy(typ[nonroot]),
        occupancy=None if flat.occupancy is None else torch.from_numpy(flat.occupancy[tree_ids]),
    )


# ---------------------------------------------------------------- the ablations' hierarchies


def prepare_trees(trees: list[Node], cfg) -> list[Node]:
    """The training hierarchies of a variant, from the full model's (``build_hierarchy``).

    The full model gets its trees back unchanged (the same objects); a variant gets new trees
    (the input is not modified) with its structure (``wall_root``) and its vectors
    (``position``, ``attach_align``; ``wall_gap``:
    :func:`grains_lite.model.neighbour_gap.neighbour_gaps`). Leaves keep their labels either
    way (``labels=False`` drops them at the network's input).
    """
    full = cfg.wall_root == "full" and cfg.position == "relative" and cfg.attach_align
    if full and cfg.wall_gap == "wall":
        return list(trees)
    out = []
    for i, t in enumerate(trees):
        if t.type != NodeType.ROOT or t.box is None:
            raise ValueError(
                f"prepare_trees: tree {i} is not a built hierarchy (a ROOT with group boxes, "
                f"from grains_lite.structure.hierarchy.build_hierarchy); got {t.type.name}"
            )
        t = copy.deepcopy(t)
        if cfg.wall_root == "none":
            t = no_wall_root_tree(t)
        elif cfg.wall_root == "wall_only":
            t = wall_only_tree(t)
        encode_positions(t, cfg)
        if cfg.wall_gap == "neighbour":
            neighbour_gaps(t)
        out.append(t)
    return out


def no_wall_root_tree(root: Node) -> Node:
    """``wall_root="none"``: the leaves of a full hierarchy regrouped with walls as objects.

    Leaves' ``object_index`` is their place among the full tree's leaves (left to right).
    """
    boxes = [leaf.box for leaf in root.leaves()]
    floor = next(i for i, b in enumerate(boxes) if b.category == FLOOR)
    furniture = [i for i, b in enumerate(boxes) if b.category not in (FLOOR, WALL)]
    supporter = hierarchy.find_supporters(boxes, furniture)
    carried: dict[int, list[int]] = {i: [] for i in range(len(boxes))}
    for i, a in supporter.items():
        carried[a].append(i)
    dist = hierarchy.footprint_distances(boxes)

    def unit(i: int) -> Node:
        leaf = Node(NodeType.BOX, box=boxes[i], object_index=i)
        if not carried[i]:
            return leaf
        return hierarchy.make_node(
            NodeType.SUPPORT, [leaf, hierarchy.build_group([unit(j) for j in carried[i]], dist)]
        )

    standing = [i for i in range(len(boxes)) if i != floor and i not in supporter]
    group = hierarchy.build_group([unit(i) for i in standing], dist)
    top = hierarchy.make_node(
        NodeType.SUPPORT, [Node(NodeType.BOX, box=boxes[floor], object_index=floor), group]
    )
    hierarchy.encode_relpos(top)
    return top


def wall_only_tree(root: Node) -> Node:
    """``wall_root="wall_only"``: ``SUPPORT(floor, WALL(WALL(w1, w3), WALL(w2, w4)))``."""
    floor, w1, w2, w3, w4 = root.children
    pairs = [
        hierarchy.make_node(NodeType.WALL, [w1, w3]),
        hierarchy.make_node(NodeType.WALL, [w2, w4]),
    ]
    top = hierarchy.make_node(NodeType.SUPPORT, [floor, hierarchy.make_node(NodeType.WALL, pairs)])
    hierarchy.encode_relpos(top)
    return top


def encode_positions(top: Node, cfg) -> None:
    """Rewrite every internal node's vectors for ``cfg.position`` and ``cfg.attach_align``."""
    nodes = [n for n in top.postorder() if not n.is_leaf]
    pairs = [p for n in nodes for p in relpos_pairs(n, cfg.root_convention)]
    ref, tgt = box_array([r for r, _ in pairs]), box_array([t for _, t in pairs])
    vec = relpos.encode_many(ref, tgt)
    if cfg.position == "center":
        out = np.zeros_like(vec)
        out[:, relpos.ANGLE] = vec[:, relpos.ANGLE]
        out[:, 1], out[:, 2] = relpos.to_frame(ref[:, :2], ref[:, 6], tgt[:, :2])
        out[:, relpos.ALIGN] = vec[:, relpos.ALIGN]
        vec = out
    elif cfg.position == "absolute":
        floor = base_leaf(top).box
        if floor.category != FLOOR:
            raise ValueError(
                f"absolute positions need the floor as the top's reference, got {floor.category!r}"
            )
        targets = box_array([base_leaf(c).box for n in nodes for c in n.children[1:]])
        vec = np.zeros_like(vec)
        vec[:, relpos.ANGLE] = relpos.angle_to_code(targets[:, 6] - floor.yaw)
        vec[:, 1], vec[:, 2] = relpos.to_frame(
            np.array(floor.center[:2]), floor.yaw, targets[:, :2]
        )
    vec = vec * rel_mask(cfg)
    start = 0
    for n in nodes:
        k = len(n.children) - 1
        n.relpos = vec[start : start + k]
        start += k


def check_batch(cfg, batch) -> None:
    """A clear error when a minibatch's trees were not prepared for this variant."""
    roots = [g for g in batch.enc_groups if g.type == NodeType.ROOT]
    n_root = int(roots[0].ids.numel()) if roots else 0
    want = batch.n_trees if cfg.wall_root == "full" else 0
    kinds = set()
    for g in batch.enc_groups:
        blocks = g.rel[..., relpos.EDGE_CLASS].sum(-1)
        kinds |= {"relative" if bool((blocks == 1).all()) else "other"}
    want_kind = "relative" if cfg.position == "relative" else "other"
    if n_root != want or (kinds and kinds != {want_kind}):
        raise ValueError(
            f"the minibatch's trees do not fit the model ({describe(cfg)}): {n_root} of "
            f"{batch.n_trees} trees have a ROOT; build them with "
            "grains_lite.model.data.prepare_trees(trees, cfg)"
        )
