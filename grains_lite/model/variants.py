"""The paper's ablations as four switches of :class:`grains_lite.model.config.GrainsConfig`.

Taught in ``notebooks/07_evaluation.ipynb`` (the ablation table). Each switch removes one
design choice of GRAINS, so that the evaluation can show what that choice buys (paper,
section 5, "Ablation"). The defaults are the full model, and with them nothing here changes
anything: :func:`prepare_trees` returns the trees as they are, every hook is the identity.

``wall_root`` -- the wall and root encoders, which "ground" objects against walls and fix the
room's frame:

- ``"full"``: ``ROOT(floor, wall1..wall4)``, objects clustered to their nearest wall by
  ``WALL(wall, group)`` nodes (the model as published).
- ``"none"``: no WALL and no ROOT nodes, no wall clustering: walls are ordinary leaves, grouped
  with the furniture like any object. The floor carries everything that stands on it (walls
  included) by one ``SUPPORT(floor, group)`` node, and the group is built by the hierarchy
  builder's usual rules (support, surround, then greedy co-occurrence by footprint distance).
  The VAE sits on the top node's code (an ordinary ``code``-wide code), the classifier also
  picks the top node's type, and leaves take any label, floor and wall included: the decoder
  may produce any number of walls, or none. The paper: only 36.9% of such scenes had exactly
  four walls.
- ``"wall_only"``: WALL nodes kept, no ROOT: opposite walls (with their clusters) merged by the
  wall encoder, ``WALL(wall1, wall3)`` and ``WALL(wall2, wall4)``, then the two pairs, then
  ``SUPPORT(floor, walls)``, as the paper did. The sampler keeps that fixed frame (so four
  walls always), but nothing ties the walls to the floor's edges but what the network learns.

``position`` -- how each child is placed relative to the first child of its node:

- ``"relative"``: the 28-D vector of :mod:`grains_lite.structure.relpos` (angle, closest edge pair's
  offsets and class, attachment, alignment).
- ``"absolute"``: the target's absolute pose in the floor's frame: index 0 its angle, 1 and 2
  its centre (x, y), everything else zero. The pose is that of the child's *reference object*
  (the leaf reached by following first children: the supporter, the wall...), because a
  group's box centre cannot be decoded without its layout; every leaf is the reference
  object of exactly one child slot (or the floor at the top), so every object gets its pose
  straight from one vector. Placement ignores the hierarchy's geometry entirely.
- ``"center"``: one centre-to-centre translation in the reference box's frame (indices 1, 2)
  with the angle (index 0) and the alignment block (23..27); no edge-pair class and no
  attachment (both are defined by the edge offsets the translation replaces).

``attach_align=False`` -- indices 19..27 (attachment and alignment one-hots) are zeroed in the
data and masked out of every decoder output (so not predicted and not in the loss); decoding
then reads the angle of index 0 and the raw offsets.

``labels=False`` -- leaf vectors are the three sizes only (BoxEnc/BoxDec of width 3). The
training data keep the label so that training can fit each label's mean size (metres, in the
buffers ``label_size`` and ``label_count``, accumulated like batch normalisation's running
statistics over every leaf the model is trained on); after decoding, each object leaf gets the
label whose mean size is nearest (the paper retrieved models "based only on geometric
information about the OBBs"). It needs a per-feature size normalisation ("scale" or
"standard"): per-label statistics would tell the network the label.

Where the hooks are: :mod:`.config` (the fields), :mod:`.network` (which encoder/decoder pairs
exist, :func:`node_types`; the label-size buffers), :mod:`.data` (trees without ROOT),
:mod:`.batched` (top code, masking, leaf width, sampling roles), :mod:`.place` (decoding
positions, labels, scenes with any number of walls), :mod:`.encode` (the recursive reference
path supports only the full model and says so).
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure import relpos
from grains_lite.structure.tree import Node, NodeType

WALL_ROOT = ("full", "none", "wall_only")
POSITION = ("relative", "absolute", "center")
ALL_TYPES = (NodeType.SUPPORT, NodeType.COOC, NodeType.SURROUND, NodeType.WALL, NodeType.ROOT)

# Sampling roles beyond those of grains_lite.model.encode (FLOOR_ROLE 0, WALL_SLOT 1,
# WALL_LEAF 2, OBJECT 3): what the scene structure lets a code become.
TOP = 4  # "none": the top node (any grouping)
TOP_SUPPORT = 5  # "wall_only": the top node, SUPPORT(floor, walls)
WALL_GROUP = 6  # "wall_only": the four walls, WALL(pair, pair)
WALL_PAIR = 7  # "wall_only": two opposite walls, WALL(wall slot, wall slot)
N_ROLES = 8


# ---------------------------------------------------------------- the switches


# the paper's ablations by name -> the GrainsConfig fields each changes (the full model none);
# trained and tabulated by scripts/train_ablations.py
ABLATIONS: dict[str, dict] = {
    "full": {},
    # walls and floor are ordinary leaves grouped by support / co-occurrence; no WALL, no ROOT
    "no_wall_root": {"wall_root": "none"},
    # WALL nodes kept; opposite walls merged pairwise by WallEnc, then the pairs, then the
    # floor by a SUPPORT node (the paper's variant (b)); no ROOT encoder
    "no_root": {"wall_root": "wall_only"},
    # the 28-D vector replaced by the target's absolute pose in the floor frame
    "absolute": {"position": "absolute"},
    # indices 19..27 (attachment and alignment one-hots) dropped from the relative position
    "no_attach_align": {"attach_align": False},
    # a single centre-to-centre translation (and the angle) instead of edge offsets
    "center_translation": {"position": "center"},
    # leaf vectors without the one-hot label; labels assigned after decoding by box size
    "no_labels": {"labels": False},
}


def check_config(cfg) -> None:
    """A clear error for an unknown switch value or an impossible combination."""
    if cfg.wall_root not in WALL_ROOT:
        raise ValueError(f"GrainsConfig.wall_root={cfg.wall_root!r}; expected one of {WALL_ROOT}")
    if cfg.position not in POSITION:
        raise ValueError(f"GrainsConfig.position={cfg.position!r}; expected one of {POSITION}")
    if cfg.w_close > 0 and cfg.wall_root != "full":
        raise ValueError(
            "GrainsConfig.w_close > 0 needs the ROOT and WALL nodes (wall_root='full')"
        )
    if cfg.w_layout > 0 and (cfg.wall_root != "full" or cfg.position != "relative"):
        raise ValueError(
            "GrainsConfig.w_layout > 0 needs the ROOT and WALL nodes and relative positions "
            "(wall_root='full', position='relative')"
        )
    if cfg.prior not in ("standard", "fitted"):
        raise ValueError(f"GrainsConfig.prior={cfg.prior!r}; expected 'standard' or 'fitted'")
    if not cfg.labels and cfg.norm not in ("scale", "standard"):
        raise ValueError(
            f"GrainsConfig.labels=False needs norm 'scale' or 'standard', not {cfg.norm!r} "
            "(per-label size statistics would tell the network the label)"
        )


def is_default(cfg) -> bool:
    """Whether ``cfg`` is the full model (every switch at its default)."""
    return (
        cfg.wall_root == "full" and cfg.position == "relative" and cfg.attach_align and cfg.labels
    )


def describe(cfg) -> str:
    """The switches of ``cfg`` that differ from the full model, e.g. ``wall_root='none'``."""
    diff = []
    for name, default in (
        ("wall_root", "full"),
        ("position", "relative"),
        ("attach_align", True),
        ("labels", True),
    ):
        if getattr(cfg, name) != default:
            diff.append(f"{name}={getattr(cfg, name)!r}")
    return ", ".join(diff) or "the full model"


def require_full(cfg, what: str) -> None:
    """The recursive reference path implements the full model only."""
    if not is_default(cfg):
        raise NotImplementedError(
            f"{what}: the recursive path supports only the full model, not the ablation "
            f"{describe(cfg)}; use the batched path (grains_lite.model.batched)"
        )


def node_types(cfg) -> tuple[NodeType, ...]:
    """The internal node types that have an encoder/decoder pair."""
    if cfg.wall_root == "none":
        return ALL_TYPES[:3]
    if cfg.wall_root == "wall_only":
        return ALL_TYPES[:4]
    return ALL_TYPES


# ---------------------------------------------------------------- data: hierarchies


def prepare_trees(trees: list[Node], cfg) -> list[Node]:
    """The training hierarchies of a variant, from the full model's (``build_hierarchy``).

    The full model gets its trees back unchanged (the same objects); a variant gets new trees
    (the input is not modified) with its structure (``wall_root``) and its vectors
    (``position``, ``attach_align``). Leaves keep their labels either way (``labels=False``
    drops them at the network's input).
    """
    if cfg.wall_root == "full" and cfg.position == "relative" and cfg.attach_align:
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
        out.append(t)
    return out


def no_wall_root_tree(root: Node) -> Node:
    """``wall_root="none"``: the leaves of a full hierarchy regrouped with walls as objects.

    Leaves' ``object_index`` is their place among the full tree's leaves (left to right).
    """
    from grains_lite.structure import hierarchy as h

    boxes = [leaf.box for leaf in root.leaves()]
    floor = next(i for i, b in enumerate(boxes) if b.category == FLOOR)
    furniture = [i for i, b in enumerate(boxes) if b.category not in (FLOOR, WALL)]
    supporter = h.find_supporters(boxes, furniture)
    carried: dict[int, list[int]] = {i: [] for i in range(len(boxes))}
    for i, a in supporter.items():
        carried[a].append(i)
    dist = h.footprint_distances(boxes)

    def unit(i: int) -> Node:
        leaf = Node(NodeType.BOX, box=boxes[i], object_index=i)
        if not carried[i]:
            return leaf
        return h.make_node(
            NodeType.SUPPORT, [leaf, h.build_group([unit(j) for j in carried[i]], dist)]
        )

    standing = [i for i in range(len(boxes)) if i != floor and i not in supporter]
    group = h.build_group([unit(i) for i in standing], dist)
    top = h.make_node(
        NodeType.SUPPORT, [Node(NodeType.BOX, box=boxes[floor], object_index=floor), group]
    )
    h.encode_relpos(top)
    return top


def wall_only_tree(root: Node) -> Node:
    """``wall_root="wall_only"``: ``SUPPORT(floor, WALL(WALL(w1, w3), WALL(w2, w4)))``."""
    from grains_lite.structure import hierarchy as h

    floor, w1, w2, w3, w4 = root.children
    pairs = [h.make_node(NodeType.WALL, [w1, w3]), h.make_node(NodeType.WALL, [w2, w4])]
    top = h.make_node(NodeType.SUPPORT, [floor, h.make_node(NodeType.WALL, pairs)])
    h.encode_relpos(top)
    return top


def encode_positions(top: Node, cfg) -> None:
    """Rewrite every internal node's vectors for ``cfg.position`` and ``cfg.attach_align``."""
    from grains_lite.scenes.format import box_array
    from grains_lite.structure.hierarchy import base_leaf, relpos_pairs

    nodes = [n for n in top.postorder() if not n.is_leaf]
    pairs = [p for n in nodes for p in relpos_pairs(n)]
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


# ---------------------------------------------------------------- network inputs and outputs


def rel_mask(cfg) -> np.ndarray:
    """(28,) 1.0 where a variant's vector carries information, 0.0 where it is always zero."""
    mask = np.ones(relpos.DIM)
    if cfg.position == "absolute":
        mask[3:] = 0.0
    elif cfg.position == "center":
        mask[3:23] = 0.0
    if not cfg.attach_align:
        mask[19:] = 0.0
    return mask


def mask_rel(cfg, rel: torch.Tensor) -> torch.Tensor:
    """Decoder output with the variant's always-zero entries zeroed (not predicted)."""
    mask = rel_mask(cfg)
    if mask.all():
        return rel
    return rel * torch.as_tensor(mask, dtype=rel.dtype, device=rel.device)


def leaf_input(cfg, leaf: torch.Tensor) -> torch.Tensor:
    """The part of a data leaf vector the network sees (sizes only with ``labels=False``)."""
    return leaf if cfg.labels else leaf[:, : cfg.leaf_dim]


def top_noise(eps: torch.Tensor, width: int) -> torch.Tensor:
    """Reparametrisation noise for a top code of ``width`` (the first columns of ``eps``)."""
    if eps.shape[1] == width:
        return eps
    if eps.shape[1] < width:
        raise ValueError(f"noise of width {eps.shape[1]} for a top code of width {width}")
    return eps[:, :width]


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
            "grains_lite.model.variants.prepare_trees(trees, cfg)"
        )


# ---------------------------------------------------------------- labels=False: label sizes


def update_label_sizes(model, leaf_target: torch.Tensor) -> None:
    """Fold one minibatch's leaves into the running mean size (metres) of every label."""
    with torch.no_grad():
        onehot = leaf_target[:, 3:].to(torch.float64)
        metres = (
            leaf_target[:, :3].to(torch.float64) * model.size_std.double()
            + model.size_mean.double()
        )
        n = onehot.sum(0)
        total = model.label_count.double() + n
        seen = total > 0
        mean = model.label_size.double()
        new = (mean * model.label_count.double()[:, None] + onehot.T @ metres) / total.clamp(min=1)[
            :, None
        ]
        model.label_size.copy_(torch.where(seen[:, None], new, mean).to(model.label_size.dtype))
        model.label_count.add_(n.round().long())


def nearest_size_labels(model, sizes: np.ndarray, choices: np.ndarray) -> np.ndarray:
    """For sizes (N, 3) in metres, the label among ``choices`` whose mean size is nearest."""
    means = model.label_size.detach().cpu().numpy().astype(np.float64)[choices]
    seen = model.label_count.detach().cpu().numpy()[choices] > 0
    if seen.any():
        choices, means = choices[seen], means[seen]
    d = np.linalg.norm(sizes[:, None, :] - means[None], axis=-1)
    return choices[np.argmin(d, axis=1)]


# ---------------------------------------------------------------- sampling


def allowed_by_role() -> dict[int, tuple[int, ...]]:
    """Every role's allowed node classes, the full model's roles included."""
    from grains_lite.model.encode import ALLOWED

    grouping = (NodeType.SUPPORT, NodeType.COOC, NodeType.SURROUND)
    return {
        **ALLOWED,
        TOP: grouping,
        TOP_SUPPORT: (NodeType.SUPPORT,),
        WALL_GROUP: (NodeType.WALL,),
        WALL_PAIR: (NodeType.WALL,),
    }


def child_role_table(device) -> torch.Tensor:
    """(N_ROLES, 5, 3) role of child ``slot`` of a node of ``type`` with role ``role``."""
    from grains_lite.model.encode import FLOOR_ROLE, OBJECT, WALL_LEAF, WALL_SLOT

    table = torch.full((N_ROLES, 5, 3), OBJECT, dtype=torch.long, device=device)
    table[WALL_SLOT, NodeType.WALL, :2] = torch.tensor([WALL_LEAF, OBJECT])
    table[TOP_SUPPORT, NodeType.SUPPORT, :2] = torch.tensor([FLOOR_ROLE, WALL_GROUP])
    table[WALL_GROUP, NodeType.WALL, :2] = WALL_PAIR
    table[WALL_PAIR, NodeType.WALL, :2] = WALL_SLOT
    return table


def top_role(cfg) -> int:
    """The role of the top node when it is not a ROOT."""
    return TOP if cfg.wall_root == "none" else TOP_SUPPORT


def leaf_labels(model, leaf: np.ndarray, role: np.ndarray) -> np.ndarray:
    """Label indices of raw BoxDec outputs (N, leaf_dim) given the nodes' roles.

    Floor and wall leaves of the fixed structure take their label from the role; any other
    leaf takes the argmax over the object labels (every label for ``wall_root="none"``, where
    walls and floor are ordinary leaves), or with ``labels=False`` the label whose mean size
    is nearest.
    """
    from grains_lite.model.data import denormalise_size
    from grains_lite.model.encode import FLOOR_ROLE, WALL_LEAF, WALL_SLOT
    from grains_lite.model.place import MIN_SIZE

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


# ---------------------------------------------------------------- placement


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
