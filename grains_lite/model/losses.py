"""The loss terms shared by the recursive and the batched paths (docs/method.md, section 5).

The leaf term (sizes and label of each decoded leaf against its target), which leaves are the
room's (floor and walls, weighted ``w_room``) and the weighted sum of the terms.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from grains_lite.model.network import GrainsVAE, pick_offsets
from grains_lite.structure import relpos

NUMBERS = slice(0, relpos.EDGE_CLASS.start)  # the angle code and the two offsets
BLOCKS = (relpos.EDGE_CLASS, relpos.ATTACH, relpos.ALIGN)  # the one-hot blocks, read by argmax


def leaf_error(
    model: GrainsVAE, out: torch.Tensor, target: torch.Tensor, room: torch.Tensor | None = None
) -> torch.Tensor:
    """The leaf term of (m, leaf_dim) BoxDec outputs against their targets, summed.

    ``cfg.label_loss == "mse"`` (the authors'): squared error over the whole vector, sizes
    and one-hot label alike. ``"ce"``: squared error of the sizes plus the cross-entropy of
    the label scores, which keeps pulling on a rare label long after its one-hot error is small.
    ``room``: (m,) bool, the floor and wall leaves, whose size errors count ``cfg.w_room``
    times (every object is placed against them, and the walls must close).
    """
    sq = (out - target) ** 2
    if room is not None and model.cfg.w_room != 1.0:
        weight = 1.0 + (model.cfg.w_room - 1.0) * room.to(sq.dtype)
        sq = torch.cat([sq[:, :3] * weight[:, None], sq[:, 3:]], dim=1)
    if model.cfg.label_loss == "mse" or not model.cfg.labels:  # no label block: sizes only
        return sq.sum()
    if model.cfg.label_loss != "ce":
        raise ValueError(f"unknown label_loss {model.cfg.label_loss!r}; expected 'mse' or 'ce'")
    return sq[:, :3].sum() + F.cross_entropy(out[:, 3:], target[:, 3:].argmax(1), reduction="sum")


def rel_error(model: GrainsVAE, out: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The relative-position term of decoded 28-D vectors (..., 28) against their targets, summed.

    ``cfg.rel_loss == "mse"`` (the authors'): squared error over the whole vector. ``"ce"``
    (this repository's): squared error of the angle code and the two offsets plus the
    cross-entropy of each one-hot block (edge pair, attachment, alignment). Decoding reads each
    block by its argmax, and a wrong edge pair puts a box against the wrong edge of its
    reference; the cross-entropy keeps pulling on the right class until it wins.
    With ``cfg.rel_offsets == "per_class"`` the offsets compared are those of the target's edge
    pairs (:func:`~grains_lite.model.network.pick_offsets`): the others get no gradient.
    """
    out = pick_offsets(model.cfg, out, target)
    if model.cfg.rel_loss == "mse":
        return ((out - target) ** 2).sum()
    out = out.reshape(-1, relpos.DIM)
    target = target.reshape(-1, relpos.DIM)
    loss = ((out[:, NUMBERS] - target[:, NUMBERS]) ** 2).sum()
    for block in BLOCKS:
        loss = loss + F.cross_entropy(out[:, block], target[:, block].argmax(1), reduction="sum")
    return loss


def room_leaves(model: GrainsVAE, leaf_target: torch.Tensor) -> torch.Tensor:
    """(m,) bool: which leaf vectors (with their label block) are the floor or a wall."""
    lab = leaf_target[:, 3:].argmax(1)
    return (lab == model.floor_label) | (lab == model.wall_label)


def total_loss(model: GrainsVAE, terms: dict) -> torch.Tensor:
    """The weighted sum of the terms.

    The paper (Section 5, "Training") writes a plain sum of the reconstruction, classifier and
    KL terms; the weights of :class:`~grains_lite.model.config.GrainsConfig` (0.5, 0.5, 0.5,
    0.1 by default) are the authors' code's, and ``w_close`` this repository's own.
    """
    cfg = model.cfg
    return (
        cfg.w_leaf * terms["leaf"]
        + cfg.w_relpos * terms["relpos"]
        + cfg.w_class * terms["class"]
        + cfg.w_kl * terms["kl"]
        + cfg.w_close * terms.get("close", 0.0)
    )
