"""Hierarchy-guided editing: random edits keep scenes valid, deletes remove what they say,
replacements leave the rest in place, the ranking is deterministic (grains_lite.applications.editing)."""

from __future__ import annotations

import copy
import json
import math
import random

import numpy as np
import pytest

from grains_lite.applications import editing as E
from grains_lite.evaluation.metrics import RAISED, overlapping, wall_gap
from grains_lite.lesson import DATA
from grains_lite.scenes.format import Box, load_scenes
from grains_lite.scenes.geometry import inside_room, penetration, supporter_of
from grains_lite.scenes.labels import FLOOR, ROOM_TYPES, WALL
from grains_lite.structure.hierarchy import build_hierarchy, hierarchy_to_dict
from grains_lite.structure.reconstruct import reconstruct
from grains_lite.structure.tree import Node, NodeType

PER_ROOM = 12


def _first_scenes(room: str, n: int):
    lines = (DATA / room / "test.jsonl").read_text().splitlines()[:n]
    path = f"/tmp/grains_editing_{room}_{n}.jsonl"
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return load_scenes(path)


@pytest.fixture(scope="module")
def starts() -> dict[str, list[E.Edit]]:
    """Per room type, prepared trees of the first shipped test scenes."""
    out = {}
    for room in ROOM_TYPES:
        out[room] = [
            E.prepare(build_hierarchy(s).root, room, s.id) for s in _first_scenes(room, PER_ROOM)
        ]
    return out


def assert_valid(scene) -> None:
    """Validity checked with the geometry and metrics predicates directly."""
    cats = [o.category for o in scene.objects]
    assert cats.count(FLOOR) == 1 and cats.count(WALL) == 4, cats
    assert wall_gap(scene) <= 0.05
    assert inside_room(scene, tol=0.01).all(), scene.id
    assert not overlapping(scene), scene.id
    for b in scene.furniture:
        if b.bottom > RAISED:
            assert supporter_of(scene, b) is not None, f"{b.category} floats in {scene.id}"
        else:
            assert abs(b.bottom) < 1e-6, f"{b.category} bottom {b.bottom}"


def tree_json(root: Node) -> str:
    from grains_lite.structure.hierarchy import Hierarchy

    return json.dumps(hierarchy_to_dict(Hierarchy(root)), sort_keys=True)


def same_boxes(a: list[Box], b: list[Box], tol: float = 1e-4) -> bool:
    if len(a) != len(b):
        return False
    for p, q in zip(a, b, strict=True):
        if p.category != q.category or math.dist(p.center, q.center) > tol:
            return False
        if abs(math.remainder(p.yaw - q.yaw, 2 * math.pi)) > tol:
            return False
    return True


def random_edit(rng: random.Random, cur: E.Edit, donors: list[Node], room: str) -> E.Edit:
    path = rng.choice([p for _, p in E.choices(cur.root)])
    op = rng.choice(["delete", "move", "move", "replace"])
    if op == "delete":
        return E.delete(cur.root, path, room)
    if op == "move":
        return E.move(cur.root, path, rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), room)
    cands = E.rank_candidates(cur.root, path, donors, k=4)
    return E.replace_best(cur.root, path, cands, room)[0]


def test_random_edits_keep_scenes_valid(starts):
    rng = random.Random(0)
    done = refused = 0
    for room, prepared in starts.items():
        donors = [e.root for e in prepared[-4:]]
        for start in prepared[:-4]:
            assert_valid(start.scene)
            cur = start
            for _ in range(10):
                if not E.choices(cur.root):
                    break
                before = tree_json(cur.root)
                try:
                    new = random_edit(rng, cur, donors, room)
                except E.EditError:
                    refused += 1
                    continue
                assert tree_json(cur.root) == before, "the edit changed its input tree"
                assert_valid(new.scene)
                rebuilt = reconstruct(new.root, room, new.scene.id)
                assert same_boxes(rebuilt.objects, new.scene.objects, 1e-9)
                done += 1
                cur = new
    print(f"{done} random edits, all valid; {refused} refused")
    assert done >= 250 and refused < done / 4


def _labels(scene) -> list[str]:
    return sorted(o.category for o in scene.objects)


def test_delete_removes_exactly_the_subtree(starts):
    for room, prepared in starts.items():
        for start in prepared[:4]:
            n = len(start.scene.objects)
            for path, node in E.nodes(start.root):
                if not E.editable(start.root, path):
                    continue
                parent = E.get(start.root, path[:-1])
                gone = parent if parent.type == NodeType.SUPPORT and path[-1] == 0 else node
                out = E.delete(start.root, path, room)
                assert len(out.scene.objects) == n - len(gone.leaves())
                removed = list(_labels(start.scene))
                for leaf in gone.leaves():
                    removed.remove(leaf.box.category)
                assert _labels(out.scene) == sorted(removed)
                assert_valid(out.scene)


def test_floor_walls_protected_and_wall_group_clears_the_wall(starts):
    start = starts["bedroom"][0]
    for path in [(), (0,)] + [(i, 0) for i in range(1, 5)]:
        with pytest.raises(E.EditError):
            E.delete(start.root, path, "bedroom")
        with pytest.raises(E.EditError):
            E.move(start.root, path, 0.1, 0.0, "bedroom")
    walls = [i for i, c in enumerate(start.root.children) if c.type == NodeType.WALL]
    assert walls
    i = walls[0]
    group = start.root.children[i].children[1]
    out = E.delete(start.root, (i, 1), "bedroom")
    assert out.root.children[i].type == NodeType.BOX
    assert out.root.children[i].box.category == WALL
    assert len(out.scene.objects) == len(start.scene.objects) - len(group.leaves())
    same = E.delete(start.root, (i,), "bedroom")  # the WALL node: clears the wall too
    assert tree_json(same.root) == tree_json(out.root)


def _outside(root: Node, path: tuple) -> tuple[list[int], int]:
    """Leaf numbers before the subtree at ``path`` and the number after it."""
    ids = {id(n) for n in E.get(root, path).postorder()}
    leaves = root.leaves()
    first = next(i for i, leaf in enumerate(leaves) if id(leaf) in ids)
    inside = sum(id(leaf) in ids for leaf in leaves)
    return list(range(first)), len(leaves) - first - inside


def test_replace_keeps_the_rest_in_place(starts):
    checked = 0
    for room, prepared in starts.items():
        donors = [e.root for e in prepared[-3:]]
        for start in prepared[:5]:
            for _, path in E.choices(start.root):
                parent = E.get(start.root, path[:-1])
                if parent.type == NodeType.SUPPORT and path[-1] == 0:
                    continue  # what a new supporter carries stands on its top: heights change
                cands = E.rank_candidates(start.root, path, donors, k=3)
                try:
                    out, cand = E.replace_best(start.root, path, cands, room)
                except E.EditError:
                    continue
                before, after = _outside(start.root, path)
                new_before, new_after = _outside(out.root, path)
                assert len(new_before) == len(before) and new_after == after
                old, new = start.scene.objects, out.scene.objects
                assert same_boxes(old[: len(before)], new[: len(before)])
                assert same_boxes(old[len(old) - after :], new[len(new) - after :])
                got = sorted(leaf.box.category for leaf in E.get(out.root, path).leaves())
                assert got == sorted(leaf.box.category for leaf in cand.node.leaves())
                checked += 1
    assert checked >= 40


def test_move_translates_the_subtree_only_and_clips(starts):
    start = starts["bedroom"][1]
    for _, path in E.choices(start.root):
        try:
            out = E.move(start.root, path, 20.0, 0.0, "bedroom")  # far through a wall: clipped
        except E.EditError:
            continue
        break
    else:
        pytest.fail("no node can move along +x")
    assert "clipped" in out.note
    assert_valid(out.scene)
    ids = {id(n) for n in E.get(start.root, path).postorder()}
    inside = [id(leaf) in ids for leaf in start.root.leaves()]
    shift = None
    for moved, a, b in zip(inside, start.scene.objects, out.scene.objects, strict=True):
        d = np.subtract(b.center, a.center)
        if moved:
            shift = d if shift is None else shift
            assert np.allclose(d, shift, atol=1e-6) and abs(d[1]) < 1e-6
        else:
            assert np.allclose(d, 0, atol=1e-4)
    assert shift is not None and 0 < shift[0] < 20.0
    floor_level = [
        i
        for i, o in enumerate(out.scene.objects)
        if o.category not in ("floor", "wall", "rug") and o.bottom <= RAISED
    ]
    depth = penetration([out.scene.objects[i] for i in floor_level])
    for a, b in np.argwhere(depth > 1e-3):
        assert inside[floor_level[a]] == inside[floor_level[b]], "the move went into a neighbour"


def test_move_refused_when_it_cannot_move_at_all(starts):
    for start in starts["bedroom"]:
        for _, path in E.choices(start.root):
            try:
                out = E.move(start.root, path, 20.0, 0.0, "bedroom")
            except E.EditError as e:
                assert "cannot move" in str(e)
                continue
            with pytest.raises(E.EditError, match="cannot move"):
                E.move(out.root, path, 20.0, 0.0, "bedroom")
            return
    pytest.fail("no movable node")


def test_ranking_is_deterministic_and_identical_context_first(starts):
    prepared = starts["living_room"]
    start = prepared[0]
    path = max((p for _, p in E.choices(start.root)), key=len)
    twin = copy.deepcopy(start.root)  # same siblings, another node in the selected slot
    parent = E.get(twin, path[:-1])
    parent.children[path[-1]] = Node(
        NodeType.BOX, box=Box("plant", (0.0, 0.0, 0.0), (0.3, 0.3, 0.8), 0.0)
    )
    donors = [e.root for e in prepared[1:6]]
    donors.insert(2, twin)
    first = E.rank_candidates(start.root, path, donors, k=10)
    second = E.rank_candidates(start.root, path, donors, k=10)
    assert [(c.donor, c.path, c.distance) for c in first] == [
        (c.donor, c.path, c.distance) for c in second
    ]
    assert first[0].donor == 2 and first[0].path == path
    assert first[0].distance == 0 and first[0].similarity == 1.0
    assert [c.distance for c in first] == sorted(c.distance for c in first)


def test_replace_refuses_a_donor_too_large_and_best_takes_the_next(starts):
    start = starts["bedroom"][2]
    path = E.choices(start.root)[0][1]
    huge = Node(NodeType.BOX, box=Box("wardrobe_cabinet", (0.0, 0.0, 0.0), (9.0, 9.0, 2.0), 0.0))
    with pytest.raises(E.EditError, match="invalid"):
        E.replace(start.root, path, huge, "bedroom")
    donors = [huge, *(e.root for e in starts["bedroom"][3:6])]
    cands = E.rank_candidates(start.root, path, donors, k=40)
    big = E.Candidate(0, (), huge, 0.0, 1.0, "huge")
    out, used = E.replace_best(start.root, path, [big, *cands], "bedroom")
    assert used is not big and "skipped" in out.note
    assert_valid(out.scene)
    with pytest.raises(E.EditError, match="floor or a wall"):
        E.replace(start.root, path, start.root.children[1], "bedroom")


def test_surround_loses_a_flanker_and_becomes_a_cooc(starts):
    found = [
        (start, room, path)
        for room, prepared in starts.items()
        for start in prepared
        for path, node in E.nodes(start.root)
        if node.type == NodeType.SURROUND
    ]
    assert found, "no surround among the shipped test scenes"
    for start, room, path in found[:5]:
        for slot in (0, 2):
            out = E.delete(start.root, (*path, slot), room)
            node = E.get(out.root, path)
            assert node.type == NodeType.COOC and len(node.children) == 2
            d = [math.sqrt(sum(v * v for v in c.box.size)) for c in node.children]
            assert d[0] >= d[1] - 1e-9, "the larger child first"
            assert len(out.scene.objects) == len(start.scene.objects) - len(
                E.get(start.root, (*path, slot)).leaves()
            )
            assert_valid(out.scene)


CHECKPOINT = DATA / "checkpoints" / "bedroom.pt"


def test_random_edits_on_generated_rooms():
    from grains_lite.model.sample import load_model, sample_scenes

    model = load_model(CHECKPOINT)
    scenes, trees, _ = sample_scenes(model, 40, seed=3, with_report=True)
    rooms = []
    for s, t in zip(scenes, trees, strict=True):
        try:
            rooms.append(E.prepare(t, "bedroom", s.id, snap=True))
        except E.EditError:
            continue
    rooms = [e for e in rooms if E.choices(e.root)]
    assert len(rooms) >= 3, (
        f"only {len(rooms)} of 40 generated rooms are valid with something to edit"
    )
    rng = random.Random(1)
    donors = [e.root for e in rooms[:3]]
    done = 0
    for start in rooms[3:]:
        cur = start
        for _ in range(5):
            if not E.choices(cur.root):
                break
            try:
                cur = random_edit(rng, cur, donors, "bedroom")
            except E.EditError:
                continue
            assert_valid(cur.scene)
            done += 1
    print(f"{done} random edits on {len(rooms) - 3} generated rooms, all valid")
