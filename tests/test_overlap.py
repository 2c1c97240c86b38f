"""Sampled rooms placed in torch and their penalties (grains_lite.model.overlap)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from model_helpers import ROOM, tiny_config

from grains_lite.lesson import DATA
from grains_lite.model.batched import grow_trees, sample_batch
from grains_lite.model.network import GrainsVAE
from grains_lite.model.overlap import (
    HUBER,
    check_layout_config,
    place_grown,
    room_penalties,
    same_room_pairs,
)
from grains_lite.model.place import place_samples
from grains_lite.model.sample import latent, load_model

torch.set_num_threads(1)


def _sorted(boxes: np.ndarray, tree: np.ndarray) -> np.ndarray:
    order = np.lexsort((np.round(boxes[:, 1], 4), np.round(boxes[:, 0], 4), tree))
    return boxes[order]


@pytest.mark.parametrize("source", ["shipped", "untrained"])
def test_float32_placement_of_grown_trees_is_the_float64_placement_of_samples(source):
    if source == "shipped":
        model = load_model(DATA / "checkpoints" / "bedroom.pt")
    else:
        torch.manual_seed(2)
        model = GrainsVAE(tiny_config(), ROOM).eval()
    z = latent(model, 120, seed=4)
    numpy_side = place_samples(model, sample_batch(model, z))
    with torch.no_grad():
        torch_side = place_grown(model, grow_trees(model, z))
    got = torch_side["boxes"].double().numpy()
    assert sorted(torch_side["tree"]) == sorted(numpy_side.tree)
    a, b = _sorted(numpy_side.boxes, numpy_side.tree), _sorted(got, torch_side["tree"])
    diff = np.abs(a - b)
    diff[:, 6] = np.abs(np.remainder(a[:, 6] - b[:, 6] + np.pi, 2 * np.pi) - np.pi)
    assert diff.max() < 1e-4  # float32 against float64


def test_same_room_pairs():
    rows = np.array([10, 11, 12, 13, 14])
    tree = np.array([1, 0, 1, 1, 0])
    i, j = same_room_pairs(rows, tree)
    assert sorted(zip(i.tolist(), j.tolist(), strict=True)) == [
        (10, 12), (10, 13), (11, 14), (12, 13)
    ]  # fmt: skip
    assert [len(x) for x in same_room_pairs(rows[:1], tree[:1])] == [0, 0]


def _placed(boxes: list[list[float]], roles: list[int], labels: list[int]) -> dict:
    arr = torch.tensor(boxes, dtype=torch.float64, requires_grad=True)
    return {
        "boxes": arr,
        "tree": np.zeros(len(boxes), dtype=np.int64),
        "role": np.array(roles),
        "label": np.array(labels),
        "floor_standing": np.ones(len(boxes), dtype=bool),
    }


def test_the_penalty_is_the_cost_of_overlap_depths_and_outside_distances():
    model = GrainsVAE(tiny_config(), ROOM)
    from grains_lite.model.roles import FLOOR_ROLE, OBJECT

    bed, stand = model.labels.index("bed"), model.labels.index("stand")
    floor = [0, 0, -0.05, 4.0, 3.0, 0.1, 0.0]
    a = [-1.0, 0.0, 0.25, 2.0, 1.6, 0.5, 0.0]  # x in [-2, 0]
    b = [0.1, 0.0, 0.25, 0.6, 0.4, 0.5, 0.0]  # x in [-0.2, 0.4]: 0.2 deep on x, 0.4 on y
    c = [1.9, 1.4, 0.25, 0.4, 0.4, 0.5, 0.0]  # x to 2.1 (0.1 out), y to 1.6 (0.1 out)
    placed = _placed([floor, a, b, c], [FLOOR_ROLE, OBJECT, OBJECT, OBJECT],
                     [model.floor_label, bed, stand, stand])  # fmt: skip
    loss = room_penalties(model, placed, 1).sum()
    assert loss.item() == pytest.approx(HUBER * (2 * 0.2 - HUBER) + 0.1**2 + 0.1**2)  # 0.2 > HUBER
    loss.backward()
    g = placed["boxes"].grad
    assert g[2, 0] < 0 < g[1, 0]  # descending moves the stand to +x, the bed to -x
    assert g[3, 0] > 0 and g[3, 1] > 0  # and the third stand back into the room
    assert torch.all(g[:, 3:6] == 0)  # sizes are held fixed
    assert torch.all(g[0] == 0)  # so is the floor


def test_torch_placement_needs_the_shipped_structure():
    check_layout_config(GrainsVAE(tiny_config(), ROOM))
    with pytest.raises(ValueError, match="walls"):
        check_layout_config(GrainsVAE(tiny_config(root_convention="chain"), ROOM))


def test_soft_reading_tends_to_argmax_and_reaches_the_edge_classes():
    model = load_model(DATA / "checkpoints" / "bedroom.pt")
    z = latent(model, 60, seed=5)
    with torch.no_grad():
        g = grow_trees(model, z)
        hard = place_grown(model, g)["boxes"]
        sharp = place_grown(model, g, soft=1e4)["boxes"]
    assert (hard - sharp).abs().max() < 1e-3
    grads = {}
    for soft in (0.0, 10.0):
        g = grow_trees(model, z)
        g.rel.retain_grad()
        room_penalties(model, place_grown(model, g, soft), 60).sum().backward()
        grads[soft] = g.rel.grad[..., 3:23].abs().sum()  # edge classes and attachments
    assert grads[0.0] == 0 and grads[10.0] > 0
