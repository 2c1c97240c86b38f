"""Reference helpers that the lessons' graded exercises are compared with."""

import numpy as np
import pytest

from grains_lite.applications.segmentation import class_frequencies
from grains_lite.evaluation.kernel import WALK_LENGTH, kernel_matrix, walk_kernel_dense
from grains_lite.scenes.synth import generate_scenes


@pytest.fixture(scope="module")
def beds():
    return generate_scenes("bedroom", 6, seed=43)


def test_walk_kernel_dense_default_length_is_the_fast_kernel(beds):
    k = kernel_matrix(beds)
    for i in range(3):
        dense = walk_kernel_dense(beds[i], beds[i + 3])
        assert dense == pytest.approx(k[i, i + 3], abs=1e-9)
        assert walk_kernel_dense(beds[i], beds[i + 3], length=WALK_LENGTH) == dense


def test_walk_kernel_dense_shorter_walks(beds):
    a, b = beds[0], beds[1]
    values = [walk_kernel_dense(a, b, length=p) for p in range(WALK_LENGTH + 1)]
    assert all(0.0 <= v <= 1.0 for v in values)
    assert len(set(np.round(values, 12))) > 1, "the walk length changes the kernel"
    assert walk_kernel_dense(a, a, length=0) == pytest.approx(1.0)


def test_class_frequencies():
    labels = np.array([[0, 0, 3], [3, 3, 1]])
    freq = class_frequencies(labels, 6)
    assert freq.shape == (6,)
    assert np.allclose(freq, [2 / 6, 1 / 6, 0, 3 / 6, 0, 0])
    with pytest.raises(ValueError):
        class_frequencies(np.array([], dtype=int), 3)
