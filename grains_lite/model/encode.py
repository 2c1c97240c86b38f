"""The plain recursive encoder and decoder over one tree: the paper's equations, as code.

Taught in ``notebooks/04_encoders_decoders.ipynb`` and ``notebooks/05_training.ipynb``. This
is the reference: :mod:`grains_lite.model.batched` computes the same numbers for many trees
at once (tested to 1e-5) and is what training and sampling use.

- :func:`encode_tree`: leaves through BoxEnc, then each internal node's encoder on its
  children's codes and relative positions, up to the root code.
- :func:`tree_loss`: the VAE on the root code (:func:`reparameterise`, :func:`kl_divergence`),
  then the decoders applied along the ground-truth tree, with the loss of Section 5 of the
  paper (sums over the tree), weighted as in the authors' code.
- :func:`decode_tree`: sampling; the classifier picks each node's decoder (depth-first).

Only the full model: for the ablations (:data:`grains_lite.model.config.ABLATIONS`) these functions
raise NotImplementedError naming the variant (the batched path implements them).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from grains_lite.model.config import describe, is_default
from grains_lite.model.data import (
    denormalise_rel,
    leaf_box,
    leaf_vector,
    node_relpos,
    normalise_leaf,
    normalise_rel,
)
from grains_lite.model.losses import leaf_error, rel_error, total_loss
from grains_lite.model.network import GrainsVAE, pick_offsets
from grains_lite.model.occupancy import needs_occupancy, tree_occupancy
from grains_lite.model.roles import (
    ALLOWED,
    FLOOR_ROLE,
    LEAF_LABEL_OF_ROLE,
    OBJECT,
    WALL_LEAF,
    WALL_SLOT,
)
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure.tree import ARITY, Node, NodeType


def _require_full(model: GrainsVAE, what: str) -> None:
    """This reference implements the full model; the ablations run on the batched path."""
    if not is_default(model.cfg):
        raise NotImplementedError(
            f"{what}: the recursive path supports only the full model, not the ablation "
            f"{describe(model.cfg)}; use the batched path (grains_lite.model.batched)"
        )


def _param(model: GrainsVAE) -> torch.Tensor:
    return next(model.parameters())


def leaf_input(model: GrainsVAE, node: Node) -> torch.Tensor:
    """The normalised leaf vector of a BOX node, shape (1, leaf_dim)."""
    v = normalise_leaf(leaf_vector(node, model.labels), model.normalisation())
    p = _param(model)
    return torch.as_tensor(v, dtype=torch.float32, device=p.device).to(p.dtype)[None]


def rel_input(model: GrainsVAE, node: Node) -> torch.Tensor:
    """The normalised relative positions of an internal node, shape (1, k-1, 28)."""
    r = normalise_rel(node_relpos(node), model.normalisation())
    p = _param(model)
    return torch.as_tensor(r, dtype=torch.float32, device=p.device).to(p.dtype)[None]


def encode_tree(model: GrainsVAE, node: Node) -> torch.Tensor:
    """The code of ``node`` (the root code for a ROOT), shape (1, n)."""
    _require_full(model, "encode_tree")
    if node.is_leaf:
        return model.box_enc(leaf_input(model, node))
    codes = [encode_tree(model, c) for c in node.children]
    return model.encoder(node.type)(codes, rel_input(model, node))


def tree_maps(model: GrainsVAE, root: Node, code: torch.Tensor) -> torch.Tensor:
    """(1, 5, cells) occupancy maps of a training hierarchy, as ``code``'s tensors."""
    maps = tree_occupancy(root, model.cfg.occupancy_grid)
    return torch.from_numpy(maps)[None].to(code.device, code.dtype)


def decode_children(
    model: GrainsVAE,
    node: Node,
    code: torch.Tensor,
    maps: torch.Tensor | None = None,
    slot: int = 0,
) -> tuple[list[torch.Tensor], torch.Tensor]:
    """The child codes and positions that ``node``'s decoder gives for its code ``code``
    (teacher forcing: a ROOT decoder that reads occupancy maps reads the tree's own, and a
    WALL decoder that reads them, ``cfg.wall_maps``, its tree's ``maps`` (1, 5, cells) and
    its ``slot`` under the ROOT). The positions are the decoder's own (``cfg.rel_out``
    wide): the 28-D vectors are :func:`~grains_lite.model.network.pick_offsets` of them."""
    if node.type == NodeType.ROOT and needs_occupancy(model.cfg):
        return model.root_children(code, tree_maps(model, node, code) if maps is None else maps)
    if node.type == NodeType.WALL and model.cfg.wall_maps:
        return _wall_children(model, code, maps, slot)
    return model.decoder(node.type)(code)


def _wall_children(
    model: GrainsVAE, code: torch.Tensor, maps: torch.Tensor | None, slot: int
) -> tuple[list[torch.Tensor], torch.Tensor]:
    row = None if maps is None else maps[:, slot]
    return model.wall_children(code, row, torch.tensor([slot], device=code.device))


def _decode_loss(
    model: GrainsVAE,
    node: Node,
    code: torch.Tensor,
    terms: dict,
    maps: torch.Tensor | None = None,
    slot: int = 0,
) -> None:
    """Decode along the ground truth below ``node`` (an internal node with code ``code``;
    ``maps``, ``slot``: its tree's occupancy maps and its slot under the ROOT)."""
    if node.type == NodeType.ROOT and needs_occupancy(model.cfg):
        maps = tree_maps(model, node, code)
    codes, rel = decode_children(model, node, code, maps, slot)
    terms["relpos"] = terms["relpos"] + rel_error(model, rel, rel_input(model, node))
    for k, (child, c) in enumerate(zip(node.children, codes, strict=True)):
        target = torch.tensor([int(child.type)], device=c.device)
        terms["class"] = terms["class"] + F.cross_entropy(
            model.classifier(c), target, reduction="sum"
        )
        if child.is_leaf:
            target = leaf_input(model, child)
            room = torch.tensor([child.box.category in (FLOOR, WALL)], device=c.device)
            terms["leaf"] = terms["leaf"] + leaf_error(model, model.box_dec(c), target, room)
        else:
            _decode_loss(model, child, c, terms, maps, k)


def reparameterise(mu: torch.Tensor, logvar: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
    """The reparametrisation trick: ``z = mu + sigma * eps`` with ``sigma = exp(logvar / 2)``.

    ``eps`` is standard normal noise of ``mu``'s shape, drawn by the caller, so that the
    gradient flows through ``mu`` and ``logvar`` (taught in ``notebooks/05_training.ipynb``).
    """
    return mu + eps * torch.exp(0.5 * logvar)


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, sigma^2) || N(0, I)) of a diagonal Gaussian, summed over every entry."""
    return -0.5 * (1 + logvar - mu**2 - logvar.exp()).sum()


def tree_loss(
    model: GrainsVAE, root: Node, eps: torch.Tensor | None = None
) -> dict[str, torch.Tensor]:
    """Every loss term of one tree; ``eps`` (1, root_code) is the reparametrisation noise.

    Without ``eps`` the decoder starts from the mean (no noise).
    """
    _require_full(model, "tree_loss")
    root_code = encode_tree(model, root)
    mu, logvar = model.sampler(root_code)
    z = mu if eps is None else reparameterise(mu, logvar, eps)
    zero = root_code.new_zeros(())
    terms = {"leaf": zero, "relpos": zero, "class": zero}
    terms["kl"] = kl_divergence(mu, logvar)
    _decode_loss(model, root, z, terms)
    terms["total"] = total_loss(model, terms)
    return terms


def _choose(model: GrainsVAE, code: torch.Tensor, role: int) -> NodeType:
    scores = model.classifier(code)[0]
    allowed = list(ALLOWED[role])
    return NodeType(allowed[int(torch.argmax(scores[allowed]))])


def _leaf(model: GrainsVAE, code: torch.Tensor, role: int) -> Node:
    out = model.box_dec(code)[0].detach().cpu().numpy().astype(np.float64)
    return Node(NodeType.BOX, box=leaf_box(model, out, LEAF_LABEL_OF_ROLE.get(role)))


def _decode(model, code, role, depth, budget, hits, maps=None, slot=0) -> Node:
    """Depth-first decoding of one code; ``budget`` = [nodes left]; ``maps``, ``slot``: the
    tree's occupancy maps and the code's slot under the ROOT (for a WALL decoder that reads
    them)."""
    t = _choose(model, code, role)
    if t != NodeType.BOX and depth >= model.cfg.max_depth:
        hits["depth"] = True
        t = NodeType.BOX
    if t != NodeType.BOX and budget[0] < ARITY[t]:
        hits["nodes"] = True
        t = NodeType.BOX
    if t == NodeType.BOX:
        return _leaf(model, code, role)
    budget[0] -= ARITY[t]
    if t == NodeType.WALL and model.cfg.wall_maps:
        codes, rel = _wall_children(model, code, maps, slot)
    else:
        codes, rel = model.decoder(t)(code)
    roles = [WALL_LEAF, OBJECT] if t == NodeType.WALL else [OBJECT] * ARITY[t]
    children = [
        _decode(model, c, r, depth + 1, budget, hits) for c, r in zip(codes, roles, strict=True)
    ]
    return Node(t, children=children, relpos=_rel_out(model, rel))


def _rel_out(model: GrainsVAE, rel: torch.Tensor) -> np.ndarray:
    r = pick_offsets(model.cfg, rel)[0].detach().cpu().numpy().astype(np.float64)
    return denormalise_rel(r, model.normalisation())


@torch.no_grad()
def decode_tree(
    model: GrainsVAE, z: torch.Tensor, occupancy_maps: torch.Tensor | None = None
) -> tuple[Node, dict[str, bool]]:
    """Decode one root code (1, root_code) into a Node tree; also say which caps it hit.
    A ROOT decoder that reads occupancy maps needs ``occupancy_maps`` (1, 5, cells), those of
    the room z decodes to (:func:`grains_lite.model.stepwise.decoded_occupancy`).

    The root decoder gives the floor (always a leaf) and four walls (a leaf or a WALL node
    whose first child is the wall leaf); object groups below may be any of BOX, SUPPORT,
    COOC, SURROUND. A node at ``max_depth``, or one whose children would take the tree past
    ``max_nodes``, becomes a leaf.
    """
    _require_full(model, "decode_tree")
    hits = {"depth": False, "nodes": False}
    budget = [model.cfg.max_nodes - 6]  # root + floor + four walls
    codes, rel = model.root_children(z, occupancy_maps)
    children = [_leaf(model, codes[0], FLOOR_ROLE)]
    children += [
        _decode(model, c, WALL_SLOT, 1, budget, hits, occupancy_maps, k)
        for k, c in enumerate(codes[1:], 1)
    ]
    return Node(NodeType.ROOT, children=children, relpos=_rel_out(model, rel)), hits
