"""Colliding pairs by their lowest common ancestor (grains_lite/evaluation/collision_pairs.py)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from grains_lite.evaluation.collision_pairs import (
    VECTOR_KINDS,
    WALL_PAIR_KINDS,
    colliding_pairs,
    lowest_common_ancestor,
    object_leaves,
    only_in_corners,
    pairs_by_node,
    root_pair_kinds,
    root_pair_walls,
    vector_kind,
    within_group_kinds,
    within_group_pairs,
)
from grains_lite.lesson import DATA
from grains_lite.model.sample import load_model, sample_scenes
from grains_lite.scenes.format import Box, load_scenes
from grains_lite.scenes.geometry import overlapping_pairs
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure import relpos
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.reconstruct import reconstruct

ROOM = "bedroom"


def _sampled(n: int = 60):
    model = load_model(DATA / "checkpoints" / f"{ROOM}.pt")
    _, trees, _ = sample_scenes(model, n, seed=5, with_report=True)
    return trees


def test_lowest_common_ancestor_walks_up_from_both_leaves():
    tree = _sampled(1)[0]
    leaves = tree.leaves()
    assert lowest_common_ancestor(tree, leaves[0], leaves[0]) is leaves[0]
    assert lowest_common_ancestor(tree, tree, leaves[-1]) is tree
    for child in tree.children:
        below = child.leaves()
        if len(below) > 1:  # two leaves of one child of the root never meet at the root
            assert lowest_common_ancestor(tree, below[0], below[-1]) is not tree
    # two leaves under two different children of the root meet at the root
    a, b = tree.children[0].leaves()[0], tree.children[-1].leaves()[0]
    assert lowest_common_ancestor(tree, a, b) is tree


def test_every_overlapping_pair_is_counted_once_with_its_labels():
    trees = _sampled()
    total = 0
    for tree in trees:
        scene = reconstruct(tree, ROOM, "pairs")
        pairs = colliding_pairs(tree, ROOM)
        expected = overlapping_pairs(scene)
        assert len(pairs) == len(expected)
        for (node, a, b, i, j), pair in zip(pairs, expected, strict=True):
            assert (i, j) == pair
            assert (a, b) == tuple(
                sorted((scene.furniture[i].category, scene.furniture[j].category))
            )
            assert node in ("ROOT", "COOC", "SUPPORT", "SURROUND", "WALL")
            assert FLOOR not in (a, b) and WALL not in (a, b)
        total += len(pairs)
    counts = pairs_by_node(trees, ROOM)
    assert sum(counts.values()) == total > 0  # the shipped model's samples do collide
    assert counts["ROOT"] > 0


def test_a_sampled_room_with_its_walls_snapped_has_the_same_objects():
    model = load_model(DATA / "checkpoints" / f"{ROOM}.pt")
    scenes, trees, _ = sample_scenes(model, 40, seed=5, with_report=True)
    for scene, tree in zip(scenes, trees, strict=True):
        own = colliding_pairs(tree, ROOM, scene)
        assert [(p.i, p.j) for p in own] == overlapping_pairs(scene)
    snapped = pairs_by_node(trees, ROOM, scenes)
    assert sum(snapped.values()) == sum(len(overlapping_pairs(s)) for s in scenes)
    fewer = dataclasses.replace(scenes[0], objects=scenes[0].objects[:-1])  # one object short
    with pytest.raises(ValueError, match="object leaves but"):
        colliding_pairs(trees[0], ROOM, fewer)


def test_pairs_at_the_root_are_told_by_the_walls_of_their_groups():
    model = load_model(DATA / "checkpoints" / f"{ROOM}.pt")
    scenes, trees, _ = sample_scenes(model, 60, seed=5, with_report=True)
    kinds = root_pair_kinds(trees, ROOM, scenes)
    assert sum(kinds.values()) == pairs_by_node(trees, ROOM, scenes)["ROOT"] > 0
    assert set(kinds) <= set(WALL_PAIR_KINDS) and kinds["neighbouring walls"] > 0
    # the ROOT's children after the floor are its walls in order around the room: the walls of
    # neighbouring children meet at a corner, those of children two apart face each other
    for room in load_scenes(DATA / ROOM / "train.jsonl")[:50]:
        root = build_hierarchy(room).root
        fc = room.floor.center
        turns = []
        for c in root.children[1:]:
            w = next(n.box for n in c.leaves() if n.box.category == WALL)
            turns.append(math.atan2(w.center[1] - fc[1], w.center[0] - fc[0]))
        steps = [abs(relpos.wrap_pi(turns[(k + 1) % 4] - turns[k])) for k in range(4)]
        assert steps == pytest.approx([math.pi / 2] * 4, abs=0.3), room.id
    # a pair built by hand: an object of the first wall's group moved onto one of the third's
    for tree in trees:
        first, third = tree.children[1].leaves(), tree.children[3].leaves()
        a = next((n for n in first if n.box.category not in (FLOOR, WALL)), None)
        b = next((n for n in third if n.box.category not in (FLOOR, WALL)), None)
        if a is not None and b is not None and a.box.bottom <= 0.01 and b.box.bottom <= 0.01:
            break
    else:
        pytest.skip("no room with objects against its first and third walls")
    moved = reconstruct(tree, ROOM, "pairs")
    leaves = object_leaves(tree)
    i, j = leaves.index(a), leaves.index(b)
    objects = list(moved.furniture)
    objects[i] = dataclasses.replace(objects[i], center=list(objects[j].center))
    moved = dataclasses.replace(moved, objects=[moved.floor, *moved.walls, *objects])
    assert "opposite walls" in root_pair_walls(tree, ROOM, moved)
    assert not only_in_corners(tree, ROOM, moved)
    # rooms that collide only in corners are those whose every pair is on neighbouring walls
    for tree, scene in zip(trees, scenes, strict=True):
        kinds = root_pair_walls(tree, ROOM, scene)
        corners = kinds.count("neighbouring walls")
        expected = corners > 0 and corners == len(colliding_pairs(tree, ROOM, scene))
        assert only_in_corners(tree, ROOM, scene) == expected
    assert any(only_in_corners(t, ROOM, s) for t, s in zip(trees, scenes, strict=True))
    assert not any(
        only_in_corners(t, ROOM, s)
        for t, s in zip(trees, scenes, strict=True)
        if not colliding_pairs(t, ROOM, s)
    )


def test_what_a_vector_says_of_its_two_boxes():
    bed = Box("bed", (0.0, 0.0, 0.3), (2.0, 1.6, 0.6), 0.0)

    def kind(x: float, y: float) -> str:
        return vector_kind(relpos.encode(bed, Box("stand", (x, y, 0.3), (0.5, 0.4, 0.6), 0.0)))

    assert kind(0.0, 1.5) == "separating"  # beside the bed, 0.5 m clear
    assert kind(0.0, 1.0) == "separating"  # touching (attached on axis 2)
    assert kind(0.3, 0.0) == "overlapping pairs"  # on the bed: aligned edges on both axes
    vec = relpos.encode(bed, Box("stand", (0.0, 1.5, 0.3), (0.5, 0.4, 0.6), 0.0))
    vec[2] = -vec[2]  # the same edge pair with a gap of the other sign: back into the bed
    assert vector_kind(vec) == "gap against pair"
    inside = relpos.decode(bed, (0.5, 0.4), vec)
    stand = Box("stand", (inside[0], inside[1], 0.3), (0.5, 0.4, 0.6), inside[2])
    assert abs(stand.center[1]) < 0.8  # it does land inside the bed's side range


def test_a_vector_that_separates_two_children_leaves_them_no_collision():
    trees = _sampled()
    kinds = within_group_kinds(trees, ROOM)
    assert set(kinds) <= set(VECTOR_KINDS)
    for g in (g for t in trees for g in within_group_pairs(t, ROOM)):
        assert g.pair.node != "ROOT"
        assert g.vector is None or vector_kind(g.vector) == g.kind
    assert kinds["separating"] == 0  # disjoint boxes, disjoint contents
    within = sum(1 for t in trees for p in colliding_pairs(t, ROOM) if p.node != "ROOT")
    assert sum(kinds.values()) == within > 0
    assert kinds["gap against pair"] > 0
