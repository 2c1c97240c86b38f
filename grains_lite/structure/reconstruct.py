"""Building a scene back from a hierarchy (docs/method.md, section 6).

Taught in ``notebooks/03_hierarchies.ipynb``. Only the node types, the children, the leaves'
categories and sizes and the 28-D vectors are used (never stored positions), so the same
function places the trees the network decodes:

1. **Bottom-up**, every node's group box is recomputed in the frame of its first child's box:
   child 1 sits at the origin, children 2..k are decoded from the vectors (at the ROOT as
   :data:`grains_lite.structure.tree.ROOT_CONVENTION` says: ours place each wall itself, and its group
   follows), and the node's box is their bounding box, axis-aligned with child 1. Heights come
   from support: the second child of a SUPPORT node (and every wall under ROOT) stands on
   the first child's top, every other child on its parent's base.
2. **Top-down**, the floor is put at its contract pose (centre (0, 0, -h/2), yaw 0, or a
   pose of the caller's choice) and every child's box is placed in its parent's frame.

Network outputs are accepted: every one-hot block is read by argmax, non-finite numbers
count as zero and sizes are clipped to at least the size grid
(:data:`grains_lite.scenes.geometry.GRID_SIZE`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.geometry import GRID_SIZE
from grains_lite.structure import relpos
from grains_lite.structure.tree import ROOT_CONVENTION, Node, NodeType, copy_tree, wall_leaf


@dataclass
class Layout:
    """A node's box and its children's boxes, in the frame of the node's own box."""

    size: np.ndarray  # (3,) front, side, height of the node's box
    offset: np.ndarray  # (2,) the node box's centre in its first child's box frame
    poses: np.ndarray  # (k, 3) children's boxes (u, v, yaw) in the node box frame
    bases: np.ndarray  # (k,) children's bottoms above the node's bottom


def _leaf_size(node: Node, scene_id: str) -> np.ndarray:
    if node.box is None:
        raise ValueError(f"scene {scene_id!r}: a BOX leaf has no box (category and size)")
    size = np.nan_to_num(np.asarray(node.box.size, dtype=float), nan=GRID_SIZE)
    return np.maximum(size, GRID_SIZE)


def compose(parent: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World pose (x, y, yaw) of a pose given in a parent's frame."""
    x, y = relpos.from_frame(parent[:2], parent[2], local[0], local[1])
    return np.array([float(x), float(y), parent[2] + local[2]])


def layout(
    node: Node,
    scene_id: str = "",
    out: dict | None = None,
    convention: str = ROOT_CONVENTION,
    reuse: bool = False,
) -> dict[int, Layout]:
    """Bottom-up pass: a :class:`Layout` for every node, keyed by ``id(node)``; ``convention``:
    what the ROOT's vectors relate (:data:`grains_lite.structure.tree.ROOT_CONVENTIONS`);
    ``reuse``: a subtree whose root is in ``out`` already is not laid out again (for a caller
    that lays out a tree's subtrees bottom-up and changes none it has laid out)."""
    out = {} if out is None else out
    if node.is_leaf:
        out[id(node)] = Layout(
            _leaf_size(node, scene_id), np.zeros(2), np.zeros((0, 3)), np.zeros(0)
        )
        return out
    k = len(node.children)
    vecs = None if node.relpos is None else np.asarray(node.relpos, dtype=float)
    if k < 1 or vecs is None or vecs.shape != (k - 1, relpos.DIM):
        got = None if vecs is None else vecs.shape
        raise ValueError(
            f"scene {scene_id!r}: {node.type.name} node with {k} children needs relpos of "
            f"shape ({k - 1}, {relpos.DIM}), got {got}"
        )
    for c in node.children:
        if not (reuse and id(c) in out):
            layout(c, scene_id, out, convention, reuse)
    sizes = np.array([out[id(c)].size for c in node.children])  # (k, 3)
    poses = np.zeros((k, 3))  # in child 1's frame
    at_root = node.type == NodeType.ROOT
    if k > 1:
        if at_root and convention == "chain":
            for i in range(1, k):
                ref = np.array([[*poses[i - 1, :2], 0, *sizes[i - 1], poses[i - 1, 2]]])
                poses[i] = relpos.decode_many(ref, sizes[i : i + 1, :2], vecs[i - 1 : i])[0]
        elif at_root and convention == "walls":  # each vector places the wall; its group follows
            ref = np.array([[0, 0, 0, *sizes[0], 0]])
            for i, c in enumerate(node.children[1:], start=1):
                wall = out[id(wall_leaf(c))].size
                at = relpos.decode_many(ref, wall[None, :2], vecs[i - 1 : i])[0]
                back = np.zeros(3) if c.is_leaf else -out[id(c)].poses[0]  # group centre
                poses[i] = compose(at, back)  # in the wall's frame (yaw 0)
        else:
            ref = np.repeat([[0, 0, 0, *sizes[0], 0]], k - 1, axis=0)
            poses[1:] = relpos.decode_many(ref, sizes[1:, :2], vecs)
    hu, hv = relpos.rotated_half_extent(sizes[:, 0], sizes[:, 1], poses[:, 2])
    lo = np.array([(poses[:, 0] - hu).min(), (poses[:, 1] - hv).min()])
    hi = np.array([(poses[:, 0] + hu).max(), (poses[:, 1] + hv).max()])
    offset = (lo + hi) / 2
    bases = np.zeros(k)
    if node.type in (NodeType.SUPPORT, NodeType.ROOT):
        bases[1:] = sizes[0, 2]  # standing on the first child's top
    height = float((bases + sizes[:, 2]).max())
    local = poses.copy()
    local[:, :2] -= offset
    out[id(node)] = Layout(np.array([*(hi - lo), height]), offset, local, bases)
    return out


def place(
    root: Node,
    floor_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    scene_id: str = "",
    convention: str = ROOT_CONVENTION,
) -> list[tuple[Node, Box]]:
    """Every node with its placed box (group boxes for internal nodes), in pre-order.

    ``floor_pose`` is the (x, y, yaw) of the root's first child (the floor); the floor's top
    is at z = 0. ``convention``: the ROOT's, as in :func:`layout`.
    """
    lay = layout(root, scene_id, convention=convention)
    placed: list[tuple[Node, Box]] = []

    def visit(node: Node, pose: np.ndarray, base: float) -> None:
        lo = lay[id(node)]
        size = tuple(float(s) for s in lo.size)
        category = node.box.category if node.is_leaf else node.type.name.lower()
        center = (float(pose[0]), float(pose[1]), base + size[2] / 2)
        placed.append((node, Box(category, center, size, float(relpos.wrap_pi(pose[2])))))
        for child, local, b in zip(node.children, lo.poses, lo.bases, strict=True):
            visit(child, compose(pose, local), base + float(b))

    first = np.asarray(floor_pose, dtype=float)
    lo = lay[id(root)]
    root_pose = compose(first, np.array([*lo.offset, 0.0]))
    base = -float(lay[id(root.children[0])].size[2]) if root.children else 0.0
    if root.type != NodeType.ROOT:
        base = 0.0
    visit(root, root_pose, base)
    return placed


def placed_copy(root: Node) -> Node:
    """A copy of ``root`` in which every node's ``box`` is its box placed in the room."""
    out = copy_tree(root)
    for node, box in place(out):
        node.box = box
    return out


def reconstruct(
    root: Node,
    room_type: str,
    scene_id: str,
    floor_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    convention: str = ROOT_CONVENTION,
) -> Scene:
    """The scene of a hierarchy: one object per leaf, left to right (``convention``: the
    ROOT's, as in :func:`layout`)."""
    placed = place(root, floor_pose, scene_id, convention)
    boxes = [box for node, box in placed if node.is_leaf]
    return Scene(room_type, scene_id, boxes)


def round_trip_errors(scene: Scene, hierarchy) -> tuple[float, float]:
    """Largest centre distance (m) and yaw difference (rad, modulo 2 pi) between the kept
    objects of ``scene`` and the scene rebuilt from ``hierarchy`` (floor at its pose in
    ``scene``)."""
    floor = scene.floor
    floor_pose = (floor.center[0], floor.center[1], floor.yaw)
    rebuilt = reconstruct(
        hierarchy.root, scene.room_type, scene.id, floor_pose, hierarchy.convention
    )
    pos = ang = 0.0
    for leaf, box in zip(hierarchy.root.leaves(), rebuilt.objects, strict=True):
        orig = scene.objects[leaf.object_index]
        pos = max(pos, math.dist(orig.center, box.center))
        ang = max(ang, abs(math.remainder(orig.yaw - box.yaw, 2 * math.pi)))
    return pos, ang
