"""Group counts from the rooms' hierarchies (grains_lite.structure.groups) and the one support
relation they share with the builder (grains_lite.scenes.geometry)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from grains_lite.lesson import DATA
from grains_lite.scenes import geometry
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.scenes.synth import generate_scenes
from grains_lite.structure import groups, hierarchy_reference
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.tree import NodeType


def as_furniture_indices(scene) -> list[int]:
    return [i for i, o in enumerate(scene.objects) if o.category not in (FLOOR, WALL)]


@pytest.fixture(scope="module")
def rooms():
    shipped = load_scenes(DATA / "bedroom" / "train.jsonl")[:150]
    return shipped + generate_scenes("office", 60, 3, messy=True)


def test_the_support_relation_is_one_for_builder_and_statistics(rooms):
    for s in rooms:
        furniture = as_furniture_indices(s)
        fast = geometry.find_supporters(s.objects, furniture)
        assert fast == hierarchy_reference.find_supporters(s.objects, furniture), s.id
        for up, low in fast.items():
            assert geometry.supports(s.objects[low], s.objects[up])
            assert geometry.supporter_of(s, s.objects[up]) is not None


def test_overlap_lengths_of_a_turned_lamp():
    stand = np.array([0.0, 0.0, 0.3, 0.5, 0.5, 0.6, 0.0])
    lamp = np.array([0.2, 0.0, 0.8, 0.2, 0.2, 0.4, np.pi / 4])
    half = 0.2 * np.sqrt(2) / 2  # the turned footprint's half extent
    want = [0.25 - (0.2 - half), 2 * half]
    np.testing.assert_allclose(geometry.overlap_lengths(stand, lamp), want, atol=1e-12)


def test_group_counts_are_the_hierarchies_nodes(rooms):
    stats = groups.scene_stats(rooms)
    types = Counter(n.type for s in rooms for n in build_hierarchy(s).root.postorder())
    n = len(rooms)
    assert stats["nodes_per_room"]["support"] == pytest.approx(types[NodeType.SUPPORT] / n)
    assert stats["nodes_per_room"]["surround"] == pytest.approx(types[NodeType.SURROUND] / n)
    assert stats["nodes_per_room"]["wall"] == pytest.approx(types[NodeType.WALL] / n)
    assert sum(stats["support"].values()) == types[NodeType.SUPPORT]
    assert "bed / stand / stand" in stats["surround"]
    assert "stand / table_lamp" in stats["support"]


def test_a_support_group_names_its_supporter_and_what_it_carries(rooms):
    for s in rooms[:40]:
        held = {}
        for up, low in geometry.find_supporters(s.objects, as_furniture_indices(s)).items():
            held.setdefault(low, []).append(s.objects[up].category)
        direct = sorted(f"{s.objects[k].category} / {'+'.join(sorted(v))}" for k, v in held.items())
        got = sorted(groups.support_nodes(s))
        assert [g.split(" / ")[0] for g in got] == [d.split(" / ")[0] for d in direct], s.id


def test_the_moved_statistics_say_where_they_went():
    with pytest.raises(ImportError, match="moved to grains_lite.structure.groups.compare"):
        from grains_lite.scenes.stats import compare  # noqa: F401
