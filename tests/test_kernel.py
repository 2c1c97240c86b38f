"""The scene graph kernel: symmetric, normalised, exact, and sensitive to changes."""

import dataclasses

import numpy as np
import pytest

from grains_lite.evaluation.kernel import (
    build_walks,
    diversity,
    kernel_matrix,
    nearest,
    scene_kernel,
    walk_kernel_dense,
)
from grains_lite.scenes.format import Scene
from grains_lite.scenes.synth import generate_scenes


@pytest.fixture(scope="module")
def beds():
    return generate_scenes("bedroom", 40, seed=41)


def perturbed(scene: Scene, scale: float = 1.03, dx: float = 0.01) -> Scene:
    """Every piece of furniture a little wider and deeper (same height) and a little moved."""
    objs = []
    for o in scene.objects:
        if o.category in ("floor", "wall"):
            objs.append(o)
        else:
            size = (o.size[0] * scale, o.size[1] * scale, o.size[2])
            objs.append(dataclasses.replace(o, size=size, center=(o.center[0] + dx, *o.center[1:])))
    return Scene(scene.room_type, scene.id + "_p", objs)


def test_symmetric_and_normalised(beds):
    k = kernel_matrix(beds)
    assert k.shape == (40, 40)
    assert np.allclose(k, k.T, atol=1e-12)
    assert np.allclose(np.diag(k), 1.0)
    assert k.min() >= 0 and k.max() <= 1
    cross = kernel_matrix(beds[:10], beds[10:])
    assert np.allclose(cross, k[:10, 10:], atol=1e-12)


def test_matches_product_graph_recursion(beds):
    k = kernel_matrix(beds[:6], beds[6:12])
    dense = np.array([[walk_kernel_dense(a, b) for b in beds[6:12]] for a in beds[:6]])
    assert np.allclose(k, dense, atol=1e-9)


def test_perturbed_copy_is_closer_than_other_scenes(beds):
    for s in beds[:10]:
        near = scene_kernel(s, perturbed(s))
        others = [scene_kernel(s, t) for t in beds[20:30]]
        assert near > 0.8
        assert near > max(others)


def test_relations_matter(beds):
    s = next(s for s in beds if any(o.category == "table_lamp" for o in s.furniture))
    lifted = Scene(
        s.room_type,
        s.id,
        [
            dataclasses.replace(o, center=(o.center[0], o.center[1], o.center[2] + 0.5))
            if o.category == "table_lamp"
            else o
            for o in s.objects
        ],
    )  # the lamp no longer rests on its stand: the support edges disappear
    assert scene_kernel(s, lifted) < 0.999


def test_nearest_finds_copies(beds):
    train = beds[:30]
    gen = [perturbed(beds[3], 1.0, 0.0), perturbed(beds[7], 1.0, 0.0), beds[35]]
    nn = nearest(gen, train)
    assert list(nn.train_index[:2]) == [3, 7]
    assert nn.train_similarity[:2] == pytest.approx([1.0, 1.0])
    summary = nn.summary()
    assert summary["near_duplicates_of_train"] == pytest.approx(2 / 3)
    sub = nearest(gen, train, max_train=10, seed=1)
    assert len(sub.train_subset) == 10 and set(sub.train_index) <= set(sub.train_subset)


def test_diversity_is_the_summary_figure(beds):
    gen = [beds[2], perturbed(beds[2], 1.0, 0.0), beds[9], beds[20]]
    nn = nearest(gen, beds[30:40])
    assert diversity(gen) == pytest.approx(nn.summary()["diversity_mean"])
    assert list(nn.gen_index[:2]) == [1, 0]  # a copy is its original's nearest other scene
    assert diversity(gen) < diversity([beds[2], beds[9], beds[20]])  # a copy adds none
    with pytest.raises(ValueError):
        diversity(beds[:1])


def test_walk_set_counts(beds):
    ws = build_walks(beds[:5])
    assert len(ws) == 5
    assert (ws.self_k > 0).all()
    assert list(ws.n_nodes) == [len(s.furniture) for s in beds[:5]]
