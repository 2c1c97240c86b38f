"""The batched path: all trees of a minibatch at once, one matrix multiply per node group.

Taught in ``notebooks/05_training.ipynb`` (training) and ``notebooks/06_sampling.ipynb``
(sampling). It computes exactly what :mod:`grains_lite.model.encode` computes, tree by tree,
but on groups: encoding goes up by height (all leaves, then every node of one type at
height 1, ...), decoding goes down by depth along the ground-truth structure; the index
tensors come ready from :func:`grains_lite.model.data.make_batch`. The codes live in one
buffer, and the groups of one level (height or depth) read it in one gather and write it in
one ``index_copy_``: in the backward pass each read or write costs a pass over the whole
buffer, so they go one per level rather than one per group and child. Sampling grows all trees
level by level: classify every current code, route each to its decoder by predicted class.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from grains_lite.model.closure import closure_loss
from grains_lite.model.data import Batch, Group, check_batch
from grains_lite.model.losses import leaf_error, rel_error, room_leaves, total_loss
from grains_lite.model.network import (
    GrainsVAE,
    decoded_rel,
    leaf_input,
    mask_rel,
    top_noise,
    update_label_sizes,
)
from grains_lite.model.occupancy import STEPS, needs_occupancy
from grains_lite.model.roles import (
    FLOOR_ROLE,
    N_ROLES,
    WALL_SLOT,
    allowed_by_role,
    child_role_table,
    top_role,
)
from grains_lite.structure.tree import ARITY, NodeType


def levels(groups: list[Group]) -> list[list[Group]]:
    """The groups split into runs of one level (:attr:`Group.level`): a level's groups read
    only what earlier levels wrote, so each level is one gather and one write of the buffer."""
    return [list(run) for _, run in itertools.groupby(groups, key=lambda g: g.level)]


def gather(codes: torch.Tensor, index: list[torch.Tensor]) -> list[torch.Tensor]:
    """``codes[i]`` for each index tensor of ``index``, shaped ``i.shape + (width,)``, read in
    one gather: the gradient of a gather is a buffer-sized tensor, so fewer are cheaper."""
    if not index:
        return []
    rows = codes[torch.cat([i.reshape(-1) for i in index])]
    parts = rows.split([i.numel() for i in index])
    return [x.reshape(*i.shape, codes.shape[1]) for x, i in zip(parts, index, strict=True)]


def write(codes: torch.Tensor, index: list[torch.Tensor], values: list[torch.Tensor]) -> None:
    """``codes[i] = v`` for each pair, in place and in one write (``v``: ``i.shape + (width,)``)."""
    rows = torch.cat([v.reshape(-1, codes.shape[1]) for v in values])
    codes.index_copy_(0, torch.cat([i.reshape(-1) for i in index]), rows)


def encode_batch(model: GrainsVAE, batch: Batch) -> torch.Tensor:
    """Root codes (n_trees, root_code) of every tree of the batch."""
    p = next(model.parameters())
    check_batch(model.cfg, batch)
    leaf = leaf_input(model.cfg, batch.leaf_target)
    # one buffer, written in place: autograd keeps no copy of it (every read is a gather)
    codes = p.new_zeros(batch.n_nodes, model.cfg.code)
    codes.index_copy_(0, batch.leaf_ids, model.box_enc(leaf.to(p.dtype)))
    for level in levels(batch.enc_groups):
        kids = gather(codes, [g.child for g in level])  # each (m, k, code)
        out = [
            model.encoder(g.type)(list(x.unbind(1)), g.rel.to(p.dtype))
            for g, x in zip(level, kids, strict=True)
        ]
        if level[0].type == NodeType.ROOT:  # the last level: root codes, of their own width
            return out[0]
        write(codes, [g.ids for g in level], out)
    return codes[batch.root_ids]  # an ablation without ROOT: the top nodes' codes


def batch_loss(
    model: GrainsVAE,
    batch: Batch,
    eps: torch.Tensor | None = None,
    z_prior: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """The loss terms of docs/method.md, section 5, summed over each tree and averaged over the batch;
    with ``z_prior`` (codes from N(0, I)) also the closure term of
    :mod:`grains_lite.model.closure` (``w_close`` > 0) on the rooms they decode to."""
    p = next(model.parameters())
    root = encode_batch(model, batch)
    mu, logvar = model.sampler(root)
    z = mu if eps is None else mu + top_noise(eps, mu.shape[1]) * torch.exp(0.5 * logvar)
    terms = {"kl": -0.5 * (1 + logvar - mu**2 - logvar.exp()).sum()}
    terms.update(decode_terms(model, batch, z))
    terms = {k: v / batch.n_trees for k, v in terms.items()}
    if z_prior is not None and model.cfg.w_close > 0:
        # an occupancy ROOT reads the minibatch's own maps with these codes: real maps, cheaper
        # than decoding and placing each code's room (grains_lite.model.stepwise)
        terms["close"] = closure_loss(model, z_prior.to(p.dtype), batch.occupancy)
    terms["total"] = total_loss(model, terms)
    return terms


def root_slot_keys(child: torch.Tensor, n_nodes: int) -> torch.Tensor:
    """(n_nodes,) for every child of a ROOT, its tree's row of the ROOT group ``child``
    (n, STEPS) times STEPS plus its slot (its row of the maps flattened to (n * STEPS,
    cells)); -1 elsewhere."""
    key = torch.full((n_nodes,), -1, dtype=torch.long, device=child.device)
    key[child.reshape(-1)] = torch.arange(child.numel(), device=child.device)
    return key


def decode_terms(model: GrainsVAE, batch: Batch, z: torch.Tensor) -> dict[str, torch.Tensor]:
    """The reconstruction terms (relpos, leaf, class; summed over the batch, not averaged) of
    decoding the batch's trees from the codes ``z`` (n_trees, top_code), by teacher forcing."""
    p = next(model.parameters())
    if needs_occupancy(model.cfg) and batch.occupancy is None:
        raise ValueError(
            "this model's ROOT decoder reads occupancy maps: build the trees with "
            "flatten_trees(..., occupancy_grid=grid_of(model.cfg))"
        )
    terms = {}
    codes = p.new_zeros(batch.n_nodes, model.cfg.code)  # written in place, as in encode_batch
    if model.cfg.wall_root != "full":  # no ROOT: the top node is decoded from z itself
        codes.index_copy_(0, batch.root_ids, z)
    rels, targets = [], []  # every decoded vector, for one relpos term at the end
    slot_key = None  # wall_maps: each ROOT child's row of the maps (tree * 5 + slot)
    for level in levels(batch.dec_groups):
        # a ROOT decodes z itself; every other group reads its codes (one gather per level)
        reads = iter(gather(codes, [g.ids for g in level if g.type != NodeType.ROOT]))
        written = []
        for g in level:
            if g.type == NodeType.ROOT:
                kids, rel = model.root_children(z, batch.occupancy)
                if model.cfg.wall_maps:
                    slot_key = root_slot_keys(g.child, batch.n_nodes)
            elif g.type == NodeType.WALL and model.cfg.wall_maps:
                key = slot_key[g.ids]
                maps = batch.occupancy.reshape(-1, batch.occupancy.shape[-1])[key]
                kids, rel = model.wall_children(next(reads), maps, key % STEPS)
            else:
                kids, rel = model.decoder(g.type)(next(reads))
            rels.append(rel.reshape(-1, rel.shape[-1]))
            targets.append(g.rel.reshape(-1, g.rel.shape[-1]))
            written.append(torch.stack(kids, 1))  # (m, k, code), as g.child
        write(codes, [g.child for g in level], written)
    terms["relpos"] = p.new_zeros(())
    if rels:
        rel = mask_rel(model.cfg, torch.cat(rels))
        terms["relpos"] = rel_error(model, rel, torch.cat(targets).to(p.dtype))
    leaf_target = leaf_input(model.cfg, batch.leaf_target)
    if model.training and not model.cfg.labels:
        update_label_sizes(model, batch.leaf_target)
    leaf_out = model.box_dec(codes[batch.leaf_ids])
    room = room_leaves(model, batch.leaf_target)
    terms["leaf"] = leaf_error(model, leaf_out, leaf_target.to(p.dtype), room)
    logits = model.classifier(codes[batch.class_ids])
    terms["class"] = F.cross_entropy(logits, batch.class_target, reduction="sum")
    return terms


@dataclass
class SampledTrees:
    """Decoded trees as flat arrays (nodes in creation order; node i of tree ``tree[i]``)."""

    tree: np.ndarray  # (M,) tree index
    parent: np.ndarray  # (M,) parent node, -1 for roots
    slot: np.ndarray  # (M,) child position under the parent
    type: np.ndarray  # (M,) final node type
    role: np.ndarray  # (M,) FLOOR_ROLE / WALL_SLOT / WALL_LEAF / OBJECT (-1 for roots)
    depth: np.ndarray  # (M,)
    leaf: np.ndarray  # (M, leaf_dim) raw BoxDec output (network units), leaves only
    rel: np.ndarray  # (M, 4, 28) raw decoder relative positions (network units, float32)
    hit_depth: np.ndarray  # (N,) bool, per tree
    hit_nodes: np.ndarray  # (N,) bool, per tree
    n_trees: int
    # (M, 4, rel_out) the decoders' outputs before one offset per axis is picked (float32);
    # only for rel_offsets="per_class", where the other pairs' offsets are not in ``rel``
    rel_head: np.ndarray | None = None


def _masked_argmax(logits: torch.Tensor, role: torch.Tensor) -> torch.Tensor:
    """The best allowed class of each code given its role (the ablations' roles included)."""
    mask = torch.zeros(N_ROLES, 5, dtype=torch.bool, device=logits.device)
    for r, allowed in allowed_by_role().items():
        mask[r, list(allowed)] = True
    return logits.masked_fill(~mask[role], float("-inf")).argmax(1)


@dataclass
class GrownTrees:
    """:class:`SampledTrees` as torch tensors, the decoder outputs still in the autograd graph
    (for the layout term of :mod:`grains_lite.model.overlap`)."""

    tree: torch.Tensor
    parent: torch.Tensor
    slot: torch.Tensor
    type: torch.Tensor
    role: torch.Tensor
    depth: torch.Tensor
    leaf: torch.Tensor  # (M, leaf_dim)
    rel: torch.Tensor  # (M, 4, 28)
    hit_depth: torch.Tensor
    hit_nodes: torch.Tensor
    n_trees: int
    rel_head: torch.Tensor | None = None  # (M, 4, rel_out), rel_offsets="per_class" only


@torch.no_grad()
def sample_batch(
    model: GrainsVAE,
    z: torch.Tensor,
    occupancy_maps: torch.Tensor | None = None,
    slots: tuple[int, ...] | None = None,
) -> SampledTrees:
    """Decode root codes z (N, root_code) level by level into flat trees (:func:`grow_trees`),
    as numpy arrays."""
    g = grow_trees(model, z, occupancy_maps, slots)

    def np_(x: torch.Tensor) -> np.ndarray:
        return x.cpu().numpy()

    return SampledTrees(
        tree=np_(g.tree),
        parent=np_(g.parent),
        slot=np_(g.slot),
        type=np_(g.type),
        role=np_(g.role),
        depth=np_(g.depth),
        leaf=np_(g.leaf).astype(np.float64),
        rel=np_(g.rel),  # float32 as decoded: mostly padding, read in float64 by part
        hit_depth=np_(g.hit_depth),
        hit_nodes=np_(g.hit_nodes),
        n_trees=g.n_trees,
        rel_head=None if g.rel_head is None else np_(g.rel_head),
    )


def grow_trees(
    model: GrainsVAE,
    z: torch.Tensor,
    occupancy_maps: torch.Tensor | None = None,
    slots: tuple[int, ...] | None = None,
) -> GrownTrees:
    """Decode root codes z (N, root_code) level by level into flat trees; differentiable in
    the decoders' outputs when autograd is on (the choices of node types never are; nor are
    the occupancy maps, :meth:`~grains_lite.model.network.GrainsVAE.root_children`).
    ``slots``: grow only these children of the ROOT (0 the floor, 1-4 the walls), as
    :mod:`grains_lite.model.stepwise` does to place one group at a time.

    Caps: a node at depth ``max_depth`` becomes a leaf; when the internal nodes a tree
    chose at one level would take it past ``max_nodes``, all of them become leaves.
    """
    cfg = model.cfg
    dev = z.device
    n = z.shape[0]
    arity = torch.tensor([ARITY[NodeType(t)] for t in range(5)], device=dev)
    tree_l, parent_l, slot_l, type_l, role_l, depth_l = [], [], [], [], [], []
    # each list starts with an empty block, so that no codes (n = 0) give empty trees
    leaf_ids_l = [torch.zeros(0, dtype=torch.long, device=dev)]
    leaf_out_l = [z.new_zeros(0, cfg.leaf_dim)]
    rel_ids_l = [torch.zeros(0, dtype=torch.long, device=dev)]
    rel_out_l = [z.new_zeros(0, 4, 28)]
    heads = cfg.rel_offsets == "per_class"  # keep every pair's offsets (grains_lite.model.apart)
    head_l = [z.new_zeros(0, 4, cfg.rel_out)]
    trees = torch.arange(n, device=dev)
    hit_depth = torch.zeros(n, dtype=torch.bool, device=dev)
    hit_nodes = torch.zeros(n, dtype=torch.bool, device=dev)
    child_roles = child_role_table(dev)
    if cfg.wall_root == "full":
        # the roots are nodes 0..n-1
        tree_l.append(trees)
        parent_l.append(torch.full((n,), -1, device=dev))
        slot_l.append(torch.zeros(n, dtype=torch.long, device=dev))
        type_l.append(torch.full((n,), int(NodeType.ROOT), device=dev))
        role_l.append(torch.full((n,), -1, device=dev))
        depth_l.append(torch.zeros(n, dtype=torch.long, device=dev))
        kids, rel = model.root_children(z, occupancy_maps)
        rel_ids_l.append(trees)
        rel_out_l.append(decoded_rel(cfg, rel))
        head_l.append(rel)
        next_id = n
        count = torch.full((n,), 6, device=dev)  # root + floor + four walls
        # frontier: codes, their node ids, trees, roles, depth
        codes = torch.stack(kids, 1).reshape(n * 5, cfg.code)
        f_tree = trees.repeat_interleave(5)
        f_parent = f_tree.clone()
        f_slot = torch.arange(5, device=dev).repeat(n)
        f_role = torch.tensor([FLOOR_ROLE] + [WALL_SLOT] * 4, device=dev).repeat(n)
        depth = 1
        if slots is not None:
            keep = torch.isin(f_slot, torch.tensor(slots, device=dev))
            codes, f_tree, f_parent, f_slot, f_role = (
                x[keep] for x in (codes, f_tree, f_parent, f_slot, f_role)
            )
    else:  # an ablation without ROOT: the top codes are the first frontier (nodes 0..n-1)
        next_id = 0
        count = torch.ones(n, dtype=torch.long, device=dev)
        codes, f_tree = z, trees
        f_parent = torch.full((n,), -1, device=dev)
        f_slot = torch.zeros(n, dtype=torch.long, device=dev)
        f_role = torch.full((n,), top_role(cfg), device=dev)
        depth = 0
    while codes.shape[0]:
        m = codes.shape[0]
        ids = torch.arange(next_id, next_id + m, device=dev)
        next_id += m
        cls = _masked_argmax(model.classifier(codes), f_role)
        internal = cls != NodeType.BOX
        if depth >= cfg.max_depth:
            hit_depth |= torch.zeros_like(hit_depth).index_fill_(0, f_tree[internal], True)
            cls = torch.where(internal, torch.zeros_like(cls), cls)
        internal = cls != NodeType.BOX
        add = torch.zeros_like(count).index_add_(0, f_tree, arity[cls] * internal)
        over = count + add > cfg.max_nodes
        capped = internal & over[f_tree]
        hit_nodes |= over & (add > 0)
        cls = torch.where(capped, torch.zeros_like(cls), cls)
        count = count + torch.where(over, torch.zeros_like(add), add)
        tree_l.append(f_tree)
        parent_l.append(f_parent)
        slot_l.append(f_slot)
        type_l.append(cls)
        role_l.append(f_role)
        depth_l.append(torch.full((m,), depth, device=dev))
        leaf = cls == NodeType.BOX
        leaf_ids_l.append(ids[leaf])
        leaf_out_l.append(model.box_dec(codes[leaf]))
        nxt = ([], [], [], [], [])
        for t in (NodeType.SUPPORT, NodeType.COOC, NodeType.SURROUND, NodeType.WALL):
            sel = cls == t
            if not bool(sel.any()):
                continue
            k = ARITY[t]
            if t == NodeType.WALL and cfg.wall_maps:  # every WALL node is a ROOT child
                here = (f_tree[sel], f_slot[sel])
                kc, kr = model.wall_children(codes[sel], occupancy_maps[here], f_slot[sel])
            else:
                kc, kr = model.decoder(t)(codes[sel])
            rel_ids_l.append(ids[sel])
            rel_out_l.append(decoded_rel(cfg, kr))
            head_l.append(kr)
            nsel = int(sel.sum())
            nxt[0].append(torch.stack(kc, 1).reshape(nsel * k, -1))
            nxt[1].append(f_tree[sel].repeat_interleave(k))
            nxt[2].append(ids[sel].repeat_interleave(k))
            nxt[3].append(torch.arange(k, device=dev).repeat(nsel))
            # WALL under a wall slot: (WALL_LEAF, OBJECT); every other child: OBJECT (and the
            # fixed wall frame of wall_root="wall_only")
            nxt[4].append(child_roles[f_role[sel], t, :k].reshape(-1))
        if not nxt[0]:
            break
        codes, f_tree, f_parent, f_slot, f_role = (torch.cat(x) for x in nxt)
        depth += 1
    total = next_id
    leaf_out = torch.cat(leaf_out_l)
    leaf = leaf_out.new_zeros(total, cfg.leaf_dim).index_copy(0, torch.cat(leaf_ids_l), leaf_out)
    rel_out = torch.cat([F.pad(r, (0, 0, 0, 4 - r.shape[1])) for r in rel_out_l])  # (., 4, 28)
    relout = rel_out.new_zeros(total, 4, 28).index_copy(0, torch.cat(rel_ids_l), rel_out)
    relhead = None
    if heads:
        head = torch.cat([F.pad(r, (0, 0, 0, 4 - r.shape[1])) for r in head_l])
        relhead = head.new_zeros(total, 4, cfg.rel_out).index_copy(0, torch.cat(rel_ids_l), head)
    return GrownTrees(
        *(torch.cat(x) for x in (tree_l, parent_l, slot_l, type_l, role_l, depth_l)),
        leaf=leaf,
        rel=relout,
        hit_depth=hit_depth,
        hit_nodes=hit_nodes,
        n_trees=n,
        rel_head=relhead,
    )
