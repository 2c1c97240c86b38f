"""The hierarchy data structure: typed nodes over a scene's boxes (Section 4.1 of the paper;
docs/method.md, section 4).

Taught in ``notebooks/03_hierarchies.ipynb``; built by :mod:`grains_lite.structure.hierarchy`, turned
back into a scene by :mod:`grains_lite.structure.reconstruct`, encoded by :mod:`grains_lite.model`.

Children come in an order that carries meaning:

- BOX: a leaf, one object (``box`` is that object, ``object_index`` its place in the scene).
- SUPPORT (2): the supporter, then the supported object or group.
- COOC (co-occurrence, 2): the child with the larger box diagonal first.
- SURROUND (3): the central object, then the two surrounding ones ordered by angle.
- WALL (2): the wall, then the group standing against it.
- ROOT (5): the floor, then the four walls anticlockwise seen from above. Wall 1 is the wall
  whose front (inner normal) points along the floor's front axis: for a floor with yaw 0 the
  wall at x = -Lx/2 (yaw 0), then y = -Ly/2, x = +Lx/2, y = +Ly/2
  (:func:`grains_lite.structure.hierarchy.order_walls`).

Every internal node stores ``relpos``: one 28-D vector per child after the first
(shape ``(k - 1, 28)``). For ROOT see :data:`ROOT_CONVENTION`.
The values of :class:`NodeType` for BOX..WALL are the node classifier's five classes.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from grains_lite.scenes.format import Box


class NodeType(IntEnum):
    BOX = 0
    SUPPORT = 1
    COOC = 2
    SURROUND = 3
    WALL = 4
    ROOT = 5


ARITY: dict[NodeType, int] = {
    NodeType.BOX: 0,
    NodeType.SUPPORT: 2,
    NodeType.COOC: 2,
    NodeType.SURROUND: 3,
    NodeType.WALL: 2,
    NodeType.ROOT: 5,
}

# What the ROOT's four vectors relate (read at call time as ``grains_lite.structure.tree.ROOT_CONVENTION``
# by the hierarchy builder, the reconstruction, the vectorised placement and the closure term):
# "chain": floor->wall1, wall1->wall2, wall2->wall3, wall3->wall4 between the children's
#          (group) boxes, as in the authors' files;
# "floor": floor->each child's (group) box, as in the paper;
# "walls": floor->each wall itself (the wall leaf, not its group's box).
ROOT_CONVENTIONS = ("chain", "floor", "walls")
# ours: sampled rooms close (grains_lite/model/closure.py). A constant, the default of every
# function that reads or writes ROOT vectors (their ``convention`` argument) and of
# GrainsConfig.root_convention; never reassigned.
ROOT_CONVENTION = "walls"


def wall_leaf(child: Node) -> Node:
    """The wall of one of the ROOT's wall children: the child if a BOX, else its first child."""
    return child if child.is_leaf else child.children[0]


@dataclass
class Node:
    """One node of a scene hierarchy."""

    type: NodeType
    children: list[Node] = field(default_factory=list)
    box: Box | None = None  # leaf: the object; internal: the group box (set by the builder)
    relpos: np.ndarray | None = None  # (len(children) - 1, 28) for internal nodes
    object_index: int | None = None  # leaf: index into the source scene's objects

    @property
    def is_leaf(self) -> bool:
        return self.type == NodeType.BOX

    def leaves(self) -> list[Node]:
        """Leaves left to right."""
        return [n for n in self.postorder() if n.is_leaf]

    def postorder(self) -> Iterator[Node]:
        """Children before parents, left to right (the authors' op order)."""
        for c in self.children:
            yield from c.postorder()
        yield self

    def depth(self) -> int:
        """Edges from this node to its deepest leaf."""
        return 0 if self.is_leaf else 1 + max(c.depth() for c in self.children)

    def count(self) -> dict[str, int]:
        """How many nodes of each type the subtree holds."""
        out = {t.name: 0 for t in NodeType}
        for n in self.postorder():
            out[n.type.name] += 1
        return out


def leaf_depths(root: Node) -> list[int]:
    """Depth of every leaf below ``root`` (edges from ``root``), left to right as
    :meth:`Node.leaves` lists them: the reference of lesson 03's first exercise."""
    out: list[int] = []

    def walk(node: Node, depth: int) -> None:
        if node.is_leaf:
            out.append(depth)
        for c in node.children:
            walk(c, depth + 1)

    walk(root, 0)
    return out


def copy_tree(node: Node) -> Node:
    """A copy of a tree (boxes are immutable and shared; relpos arrays copied)."""
    return Node(
        node.type,
        [copy_tree(c) for c in node.children],
        node.box,
        None if node.relpos is None else np.array(node.relpos, dtype=float),
        node.object_index,
    )
