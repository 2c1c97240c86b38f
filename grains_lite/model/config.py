"""Every size, loss weight and cap of the RvNN-VAE in one dataclass (docs/method.md, section 5).

Taught in ``notebooks/04_encoders_decoders.ipynb``. The defaults are the paper's sizes:
codes of 250, hidden layers of 750, a root code of 350 with a hidden layer of 1,050; the loss
weights are the authors' (0.5 leaves, 0.5 relative positions, 0.5 node type, 0.1 KL).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from grains_lite.structure import relpos
from grains_lite.structure.tree import ROOT_CONVENTION, ROOT_CONVENTIONS

N_CLASSES = 5  # BOX, SUPPORT, COOC, SURROUND, WALL: the node classifier's classes


# ---------------------------------------------------------------- the ablation switches
# The paper's ablations (section 5, "Ablation") as four switches; each layer of the model
# implements what a switch changes there: data (model.data.prepare_trees), network inputs and
# outputs (model.network), sampling roles (model.roles), placement (model.place).

WALL_ROOT = ("full", "none", "wall_only")

POSITION = ("relative", "absolute", "center")

# how the ROOT decoder gives its five children (model.modules): "paper", all at once from one
# MLP (RootDec, Section 5); "coordinated", one after another, each conditioned on the ones
# already decoded (CoordRootDec); "occupancy", the same, also told where the objects of the
# groups already decoded stand (OccupancyRootDec). Both this repository's, taught in
# notebooks/13_why_rooms_collide.ipynb
ROOT_DECODERS = ("paper", "coordinated", "occupancy")
REL_LOSSES = ("mse", "ce")
# the offsets of a decoded 28-D vector: "shared", two numbers whatever the edge pair (the
# paper's); "per_class", one offset per edge-pair class on each axis, the chosen class's read
# (grains_lite.model.network.pick_offsets; this repository's, taught in
# notebooks/13_why_rooms_collide.ipynb)
REL_OFFSETS = ("shared", "per_class")
# the frame of the maps OccupancyRootDec reads (grains_lite.model.occupancy.wall_frame_order):
# "floor", every map in the floor's frame; "wall", the map before wall k turned so that wall k
# is always the same side (both this repository's)
OCCUPANCY_FRAMES = ("floor", "wall")
# what the axis-2 gap of a wall group's vector is measured from (grains_lite.model.neighbour_gap):
# "wall", the end of its wall (the paper's); "neighbour", the far edge of the earlier wall's
# group in that corner (this repository's, taught in notebooks/13_why_rooms_collide.ipynb)
WALL_GAPS = ("wall", "neighbour")
EXTRA_OFFSETS = 6  # per_class: three more offsets per axis (classes 1..3; class 0 keeps 1, 2)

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
    if cfg.root_convention not in ROOT_CONVENTIONS:
        raise ValueError(
            f"GrainsConfig.root_convention={cfg.root_convention!r}; expected one of "
            f"{ROOT_CONVENTIONS}"
        )
    if cfg.rel_loss not in REL_LOSSES:
        raise ValueError(f"GrainsConfig.rel_loss={cfg.rel_loss!r}; expected one of {REL_LOSSES}")
    if cfg.rel_loss == "ce" and not rel_mask(cfg).all():
        raise ValueError(
            "GrainsConfig.rel_loss='ce' needs every one-hot block of the 28-D vector "
            "(position='relative', attach_align=True)"
        )
    if cfg.rel_offsets not in REL_OFFSETS:
        raise ValueError(
            f"GrainsConfig.rel_offsets={cfg.rel_offsets!r}; expected one of {REL_OFFSETS}"
        )
    if cfg.rel_offsets == "per_class" and not rel_mask(cfg).all():
        raise ValueError(
            "GrainsConfig.rel_offsets='per_class' needs the edge-pair block of the 28-D vector "
            "(position='relative', attach_align=True)"
        )
    if cfg.root_decoder not in ROOT_DECODERS:
        raise ValueError(
            f"GrainsConfig.root_decoder={cfg.root_decoder!r}; expected one of {ROOT_DECODERS}"
        )
    if cfg.root_decoder != "paper" and cfg.wall_root != "full":
        raise ValueError(
            f"GrainsConfig.root_decoder={cfg.root_decoder!r} needs the ROOT node (wall_root='full')"
        )
    if cfg.occupancy_grid < 2:
        raise ValueError(f"GrainsConfig.occupancy_grid={cfg.occupancy_grid}; expected at least 2")
    if cfg.wall_maps and cfg.root_decoder != "occupancy":
        raise ValueError(
            f"GrainsConfig.wall_maps=True needs the maps of root_decoder='occupancy', "
            f"not {cfg.root_decoder!r}"
        )
    if cfg.occupancy_frame not in OCCUPANCY_FRAMES:
        raise ValueError(
            f"GrainsConfig.occupancy_frame={cfg.occupancy_frame!r}; expected one of {OCCUPANCY_FRAMES}"
        )
    if cfg.wall_gap not in WALL_GAPS:
        raise ValueError(f"GrainsConfig.wall_gap={cfg.wall_gap!r}; expected one of {WALL_GAPS}")
    if cfg.wall_gap == "neighbour" and not (
        cfg.wall_root == "full" and cfg.position == "relative" and cfg.root_convention == "walls"
    ):
        raise ValueError(
            "GrainsConfig.wall_gap='neighbour' needs the ROOT, relative positions and "
            f"root_convention='walls', not wall_root={cfg.wall_root!r}, "
            f"position={cfg.position!r}, root_convention={cfg.root_convention!r}"
        )
    if cfg.on_floor and cfg.wall_gap != "neighbour":
        raise ValueError(
            f"GrainsConfig.on_floor=True needs wall_gap='neighbour', not {cfg.wall_gap!r}"
        )
    if cfg.apart and cfg.position != "relative":
        raise ValueError(f"GrainsConfig.apart=True needs position='relative', not {cfg.position!r}")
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


# fields that older checkpoints record at these values, and that mean nothing now: the layout
# term on sampled rooms was an experiment (experiments/layout_term), never shipped
RETIRED = {"w_layout": 0.0, "layout_soft": 0.0}


@dataclass(frozen=True)
class GrainsConfig:
    """Sizes, loss weights, normalisation and decoding caps of one model."""

    n_labels: int  # length of the one-hot label block of a leaf (20 for bedrooms)
    code: int = 250  # code of every node but the root
    hidden: int = 750  # hidden layer of every MLP but the root's
    root_code: int = 350
    root_hidden: int = 1050
    w_leaf: float = 0.5
    w_relpos: float = 0.5
    w_class: float = 0.5
    w_kl: float = 0.1
    w_room: float = 1.0  # extra weight on the floor's and walls' size errors (1: none)
    w_close: float = 0.0  # weight of the closure term on sampled rooms (model/closure.py; 0: off)
    norm: str = "scale"  # "scale": lengths / scale; "standard": per-feature mean and std;
    # "label": sizes standardised per label and feature, offsets per feature
    scale: float = 7.0  # metres per unit for norm="scale" (the authors' 7 m)
    label_loss: str = "mse"  # leaf labels: "mse" on the one-hot (the authors') or "ce"
    rel_loss: str = "mse"  # 28-D vectors: "mse" on all of it (the authors') or "ce" on its blocks
    # decoded offsets (REL_OFFSETS): "shared" (the paper's) or "per_class"; checkpoints that
    # predate the field load as "shared"
    rel_offsets: str = "shared"
    prior: str = "standard"  # root codes for sampling: "standard" N(0, I) (the paper's) or
    # "fitted", a Gaussian fitted to the training codes after training (grains_lite/model/prior.py)
    max_depth: int = 12  # decoding cap: a node this deep becomes a leaf
    max_nodes: int = 64  # decoding cap: nodes per tree, root included
    # the paper's ablations (ABLATIONS, below); the defaults are the full model
    wall_root: str = "full"  # "full", "none" (no WALL/ROOT nodes), "wall_only" (no ROOT)
    position: str = "relative"  # "relative" (28-D), "absolute" (floor frame), "center"
    attach_align: bool = True  # False: indices 19..27 of the 28-D vector zeroed, not predicted
    labels: bool = True  # False: leaf vectors without the one-hot label
    # what the ROOT's four vectors relate (grains_lite.structure.tree.ROOT_CONVENTIONS); the
    # model's trees are built, placed and closed in it
    root_convention: str = ROOT_CONVENTION
    # the ROOT decoder (ROOT_DECODERS): "paper" (RootDec), "coordinated" (CoordRootDec) or
    # "occupancy" (OccupancyRootDec);
    # checkpoints that predate the field load as "paper"
    root_decoder: str = "paper"
    # cells along each side of the floor in the maps that root_decoder="occupancy" reads
    # (grains_lite.model.occupancy)
    occupancy_grid: int = 12
    # the maps' frame (OCCUPANCY_FRAMES); checkpoints that predate the field load as "floor"
    occupancy_frame: str = "floor"
    # the WALL decoder also reads the map before its wall, turned to its wall's frame
    # (MapWallDec; this repository's); checkpoints that predate the field load as False
    wall_maps: bool = False
    # what a wall group's gap along its wall is measured from (WALL_GAPS); checkpoints that
    # predate the field load as "wall"
    wall_gap: str = "wall"
    # sampling only: every wall group kept on the floor along its wall
    # (neighbour_gap.slide_groups; needs wall_gap="neighbour"); checkpoints that predate the
    # field load as False
    on_floor: bool = False
    # sampling only: COOC and SURROUND vectors read with the best edge pair that keeps their
    # children's objects apart (grains_lite.model.apart; needs position="relative");
    # checkpoints that predate the field load as False
    apart: bool = False

    def __post_init__(self) -> None:
        check_config(self)

    @property
    def leaf_dim(self) -> int:
        """A leaf vector: 3 sizes and the one-hot label (sizes only with ``labels=False``)."""
        return 3 + self.n_labels if self.labels else 3

    @property
    def rel_out(self) -> int:
        """Numbers a decoder gives per relative position: the 28-D vector, and with
        ``rel_offsets="per_class"`` the offsets of the other edge-pair classes after it."""
        return relpos.DIM + (EXTRA_OFFSETS if self.rel_offsets == "per_class" else 0)

    @property
    def top_code(self) -> int:
        """Width of the code the VAE sits on: the root code, or an ordinary code without ROOT."""
        return self.root_code if self.wall_root == "full" else self.code

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> GrainsConfig:
        """Build from a dict; unknown keys are an error naming them."""
        known = {f.name for f in fields(cls)}
        d = {k: v for k, v in d.items() if not (k in RETIRED and v == RETIRED[k])}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown GrainsConfig field(s): {', '.join(unknown)}")
        return cls(**d)


# The shipped checkpoints' widths, normalisation, label loss and loss weights, each chosen by
# a measurement on 2 CPU cores (the figures: experiments/results.md, "The shipped config").
SHIPPED_WIDTHS: dict[str, int] = dict(code=128, hidden=384, root_code=192, root_hidden=512)
SHIPPED_NORM = "label"
SHIPPED_LABEL_LOSS = "ce"
SHIPPED_W_ROOM = 3.0
SHIPPED_W_CLOSE = 100.0


def shipped_config(n_labels: int) -> GrainsConfig:
    """The configuration of the shipped models."""
    return GrainsConfig(
        n_labels=n_labels,
        norm=SHIPPED_NORM,
        label_loss=SHIPPED_LABEL_LOSS,
        w_room=SHIPPED_W_ROOM,
        w_close=SHIPPED_W_CLOSE,
        **SHIPPED_WIDTHS,
    )


# The shipped recipe: scripts/train_all.py trains and scores every shipped model with it, and
# the ablations (scripts/train_ablations.py) train their variants with it.
SHIPPED_BATCH_SIZE = 100
SHIPPED_EPOCHS = {"bedroom": 200, "living_room": 200, "kitchen": 200, "office": 200}
SHIPPED_SEED = {"bedroom": 1, "living_room": 2, "kitchen": 3, "office": 4}
SHIPPED_EVAL_SAMPLES = 1000  # rooms sampled to score a model (seed SHIPPED_EVAL_SEED)
SHIPPED_EVAL_SEED = 12345
SHIPPED_BAR = {  # what a shipped model's samples must reach: (at least / at most, value)
    "valid": (">=", 1.0),
    "closed_within_5cm_before_snap": (">=", 0.95),
    "inside": (">=", 0.97),
    "overlap_scenes": ("<=", 0.10),
    "supported": (">=", 0.95),
    "category_kl": ("<=", 0.05),
    "copies": ("<=", 0.05),
}
