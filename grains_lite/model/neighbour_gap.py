"""The along-wall gap of a wall group measured from its neighbour (``wall_gap="neighbour"``).

This repository's, not the paper's (taught in ``notebooks/13_why_rooms_collide.ipynb``). In the
paper's hierarchy the vector of ``WALL(wall, group)`` places the group along its wall by its gap
to one of the wall's two ends (the edge pair on axis 2, docs/method.md, section 3). Two groups
that share a corner are then placed by two gaps to that corner, decoded from two codes, and
nothing in either says how far the other reaches: most rooms that still collide collide there.

With this switch the gap of a group at a corner (edge pair 1, ``rmin - tmin``, or 2,
``rmax - tmax``) is measured from the far edge of what the earlier wall's group puts in that
corner, the *reach*: wall 2 from wall 1, wall 3 from wall 2, wall 4 from wall 3 or wall 1 (the
order the ROOT decodes them in; wall 1 keeps the paper's gap). The reach is how close to the
corner the group could come without any of its objects overlapping one of the earlier group's
(:func:`corner_reach`). In training the target gap is the paper's less the
reach; in sampling the group is placed by the paper's rule and then slid away from its corner
by the reach of the groups already placed (:func:`slide_groups`), walls 2, 3 and 4 in turn,
never off the floor (:func:`floor_span`). With ``on_floor`` the slide also brings every
group, wall 1's too, back onto the floor along its wall where its decoded gap put it past an
edge: a placement rule on top of the decoder, not something the decoder learns.
Both read the reach with :func:`corner_reach` from the finished earlier groups, so a training
room whose objects stand on its floor comes back exactly (``tests/test_neighbour_gap.py``), and a
decoded gap of "against my neighbour" means just that, whatever the neighbour decoded.
"""

from __future__ import annotations

import numpy as np

from grains_lite.model.roles import FLOOR_ROLE, WALL_LEAF, WALL_SLOT
from grains_lite.scenes.format import Scene, box_array, boxes_from_array
from grains_lite.structure import relpos
from grains_lite.structure.tree import Node, NodeType, wall_leaf

# wall slot -> (end of the wall, the earlier wall at that end): end +1 the wall's max end on
# axis 2 (edge pair 2), -1 its min end (edge pair 1). Walls run anticlockwise, so the max end of
# wall k meets wall k - 1 and its min end wall k + 1; only walls decoded earlier count.
EARLIER: dict[int, tuple[tuple[int, int], ...]] = {2: ((1, 1),), 3: ((1, 2),), 4: ((1, 3), (-1, 1))}
END_OF_PAIR = {1: -1, 2: 1}  # the axis-2 edge pairs that hold a group in a corner
SLOTS = (2, 3, 4)  # the walls whose gap changes, in the order they are slid
# metres: two objects meet when their extents into the room overlap by more than this. Scene
# files are on a 1 mm grid, so no two edges lie within half of it of each other, and two
# objects whose extents just touch (counters of one depth) are apart in training and in
# sampling alike, whatever the rounding of the placement.
BAND_TOL = 5e-4


def pair_ends(vectors: np.ndarray) -> np.ndarray:
    """(N,) the corner each WALL vector (N, >=28) holds its group in: -1 the min end, +1 the max
    end, 0 neither (the group beyond an end of its wall)."""
    pair = np.argmax(vectors[:, relpos.EDGE_CLASS], axis=1) // 4  # the class on axis 2
    return np.select([pair == 1, pair == 2], [-1, 1], 0)


def pairs_within_rooms(
    a: np.ndarray, b: np.ndarray, tree: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every (row of ``a``, row of ``b``) pair of one room: two index arrays of equal length."""
    b = b[np.argsort(tree[b], kind="stable")]
    n_trees = int(tree.max()) + 1 if len(tree) else 0
    count = np.bincount(tree[b], minlength=n_trees)
    start = np.cumsum(count) - count
    k = count[tree[a]]
    first = np.repeat(start[tree[a]], k)
    step = np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)
    return np.repeat(a, k), b[first + step]


def corner_reach(
    boxes: np.ndarray,
    tree: np.ndarray,
    group: np.ndarray,
    walls: np.ndarray,
    ends: np.ndarray,
    slot: int,
) -> np.ndarray:
    """(T,) how far the earlier group at the corner of wall ``slot`` reaches along that wall:
    the distance from that end of the wall to the nearest the group's corner-side edge can come
    without any of its objects overlapping one of the earlier group's.

    ``boxes`` (L, 7) objects of T rooms, ``tree`` (L,) their room, ``group`` (L,) their ROOT slot
    (0 the floor's, 1-4 the walls'); ``walls`` (T, 4, 7) the walls by slot; ``ends`` (T,) the
    corner wall ``slot``'s group is held in (:func:`pair_ends`; 0: none, reach 0).

    In the frame of wall ``slot``, u into the room and w along the wall towards the corner (the
    wall's end at w = ``rv``): an own object o and an earlier one q, centred in the corner's half
    of the wall, meet when their u extents overlap (by more than :data:`BAND_TOL`); o then needs
    its near edge at most at q's far edge, so the group's edge W (its objects' largest w) at
    most at ``q_min + W - o_max``. The reach is ``rv`` less the smallest such bound, never below
    0; it moves with neither o nor q when the group slides along its wall, so training and
    sampling read the same reach from the same finished earlier group.
    """
    n = len(walls)
    reach = np.zeros(n)
    wall = walls[:, slot - 1]
    e = relpos.extent_in_frame(wall[tree], boxes)
    for end, earlier in EARLIER[slot]:
        at_end = ends[tree] == end
        w = end * e["v"]
        own = np.flatnonzero(at_end & (group == slot))
        other = np.flatnonzero(at_end & (group == earlier) & (w > 0))
        edge = np.full(n, -np.inf)
        np.maximum.at(edge, tree[own], w[own] + e["hv"][own])
        o, q = pairs_within_rooms(own, other, tree)
        meet = (e["u"][o] - e["hu"][o] < e["u"][q] + e["hu"][q] - BAND_TOL) & (
            e["u"][q] - e["hu"][q] < e["u"][o] + e["hu"][o] - BAND_TOL
        )
        o, q = o[meet], q[meet]
        bound = np.full(n, np.inf)
        np.minimum.at(bound, tree[o], w[q] - e["hv"][q] + edge[tree[o]] - (w[o] + e["hv"][o]))
        hit = np.isfinite(bound)
        reach[hit] = np.maximum(reach[hit], wall[hit, 4] / 2 - bound[hit])
    return reach


def slide(boxes: np.ndarray, rows: np.ndarray, wall: np.ndarray, delta: np.ndarray) -> None:
    """Move ``boxes[rows]`` (in place) by ``delta`` metres along their walls' axis 2."""
    yaw = wall[:, 6]
    boxes[rows, 0] -= delta * np.sin(yaw)
    boxes[rows, 1] += delta * np.cos(yaw)


def slide_groups(
    boxes: np.ndarray,
    tree: np.ndarray,
    group: np.ndarray,
    is_wall: np.ndarray,
    walls: np.ndarray,
    floors: np.ndarray,
    ends: np.ndarray,
    on_floor: bool = False,
) -> None:
    """Sampling: slide the groups of walls 2, 3 and 4 in turn (in place) from their corners by the
    reach of the groups already placed, undoing the training targets of :func:`neighbour_gaps`.

    ``boxes`` (L, 7) every leaf of T rooms, ``tree`` and ``group`` as in :func:`corner_reach`,
    ``is_wall`` (L,) the wall leaves (neither moved nor counted), ``floors`` (T, 7) the rooms'
    floors, ``ends`` (T, 4) each wall's :func:`pair_ends` (0 for a wall with no group).

    A slide stops where the group's far side would leave the floor (:func:`floor_span`).
    ``on_floor`` (``GrainsConfig.on_floor``) also keeps every wall's group, wall 1's too,
    between the floor's two edges along its wall: a group decoded past the floor's edge at
    either end is moved back onto it (its far side first when it is longer than the floor).
    """
    obj = np.flatnonzero(~is_wall)
    sub, tree, group = boxes[obj], tree[obj], group[obj]
    for k in (1, *SLOTS) if on_floor else SLOTS:
        rows = np.flatnonzero(group == k)
        end = ends[tree[rows], k - 1]
        if k in SLOTS:
            reach = corner_reach(sub, tree, group, walls, ends[:, k - 1], k)
        else:
            reach = np.zeros(len(walls))
        past, room = floor_span(sub[rows], tree[rows], walls[:, k - 1], floors, end)
        if on_floor:
            step = np.minimum(np.maximum(reach, past), room)
        else:
            step = np.minimum(reach, np.maximum(room, 0.0))
        slide(sub, rows, walls[tree[rows], k - 1], -end * step[tree[rows]])  # from the corner
    boxes[obj] = sub


def floor_span(
    boxes: np.ndarray, tree: np.ndarray, wall: np.ndarray, floor: np.ndarray, end: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Two (T,) distances along the wall for a group (``boxes`` (L, 7), ``tree`` (L,), held at
    corner ``end`` (L,) of its room's ``wall`` (T, 7)) and its room's ``floor`` (T, 7), both
    counted as a slide away from that corner: ``past``, how far its corner-side edge stands
    past the floor's edge on that side (negative while it is on the floor), and ``room``, how
    far it can slide before one of its objects passes the floor's far edge (negative when one
    already has); -inf and inf for a room with no such group.

    A group that does not fit beside its neighbour keeps to its floor and overlaps the
    neighbour instead of standing outside the room. A training group whose objects stand on
    the floor always has the room (it stood there, the reach away from its unslid place) and
    is never past the floor, so neither changes such a training room."""
    e = relpos.extent_in_frame(wall[tree], boxes)
    f = relpos.extent_in_frame(wall, floor)
    w = end * e["v"]
    floor_w = end * f["v"][tree]
    past = np.full(len(wall), -np.inf)
    np.maximum.at(past, tree, w + e["hv"] - (floor_w + f["hv"][tree]))
    room = np.full(len(wall), np.inf)
    np.minimum.at(room, tree, w - e["hv"] - (floor_w - f["hv"][tree]))
    return past, room


def slide_decoded(
    boxes: np.ndarray,
    tree: np.ndarray,
    role: np.ndarray,
    group: np.ndarray,
    nodes: tuple[np.ndarray, ...],
    n_trees: int,
    on_floor: bool = False,
) -> None:
    """:func:`slide_groups` for decoded trees (in place): ``boxes``, ``tree``, ``role`` and
    ``group`` of their placed leaves (as in :class:`grains_lite.model.place.PlacedLeaves`),
    ``nodes`` the trees' node arrays (tree, parent, slot, type, (M, 4, 28) vectors)."""
    node_tree, parent, slot, typ, rel = nodes
    is_wall = np.isin(role, (WALL_SLOT, WALL_LEAF))
    walls = np.zeros((n_trees, 4, 7))
    rows = np.flatnonzero(is_wall & (group > 0))
    walls[tree[rows], group[rows] - 1] = boxes[rows]
    ends = np.zeros((n_trees, 4), dtype=np.int64)
    top = np.maximum(parent, 0)
    wall_nodes = np.flatnonzero(
        (parent >= 0) & (typ[top] == NodeType.ROOT) & (typ == NodeType.WALL) & (slot >= 1)
    )
    ends[node_tree[wall_nodes], slot[wall_nodes] - 1] = pair_ends(rel[wall_nodes, 0])
    floors = np.zeros((n_trees, 7))
    floor_rows = np.flatnonzero(role == FLOOR_ROLE)
    floors[tree[floor_rows]] = boxes[floor_rows]
    slide_groups(boxes, tree, group, is_wall, walls, floors, ends, on_floor)


def tree_arrays(root: Node, boxes: np.ndarray) -> tuple[np.ndarray, ...]:
    """What :func:`slide_groups` reads of one room, from its hierarchy and the (L, 7) ``boxes``
    of its leaves (left to right): each leaf's ROOT slot, which leaves are walls, the (1, 4, 7)
    walls by slot, the (1, 7) floor and the (1, 4) corners their groups are held in."""
    children = root.children
    group, is_wall = [], []
    for k, child in enumerate(children):
        for leaf in child.leaves():
            group.append(k)
            is_wall.append(k > 0 and leaf is wall_leaf(child))
    group_a, wall_a = np.asarray(group, dtype=np.int64), np.asarray(is_wall, dtype=bool)
    walls = boxes[wall_a][None]
    floor = boxes[:1]  # the ROOT's first child is the floor, its first leaf
    ends = np.zeros((1, 4), dtype=np.int64)
    for k in range(1, 5):
        if children[k].type == NodeType.WALL:
            ends[0, k - 1] = pair_ends(np.asarray(children[k].relpos, dtype=float))[0]
    return group_a, wall_a, walls, floor, ends


def neighbour_gaps(root: Node) -> None:
    """Training: rewrite (in place) the axis-2 gap of the WALL vectors of walls 2, 3 and 4 of a
    built hierarchy as measured from the reach of the earlier group at their corner.

    The paper's gap of edge pair 1 is ``rmin - tmin`` (at most 0 for a group inside its wall),
    measured from the neighbour ``rmin + reach - tmin``: the gap plus the reach; that of pair 2,
    ``rmax - tmax``, less it. Either way 0 means flush against the neighbour's objects (and
    attached to them: :func:`reattach`).
    """
    boxes = box_array([leaf.box for leaf in root.leaves()])
    group, is_wall, walls, _, ends = tree_arrays(root, boxes)
    objects = ~is_wall
    tree = np.zeros(int(objects.sum()), dtype=np.int64)
    for k in SLOTS:
        reach = corner_reach(boxes[objects], tree, group[objects], walls, ends[:, k - 1], k)[0]
        if reach > 0:
            child = root.children[k]
            rel = np.array(child.relpos, dtype=float)
            rel[0, 2] += -ends[0, k - 1] * reach
            rel[0] = reattach(rel[0])
            child.relpos = rel


def slide_scene(root: Node, scene: Scene, on_floor: bool = False) -> Scene:
    """The reference path's slide: ``scene`` (placed from the decoded hierarchy ``root`` by
    :func:`grains_lite.structure.reconstruct.reconstruct`) with its groups slid as
    :func:`slide_groups` slides a batch."""
    boxes = box_array(scene.objects)
    group, is_wall, walls, floor, ends = tree_arrays(root, boxes)
    tree = np.zeros(len(boxes), dtype=np.int64)
    slide_groups(boxes, tree, group, is_wall, walls, floor, ends, on_floor)
    cats = [o.category for o in scene.objects]
    return Scene(scene.room_type, scene.id, boxes_from_array(cats, boxes))


def reattach(vec: np.ndarray) -> np.ndarray:
    """A 28-D vector whose axis-2 gap changed, with its attachment on axis 2 read again as
    :func:`grains_lite.structure.relpos.encode_many` reads it (aligned and within
    ``ATTACH_TOL``): decoding puts an attached gap at zero, so a stale flag would undo the
    change, and a group flush against its neighbour is attached to it."""
    out = vec.copy()
    att = int(np.argmax(vec[relpos.ATTACH]))
    aligned = int(np.argmax(vec[relpos.ALIGN])) > 0
    on_axis_1 = att in (1, 3)
    on_axis_2 = aligned and abs(vec[2]) < relpos.ATTACH_TOL
    out[relpos.ATTACH] = 0.0
    out[relpos.ATTACH.start + int(relpos.attachment_class(on_axis_1, on_axis_2))] = 1.0
    return out
