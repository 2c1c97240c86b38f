"""Points from scene meshes, patches, the small PointNet, its training and its metrics."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from grains_lite.applications.segmentation import (
    PatchSet,
    PointNetSeg,
    make_patches,
    predict,
    sample_scene_points,
    scene_patches,
    seg_classes,
    segmentation_metrics,
    train_pointnet,
)
from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.labels import FLOOR, WALL

LX, LY, H = 4.0, 3.0, 2.8


def _room(objects: list[Box]) -> Scene:
    walls = [
        Box(WALL, (-LX / 2 - 0.05, 0.0, H / 2), (0.1, LY, H), 0.0),
        Box(WALL, (LX / 2 + 0.05, 0.0, H / 2), (0.1, LY, H), np.pi),
        Box(WALL, (0.0, -LY / 2 - 0.05, H / 2), (0.1, LX, H), np.pi / 2),
        Box(WALL, (0.0, LY / 2 + 0.05, H / 2), (0.1, LX, H), -np.pi / 2),
    ]
    floor = Box(FLOOR, (0.0, 0.0, -0.05), (LX, LY, 0.1), 0.0)
    return Scene("bedroom", "bedroom_0_000000", [floor, *walls, *objects])


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """Tiny tensors: one thread avoids waiting on a busy second core."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def scene() -> Scene:
    bed = Box("bed", (-1.05, -0.4, 0.4), (1.9, 1.6, 0.8), 0.0)
    wardrobe = Box("wardrobe_cabinet", (1.6, 1.0, 1.0), (0.5, 1.0, 2.0), np.pi)
    return _room([bed, wardrobe])


def test_classes_drop_walls_keep_floor():
    classes = seg_classes("bedroom")
    assert WALL not in classes and FLOOR in classes and len(classes) == 19


def test_points_labels_follow_the_objects(scene):
    classes = seg_classes("bedroom")
    pts, lab = sample_scene_points(scene, 3000, seed=0)
    assert pts.shape == (3000, 3) and pts.dtype == np.float32 and lab.shape == (3000,)
    assert set(np.unique(lab)) <= {classes.index(c) for c in ("floor", "bed", "wardrobe_cabinet")}
    floor = lab == classes.index(FLOOR)
    assert floor.any() and np.allclose(pts[floor, 2], 0.0, atol=1e-5)  # top face only
    assert np.all(np.abs(pts[:, 0]) <= LX / 2 + 1e-5) and np.all(np.abs(pts[:, 1]) <= LY / 2 + 1e-5)
    for name, box in (("bed", scene.objects[5]), ("wardrobe_cabinet", scene.objects[6])):
        p = pts[lab == classes.index(name)]
        assert len(p) > 0
        c, half = np.array(box.center), np.array(box.size) / 2  # yaw 0 or pi: same extents
        assert np.all(np.abs(p - c) <= half + 1e-4), name


def test_same_seed_same_points(scene):
    a = sample_scene_points(scene, 500, seed=3)
    b = sample_scene_points(scene, 500, seed=3)
    c = sample_scene_points(scene, 500, seed=4)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    x1, y1 = scene_patches(scene, seed=7, grid=2, points=64)
    x2, y2 = scene_patches(scene, seed=7, grid=2, points=64)
    assert np.array_equal(x1, x2) and np.array_equal(y1, y2)


def test_patches_are_normalised_cells(scene):
    xyz, lab = scene_patches(scene, seed=0, grid=2, points=128)
    assert xyz.shape == (4, 128, 3) and lab.shape == (4, 128)
    # each cell is LX/2 x LY/2, the points centred on it
    assert np.all(np.abs(xyz[..., 0]) <= LX / 4 + 1e-4)
    assert np.all(np.abs(xyz[..., 1]) <= LY / 4 + 1e-4)
    assert xyz[..., 2].min() >= -1e-5
    bed = seg_classes("bedroom").index("bed")
    # the bed lies in the -x half: cells 0 and 1 (row-major from the (-x, -y) corner)
    assert (lab[:2] == bed).any() and not (lab[2:] == bed).any()
    ps = make_patches([scene, scene], seed=0, grid=2, points=32)
    assert ps.points.shape == (8, 32, 3) and len(ps.scene_ids) == 8
    assert len(ps + ps.subset(np.arange(4))) == 12


def test_pointnet_shapes_and_permutation():
    torch.manual_seed(0)
    net = PointNetSeg(19).eval()
    x = torch.randn(3, 50, 3)
    out = net(x)
    assert out.shape == (3, 50, 19)
    perm = torch.randperm(50)
    assert torch.allclose(net(x[:, perm]), out[:, perm], atol=1e-5)


def test_training_lowers_the_loss(scene):
    ps = make_patches([scene] * 2, seed=1, grid=2, points=48)
    torch.manual_seed(0)
    net = PointNetSeg(len(ps.classes))
    before = _loss(net, ps)
    losses = train_pointnet(net, ps, epochs=8, seed=0, batch_size=4, lr=1e-2, progress=False)
    assert len(losses) == 8 and losses[-1] < losses[0]
    assert _loss(net, ps) < before
    pred = predict(net, ps.points)
    assert pred.shape == ps.labels.shape
    r = segmentation_metrics(pred, ps.labels, len(ps.classes))
    assert 0.0 <= r["accuracy"] <= 1.0 and 0.0 <= r["miou"] <= 1.0


def _loss(net: PointNetSeg, ps: PatchSet) -> float:
    net.eval()
    with torch.no_grad():
        logits = net(torch.from_numpy(ps.points))
        return float(
            torch.nn.functional.cross_entropy(
                logits.reshape(-1, net.n_classes), torch.from_numpy(ps.labels).reshape(-1)
            )
        )


def test_metrics_on_a_hand_made_example():
    true = np.array([0, 0, 0, 1, 1, 2])
    pred = np.array([0, 0, 1, 1, 1, 1])
    r = segmentation_metrics(pred, true, n_classes=4)
    assert r["accuracy"] == pytest.approx(4 / 6)
    # IoU: class 0 = 2/3, class 1 = 2/4, class 2 = 0/1, class 3 absent (left out)
    assert r["iou"][:3] == pytest.approx([2 / 3, 0.5, 0.0])
    assert np.isnan(r["iou"][3])
    assert r["miou"] == pytest.approx((2 / 3 + 0.5 + 0.0) / 3)
    perfect = segmentation_metrics(true, true, n_classes=4)
    assert perfect["accuracy"] == 1.0 and perfect["miou"] == 1.0
    with pytest.raises(ValueError):
        segmentation_metrics(pred[:3], true, n_classes=4)


def test_unknown_category_names_the_scene():
    bad = _room([Box("kitchen_cabinet", (0.0, 0.0, 0.4), (0.6, 0.8, 0.8), 0.0)])
    with pytest.raises(KeyError, match="bedroom_0_000000"):
        sample_scene_points(bad, 100, seed=0)
