"""The whole RvNN-VAE: all modules of :mod:`grains_lite.model.modules` plus the normalisation.

Taught in ``notebooks/04_encoders_decoders.ipynb``. A :class:`GrainsVAE` knows its room type,
its label set and the numbers that turn metres into network units, so a checkpoint alone is
enough to sample. Lengths (box sizes, the two offsets of a 28-D vector) are normalised as
``(x - mean) / std``; with ``norm="scale"`` the mean is 0 and the std is ``cfg.scale``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from grains_lite.model import modules as m
from grains_lite.model.config import GrainsConfig, describe, rel_mask
from grains_lite.model.occupancy import needs_occupancy
from grains_lite.model.roles import node_types
from grains_lite.scenes.labels import FLOOR, RUG, WALL, labels_for
from grains_lite.structure import relpos
from grains_lite.structure.tree import NodeType

# which module pair serves which internal node type
PAIR_NAMES: dict[NodeType, str] = {
    NodeType.SUPPORT: "supp",
    NodeType.COOC: "cooc",
    NodeType.SURROUND: "surr",
    NodeType.WALL: "wall",
    NodeType.ROOT: "root",
}
PAIR_CLASSES: dict[NodeType, tuple[type, type]] = {
    NodeType.SUPPORT: (m.SuppEnc, m.SuppDec),
    NodeType.COOC: (m.CoocEnc, m.CoocDec),
    NodeType.SURROUND: (m.SurrEnc, m.SurrDec),
    NodeType.WALL: (m.WallEnc, m.WallDec),
    NodeType.ROOT: (m.RootEnc, m.RootDec),
}
# the ROOT decoder of each GrainsConfig.root_decoder (config.ROOT_DECODERS)
ROOT_DECODER_CLASSES: dict[str, type] = {
    "paper": m.RootDec,
    "coordinated": m.CoordRootDec,
    "occupancy": m.OccupancyRootDec,
}


def pair_classes(cfg: GrainsConfig, t: NodeType) -> tuple[type, type]:
    """The encoder and decoder classes of node type ``t`` in a model of ``cfg``."""
    enc, dec = PAIR_CLASSES[t]
    if t == NodeType.ROOT:
        dec = ROOT_DECODER_CLASSES[cfg.root_decoder]
    if t == NodeType.WALL and cfg.wall_maps:
        dec = m.MapWallDec
    return enc, dec


class GrainsVAE(nn.Module):
    """Encoders, decoders, classifier and sampler of one room type."""

    def __init__(self, cfg: GrainsConfig, room_type: str):
        super().__init__()
        self.cfg = cfg
        self.room_type = room_type
        self.labels: tuple[str, ...] = labels_for(room_type)
        if len(self.labels) != cfg.n_labels:
            raise ValueError(
                f"config has n_labels={cfg.n_labels} but {room_type} has {len(self.labels)} labels"
            )
        self.box_enc = m.BoxEnc(cfg)
        self.box_dec = m.BoxDec(cfg)
        # one encoder/decoder pair per internal node type the variant has (all five by default)
        types = node_types(cfg)
        self.enc = nn.ModuleDict({PAIR_NAMES[t]: pair_classes(cfg, t)[0](cfg) for t in types})
        self.dec = nn.ModuleDict({PAIR_NAMES[t]: pair_classes(cfg, t)[1](cfg) for t in types})
        self.classifier = m.NodeClassifier(cfg)
        self.sampler = m.Sampler(cfg)
        # length normalisation: sizes (front, side, height) and the two relpos offsets
        size_shape = (cfg.n_labels, 3) if cfg.norm == "label" else (3,)  # per label or not
        self.register_buffer("size_mean", torch.zeros(size_shape))
        self.register_buffer("size_std", torch.full(size_shape, cfg.scale))
        self.register_buffer("off_mean", torch.zeros(2))
        self.register_buffer("off_std", torch.full((2,), cfg.scale))
        if cfg.prior == "fitted":  # N(mean, chol chol^T), fitted after training (prior.py)
            self.register_buffer("prior_mean", torch.zeros(cfg.top_code))
            self.register_buffer("prior_chol", torch.eye(cfg.top_code))
        self.floor_label = self.labels.index(FLOOR)
        self.wall_label = self.labels.index(WALL)
        self.rug_label = self.labels.index(RUG) if RUG in self.labels else -1  # -1: no rugs
        if not cfg.labels:  # each label's mean size (m), fitted in training (update_label_sizes)
            self.register_buffer("label_size", torch.zeros(cfg.n_labels, 3))
            self.register_buffer("label_count", torch.zeros(cfg.n_labels, dtype=torch.long))

    def encoder(self, t: NodeType) -> m.MergeEnc:
        return self.enc[self._pair(t)]

    def decoder(self, t: NodeType) -> m.SplitDec | m.CoordRootDec:
        return self.dec[self._pair(t)]

    def root_children(
        self, z: torch.Tensor, occupancy_maps: torch.Tensor | None = None
    ) -> tuple[list[torch.Tensor], torch.Tensor]:
        """The ROOT decoder's five child codes and four vectors for root codes z. A decoder
        that reads occupancy maps (:mod:`grains_lite.model.occupancy`) gets ``occupancy_maps``,
        which it must have (while sampling: :func:`grains_lite.model.stepwise.maps_for`)."""
        decoder = self.decoder(NodeType.ROOT)
        if not needs_occupancy(self.cfg):
            return decoder(z)
        if occupancy_maps is None:
            raise ValueError(
                "this model's ROOT decoder reads occupancy maps: decode with "
                "grains_lite.model.stepwise (sample_trees, maps_for)"
            )
        return decoder(z, occupancy_maps.to(z.dtype))

    def wall_children(
        self,
        code: torch.Tensor,
        maps: torch.Tensor | None = None,
        slots: torch.Tensor | None = None,
    ) -> tuple[list[torch.Tensor], torch.Tensor]:
        """The WALL decoder's two child codes and vector for WALL codes ``code`` (B, code). A
        decoder that reads the maps (``cfg.wall_maps``, :class:`~grains_lite.model.modules.MapWallDec`)
        gets each node's row of its tree's occupancy maps, ``maps`` (B, cells), and which of the
        ROOT's children it is, ``slots`` (B,), which it must have."""
        decoder = self.decoder(NodeType.WALL)
        return decoder(*self._wall_inputs(code, maps, slots))

    def wall_leaf(
        self,
        code: torch.Tensor,
        maps: torch.Tensor | None = None,
        slots: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """``wall_children(code, maps, slots)[0][0]`` alone: the codes of the wall leaves, for
        less work (:meth:`~grains_lite.model.modules.SplitDec.first_child`)."""
        return self.decoder(NodeType.WALL).first_child(*self._wall_inputs(code, maps, slots))

    def _wall_inputs(
        self, code: torch.Tensor, maps: torch.Tensor | None, slots: torch.Tensor | None
    ) -> tuple[torch.Tensor, ...]:
        if not self.cfg.wall_maps:
            return (code,)
        if maps is None or slots is None:
            raise ValueError(
                "this model's WALL decoder reads occupancy maps: give each WALL node its "
                "tree's map before it and its slot under the ROOT"
            )
        return code, maps.to(code.dtype), slots

    def _pair(self, t: NodeType) -> str:
        name = PAIR_NAMES[NodeType(t)]
        if name not in self.enc:
            raise KeyError(
                f"this model ({describe(self.cfg)}) has no {NodeType(t).name} encoder/decoder"
            )
        return name

    def set_normalisation(self, stats: dict[str, np.ndarray]) -> None:
        """Store the per-feature means and stds (from :func:`grains_lite.model.data.fit_normalisation`)."""
        for k in ("size_mean", "size_std", "off_mean", "off_std"):
            getattr(self, k).copy_(torch.as_tensor(np.asarray(stats[k]), dtype=torch.float32))

    def normalisation(self) -> dict[str, np.ndarray]:
        return {
            k: getattr(self, k).detach().cpu().numpy().astype(np.float64)
            for k in ("size_mean", "size_std", "off_mean", "off_std")
        }

    def object_labels(self) -> list[int]:
        """Label indices an object may take: the label set minus floor and wall."""
        return [i for i in range(len(self.labels)) if i not in (self.floor_label, self.wall_label)]

    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


# ---------------------------------------------------------------- the ablations' inputs and outputs


def mask_rel(cfg, rel: torch.Tensor) -> torch.Tensor:
    """Decoder output with the variant's always-zero entries zeroed (not predicted)."""
    mask = rel_mask(cfg)
    if mask.all():
        return rel
    return rel * torch.as_tensor(mask, dtype=rel.dtype, device=rel.device)


def pick_offsets(cfg, head: torch.Tensor, chosen: torch.Tensor | None = None) -> torch.Tensor:
    """The 28-D vectors (..., 28) in a decoder's positions (..., ``cfg.rel_out``).

    With ``rel_offsets="per_class"`` a decoder gives, on each axis, one offset for each of the
    four edge-pair classes (the class 0 offsets at indices 1 and 2, classes 1..3 after the 28-D
    vector); the vector takes those of the edge pair it names: the decoded pair's (argmax)
    while sampling, ``chosen``'s (the target vectors, in the loss) in training. One shared
    offset must serve every edge pair a code may decode to, and where the pair is uncertain
    (the target before or after its reference) a squared error pulls it to the average of
    their gaps, whose signs differ: the pair decoded may get a gap of the other sign, which
    pushes the target back into its reference. One offset per pair need not average.
    """
    if cfg.rel_offsets == "shared":
        return head
    vec = head[..., : relpos.DIM]
    pair = (vec if chosen is None else chosen)[..., relpos.EDGE_CLASS].argmax(-1)
    per_axis = head[..., relpos.DIM :].unflatten(-1, (2, 3))  # (..., axis, class 1..3)
    table = torch.cat([vec[..., relpos.OFFSETS, None], per_axis], dim=-1)  # (..., 2, 4)
    cls = torch.stack([pair % 4, pair // 4], dim=-1)  # relpos.edge_class_index's inverse
    offsets = table.gather(-1, cls[..., None])[..., 0]
    return torch.cat([vec[..., :1], offsets, vec[..., relpos.OFFSETS.stop :]], dim=-1)


def decoded_rel(cfg, head: torch.Tensor) -> torch.Tensor:
    """A decoder's positions as the 28-D vectors that sampling places the children with."""
    return mask_rel(cfg, pick_offsets(cfg, head))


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
