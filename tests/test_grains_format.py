"""The authors' three-file format: the stack machine, the frame change, round trips, bad input."""

from __future__ import annotations

import json
import math
import struct
from argparse import Namespace
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from grains_lite.commands import import_grains
from grains_lite.scenes import synth
from grains_lite.scenes.labels import labels_for
from grains_lite.structure import grains_format as gf
from grains_lite.structure import hierarchy, reconstruct, relpos
from grains_lite.structure.tree import ROOT_CONVENTION, ROOT_CONVENTIONS, Node, NodeType

SCALE = 7.0
BEDROOM = labels_for("bedroom")


# --- a hand-made room in the authors' conventions ---------------------------------------------
#
# Their frame: y up; a box's side axis is cross(front, up). Floor 4 m (front) x 3 m (side).
# Wall 1 behind the floor's front, facing it; walls 2..4 as in their sortWalls_v2.m. Against
# wall 1 a SURROUND: a bed (2.0 x 1.6, facing away from the wall, headboard on it) with a
# stand on each side 0.1 m from the bed, backs on the wall: stand A on the bed's +side (their
# side axis), stand B on its -side. Post-order: floor, wall1, bed, A, B, SURROUND, WALL,
# wall2, wall3, wall4, ROOT.


def gvec(angle, off1, off2, c1, c2, att, align):
    """One 28-D vector in the authors' units (offsets given in metres)."""
    v = np.zeros(28)
    v[0], v[1], v[2] = angle, off1 / SCALE, off2 / SCALE
    v[3 + c1 + 4 * c2] = 1
    v[19 + att] = 1
    v[23 + align] = 1
    return v


HAND_SIZES = [  # (front, up, side), metres
    ("floor", (4.0, 0.1, 3.0)),
    ("wall", (0.1, 2.8, 3.0)),
    ("bed", (2.0, 0.5, 1.6)),
    ("stand", (0.4, 0.5, 0.4)),
    ("stand", (0.4, 0.5, 0.4)),
    ("wall", (0.1, 2.8, 4.0)),
    ("wall", (0.1, 2.8, 3.0)),
    ("wall", (0.1, 2.8, 4.0)),
]
HAND_OPS = [0, 0, 0, 0, 0, 3, 5, 0, 0, 0, 4]
NEXT_WALL = gvec(0.5, 0, 0, 3, 3, 3, 4)  # 270 deg in their frame, front = -their side
HAND_VECS = [  # in the order the stack machine consumes them
    gvec(-1, 0, 0.1, 1, 0, 1, 1),  # SURROUND, 3rd child: bed -> B (rmin - tmax = +0.1)
    gvec(-1, 0, -0.1, 1, 3, 1, 1),  # SURROUND, 2nd child: bed -> A (rmax - tmin = -0.1)
    gvec(-1, 0, -0.2, 3, 1, 1, 1),  # WALL: wall1 -> group (2.0 x 2.6, 0.2 from each side)
    NEXT_WALL,  # ROOT: wall3 -> wall4
    NEXT_WALL,  # ROOT: wall2 -> wall3
    gvec(0.5, -0.1, 0, 1, 3, 2, 4),  # ROOT: WALL group 1 -> wall2
    gvec(-1, 0.1, 0, 1, 1, 2, 1),  # ROOT: floor -> WALL group 1
]
# Relative positions of groups are measured against group boxes (docs/method.md, section 4): the WALL
# node's box is the bounding box of wall 1 and the SURROUND group, 2.1 x 3.0 centred 1.05 m
# behind the floor's centre, whose back face is 0.1 m beyond the floor's edge.


def hand_arrays(rooms: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The hand-made room repeated ``rooms`` times, as the three matrices."""
    boxes = np.zeros((3 + len(BEDROOM), 25))
    for j, (cat, size) in enumerate(HAND_SIZES):
        boxes[:3, j] = np.array(size) / SCALE
        boxes[3 + BEDROOM.index(cat), j] = 1
    ops = np.full((50, 1), -1, dtype=np.int16)
    ops[: len(HAND_OPS), 0] = HAND_OPS
    rel = np.zeros((28, 50))
    rel[:, : len(HAND_VECS)] = np.array(HAND_VECS).T
    return np.tile(boxes, rooms), np.tile(ops, rooms), np.tile(rel, rooms)


def write_set(d: Path, boxes, ops, rel, names=("boxes", "ops", "relposes")) -> dict[str, Path]:
    d.mkdir(parents=True, exist_ok=True)
    paths = {"boxes": d / "boxes.mat", "ops": d / "ops.mat", "relpos": d / "relpos.mat"}
    for (key, p), name, arr in zip(paths.items(), names, (boxes, ops, rel), strict=True):
        scipy.io.savemat(p, {name: arr})
        assert key in gf.VARIABLES
    return paths


def read_raw(paths: dict[str, Path], room="bedroom") -> gf.RawGrains:
    return gf.read_files(paths["boxes"], paths["ops"], paths["relpos"], room)


def parse_all(raw: gf.RawGrains, room="bedroom") -> list[Node]:
    labels = labels_for(room)
    boxes = np.concatenate([gf.sizes_from_grains(raw.boxes[..., :3]), raw.boxes[..., 3:]], 2)
    vecs = gf.relpos_from_grains(raw.relposes)
    return [gf.parse_room(raw.ops[r], boxes[r], vecs[r], labels) for r in range(raw.rooms)]


def ours(angle, off1, off2, c1, c2, att, align):
    v = gvec(angle, off1 * SCALE, off2 * SCALE, c1, c2, att, align)
    return v


def test_hand_made_room_reads_to_the_expected_tree(tmp_path):
    raw = read_raw(write_set(tmp_path, *hand_arrays()))
    (root,) = parse_all(raw)
    assert root.type == NodeType.ROOT
    assert [c.type for c in root.children] == [NodeType.BOX, NodeType.WALL] + [NodeType.BOX] * 3
    assert [leaf.box.category for leaf in root.leaves()] == [c for c, _ in HAND_SIZES]
    # the SURROUND's flankers come in our angle order (anticlockwise): B, then A
    assert [leaf.object_index for leaf in root.leaves()] == [0, 1, 2, 4, 3, 5, 6, 7]
    wall_node = root.children[1]
    surround = wall_node.children[1]
    assert wall_node.children[0].box.category == "wall"
    assert surround.type == NodeType.SURROUND
    assert [c.box.category for c in surround.children] == ["bed", "stand", "stand"]
    # sizes (front, up, side) -> our (front, side, height), in metres
    assert surround.children[0].box.size == pytest.approx((2.0, 1.6, 0.5))
    assert root.children[2].box.size == pytest.approx((0.1, 4.0, 2.8))
    # vectors: consumed last child first, so relpos rows are child 2, child 3, ...; and
    # in our frame axis 2 is reversed (stand A, on their +side, is on our -side).
    assert surround.relpos.shape == (2, 28)
    np.testing.assert_allclose(surround.relpos[0], ours(-1, 0, -0.1, 1, 3, 1, 1), atol=1e-12)
    np.testing.assert_allclose(surround.relpos[1], ours(-1, 0, 0.1, 1, 0, 1, 1), atol=1e-12)
    np.testing.assert_allclose(wall_node.relpos[0], ours(-1, 0, 0.2, 3, 2, 1, 1), atol=1e-12)
    # ROOT chain floor->wall1, wall1->wall2, ...: the next wall is 90 degrees anticlockwise
    assert root.relpos.shape == (4, 28)
    np.testing.assert_allclose(root.relpos[0], ours(-1, 0.1, 0, 1, 2, 2, 1), atol=1e-12)
    np.testing.assert_allclose(root.relpos[1], ours(-0.5, -0.1, 0, 1, 0, 2, 3), atol=1e-12)
    for k in (2, 3):
        np.testing.assert_allclose(root.relpos[k], ours(-0.5, 0, 0, 3, 0, 3, 3), atol=1e-12)


def test_our_encoder_agrees_with_the_converted_vectors():
    """The converted vectors are what our own encoder writes for the room as we expect it."""
    from grains_lite.scenes.format import Box

    bed = Box("bed", (-1.0, 0.0, 0.25), (2.0, 1.6, 0.5), 0.0)
    a = Box("stand", (-1.8, -1.1, 0.25), (0.4, 0.4, 0.5), 0.0)
    b = Box("stand", (-1.8, 1.1, 0.25), (0.4, 0.4, 0.5), 0.0)
    w1 = Box("wall", (-2.05, 0.0, 1.4), (0.1, 3.0, 2.8), 0.0)
    w2 = Box("wall", (0.0, -1.55, 1.4), (0.1, 4.0, 2.8), math.pi / 2)
    w3 = Box("wall", (2.05, 0.0, 1.4), (0.1, 3.0, 2.8), math.pi)
    g1 = Box("group", (-1.05, 0.0, 1.4), (2.1, 3.0, 2.8), 0.0)
    floor = Box("floor", (0.0, 0.0, -0.05), (4.0, 3.0, 0.1), 0.0)
    conv = gf.relpos_from_grains(np.array(HAND_VECS))
    np.testing.assert_allclose(relpos.encode(bed, a), conv[1], atol=1e-9)
    np.testing.assert_allclose(relpos.encode(bed, b), conv[0], atol=1e-9)
    np.testing.assert_allclose(relpos.encode(g1, w2), conv[5], atol=1e-9)
    np.testing.assert_allclose(relpos.encode(w2, w3), conv[4], atol=1e-9)
    # floor -> group 1 ties on axis 2 (both side edges flush): the classes differ, the pose not
    np.testing.assert_allclose(relpos.decode(floor, g1.size, conv[6]), (-1.05, 0.0, 0.0))
    np.testing.assert_allclose(relpos.decode(w1, (2.0, 2.6), conv[2]), (-1.0, 0.0, 0.0))


def their_vector(ref: np.ndarray, tgt: np.ndarray) -> np.ndarray:
    """The authors' gen2dOffset_v2 (no attachment/alignment bits) on our (7,) box rows,
    after mapping our z-up frame to their y-up frame: (x, y, z)_theirs = (x, z, -y)_ours."""

    def frame(yaw):
        front = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
        up = np.array([0.0, 1.0, 0.0])
        return front, up, np.cross(front, up)

    pf, pu, pa = frame(ref[6])
    trans = np.stack([pf, pu, pa])
    cf, cu, ca = frame(tgt[6])
    cent = trans @ (np.array([tgt[0], tgt[2], -tgt[1]]) - np.array([ref[0], ref[2], -ref[1]]))
    nf, na = trans @ cf, trans @ ca
    csize = (tgt[3], tgt[5], tgt[4])
    pts = [
        cent + sf * csize[0] * nf / 2 + sa * csize[2] * na / 2 for sf in (1, -1) for sa in (1, -1)
    ]
    pts = np.array(pts)
    pmin = np.array([-ref[3] / 2, -ref[4] / 2])
    pmax = -pmin
    cmin = np.array([pts[:, 0].min(), pts[:, 2].min()])
    cmax = np.array([pts[:, 0].max(), pts[:, 2].max()])
    v = np.zeros(28)
    cls = []
    for ax in (0, 1):
        d = np.array([pmin[ax] - cmax[ax], pmin[ax] - cmin[ax], pmax[ax] - cmax[ax]])
        d = np.append(d, pmax[ax] - cmin[ax])
        k = int(np.argmin(np.abs(d)))
        cls.append(k)
        v[1 + ax] = d[k]
    v[3 + cls[0] + 4 * cls[1]] = 1
    deg = math.degrees(math.atan2(nf[2], nf[0]))
    v[0] = (deg % 360) / 180 - 1
    return v


def test_frame_mapping_matches_the_authors_encoder():
    """Our encoder and the authors' one (in their frame) agree after the frame change."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        ref = np.r_[rng.uniform(-2, 2, 2), 0.3, rng.uniform(0.3, 2, 2), 0.5, rng.uniform(-4, 4)]
        tgt = np.r_[rng.uniform(-3, 3, 2), 0.3, rng.uniform(0.3, 2, 2), 0.5, rng.uniform(-4, 4)]
        mine = relpos.encode_many(ref[None], tgt[None])[0]
        theirs = gf.relpos_from_grains(their_vector(ref, tgt), scale=1.0)
        assert abs((mine[0] - theirs[0] + 1) % 2 - 1) < 1e-9
        np.testing.assert_allclose(mine[1:19], theirs[1:19], atol=1e-9)


def test_flip_is_an_involution():
    rng = np.random.default_rng(1)
    v = rng.normal(size=(50, 28))
    v[:, 0] = rng.uniform(-1, 1, 50)
    v[0, 0] = -1.0
    np.testing.assert_array_equal(gf.flip_side_axis(gf.flip_side_axis(v)), v)
    back = gf.relpos_from_grains(gf.relpos_to_grains(v, 7.0), 7.0)
    np.testing.assert_allclose(back, v, rtol=1e-15, atol=1e-15)
    assert gf.flip_side_axis(v)[0, 0] == -1.0  # 0 degrees stays -1


def test_hand_made_room_imports_to_the_expected_scene(tmp_path):
    paths = write_set(tmp_path, *hand_arrays())
    res = gf.import_grains(paths["boxes"], paths["ops"], paths["relpos"], "bedroom")
    assert res.summary() == {"rooms_read": 1, "imported": 1, "skipped": 0, "repaired": 0}
    expected = [
        ("floor", (0.0, 0.0, -0.05), (4.0, 3.0, 0.1), 0.0),
        ("wall", (-2.05, 0.0, 1.4), (0.1, 3.0, 2.8), 0.0),
        ("bed", (-1.0, 0.0, 0.25), (2.0, 1.6, 0.5), 0.0),
        ("stand", (-1.8, 1.1, 0.25), (0.4, 0.4, 0.5), 0.0),
        ("stand", (-1.8, -1.1, 0.25), (0.4, 0.4, 0.5), 0.0),
        ("wall", (0.0, -1.55, 1.4), (0.1, 4.0, 2.8), math.pi / 2),
        ("wall", (2.05, 0.0, 1.4), (0.1, 3.0, 2.8), math.pi),
        ("wall", (0.0, 1.55, 1.4), (0.1, 4.0, 2.8), -math.pi / 2),
    ]
    from grains_lite.scenes.format import Box

    got = res.scenes[0].objects
    assert_same_objects([Box(*e) for e in expected], got)
    assert [o.category for o in got] == [e[0] for e in expected]
    assert got[3].center[1] == pytest.approx(1.1) and got[4].center[1] == pytest.approx(-1.1)
    # our builder orders the flankers the same way (the +y stand first)
    h = hierarchy.build_hierarchy(res.scenes[0])
    (sur,) = [n for n in h.root.postorder() if n.type == NodeType.SURROUND]
    ys = [got[c.object_index].center[1] for c in sur.children]
    assert ys == pytest.approx([0.0, 1.1, -1.1])


# --- helpers for comparisons ------------------------------------------------------------------


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def assert_same_objects(want, got, tol=1e-4):
    """Same multiset of boxes within ``tol`` (m and rad), in any order."""
    assert len(want) == len(got), (len(want), len(got))
    free = list(got)
    for w in want:
        for g in free:
            if (
                g.category == w.category
                and np.allclose(g.center, w.center, atol=tol, rtol=0)
                and np.allclose(g.size, w.size, atol=tol, rtol=0)
                and _angle_diff(g.yaw, w.yaw) <= tol
            ):
                free.remove(g)
                break
        else:
            raise AssertionError(f"no match for {w} among {free}")


def assert_same_tree(a: Node, b: Node, atol=1e-9):
    assert a.type == b.type
    assert len(a.children) == len(b.children)
    if a.is_leaf:
        assert a.box.category == b.box.category
        np.testing.assert_allclose(a.box.size, b.box.size, atol=atol, rtol=0)
        return
    np.testing.assert_allclose(np.asarray(a.relpos), np.asarray(b.relpos), atol=atol, rtol=0)
    for x, y in zip(a.children, b.children, strict=True):
        assert_same_tree(x, y, atol)


def assert_same_room_tree(
    a: Node, b: Node, conventions=(ROOT_CONVENTION, ROOT_CONVENTION), exact: bool = False
):
    """Two ROOT trees the same below the ROOT, whose ROOT vectors (read in ``conventions``)
    place the same room: vectors written again from boxes may break ties between equally
    close edge pairs the other way. ``exact`` (the chain, nothing rewritten): the same vectors."""
    if exact:
        assert_same_tree(a, b)
        return
    for x, y in zip(a.children, b.children, strict=True):
        assert_same_tree(x, y)
    ra, rb = (reconstruct.reconstruct(t, "bedroom", "r", convention=c) for t, c in
              zip((a, b), conventions, strict=True))  # fmt: skip
    assert_same_objects(ra.objects, rb.objects)


# --- export then import -----------------------------------------------------------------------


def synth_scenes(room: str, n: int, seed: int):
    return synth.generate_scenes(room, n, seed)


@pytest.mark.parametrize("room", ["bedroom", "living_room", "kitchen", "office"])
def test_export_then_import_is_exact(tmp_path, room):
    export_then_import_is_exact(tmp_path, room)


@pytest.mark.parametrize("convention", ROOT_CONVENTIONS)
def test_export_then_import_under_every_root_convention(tmp_path, convention):
    # the files always hold the authors' chain; our trees keep their own ROOT vectors
    export_then_import_is_exact(tmp_path, "bedroom", convention)


def export_then_import_is_exact(tmp_path, room, convention=ROOT_CONVENTION):
    scenes = synth_scenes(room, 12, seed=3)
    exp = gf.export_grains(scenes, tmp_path, room, convention=convention)
    assert exp.written == [s.id for s in scenes] and not exp.skipped
    ops = scipy.io.loadmat(tmp_path / "ops.mat")["ops"]
    assert ops.dtype == np.int16 and ops.shape == (50, len(scenes))
    assert scipy.io.loadmat(tmp_path / "boxes.mat")["boxes"].shape == (
        3 + len(labels_for(room)),
        25 * len(scenes),
    )
    assert scipy.io.loadmat(tmp_path / "relpos.mat")["relposes"].shape == (28, 50 * len(scenes))
    res = gf.import_grains(
        tmp_path / "boxes.mat",
        tmp_path / "ops.mat",
        tmp_path / "relpos.mat",
        room,
        convention=convention,
    )
    assert res.summary() == {
        "rooms_read": len(scenes),
        "imported": len(scenes),
        "skipped": 0,
        "repaired": 0,
    }
    for s, got, tree in zip(scenes, res.scenes, res.trees, strict=True):
        h = hierarchy.build_hierarchy(s, convention=convention)
        kept = [s.objects[leaf.object_index] for leaf in h.root.leaves()]
        assert_same_objects(kept, got.objects)
        assert_same_room_tree(h.root, tree, (convention, convention), convention == "chain")


def test_export_skips_rooms_too_large(tmp_path):
    from grains_lite.scenes.format import Box

    leaves = [Node(NodeType.BOX, box=Box("bed", (0, 0, 0), (1, 1, 1), 0)) for _ in range(26)]
    root = leaves[0]
    for leaf in leaves[1:]:
        root = Node(NodeType.COOC, children=[root, leaf], relpos=np.zeros((1, 28)))
    with pytest.raises(gf.RoomTooLarge, match="26 leaves"):
        gf.tree_to_columns(root, "bedroom")
    raw = read_raw(write_set(tmp_path / "in", *hand_arrays()))
    (authors,) = parse_all(raw)  # the file's own tree (a ROOT chain)
    (small,) = gf.import_arrays(raw, "bedroom").trees  # ours (our ROOT convention)
    res = gf.export_trees([("big", root), ("small", small)], tmp_path / "out", "bedroom")
    assert res.written == ["small"] and "big" in res.skipped
    back = read_raw({k: tmp_path / "out" / p.name for k, p in write_paths(tmp_path).items()})
    assert back.rooms == 1
    assert_same_room_tree(parse_all(back)[0], authors, ("chain", "chain"))


def write_paths(d: Path) -> dict[str, Path]:
    return {"boxes": d / "boxes.mat", "ops": d / "ops.mat", "relpos": d / "relpos.mat"}


# --- bad input --------------------------------------------------------------------------------


def test_wrong_variable_name(tmp_path):
    paths = write_set(tmp_path, *hand_arrays(), names=("boxes", "ops", "relpos"))
    with pytest.raises(
        gf.GrainsFormatError, match=r"relpos\.mat: no variable 'relposes'.*'relpos'"
    ):
        read_raw(paths)


def test_missing_file(tmp_path):
    paths = write_set(tmp_path, *hand_arrays())
    paths["ops"] = tmp_path / "nope.mat"
    with pytest.raises(gf.GrainsFormatError, match="nope.mat: no such file"):
        read_raw(paths)


@pytest.mark.parametrize(
    "which, cut, match",
    [
        ("boxes", lambda a: a[:, :-1], r"boxes\.mat: variable 'boxes': expected shape"),
        ("ops", lambda a: a[:-1], r"ops\.mat: variable 'ops': expected shape \(50, N\)"),
        ("relpos", lambda a: a[:-1], r"relpos\.mat: variable 'relposes': expected shape"),
        ("relpos", lambda a: a[:, :-50], r"relpos\.mat: variable 'relposes': expected shape"),
    ],
)
def test_wrong_shapes(tmp_path, which, cut, match):
    arrays = dict(zip(("boxes", "ops", "relpos"), hand_arrays(2), strict=True))
    arrays[which] = cut(arrays[which])
    with pytest.raises(gf.GrainsFormatError, match=match):
        read_raw(write_set(tmp_path, arrays["boxes"], arrays["ops"], arrays["relpos"]))


def test_label_count_must_match_the_room_type(tmp_path):
    paths = write_set(tmp_path, *hand_arrays())
    with pytest.raises(gf.GrainsFormatError, match="23 rows = 3 sizes \\+ 20 labels, but office"):
        read_raw(paths, room="office")


def test_matlab_v73_gets_a_clear_error(tmp_path):
    head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 ."
    (tmp_path / "boxes.mat").write_bytes(
        head.ljust(116) + bytes(8) + struct.pack("<H", 0x0200) + b"IM" + bytes(512)
    )
    with pytest.raises(gf.GrainsFormatError, match="v7.3.*-v7"):
        gf.read_mat(tmp_path / "boxes.mat", "boxes")


def test_ops_that_do_not_reduce_are_fatal(tmp_path):
    boxes, ops, rel = hand_arrays(3)
    ops[len(HAND_OPS) - 1, 1] = -1  # room 1 loses its ROOT: five nodes stay on the stack
    ops[0, 2] = 1  # room 2 starts with a SUPPORT on an empty stack
    raw = read_raw(write_set(tmp_path, boxes, ops, rel))
    with pytest.raises(gf.GrainsFormatError) as e:
        gf.import_arrays(raw, "bedroom")
    msg = str(e.value)
    assert "ops.mat: variable 'ops': 2 of 3 room(s) do not reduce to one node" in msg
    assert "room 1: leaves 5 nodes on the stack" in msg
    assert "room 2: ops[0] = 1 needs 2 nodes on the stack, finds 0" in msg


def test_a_bad_room_among_good_ones_is_skipped_and_reported(tmp_path):
    boxes, ops, rel = hand_arrays(6)
    rel[5, 50 * 1 + 2] = np.nan  # room 1: NaN in a vector the ops use
    boxes[3 + BEDROOM.index("sofa"), 25 * 2 + 2] = 1  # room 2: the bed slot is two-hot
    boxes[1, 25 * 3 + 3] = 0.0  # room 3: a stand of zero height: repaired
    ops[6, 4] = 2  # room 4: a CO-OCCURRENCE in place of the WALL node
    boxes[:, 25 * 5 + 8] = boxes[:, 25 * 5 + 7]  # room 5: a filled slot the ops never use
    paths = write_set(tmp_path, boxes, ops, rel)
    res = gf.import_grains(paths["boxes"], paths["ops"], paths["relpos"], "bedroom")
    assert res.rooms == [0, 3]
    assert set(res.skipped) == {1, 2, 4, 5}
    assert "relpos slot 2: non-finite" in res.skipped[1]
    assert "box slot 2: label vector is not one-hot" in res.skipped[2]
    assert "child 2 is neither a wall box nor a WALL node" in res.skipped[4]
    assert "ops use 8 boxes, box slots hold 9" in res.skipped[5]
    assert list(res.repaired) == [3] and "height size 0 m clipped to 0.002 m" in res.repaired[3][0]
    stand = [o for o in res.scenes[1].objects if o.category == "stand"]
    assert sorted(o.size[2] for o in stand) == pytest.approx([0.002, 0.5])


def test_cli_import_summary_and_reports(tmp_path, capsys):
    boxes, ops, rel = hand_arrays(3)
    rel[5, 50 * 1 + 2] = np.nan
    paths = write_set(tmp_path, boxes, ops, rel)
    out, trees = tmp_path / "scenes.jsonl", tmp_path / "trees.json"
    args = Namespace(
        boxes=str(paths["boxes"]), ops=str(paths["ops"]), relpos=str(paths["relpos"]),
        room="bedroom", scale=7.0, out=str(out), trees=str(trees),
    )  # fmt: skip
    assert import_grains.run(args) == 0
    cap = capsys.readouterr()
    last = json.loads(cap.out.strip().splitlines()[-1])
    assert last == {"rooms_read": 3, "imported": 2, "skipped": 1, "repaired": 0}
    assert "room 1: skipped: relpos slot 2: non-finite value" in cap.err
    assert "3 rooms read, 2 imported, 1 skipped, 0 repaired" in cap.err
    from grains_lite.scenes.format import load_scenes

    got = load_scenes(out)
    assert [s.id for s in got] == ["bedroom_grains_000000", "bedroom_grains_000002"]
    loaded = hierarchy.load_trees(trees)
    assert [h.scene_id for h in loaded] == [s.id for s in got]
    (root,) = gf.import_arrays(
        read_raw(write_set(tmp_path / "one", *hand_arrays())), "bedroom"
    ).trees
    assert_same_tree(loaded[0].root, root, atol=1e-6)
    assert loaded[0].root.relpos.shape == (4, 28)


def test_nothing_written_on_a_fatal_error(tmp_path, capsys):
    boxes, ops, rel = hand_arrays(2)
    ops[0, 1] = 4
    paths = write_set(tmp_path, boxes, ops, rel)
    out, trees = tmp_path / "scenes.jsonl", tmp_path / "trees.json"
    out.write_text("old contents\n")
    args = Namespace(
        boxes=str(paths["boxes"]), ops=str(paths["ops"]), relpos=str(paths["relpos"]),
        room="bedroom", scale=7.0, out=str(out), trees=str(trees),
    )  # fmt: skip
    assert import_grains.run(args) == 2
    assert "do not reduce to one node" in capsys.readouterr().err
    assert out.read_text() == "old contents\n"
    assert not trees.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["boxes.mat", "ops.mat", "relpos.mat",
                                                          "scenes.jsonl"]  # fmt: skip
    args.room = "kitchen"  # label count mismatch: also fatal, also nothing written
    assert import_grains.run(args) == 2
    assert "but kitchen has 15 labels" in capsys.readouterr().err
    assert out.read_text() == "old contents\n"


@pytest.mark.parametrize("room", ["bedroom", "office"])
def test_batched_placement_agrees_with_reconstruct(room):
    scenes = synth_scenes(room, 15, seed=11)
    roots = [hierarchy.build_hierarchy(s).root for s in scenes]
    for root in roots:  # the authors' ROOT vectors, whatever our convention
        hierarchy.encode_relpos(root, "chain")
    got = gf.place_many(roots, room, [s.id for s in scenes])
    for root, s, g in zip(roots, scenes, got, strict=True):
        want = reconstruct.reconstruct(root, room, s.id, convention="chain")
        assert [o.category for o in g.objects] == [o.category for o in want.objects]
        for a, b in zip(want.objects, g.objects, strict=True):
            np.testing.assert_allclose([*a.center, *a.size, a.yaw], [*b.center, *b.size, b.yaw],
                                       atol=1e-9)  # fmt: skip


def test_export_is_atomic(tmp_path):
    scenes = synth_scenes("bedroom", 3, seed=5)
    gf.export_grains(scenes[:2], tmp_path, "bedroom")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert sorted(before) == ["boxes.mat", "ops.mat", "relpos.mat"]
    other = synth_scenes("office", 1, seed=5)
    with pytest.raises(ValueError, match="is a office, not a bedroom"):
        gf.export_grains(scenes + other, tmp_path, "bedroom")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    exp = gf.export_grains(scenes, tmp_path, "bedroom")
    assert len(exp.written) == 3 and sorted(p.name for p in tmp_path.iterdir()) == sorted(before)
    assert scipy.io.loadmat(tmp_path / "ops.mat")["ops"].shape == (50, 3)


def test_unknown_op_codes_skip_the_room(tmp_path):
    boxes, ops, rel = hand_arrays(3)
    ops[3, 1] = 9
    ops[len(HAND_OPS) + 1, 2] = 0
    res = gf.import_arrays(read_raw(write_set(tmp_path, boxes, ops, rel)), "bedroom")
    assert res.rooms == [0]
    assert res.skipped == {
        1: "ops[3] = 9: not an op code",
        2: "ops[12] = 0: an op after the -1 padding",
    }
