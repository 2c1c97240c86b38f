"""The six encoder/decoder pairs, the node classifier and the VAE sampler (Section 5 of the paper).

Taught in ``notebooks/04_encoders_decoders.ipynb``. Each class is one box of the paper's
figure of the autoencoder training setup; read them next to the equations of its Section 5.
Codes are tanh outputs, so they live in [-1, 1].
Decoders output child codes (tanh) and relative positions (linear: the 28-D vector holds a
signed angle, two signed offsets and one-hot blocks, which a tanh would squash; the paper's
layers are all tanh, so this is this repository's choice).

Input layout, as in the paper: ``[x1, x2, r12, x3, r13, ...]`` for an encoder, the same
layout out of a decoder. The paper's RootEnc takes the four 28-D vectors relative to the
floor (the authors' files: a chain floor->wall1, wall1->wall2, ...); ours place each wall
itself relative to the floor (:data:`grains_lite.structure.tree.ROOT_CONVENTION`). The paper also mentions batch
normalisation; we leave it out (the model trains well without it, and without it a code
does not depend on the other trees of its minibatch, which keeps encoding deterministic).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from grains_lite.model import occupancy
from grains_lite.model.config import N_CLASSES, GrainsConfig
from grains_lite.structure import relpos
from grains_lite.structure.tree import ARITY, NodeType

ROOT_ARITY = ARITY[NodeType.ROOT]  # the floor and four walls


def interleave(codes: list[torch.Tensor], rel: torch.Tensor) -> torch.Tensor:
    """``[x1, x2, r12, x3, r13, ...]`` from k codes (B, n) and relative positions (B, k-1, 28)."""
    parts = [codes[0]]
    for i, x in enumerate(codes[1:]):
        parts += [x, rel[:, i]]
    return torch.cat(parts, dim=1)


def split(
    out: torch.Tensor, k: int, n: int, width: int = relpos.DIM
) -> tuple[list[torch.Tensor], torch.Tensor]:
    """The inverse of :func:`interleave`: k codes (tanh applied) and (B, k-1, width) positions
    (``width``: ``GrainsConfig.rel_out``, 28 unless the offsets are per class)."""
    codes = [torch.tanh(out[:, :n])]
    rels = []
    at = n
    for _ in range(k - 1):
        codes.append(torch.tanh(out[:, at : at + n]))
        rels.append(out[:, at + n : at + n + width])
        at += n + width
    return codes, torch.stack(rels, dim=1)


class BoxEnc(nn.Module):
    """Leaf vector [3 sizes, one-hot label] -> code: one linear layer (and tanh)."""

    def __init__(self, cfg: GrainsConfig):
        super().__init__()
        self.linear = nn.Linear(cfg.leaf_dim, cfg.code)

    def forward(self, leaf: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.linear(leaf))


class BoxDec(nn.Module):
    """Code -> leaf vector [3 sizes, label scores]: one linear layer."""

    def __init__(self, cfg: GrainsConfig):
        super().__init__()
        self.linear = nn.Linear(cfg.code, cfg.leaf_dim)

    def forward(self, code: torch.Tensor) -> torch.Tensor:
        return self.linear(code)


class MergeEnc(nn.Module):
    """k child codes and k-1 relative positions -> one code: y = f([x1 x2 r12 x3 r13 ...])."""

    arity = 2

    def __init__(self, cfg: GrainsConfig, code_out: int | None = None, hidden: int | None = None):
        super().__init__()
        k = self.arity
        self.hidden = nn.Linear(k * cfg.code + (k - 1) * relpos.DIM, hidden or cfg.hidden)
        self.out = nn.Linear(hidden or cfg.hidden, code_out or cfg.code)

    def forward(self, codes: list[torch.Tensor], rel: torch.Tensor) -> torch.Tensor:
        h = torch.tanh(self.hidden(interleave(codes, rel)))
        return torch.tanh(self.out(h))


class SplitDec(nn.Module):
    """One code -> k child codes and k-1 relative positions: [x1' x2' r12' ...] = f(y)."""

    arity = 2

    def __init__(self, cfg: GrainsConfig, code_in: int | None = None, hidden: int | None = None):
        super().__init__()
        k = self.arity
        self.n = cfg.code
        self.width = cfg.rel_out
        self.hidden = nn.Linear(code_in or cfg.code, hidden or cfg.hidden)
        self.out = nn.Linear(hidden or cfg.hidden, k * cfg.code + (k - 1) * cfg.rel_out)

    def forward(self, code: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        return split(self.out(torch.tanh(self.hidden(code))), self.arity, self.n, self.width)

    def first_child(self, code: torch.Tensor) -> torch.Tensor:
        """``forward(code)[0][0]`` alone, from the output layer's first ``n`` rows: the closure
        term reads only a WALL node's first child (its wall leaf), and the other rows of the
        output layer are most of its cost."""
        h = torch.tanh(self.hidden(code))
        return torch.tanh(F.linear(h, self.out.weight[: self.n], self.out.bias[: self.n]))


class SuppEnc(MergeEnc):
    """Support: the supporter x1 and the supported object or group x2."""


class SuppDec(SplitDec):
    """Support, decoding."""


class CoocEnc(MergeEnc):
    """Co-occurrence: the child with the larger box x1, the other x2."""


class CoocDec(SplitDec):
    """Co-occurrence, decoding."""


class WallEnc(MergeEnc):
    """Wall: the wall x1 and the object group standing against it x2."""


class WallDec(SplitDec):
    """Wall, decoding."""


class MapWallDec(WallDec):
    """:class:`WallDec` that also reads the map of the floor before its wall.

    This repository's, not the paper's (``GrainsConfig.wall_maps=True``, with the occupancy
    ROOT; taught in ``notebooks/13_why_rooms_collide.ipynb``). The WALL decoder's vector is
    what places a wall group along its wall, so it is the decoder that must know how far the
    groups decoded before reach into its wall's corners. It reads the map the occupancy ROOT
    read before emitting its wall (:mod:`grains_lite.model.occupancy`, the groups of the ROOT's
    children before it), turned so that its wall is always the same side
    (:func:`grains_lite.model.occupancy.wall_frame_order`), beside its code: hidden =
    tanh(W [code, tanh(V map)]). ``maps`` (B, cells): each node's row of its tree's maps, in the
    floor's frame; ``slots`` (B,): which of the ROOT's children it is (1-4).
    """

    def __init__(self, cfg: GrainsConfig):
        super().__init__(cfg, code_in=cfg.code + occupancy.FEATURES)
        self.seen = nn.Linear(cfg.occupancy_grid**2, occupancy.FEATURES)
        order = torch.from_numpy(occupancy.wall_frame_order(cfg.occupancy_grid))
        self.register_buffer("order", order, persistent=False)

    def forward(
        self, code: torch.Tensor, maps: torch.Tensor, slots: torch.Tensor
    ) -> tuple[list[torch.Tensor], torch.Tensor]:
        return super().forward(self.with_map(code, maps, slots))

    def first_child(  # type: ignore[override]
        self, code: torch.Tensor, maps: torch.Tensor, slots: torch.Tensor
    ) -> torch.Tensor:
        return super().first_child(self.with_map(code, maps, slots))

    def with_map(self, code: torch.Tensor, maps: torch.Tensor, slots: torch.Tensor) -> torch.Tensor:
        """[code, tanh(V map)], the map turned to the node's wall: the input of the MLP."""
        turned = torch.gather(maps, 1, self.order[slots])
        return torch.cat([code, torch.tanh(self.seen(turned))], dim=1)


class SurrEnc(MergeEnc):
    """Surround: the central object x1 and the two objects x2, x3 on either side."""

    arity = 3


class SurrDec(SplitDec):
    """Surround, decoding."""

    arity = 3


class RootEnc(MergeEnc):
    """Root: the floor x1 and the four walls x2..x5 (anticlockwise) -> the root code."""

    arity = 5

    def __init__(self, cfg: GrainsConfig):
        super().__init__(cfg, code_out=cfg.root_code, hidden=cfg.root_hidden)


class RootDec(SplitDec):
    """Root code -> floor code, four wall codes and four relative positions."""

    arity = 5

    def __init__(self, cfg: GrainsConfig):
        super().__init__(cfg, code_in=cfg.root_code, hidden=cfg.root_hidden)


class CoordRootDec(nn.Module):
    """Root code -> the floor and four walls one after another, each knowing the ones before.

    This repository's, not the paper's (``GrainsConfig.root_decoder="coordinated"``; taught in
    ``notebooks/13_why_rooms_collide.ipynb``). The paper's :class:`RootDec` emits the five
    children at once, and nothing in the loss looks at two wall groups together: in rooms from
    N(0, I), most overlapping pairs are objects under different walls. Here a running state
    (a GRU cell, started from the root code) carries what has been decoded: at step k one MLP
    reads the state and emits child code k (the floor at k = 0, through its own output layer)
    and, for a wall, its 28-D vector; the state is then updated from what was emitted and a
    one-hot of k. Same interface as :class:`RootDec`: five codes (B, code), positions (B, 4, 28).
    The state has the root code's width, which keeps the parameter count close to RootDec's.
    Not shipped: trained side by side with RootDec on the four room types it removes some of the
    collisions between wall groups in three of them, leaves 27-47% of the sampled rooms with an
    overlap, and makes rooms less diverse in all four (experiments/results.md, "The ROOT decoder").

    The encoder stays the paper's :class:`RootEnc`: it already reads all five children in
    one layer, so every child's code reaches the root code together with the others; an
    order-dependent encoder would add no information, only a longer gradient path.
    """

    def __init__(self, cfg: GrainsConfig, extra: int = 0):
        super().__init__()
        self.n = cfg.code
        self.width = cfg.rel_out
        width = cfg.root_code  # the running state
        self.start = nn.Linear(cfg.root_code, width)
        self.hidden = nn.Linear(width, cfg.root_hidden)
        self.floor = nn.Linear(cfg.root_hidden, cfg.code)
        self.wall = nn.Linear(cfg.root_hidden, cfg.code + cfg.rel_out)
        self.cell = nn.GRUCell(cfg.code + cfg.rel_out + ROOT_ARITY + extra, width)

    def forward(self, code: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        return self.decode(code, None)

    def decode(
        self, code: torch.Tensor, extra: torch.Tensor | None
    ) -> tuple[list[torch.Tensor], torch.Tensor]:
        """The five children; ``extra`` (B, 5, e) or None: row k + 1 joins the state's update
        after child k (what a subclass knows of the children before k + 1)."""
        state = torch.tanh(self.start(code))
        steps = torch.eye(ROOT_ARITY, dtype=code.dtype, device=code.device)
        codes, rels = [], []
        for k in range(ROOT_ARITY):
            h = torch.tanh(self.hidden(state))
            if k == 0:
                x, r = torch.tanh(self.floor(h)), h.new_zeros(h.shape[0], self.width)
            else:
                out = self.wall(h)
                x, r = torch.tanh(out[:, : self.n]), out[:, self.n :]
                rels.append(r)
            codes.append(x)
            if k + 1 < ROOT_ARITY:  # the last child needs no update
                step = steps[k].expand(h.shape[0], ROOT_ARITY)
                parts = [x, r, step] if extra is None else [x, r, step, extra[:, k + 1]]
                state = self.cell(torch.cat(parts, dim=1), state)
        return codes, torch.stack(rels, dim=1)


class OccupancyRootDec(CoordRootDec):
    """:class:`CoordRootDec` that also sees where the groups it has emitted were placed.

    This repository's, not the paper's (``GrainsConfig.root_decoder="occupancy"``; taught in
    ``notebooks/13_why_rooms_collide.ipynb``). Before it emits wall group k, the running state
    is updated with a map of the floor covered by the objects of groups 0..k-1
    (:mod:`grains_lite.model.occupancy`: the training room's own in training, the decoded and
    placed groups' while sampling). ``occupancy_maps`` (B, 5, cells), row k the map before child
    k, in the floor's frame (``occupancy_frame="wall"``: each turned here so that its wall is
    always the same side); None reads as an empty floor. Not shipped: trained side by side with
    the others it gives the fewest rooms with an overlap in bedrooms, kitchens and offices (finer
    maps fewer still), none near 10%, and less diverse rooms (experiments/results.md, "The
    occupancy ROOT decoder").
    """

    def __init__(self, cfg: GrainsConfig):
        super().__init__(cfg, extra=occupancy.FEATURES)
        self.cells = cfg.occupancy_grid**2
        self.seen = nn.Linear(self.cells, occupancy.FEATURES)
        order = None  # occupancy_frame="wall": the map before each wall turned to one side
        if cfg.occupancy_frame == "wall":
            order = torch.from_numpy(occupancy.wall_frame_order(cfg.occupancy_grid))
        self.register_buffer("order", order, persistent=False)

    def forward(
        self, code: torch.Tensor, occupancy_maps: torch.Tensor | None = None
    ) -> tuple[list[torch.Tensor], torch.Tensor]:
        if occupancy_maps is None:
            occupancy_maps = code.new_zeros(code.shape[0], ROOT_ARITY, self.cells)
        elif self.order is not None:
            steps = torch.arange(ROOT_ARITY, device=code.device)[:, None]
            occupancy_maps = occupancy_maps[:, steps, self.order]
        return self.decode(code, torch.tanh(self.seen(occupancy_maps)))


class NodeClassifier(nn.Module):
    """Code -> hidden -> scores of the five node classes; picks the decoder while sampling."""

    def __init__(self, cfg: GrainsConfig):
        super().__init__()
        self.hidden = nn.Linear(cfg.code, cfg.hidden)
        self.out = nn.Linear(cfg.hidden, N_CLASSES)

    def forward(self, code: torch.Tensor) -> torch.Tensor:
        return self.out(torch.tanh(self.hidden(code)))


class Sampler(nn.Module):
    """The VAE on the root code: root -> hidden -> (mu, logvar).

    Without a ROOT node (an ablation, :mod:`grains_lite.model.variants`) it sits on the top
    node's code instead (``cfg.top_code``)."""

    def __init__(self, cfg: GrainsConfig):
        super().__init__()
        self.hidden = nn.Linear(cfg.top_code, cfg.hidden)
        self.mu = nn.Linear(cfg.hidden, cfg.top_code)
        self.logvar = nn.Linear(cfg.hidden, cfg.top_code)

    def forward(self, root: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = torch.tanh(self.hidden(root))
        return self.mu(h), self.logvar(h)
