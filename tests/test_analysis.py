"""The paper's analyses: co-occurrence similarity and relative-position distributions."""

import dataclasses
import math

import numpy as np
import pytest

from grains_lite.evaluation.analysis import (
    compare_relative_positions,
    cooccurrence_similarity,
    energy_distance,
    histogram_tv,
    plot_cooccurrence,
    plot_relative_positions,
    relative_positions,
)
from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.synth import generate_scenes


@pytest.fixture(scope="module")
def beds():
    return generate_scenes("bedroom", 120, seed=31)


def without(scenes, category):
    """The scenes with every object of ``category`` removed."""
    return [
        Scene(s.room_type, s.id, [o for o in s.objects if o.category != category]) for s in scenes
    ]


def test_cooccurrence_of_a_set_with_itself_is_one(beds):
    co = cooccurrence_similarity(beds, beds)
    assert co.mean_similarity == pytest.approx(1.0)
    assert np.allclose(co.similarity, 1.0)
    assert co.n_pairs > 10
    assert set(co.summary()) >= {"mean_similarity", "frequent_pairs", "worst_pairs"}


def test_cooccurrence_drops_when_a_label_is_missing(beds):
    co = cooccurrence_similarity(beds, without(beds, "stand"))
    assert co.mean_similarity < 0.99
    i = co.labels.index("stand")
    j = co.labels.index("bed")
    assert co.p_gen[i, j] == 0 and co.p_train[i, j] > 0.2
    assert co.similarity[i, j] == pytest.approx(1 - co.p_train[i, j])


def test_relative_position_in_reference_frame():
    bed = Box("bed", (1.0, 2.0, 0.4), (2.0, 1.6, 0.8), math.pi / 2)  # faces +y
    stand = Box("stand", (2.0, 2.5, 0.25), (0.4, 0.4, 0.5), math.pi / 2)
    far_bed = Box("bed", (-3.0, -3.0, 0.4), (2.0, 1.6, 0.8), 0.0)
    s = Scene("bedroom", "t", [far_bed, bed, stand])
    pts, sizes = relative_positions([s], "stand", "bed")
    # offset (1.0, 0.5) in world; bed front = +y, side = -x
    assert pts == pytest.approx(np.array([[0.5, -1.0]]))
    assert sizes == pytest.approx(np.array([[2.0, 1.6]]))


def test_distances_zero_for_same_and_large_for_shifted(beds):
    pts, _ = relative_positions(beds, "stand", "bed")
    assert len(pts) > 20
    assert energy_distance(pts, pts) == pytest.approx(0, abs=1e-9)
    assert histogram_tv(pts, pts) == pytest.approx(0, abs=1e-12)
    moved = pts + np.array([1.5, 0.0])
    assert energy_distance(pts, moved) > 0.5
    assert histogram_tv(pts, moved) > 0.5
    assert math.isnan(energy_distance(pts, np.zeros((0, 2))))


def test_compare_detects_displaced_stands(beds):
    def displace(s):
        objs = [
            dataclasses.replace(o, center=(o.center[0] + 1.0, o.center[1] + 1.0, o.center[2]))
            if o.category == "stand"
            else o
            for o in s.objects
        ]
        return Scene(s.room_type, s.id, objs)

    same = compare_relative_positions(beds, beds)
    moved = compare_relative_positions(beds, [displace(s) for s in beds])
    key = "stand_in_bed"
    assert same[key]["energy_distance_m"] == pytest.approx(0, abs=1e-9)
    assert moved[key]["energy_distance_m"] > 0.3
    assert set(same) == {"stand_in_bed", "chair_in_desk"}


def test_figures(beds):
    import matplotlib.pyplot as plt

    fig = plot_cooccurrence(cooccurrence_similarity(beds, beds[:60]))
    assert len(fig.axes) >= 3
    fig2 = plot_relative_positions(beds, beds[:60], "stand", "bed")
    assert len(fig2.axes) == 2
    plt.close("all")
