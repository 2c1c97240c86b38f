"""Hierarchies: the builder's relations and child orders, dropped objects, the exact round
trip through reconstruction (also for rotated rooms, after argmax, and through JSON), the CLI."""

import json
import math

import numpy as np
import pytest

from grains_lite.cli import main
from grains_lite.scenes.format import Box, Scene, load_scenes, save_scenes
from grains_lite.scenes.synth import generate_scenes
from grains_lite.structure import relpos
from grains_lite.structure.hierarchy import (
    build_hierarchy,
    footprint_distances,
    hierarchy_from_dict,
    hierarchy_to_dict,
    load_trees,
)
from grains_lite.structure.reconstruct import reconstruct, round_trip_errors
from grains_lite.structure.tree import ROOT_CONVENTIONS, Node, NodeType

HALF_PI = 1.570796  # as written in files


def room(objects, lx=4.0, ly=4.0, sid="hand_0"):
    objs = [Box("floor", (0.0, 0.0, -0.05), (lx, ly, 0.1), 0.0)]
    objs.append(Box("wall", (lx / 2 + 0.05, 0.0, 1.3), (0.1, ly, 2.6), 3.141593))  # x = +Lx/2
    objs.append(Box("wall", (0.0, -ly / 2 - 0.05, 1.3), (0.1, lx, 2.6), HALF_PI))  # y = -Ly/2
    objs.append(Box("wall", (0.0, ly / 2 + 0.05, 1.3), (0.1, lx, 2.6), -HALF_PI))  # y = +Ly/2
    objs.append(Box("wall", (-lx / 2 - 0.05, 0.0, 1.3), (0.1, ly, 2.6), 0.0))  # x = -Lx/2
    return Scene("bedroom", sid, objs + list(objects))


def bedroom():
    """Bed with two nightstands and lamps, a wardrobe, a desk with a chair, a floating shelf."""
    return room(
        [
            Box("bed", (-1.0, 0.0, 0.25), (2.0, 1.6, 0.5), 0.0),  # 5
            Box("stand", (-1.8, 1.0, 0.25), (0.4, 0.4, 0.5), 0.0),  # 6
            Box("stand", (-1.8, -1.0, 0.25), (0.4, 0.4, 0.5), 0.0),  # 7
            Box("table_lamp", (-1.8, 1.0, 0.7), (0.2, 0.2, 0.4), 0.0),  # 8
            Box("table_lamp", (-1.8, -1.0, 0.7), (0.2, 0.2, 0.4), 0.0),  # 9
            Box("wardrobe_cabinet", (1.0, 1.7, 1.0), (0.6, 1.2, 2.0), -HALF_PI),  # 10
            Box("desk", (1.7, -1.0, 0.375), (0.6, 1.2, 0.75), 3.141593),  # 11
            Box("chair", (1.05, -1.0, 0.45), (0.5, 0.5, 0.9), 0.0),  # 12
            Box("shelving", (0.5, 0.0, 1.65), (0.3, 0.8, 0.3), 0.0),  # 13: raised, nothing under
            Box("laptop", (0.5, 0.0, 1.85), (0.2, 0.3, 0.1), 0.0),  # 14: on the shelf
        ]
    )


def rotate(scene, angle):
    c, s = math.cos(angle), math.sin(angle)
    return Scene(
        scene.room_type,
        scene.id,
        [
            Box(o.category, (c * o.center[0] - s * o.center[1], s * o.center[0] + c * o.center[1], o.center[2]), o.size, o.yaw + angle)
            for o in scene.objects
        ],
    )  # fmt: skip


def cats(node):
    return [leaf.box.category for leaf in node.leaves()]


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    """Generated scenes of every room type, through a file (so rounded as shipped data is)."""
    out = []
    for k, r in enumerate(("bedroom", "living_room", "kitchen", "office")):
        path = tmp_path_factory.mktemp("data") / f"{r}.jsonl"
        save_scenes(path, generate_scenes(r, 12, seed=100 + k))
        out += load_scenes(path)
    return out


def test_hand_made_bedroom_structure():
    h = build_hierarchy(bedroom(), keep_floating=False)
    root = h.root
    assert root.type == NodeType.ROOT and len(root.children) == 5
    assert root.relpos.shape == (4, 28)
    assert root.children[0].box.category == "floor"
    # wall order: the wall facing +x (x = -Lx/2) first, then anticlockwise
    walls = [c if c.is_leaf else c.children[0] for c in root.children[1:]]
    assert [w.object_index for w in walls] == [4, 2, 1, 3]
    w1, w2, w3, w4 = root.children[1:]
    # bed wall: SURROUND(bed, SUPPORT(stand, lamp) x 2), the +y stand first (angle order)
    assert w1.type == NodeType.WALL and w1.children[0].box.category == "wall"
    surround = w1.children[1]
    assert surround.type == NodeType.SURROUND and surround.relpos.shape == (2, 28)
    assert surround.children[0].object_index == 5
    flank = surround.children[1:]
    assert [f.type for f in flank] == [NodeType.SUPPORT] * 2
    assert [f.children[0].object_index for f in flank] == [6, 7]
    assert [f.children[1].object_index for f in flank] == [8, 9]
    assert w2.is_leaf  # nothing against the wall at y = -Ly/2
    # desk wall: COOC(desk, chair), larger box first; the chair joined its neighbour's cluster
    assert w3.children[1].type == NodeType.COOC and cats(w3.children[1]) == ["desk", "chair"]
    assert w4.children[1].object_index == 10
    assert h.scene_id == "hand_0" and h.room_type == "bedroom"


def test_dropped_objects_are_reported():
    h = build_hierarchy(bedroom(), keep_floating=False)
    assert [(d.object_index, d.category) for d in h.dropped] == [(13, "shelving"), (14, "laptop")]
    assert "supported by nothing" in h.dropped[0].reason
    assert "supporter (object 13" in h.dropped[1].reason
    assert sorted(h.kept) == list(range(13))


def test_floating_objects_stand_on_the_floor():
    """By default a raised object with no supporter is kept, as if on the floor, with what
    it carries; only its height is lost in the round trip."""
    scene = bedroom()
    h = build_hierarchy(scene)
    assert not h.dropped and h.floating == [13] and sorted(h.kept) == list(range(15))
    sup = [n for n in h.root.postorder() if n.type == NodeType.SUPPORT]
    assert any(cats(n) == ["shelving", "laptop"] for n in sup)
    rebuilt = reconstruct(h.root, "bedroom", "x")
    by_index = dict(zip(h.kept, rebuilt.objects, strict=True))
    assert by_index[13].bottom == pytest.approx(0.0)
    assert by_index[14].bottom == pytest.approx(scene.objects[13].size[2])
    assert by_index[13].center[:2] == pytest.approx(scene.objects[13].center[:2], abs=1e-6)


def test_support_needs_overlap_and_contact():
    # a lamp 2 cm above the stand's top is not on it (|gap| > 0.01): dropped
    lifted = room(
        [
            Box("stand", (0, 0, 0.25), (0.4, 0.4, 0.5), 0),
            Box("table_lamp", (0, 0, 0.72), (0.2, 0.2, 0.4), 0),
        ]
    )
    assert [d.object_index for d in build_hierarchy(lifted, False).dropped] == [6]
    # overlapping the stand by only 0.04 m on one axis: not supported either
    edge = room(
        [
            Box("stand", (0, 0, 0.25), (0.4, 0.4, 0.5), 0),
            Box("table_lamp", (0.26, 0, 0.7), (0.2, 0.2, 0.4), 0),
        ]
    )
    assert [d.object_index for d in build_hierarchy(edge, False).dropped] == [6]
    # with enough overlap it is a SUPPORT node, supporter first
    on = room(
        [
            Box("stand", (0, 0, 0.25), (0.4, 0.4, 0.5), 0),
            Box("table_lamp", (0.1, 0, 0.7), (0.2, 0.2, 0.4), 0),
        ]
    )
    h = build_hierarchy(on)
    sup = [n for n in h.root.postorder() if n.type == NodeType.SUPPORT]
    assert not h.dropped and len(sup) == 1 and cats(sup[0]) == ["stand", "table_lamp"]  # fmt: skip


def test_nearest_of_several_supporters():
    # a laptop spanning two desks of different heights within 0.01: the closer top wins
    scene = room(
        [
            Box("desk", (0.0, -0.3, 0.375), (0.6, 0.6, 0.75), 0.0),
            Box("desk", (0.0, 0.3, 0.38), (0.6, 0.6, 0.76), 0.0),
            Box("laptop", (0.0, 0.0, 0.874), (0.3, 0.4, 0.24), 0.0),  # bottom 0.754
        ]
    )
    sup = [n for n in build_hierarchy(scene).root.postorder() if n.type == NodeType.SUPPORT]
    assert len(sup) == 1 and sup[0].children[0].object_index == 5  # top 0.75 vs 0.76


def test_surround_needs_same_label_similar_size_and_distance():
    base = [Box("bed", (-1.0, 0.0, 0.25), (2.0, 1.6, 0.5), 0.0)]
    pair = [
        Box("stand", (-1.8, 1.0, 0.25), (0.4, 0.4, 0.5), 0.0),
        Box("stand", (-1.8, -1.0, 0.25), (0.4, 0.4, 0.5), 0.0),
    ]
    other = [
        Box("stand", (-1.8, 1.0, 0.25), (0.4, 0.4, 0.5), 0.0),
        Box("chair", (-1.8, -1.0, 0.25), (0.4, 0.4, 0.5), 0.0),
    ]
    big = [
        Box("stand", (-1.8, 1.0, 0.25), (0.4, 0.4, 0.5), 0.0),
        Box("stand", (-1.7, -1.1, 0.3), (0.6, 0.6, 0.6), 0.0),
    ]
    far = [
        Box("stand", (-1.8, 1.0, 0.25), (0.4, 0.4, 0.5), 0.0),
        Box("stand", (-1.8, -1.3, 0.25), (0.4, 0.4, 0.5), 0.0),
    ]
    for flankers, expected in ((pair, 1), (other, 0), (big, 0), (far, 1)):
        h = build_hierarchy(room(base + flankers))
        n = sum(1 for x in h.root.postorder() if x.type == NodeType.SURROUND)
        assert n == expected, flankers
    # distances differing by 0.4 > 0.35: no surround
    farther = [
        Box("stand", (-1.8, 1.0, 0.25), (0.4, 0.4, 0.5), 0.0),
        Box("stand", (-1.8, -1.45, 0.25), (0.4, 0.4, 0.5), 0.0),
    ]
    h = build_hierarchy(room(base + farther))
    assert not [x for x in h.root.postorder() if x.type == NodeType.SURROUND]  # fmt: skip


def test_cooc_greedy_closest_first_and_larger_first():
    scene = room(
        [
            Box("desk", (1.7, -1.0, 0.375), (0.6, 1.2, 0.75), 3.141593),
            Box("chair", (1.05, -1.0, 0.45), (0.5, 0.5, 0.9), 0.0),
            Box("chair", (1.05, 0.1, 0.45), (0.5, 0.5, 0.9), 0.0),
        ]
    )
    h = build_hierarchy(scene)
    w = h.root.children[1:]
    cooc = [n for n in h.root.postorder() if n.type == NodeType.COOC]
    assert len(cooc) == 2
    # the desk and the first chair (0.1 apart) merge first; the group then takes the other
    assert [c.object_index for c in cooc[0].children] == [5, 6]
    assert cooc[1].children[0] is cooc[0] and cooc[1].children[1].object_index == 7
    assert any(not c.is_leaf and c.children[1] is cooc[1] for c in w)


def test_deterministic_and_json_round_trip(samples):
    for s in samples[:20]:
        a, b = build_hierarchy(s), build_hierarchy(s)
        da = hierarchy_to_dict(a)
        assert da == hierarchy_to_dict(b)
        back = hierarchy_from_dict(json.loads(json.dumps(da)))
        assert hierarchy_to_dict(back) == da
        # reconstructing from the JSON tree (rounded vectors, no positions) still round-trips
        rebuilt = reconstruct(back.root, s.room_type, s.id)
        for leaf, box in zip(back.root.leaves(), rebuilt.objects, strict=True):
            assert math.dist(box.center, s.objects[leaf.object_index].center) < 1e-4


@pytest.mark.parametrize("convention", ROOT_CONVENTIONS)
def test_round_trip_generated(samples, convention):
    worst = (0.0, 0.0)
    for s in samples:
        h = build_hierarchy(s, convention=convention)
        assert h.convention == convention
        assert not h.dropped
        assert sorted(h.kept) == list(range(len(s.objects)))
        worst = tuple(map(max, worst, round_trip_errors(s, h)))
    assert worst[0] < 1e-4 and worst[1] < 1e-4, worst


def test_round_trip_rotated_rooms(samples):
    rng = np.random.default_rng(0)
    for s in samples[::3]:
        r = rotate(s, float(rng.uniform(-math.pi, math.pi)))
        h = build_hierarchy(r)
        assert h.root.count() == build_hierarchy(s).root.count()
        pos, ang = round_trip_errors(r, h)
        assert pos < 1e-4 and ang < 1e-4


def test_round_trip_after_argmax(samples):
    """One-hot blocks replaced by noisy scores whose argmax is the right class."""
    rng = np.random.default_rng(1)
    for s in samples[::2]:
        h = build_hierarchy(s)
        for n in h.root.postorder():
            if n.is_leaf:
                continue
            noisy = n.relpos.copy()
            for block in (relpos.EDGE_CLASS, relpos.ATTACH, relpos.ALIGN):
                scores = rng.normal(0, 0.3, (len(noisy), block.stop - block.start))
                hot = np.argmax(noisy[:, block], axis=1)
                scores[np.arange(len(noisy)), hot] = scores.max(1) + rng.uniform(
                    0.01, 1, len(noisy)
                )
                noisy[:, block] = scores
            n.relpos = noisy
        pos, ang = round_trip_errors(s, h)
        assert pos < 1e-4 and ang < 1e-4


def test_reconstruct_uses_no_stored_positions():
    h = build_hierarchy(bedroom(), keep_floating=False)
    for leaf in h.root.leaves():  # forget where everything was
        leaf.box = Box(leaf.box.category, (9.0, 9.0, 9.0), leaf.box.size, 1.0)
    for n in h.root.postorder():
        if not n.is_leaf:
            n.box = None
    scene = bedroom()
    rebuilt = reconstruct(h.root, "bedroom", "hand_0")
    for leaf, box in zip(h.root.leaves(), rebuilt.objects, strict=True):
        assert math.dist(box.center, scene.objects[leaf.object_index].center) < 1e-4


def test_reconstruct_accepts_network_garbage():
    rng = np.random.default_rng(2)

    def leaf(cat):
        return Node(NodeType.BOX, box=Box(cat, (0, 0, 0), tuple(rng.uniform(-0.5, 2, 3)), 0.0))

    def node(t, kids):
        return Node(t, kids, relpos=rng.normal(0, 3, (len(kids) - 1, 28)))

    group = node(
        NodeType.SUPPORT, [leaf("desk"), node(NodeType.COOC, [leaf("laptop"), leaf("table_lamp")])]
    )
    root = node(
        NodeType.ROOT,
        [
            leaf("floor"),
            node(NodeType.WALL, [leaf("wall"), group]),
            leaf("wall"),
            leaf("wall"),
            leaf("wall"),
        ],
    )
    root.relpos[0, 0] = np.nan
    scene = reconstruct(root, "bedroom", "sample_0")
    assert len(scene.objects) == 8
    assert all(math.isfinite(v) for b in scene.objects for v in (*b.center, *b.size, b.yaw))
    assert all(min(b.size) > 0 for b in scene.objects)
    bad = Node(NodeType.COOC, [leaf("desk"), leaf("chair")], relpos=np.zeros((2, 28)))
    with pytest.raises(ValueError, match="needs relpos of shape"):
        reconstruct(bad, "bedroom", "sample_1")  # fmt: skip


def test_heights_from_support():
    h = build_hierarchy(bedroom())
    rebuilt = reconstruct(h.root, "bedroom", "x")
    by_index = dict(zip(h.kept, rebuilt.objects, strict=True))
    assert by_index[0].top == pytest.approx(0.0) and by_index[8].bottom == pytest.approx(0.5)
    assert by_index[1].bottom == pytest.approx(0.0) and by_index[5].bottom == pytest.approx(0.0)


def test_footprint_distances():
    boxes = [
        Box("a", (0, 0, 0), (1, 1, 1), 0.0),
        Box("b", (2, 0, 0), (1, 1, 1), 0.0),  # 1 m to the right
        Box("c", (0.5, 0.5, 0), (1, 1, 1), 0.7),  # overlapping a
        Box("d", (2, 2, 0), (1, 1, 1), 0.0),  # corner to corner
    ]
    d = footprint_distances(boxes)
    assert d[0, 1] == pytest.approx(1.0) and d[0, 2] == 0.0
    assert d[0, 3] == pytest.approx(math.sqrt(2)) and np.allclose(d, d.T)


def test_cli_summary(tmp_path, samples, capsys):
    path = tmp_path / "scenes.jsonl"
    save_scenes(path, samples[:10] + [bedroom()])
    trees = tmp_path / "trees.json"
    assert main(["hierarchy", str(path), "--out", str(trees), "--check"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["scenes"] == 11 and summary["objects_dropped"] == 0
    assert summary["objects_floating"] == 1  # the shelf, kept with the laptop on it
    kept = sum(len(s.furniture) for s in samples[:10]) + 10
    assert summary["objects_kept"] == kept
    assert summary["node_types"]["ROOT"] == 11 and summary["node_types"]["SURROUND"] >= 1
    assert summary["max_position_error_m"] == pytest.approx(1.5)  # the shelf's lost height
    assert summary["max_angle_error_rad"] < 1e-4
    loaded = load_trees(trees)
    assert len(loaded) == 11 and "shelving" in cats(loaded[-1].root)
    assert main(["hierarchy", str(tmp_path / "missing.jsonl")]) == 2  # a bad argument


def test_treeplot_highlights_a_subtree():
    import matplotlib

    matplotlib.use("Agg")
    from grains_lite.viz.treeplot import plot_hierarchy, preorder, subtree_objects, tree_layout

    scene = bedroom()
    h = build_hierarchy(scene)
    nodes = preorder(h.root)
    assert nodes[0] is h.root and len(nodes) == sum(h.root.count().values())
    k = next(i for i, n in enumerate(nodes) if n.type == NodeType.SURROUND)
    assert subtree_objects(nodes[k]) == [5, 6, 8, 7, 9]
    pos = tree_layout(h.root)
    assert sorted(pos[id(n)][0] for n in h.root.leaves()) == list(range(len(h.kept)))
    fig = plot_hierarchy(scene, h, highlight=k)
    tree_ax, top_ax = fig.axes[:2]
    red = [p for p in top_ax.patches if p.get_edgecolor()[:3] == (1.0, 0.0, 0.0)]
    assert len(red) == 5 + 1  # the five objects and the dashed group box
    assert "surround" in top_ax.get_title()
    with pytest.raises(ValueError, match="out of range"):
        plot_hierarchy(scene, h, highlight=len(nodes))
