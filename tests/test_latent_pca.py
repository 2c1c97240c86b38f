"""LatentPCA (grains_lite.model.sample): the directions of lesson 06's latent sliders, and the
plan widget (grains_lite.viz.render.TopDownImage) that draws their rooms."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from grains_lite.lesson import DATA
from grains_lite.model.sample import (
    LatentPCA,
    decode_latent,
    encode_scene,
    encode_scenes,
    latent,
    load_model,
    pc_id,
)
from grains_lite.scenes.format import load_scenes

torch.set_num_threads(1)
CKPT = DATA / "checkpoints" / "bedroom.pt"


@pytest.fixture(scope="module")
def model():
    if not CKPT.exists():
        pytest.skip("no shipped bedroom checkpoint")
    return load_model(CKPT)


@pytest.fixture(scope="module")
def rooms():
    return load_scenes(DATA / "bedroom" / "train.jsonl")[:80]


@pytest.fixture(scope="module")
def pca(model, rooms):
    return LatentPCA.fit(model, rooms)


def test_batched_codes_are_the_recursive_ones(model, rooms):
    mu = encode_scenes(model, rooms[:5])
    for row, room in zip(mu, rooms[:5], strict=True):
        assert np.allclose(row, encode_scene(model, room).numpy(), atol=1e-4)


def test_directions_are_orthonormal_and_sorted(pca, model):
    k = len(pca.std)
    assert pca.components.shape == (k, model.cfg.root_code)
    assert np.allclose(pca.components @ pca.components.T, np.eye(k), atol=1e-8)
    assert np.all(np.diff(pca.std) <= 1e-12) and np.isclose(pca.explained.sum(), 1.0)


def test_std_is_the_spread_of_the_codes_along_each_direction(pca, model, rooms):
    mu = encode_scenes(model, rooms)
    proj = (mu - pca.centre) @ pca.components[:3].T
    assert np.allclose(proj.std(0, ddof=1), pca.std[:3], rtol=1e-6)


def test_code_at_and_split_are_inverse(pca, model):
    assert torch.allclose(pca.code_at([0.0] * 4), torch.as_tensor(pca.centre, dtype=torch.float32))
    step = pca.code_at([1.0]) - pca.code_at([0.0])
    assert np.isclose(float(step.norm()), pca.std[0], rtol=1e-5)
    z = latent(model, 1, seed=3)[0]
    values, base = pca.split(z, 6)
    assert np.allclose(pca.code_at(values, base).numpy(), z.numpy(), atol=1e-5)
    assert np.allclose(pca.split(base, 6)[0], 0.0, atol=1e-6)  # the base has nothing left there


def test_room_at_decodes_the_code(pca, model):
    values = [0.5, -1.0, 0.0, 0.25]
    room = pca.room_at(values)
    assert room.id == pc_id(values) == "pc 0.50 -1.00 0.00 0.25"
    assert room.objects == decode_latent(model, pca.code_at(values)).objects
    assert pca.room_at([2.0]).objects != pca.room_at([0.0]).objects


def test_top_down_image_swaps_its_png(pca):
    pytest.importorskip("ipywidgets")
    from grains_lite.viz.render import TopDownImage

    plan = TopDownImage(pca.room_at([0.0]), size=(300, 260), legend=False)
    first = plan.widget.value
    assert first[:8] == b"\x89PNG\r\n\x1a\n"
    plan.update(pca.room_at([2.0]))
    assert plan.widget.value != first and plan.scene.id == "pc 2.00"
