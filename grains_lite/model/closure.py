"""A training term that asks the model's own samples for walls that close.

Taught in ``notebooks/11_beyond_the_paper.ipynb``, section 1. The loss of docs/method.md, section 5 only ever compares a
decoded training room with itself, and each wall's length is decoded on its own path
(RootDec, then WallDec for a wall with objects, then BoxDec). Nothing asks the walls of a
*sampled* room to agree, and a room from a random code closes only when four independently
decoded lengths happen to match.

What closes a room depends on what the ROOT's vectors relate (``GrainsConfig.root_convention``):

- **chain** (floor -> wall 1 -> wall 2 -> wall 3 -> wall 4): each wall starts where the previous
  one ends, so a room closes when opposite walls are equally long; the gap at the last corner
  is about sqrt((L1 - L3)^2 + (L2 - L4)^2).
- **floor** and **walls** (every wall placed from the floor): a room closes when each wall is as
  long as the floor's side it stands on: walls 1 and 3 run along the floor's side axis, walls 2
  and 4 along its front axis (the wall order of :mod:`grains_lite.structure.tree`).

``GrainsConfig.w_close`` > 0 adds, for each minibatch, as many codes z ~ N(0, I) decoded down
to the floor and the wall leaves (the node classifier choosing BOX or WALL for each wall, as in
sampling) and the mean of that squared mismatch in square metres, weighted ``w_close``. It
only asks for rectangles, not for any particular room size, and it never sees a training room.
"""

from __future__ import annotations

import torch

from grains_lite.model import data
from grains_lite.model.network import GrainsVAE
from grains_lite.structure.tree import NodeType


def sampled_wall_lengths(
    model: GrainsVAE, z: torch.Tensor, occupancy_maps: torch.Tensor | None = None
) -> torch.Tensor:
    """(n, 4) network-unit lengths of the four wall leaves decoded from root codes z."""
    return wall_lengths_of(model, room_children(model, z, occupancy_maps), occupancy_maps)


def room_children(
    model: GrainsVAE, z: torch.Tensor, occupancy_maps: torch.Tensor | None = None
) -> list[torch.Tensor]:
    """The ROOT's five child codes (the floor first) decoded from root codes z."""
    if model.cfg.wall_root != "full":
        raise ValueError("the closure term needs the ROOT and WALL nodes (wall_root='full')")
    return model.root_children(z, occupancy_maps)[0]


def wall_lengths_of(
    model: GrainsVAE, kids: list[torch.Tensor], occupancy_maps: torch.Tensor | None = None
) -> torch.Tensor:
    """(n, 4) network-unit lengths of the wall leaves under the ROOT's children ``kids`` (five
    (n, code) codes, the floor first): a wall the classifier calls BOX is the leaf itself, a
    WALL node's leaf is its first child. The four walls go through each decoder as one
    (4n, code) batch, wall-major."""
    n = kids[0].shape[0]
    code = torch.cat(kids[1:])
    allowed = torch.tensor([int(NodeType.BOX), int(NodeType.WALL)], device=code.device)
    with torch.no_grad():  # the classifier's choice, as in sampling (WALL_SLOT: BOX or WALL)
        wall = model.classifier(code)[:, allowed].argmax(1) == 1
    lengths = model.box_dec(code)[:, 1]  # the walls the classifier calls BOX
    rows = wall.nonzero()[:, 0]  # the WALL nodes: only these are decoded further
    maps = None
    if occupancy_maps is not None:  # (n, 5, cells): rows 1-4, wall-major like the codes
        maps = occupancy_maps[:, 1:].transpose(0, 1).reshape(4 * n, -1)[rows]
    slots = torch.arange(1, 5, device=code.device).repeat_interleave(n)[rows]
    leaf_code = model.wall_leaf(code[rows], maps, slots)
    lengths = lengths.index_put((rows,), model.box_dec(leaf_code)[:, 1])
    return lengths.reshape(4, n).T


def size_stats(model: GrainsVAE, label: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(3,) mean and std that turn label ``label``'s decoded sizes into metres: the model's
    buffers, read by :func:`grains_lite.model.data.size_stats`."""
    buffers = {"size_mean": model.size_mean, "size_std": model.size_std}
    return data.size_stats(buffers, labels=label)


def sampled_floor_sizes(
    model: GrainsVAE, z: torch.Tensor, occupancy_maps: torch.Tensor | None = None
) -> torch.Tensor:
    """(n, 3) floor sizes in metres decoded from root codes z (front, side, height),
    differentiable in z. The floor is the ROOT's first child, emitted before any occupancy map
    is read, so no maps are needed for it."""
    if occupancy_maps is None:
        kids, _ = model.decoder(NodeType.ROOT)(z)
    else:
        kids, _ = model.root_children(z, occupancy_maps)
    return floor_sizes_of(model, kids[0])


def floor_sizes_of(model: GrainsVAE, floor_code: torch.Tensor) -> torch.Tensor:
    """(n, 3) floor sizes in metres of the floor leaves with codes ``floor_code`` (n, code)."""
    mean, std = size_stats(model, model.floor_label)
    return model.box_dec(floor_code)[:, :3] * std + mean


def closure_loss(
    model: GrainsVAE, z: torch.Tensor, occupancy_maps: torch.Tensor | None = None
) -> torch.Tensor:
    """Mean over the codes of the squared length mismatch (m^2) that keeps a room open:
    (L1 - L3)^2 + (L2 - L4)^2 for the chain, sum_k (L_k - floor side_k)^2 otherwise. The ROOT
    decodes each code once, for the walls and the floor alike."""
    kids = room_children(model, z, occupancy_maps)
    mean, std = size_stats(model, model.wall_label)
    walls = wall_lengths_of(model, kids, occupancy_maps) * std[1] + mean[1]
    if model.cfg.root_convention == "chain":
        d = torch.stack([walls[:, 0] - walls[:, 2], walls[:, 1] - walls[:, 3]], 1)
        return (d**2).sum(1).mean()
    floor = floor_sizes_of(model, kids[0])
    sides = torch.stack([floor[:, 1], floor[:, 0], floor[:, 1], floor[:, 0]], 1)
    return ((walls - sides) ** 2).sum(1).mean()
