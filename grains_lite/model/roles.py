"""What the scene structure lets each node be: node types with a module pair, sampling roles.

While sampling, every code has a role (the floor, a wall slot, an object...), and the
classifier may pick only the node types its role allows; a node's type and slot give its
children's roles. The full model's roles come first, then those of the ablations without a
ROOT (``GrainsConfig.wall_root``, :mod:`grains_lite.model.config`).
"""

from __future__ import annotations

import torch

from grains_lite.structure.tree import NodeType

# roles of a node while sampling: what the scene structure allows it to be
FLOOR_ROLE, WALL_SLOT, WALL_LEAF, OBJECT = 0, 1, 2, 3
ALLOWED: dict[int, tuple[int, ...]] = {
    FLOOR_ROLE: (NodeType.BOX,),
    WALL_SLOT: (NodeType.BOX, NodeType.WALL),
    WALL_LEAF: (NodeType.BOX,),
    OBJECT: (NodeType.BOX, NodeType.SUPPORT, NodeType.COOC, NodeType.SURROUND),
}

LEAF_LABEL_OF_ROLE = {FLOOR_ROLE: "floor", WALL_SLOT: "wall", WALL_LEAF: "wall"}


ALL_TYPES = (NodeType.SUPPORT, NodeType.COOC, NodeType.SURROUND, NodeType.WALL, NodeType.ROOT)

# the ablations' roles: what the scene structure lets a code become without ROOT
TOP = 4  # "none": the top node (any grouping)

TOP_SUPPORT = 5  # "wall_only": the top node, SUPPORT(floor, walls)

WALL_GROUP = 6  # "wall_only": the four walls, WALL(pair, pair)

WALL_PAIR = 7  # "wall_only": two opposite walls, WALL(wall slot, wall slot)

N_ROLES = 8


def node_types(cfg) -> tuple[NodeType, ...]:
    """The internal node types that have an encoder/decoder pair."""
    if cfg.wall_root == "none":
        return ALL_TYPES[:3]
    if cfg.wall_root == "wall_only":
        return ALL_TYPES[:4]
    return ALL_TYPES


def allowed_by_role() -> dict[int, tuple[int, ...]]:
    """Every role's allowed node classes, the full model's roles included."""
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
    table = torch.full((N_ROLES, 5, 3), OBJECT, dtype=torch.long, device=device)
    table[WALL_SLOT, NodeType.WALL, :2] = torch.tensor([WALL_LEAF, OBJECT])
    table[TOP_SUPPORT, NodeType.SUPPORT, :2] = torch.tensor([FLOOR_ROLE, WALL_GROUP])
    table[WALL_GROUP, NodeType.WALL, :2] = WALL_PAIR
    table[WALL_PAIR, NodeType.WALL, :2] = WALL_SLOT
    return table


def top_role(cfg) -> int:
    """The role of the top node when it is not a ROOT."""
    return TOP if cfg.wall_root == "none" else TOP_SUPPORT
