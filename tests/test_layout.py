"""2-D layout to 3-D scene: rectangles, overlap as support, uniform leaves, decoding, scores."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from model_helpers import ROOM, tiny_config

from grains_lite.applications.layout import (
    Rect,
    as_rects,
    encode_layout,
    evaluate_layouts,
    footprints_of,
    iou_matrix,
    layout_from_scene,
    layout_hierarchy,
    layout_to_scenes,
    match,
    matched_iou,
    nearest_size_labels,
    plot_layout,
    plot_over,
    rect_iou,
    room_scene,
    uniform_leaf,
)
from grains_lite.model.network import GrainsVAE
from grains_lite.scenes.format import check_scene_dict, load_scenes
from grains_lite.structure.tree import NodeType

torch.set_num_threads(1)
DATA = Path(__file__).resolve().parent.parent / "data_samples"
HEIGHT = 0.9  # a fixed neutral height keeps these tests from reading the training set
ROOM_SIZE = (5.0, 4.0)
# a bed against the left wall, a nightstand beside it with a lamp on it, a desk
RECTS = [(-1.4, 0.0, 2.0, 1.6, 0.0), (-2.2, 1.2, 0.5, 0.5, 0.0), (-2.2, 1.2, 0.2, 0.2, 0.0),
         (1.5, -1.6, 1.4, 0.7, math.pi / 2)]  # fmt: skip


@pytest.fixture(scope="module")
def model() -> GrainsVAE:
    torch.manual_seed(3)
    return GrainsVAE(tiny_config(), ROOM).eval()


@pytest.fixture(scope="module")
def scenes():
    return load_scenes(DATA / ROOM / "test.jsonl")[:6]


def _support_pairs(root):
    """(first child's leaf size, second child's leaf size) of every SUPPORT node."""
    out = []
    for n in root.postorder():
        if n.type == NodeType.SUPPORT:
            a, b = n.children
            while not b.is_leaf:
                b = b.children[0]
            out.append((a.box.size[:2], b.box.size[:2]))
    return out


def test_bad_rectangles_are_named():
    with pytest.raises(ValueError, match=r"rects\[1\]\.width"):
        as_rects([(0, 0, 1, 1), (0, 0, -1, 1)])
    with pytest.raises(ValueError, match=r"rects\[0\]"):
        as_rects([(0, 0, 1)])
    with pytest.raises(ValueError, match=r"rects\[0\]\.y"):
        as_rects([(0, float("nan"), 1, 1)])


def test_uniform_labels(model):
    root = layout_hierarchy(room_scene(ROOM, *ROOM_SIZE), as_rects(RECTS), HEIGHT)
    objs = model.object_labels()
    leaves = root.leaves()
    assert len(leaves) == 5 + len(RECTS)
    for leaf in leaves:
        v = uniform_leaf(model, leaf)
        assert v.shape == (3 + len(model.labels),)
        if leaf.box.category in ("floor", "wall"):
            assert v[3:].sum() == 1 and v[3 + model.labels.index(leaf.box.category)] == 1
        else:
            assert np.allclose(v[3 + np.asarray(objs)], 1 / len(objs))
            assert v[3 + model.floor_label] == 0 and v[3 + model.wall_label] == 0
            assert v[2] == HEIGHT


def test_overlap_becomes_support():
    room = room_scene(ROOM, *ROOM_SIZE)
    root = layout_hierarchy(room, as_rects(RECTS), HEIGHT)
    pairs = _support_pairs(root)
    # lamp on nightstand; the bed and the desk overlap nothing
    assert len(pairs) == 1
    assert np.allclose(pairs[0][0], (0.5, 0.5)) and np.allclose(pairs[0][1], (0.2, 0.2))
    # a stack of three: each on the next larger one, the larger one first
    stack = [(0, 0, 0.3, 0.3), (0, 0, 1.2, 1.0), (0.1, 0, 0.6, 0.6)]
    pairs = _support_pairs(layout_hierarchy(room, as_rects(stack), HEIGHT))
    assert sorted((tuple(a), tuple(b)) for a, b in pairs) == [
        ((0.6, 0.6), (0.3, 0.3)),
        ((1.2, 1.0), (0.6, 0.6)),
    ]
    # overlapping by less than 5 cm: side by side, no support
    near = [(0, 0, 1.0, 1.0), (0.99, 0, 1.0, 1.0)]
    assert _support_pairs(layout_hierarchy(room, as_rects(near), HEIGHT)) == []


def test_shapes_and_valid_scenes(model):
    mu, logvar = encode_layout(model, ROOM_SIZE, RECTS, HEIGHT)
    assert mu.shape == logvar.shape == (model.cfg.root_code,)
    out = layout_to_scenes(model, ROOM_SIZE, RECTS, n_samples=3, seed=0, height=HEIGHT)
    assert len(out) == 4
    objects = set(model.labels) - {"floor", "wall"}
    for s in out:
        assert check_scene_dict(s.to_dict(), ROOM) == []
        assert len(s.walls) == 4 and all(o.category in objects for o in s.furniture)


def test_same_seed_same_scenes(model):
    def run(seed, temperature=1.0):
        out = layout_to_scenes(model, ROOM_SIZE, RECTS, 3, seed, temperature, height=HEIGHT)
        return [[o.to_dict() for o in s.objects] for s in out]

    a, b, c = run(1), run(1), run(2)
    assert a == b and a[1:] != c[1:]
    assert a[0] == c[0]  # the scene from mu does not depend on the seed
    cold = run(1, 0.0)  # temperature 0: every sample is the mean
    assert all(s == cold[0] for s in cold[1:]) and cold[0] == a[0]


def test_iou():
    a = Rect(0, 0, 1, 1)
    assert rect_iou(a, a) == pytest.approx(1.0)
    assert rect_iou(a, Rect(0.5, 0, 1, 1)) == pytest.approx(0.5 / 1.5)
    assert rect_iou(a, Rect(3, 0, 1, 1)) == 0.0
    # a square turned by 45 degrees inside the same square: octagon area 2 (sqrt2 - 1)
    oct_area = 2 * (math.sqrt(2) - 1)
    assert rect_iou(a, Rect(0, 0, 1, 1, math.pi / 4)) == pytest.approx(oct_area / (2 - oct_area))
    # width along the rectangle's own x axis: turned by 90 degrees it swaps the extents
    assert rect_iou(Rect(0, 0, 2, 1, math.pi / 2), Rect(0, 0, 1, 2)) == pytest.approx(1.0)


def test_matched_iou_of_a_layout_with_itself_is_one(scenes):
    for s in scenes:
        rects = layout_from_scene(s).rects
        assert matched_iou(rects, rects) == pytest.approx(1.0)
        shuffled = rects[::-1]
        pairs, _ = match(rects, shuffled)
        assert sorted(j for _, j in pairs) == list(range(len(rects)))
        assert all(rects[i] == shuffled[j] for i, j in pairs)
        # missing and extra objects count as 0
        assert matched_iou(rects, rects[:-1]) == pytest.approx((len(rects) - 1) / len(rects))
        assert matched_iou(rects[:-1], rects) == pytest.approx((len(rects) - 1) / len(rects))
    assert matched_iou([], []) == 1.0 and matched_iou([Rect(0, 0, 1, 1)], []) == 0.0


def test_layout_from_scene_hides_labels(scenes):
    s = scenes[0]
    lay = layout_from_scene(s)
    assert [o.category for o in lay.room.objects] == ["floor"] + ["wall"] * 4
    assert len(lay.rects) == len(lay.labels) == len(s.furniture)
    assert lay.labels == [o.category for o in s.furniture]


def test_metrics_are_within_bounds(model, scenes):
    kw = dict(n=4, seed=0, n_samples=2, height=HEIGHT, size_baseline=False)
    r = evaluate_layouts(model, scenes, **kw)
    assert r["scenes"] == 4
    for block in ("mu", "samples", "labels_shown"):
        for key in ("mean_iou", "label_accuracy", "label_recovery_all", "floor_iou"):
            assert 0.0 <= r[block][key] <= 1.0, (block, key)
        assert r[block]["label_recovery_all"] <= r[block]["label_accuracy"]
        assert sum(n for _, n in r[block]["per_label"].values()) == r[block]["matched_pairs"]
    assert 0.0 < r["majority_label_accuracy"] <= 1.0
    assert r == evaluate_layouts(model, scenes, **kw)


def test_nearest_size_baseline(scenes):
    lay = layout_from_scene(scenes[0])
    guess = nearest_size_labels(ROOM, lay.rects)
    assert len(guess) == len(lay.rects) and nearest_size_labels(ROOM, []) == []
    assert nearest_size_labels(ROOM, [Rect(0, 0, 2.2, 1.8)]) == ["bed"]


def test_iou_matrix_equals_pairwise_iou():
    rng = np.random.default_rng(0)
    a = [
        Rect(*rng.uniform(-1, 1, 2), *rng.uniform(0.1, 1.5, 2), rng.uniform(-3, 3))
        for _ in range(8)
    ]
    b = [
        Rect(*rng.uniform(-1, 1, 2), *rng.uniform(0.1, 1.5, 2), rng.uniform(-3, 3))
        for _ in range(6)
    ]
    m = iou_matrix(a, b)
    assert m.shape == (8, 6) and (m > 0).any() and (m == 0).any()
    assert np.allclose(m, [[rect_iou(r, s) for s in b] for r in a])


def test_pictures_show_inputs_over_outputs(model, scenes):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lay = layout_from_scene(scenes[0])
    out = layout_to_scenes(model, lay.room, lay.rects, n_samples=0, height=HEIGHT)[0]
    fig, (a, b) = plt.subplots(1, 2)
    plot_layout(lay.room, lay.rects, ax=a)
    plot_over(out, lay.rects, ax=b, title="mu")
    iou = matched_iou(lay.rects, footprints_of(out)[0])
    assert b.get_title() == f"mu  IoU {iou:.2f}"
    dashed = [p for p in b.patches if p.get_linestyle() == "--"]
    assert len(dashed) == len(lay.rects)
    x0, x1 = b.get_xlim()
    assert x0 <= min(r.x for r in lay.rects) and x1 >= max(r.x for r in lay.rects)
    plt.close(fig)
