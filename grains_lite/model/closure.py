"""A training term that asks the model's own samples for walls that close.

Taught in ``notebooks/05_training.ipynb``. The loss of SPEC section 5 only ever compares a
decoded training room with itself, and each wall's length is decoded on its own path
(RootDec, then WallDec for a wall with objects, then BoxDec). Nothing asks the walls of a
*sampled* room to agree, and a room from a random code closes only when four independently
decoded lengths happen to match.

With the ROOT's chain (floor -> wall 1 -> wall 2 -> wall 3 -> wall 4), each wall starts where
the previous one ends, so a room closes when opposite walls are equally long: the gap at the
last corner is about sqrt((L1 - L3)^2 + (L2 - L4)^2). ``GrainsConfig.w_close`` > 0 adds, for
each minibatch, as many codes z ~ N(0, I) decoded down to their wall leaves (the node
classifier choosing BOX or WALL for each wall, as in sampling) and the mean of
(L1 - L3)^2 + (L2 - L4)^2 in square metres, weighted ``w_close``. It only asks for
rectangles, not for any particular room size, and it never sees a training room.
"""

from __future__ import annotations

import torch

from grains_lite.model.network import GrainsVAE
from grains_lite.tree import NodeType


def sampled_wall_lengths(model: GrainsVAE, z: torch.Tensor) -> torch.Tensor:
    """(n, 4) network-unit lengths of the four wall leaves decoded from root codes z."""
    if model.cfg.wall_root != "full":
        raise ValueError("the closure term needs the ROOT and WALL nodes (wall_root='full')")
    kids, _ = model.decoder(NodeType.ROOT)(z)
    allowed = torch.tensor([int(NodeType.BOX), int(NodeType.WALL)], device=z.device)
    lengths = []
    for code in kids[1:]:
        with torch.no_grad():  # the classifier's choice, as in sampling (WALL_SLOT: BOX or WALL)
            wall = model.classifier(code)[:, allowed].argmax(1) == 1
        alone = model.box_dec(code)[:, 1]
        leaf_code = model.decoder(NodeType.WALL)(code)[0][0]
        lengths.append(torch.where(wall, model.box_dec(leaf_code)[:, 1], alone))
    return torch.stack(lengths, 1)


def closure_loss(model: GrainsVAE, z: torch.Tensor) -> torch.Tensor:
    """Mean over the codes of (L1 - L3)^2 + (L2 - L4)^2, the wall lengths in metres."""
    units = sampled_wall_lengths(model, z)
    std = model.size_std[model.wall_label, 1] if model.size_std.ndim == 2 else model.size_std[1]
    d = torch.stack([units[:, 0] - units[:, 2], units[:, 1] - units[:, 3]], 1) * std
    return (d**2).sum(1).mean()
