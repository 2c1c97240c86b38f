"""Scene completion (grains_lite.applications.completion, ``grains-lite complete``).

Fixed objects kept exactly, in rooms of any floor pose; the count constraints; the matching
energy; pinned objects in the collision clean-up; the same seed giving the same bytes; and every
bad partial room refused in one line with nothing written.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from grains_lite.applications import completion as C
from grains_lite.cli import main
from grains_lite.model.batched import grow_trees
from grains_lite.model.collisions import resolve_scene
from grains_lite.model.overlap import place_grown
from grains_lite.model.prior import draw
from grains_lite.model.roles import OBJECT
from grains_lite.model.sample import load_model
from grains_lite.scenes.format import (
    Box,
    Scene,
    check_scene_dict,
    load_scenes,
    save_scenes,
    scene_from_dict,
)
from grains_lite.scenes.geometry import inside_room, overlapping_pairs
from grains_lite.scenes.labels import FLOOR, WALL

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parent.parent
CKPT = ROOT / "data_samples/checkpoints/bedroom.pt"
POOL = 64  # a small pool keeps the tests quick
STEPS = 10


@pytest.fixture(scope="module")
def model():
    return load_model(CKPT)


@pytest.fixture(scope="module")
def test_rooms():
    return load_scenes(ROOT / "data_samples/bedroom/test.jsonl")[:40]


def partial_of(scene: Scene, labels=("bed", "wardrobe_cabinet")) -> Scene:
    room = [o for o in scene.objects if o.category in (FLOOR, WALL)]
    keep = [o for o in scene.furniture if o.category in labels]
    return Scene(scene.room_type, scene.id, room + keep)


def turned(scene: Scene, shift=(1.5, -0.7)) -> Scene:
    """The whole room turned a quarter turn about the origin and shifted, as a file holds it (a
    floor away from the origin; on the file's grid the coordinates stay exact)."""
    out = []
    for o in scene.objects:
        x, y, z = o.center
        out.append(Box(o.category, (-y + shift[0], x + shift[1], z), o.size, o.yaw + math.pi / 2))
    return scene_from_dict(json.loads(Scene(scene.room_type, scene.id, out).to_json()))


def lines(scene: Scene) -> set[str]:
    return {json.dumps(o.to_dict()) for o in scene.objects}


def assert_completes(partial: Scene, rooms: list[Scene]) -> None:
    """Every room valid, with the partial room's floor, walls and fixed objects exactly, and its
    floor-standing objects clear of the fixed ones and inside the floor."""
    want = lines(partial)
    fixed = {json.dumps(o.to_dict()) for o in partial.furniture}
    for r in rooms:
        assert check_scene_dict(r.to_dict(), "bedroom") == []
        assert want <= lines(r), "a fixed object, the floor or a wall changed"
        assert len(r.furniture) > len(partial.furniture), "nothing was added"
        assert inside_room(r, tol=C.INSIDE_TOL).all()
        for i, j in overlapping_pairs(r):
            a, b = (json.dumps(r.furniture[k].to_dict()) in fixed for k in (i, j))
            assert not (a or b), "a generated object overlaps a fixed one"


def test_fixed_objects_kept_exactly(model, test_rooms):
    for scene in test_rooms[:3]:
        partial = partial_of(scene)
        res = C.complete(model, partial, k=3, seed=1, steps=STEPS, pool=POOL)
        assert len(res.rooms) == 3
        assert_completes(partial, res.rooms)
        assert len({r.to_json() for r in res.rooms}) == 3, "the K rooms should differ"


def test_any_floor_pose(model, test_rooms):
    """A room turned and shifted completes to the same rooms, turned and shifted (to rounding),
    with its own floor, walls and fixed boxes exactly."""
    partial = partial_of(test_rooms[0])
    a = C.complete(model, partial, k=2, seed=3, steps=STEPS, pool=POOL).rooms
    moved = turned(partial)
    b = C.complete(model, moved, k=2, seed=3, steps=STEPS, pool=POOL).rooms
    assert_completes(moved, b)
    for ra, rb in zip(a, b, strict=True):
        want = turned(ra)
        assert [o.category for o in want.objects] == [o.category for o in rb.objects]
        ca = np.array([o.center for o in want.objects])
        cb = np.array([o.center for o in rb.objects])
        assert np.abs(ca - cb).max() < 2e-3


def test_same_seed_same_bytes(model, test_rooms):
    partial = partial_of(test_rooms[1])
    run = [C.complete(model, partial, k=2, seed=s, steps=STEPS, pool=POOL).rooms for s in (4, 4, 5)]
    assert [r.to_json() for r in run[0]] == [r.to_json() for r in run[1]]
    assert [r.to_json() for r in run[0]] != [r.to_json() for r in run[2]]


def test_count_constraints(model, test_rooms):
    counts = C.parse_counts("desk,chair:2", "television")
    assert counts.require == {"desk": 1, "chair": 2} and counts.forbid == {"television"}
    partial = partial_of(test_rooms[2], labels=("bed",))
    res = C.complete(model, partial, k=2, seed=0, counts=counts, steps=STEPS, pool=POOL * 4)
    for r in res.rooms:
        labels = [o.category for o in r.furniture]
        assert labels.count("desk") >= 1 and labels.count("chair") >= 2
        assert "television" not in labels
    s = res.summary()
    assert 0 < s["pool_acceptance"] < 1 and s["codes_drawn"] >= POOL * 4
    # the labels a room holds once the fixed ones replace their decoded partners
    assert C.with_fixed(["chair", "bed", "bed"], ["bed", "desk"]) == ["bed", "bed", "chair", "desk"]
    with pytest.raises(C.CompletionError, match="only 0 of 2 rooms"):
        C.complete(model, partial, k=2, counts=C.parse_counts("chair:40"), steps=0, pool=16)


@pytest.mark.parametrize(
    "require, forbid, message",
    [
        ("chair:x", None, "not a whole number"),
        ("chair:0", None, "COUNT >= 1"),
        ("stove", None, "--require stove: not a bedroom label"),
        (None, "stove", "--forbid stove: not a bedroom label"),
        ("desk", "desk", "both name desk"),
    ],
)
def test_bad_counts(require, forbid, message):
    with pytest.raises(C.CompletionError, match=message):
        C.check_counts(C.parse_counts(require, forbid), "bedroom")


def test_matching_energy(model):
    """A fixed object placed exactly where the decoded room has one costs (almost) nothing to
    match, the same object 1 m away about 1 m^2 more; and optimising never raises the energy."""
    z = draw(model, 8, 0, "standard")
    with torch.no_grad():
        placed = place_grown(model, grow_trees(model, z))
    decoded = C.decode_in_floor(model, z, np.array([4.0, 4.0]))
    t = 0
    rows = np.flatnonzero((placed["tree"] == t) & (placed["role"] == OBJECT))
    label = model.labels[placed["label"][rows[0]]]
    b = placed["boxes"][rows[0]].numpy().astype(float)
    room = decoded[t]
    base = [o for o in room.objects if o.category in (FLOOR, WALL)]

    def partial_with(dx: float) -> C.Partial:
        box = Box(label, (b[0] + dx, b[1], b[2]), (b[3], b[4], b[5]), b[6])
        return C.Partial.of(Scene("bedroom", "p", [*base, box]))

    costs = []
    for dx in (0.0, 1.0):
        targets = C.Targets.of(model, partial_with(dx))
        with torch.no_grad():
            g = grow_trees(model, z[:1])
            pl = place_grown(model, g)
            cost, pairs = C.match_costs(model, g, pl, targets, 1)
        costs.append(float(cost[0]))
        assert len(pairs[0]) == 1
    assert 0.0 <= costs[0] <= 0.2 and costs[1] > costs[0] + 0.3, costs
    targets = C.Targets.of(model, partial_with(0.5))
    with torch.no_grad():
        before, _ = C.energy(model, z, targets)
    _, after = C.optimise(model, z, targets, steps=5)
    assert (after <= before.numpy() + 1e-6).all()


def test_pinned_objects_never_move():
    floor = Box(FLOOR, (0.0, 0.0, -0.05), (4.0, 4.0, 0.1))
    walls = [Box(WALL, (-2.05, 0.0, 1.4), (0.1, 4.0, 2.8))] * 4
    bed = Box("bed", (0.0, 0.0, 0.3), (2.0, 1.6, 0.6))
    fixed = Box("wardrobe_cabinet", (0.5, 0.3, 1.0), (0.6, 1.2, 2.0))
    scene = Scene("bedroom", "s", [floor, *walls, bed, fixed])
    out, rep = resolve_scene(scene, fixed=[6])
    assert out.objects[-1] == fixed and out.objects[-2] != bed and rep.moved == 1
    assert not overlapping_pairs(out)
    unpinned, _ = resolve_scene(scene)  # largest first: the wardrobe makes way
    assert unpinned.objects[-2] == bed and unpinned.objects[-1] != fixed


def test_paste_carries_what_stands_on_the_replaced_object():
    floor = Box(FLOOR, (0.0, 0.0, -0.05), (4.0, 4.0, 0.1))
    stand = Box("stand", (1.0, 1.0, 0.25), (0.5, 0.5, 0.5))
    lamp = Box("table_lamp", (1.0, 1.0, 0.7), (0.2, 0.2, 0.4))
    scene = Scene("bedroom", "s", [floor, stand, lamp])
    new = Box("stand", (-1.0, 0.5, 0.3), (0.5, 0.5, 0.6), math.pi / 2)
    out, at, dist = C.paste(scene, [new])
    assert out.objects[at[0]] == new
    moved = next(o for o in out.objects if o.category == "table_lamp")
    assert np.allclose(moved.center, (-1.0, 0.5, 0.8)) and math.isclose(moved.yaw, math.pi / 2)
    assert math.isclose(dist[0], math.dist((1.0, 1.0), (-1.0, 0.5)))


def test_baseline_keeps_fixed_objects(test_rooms):
    partial = partial_of(test_rooms[5])
    train = load_scenes(ROOT / "data_samples/bedroom/train.jsonl")[:200]
    rooms = C.nearest_room_baseline(partial, train, k=2)
    assert len(rooms) == 2
    assert_completes(partial, rooms)


# --- the command ------------------------------------------------------------------------------


def run_main(capsys, argv: list) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    got = capsys.readouterr()
    return rc, got.out, got.err


def test_command(tmp_path, capsys, test_rooms):
    partials = [partial_of(s) for s in test_rooms[:2]]
    save_scenes(tmp_path / "p.jsonl", partials)
    argv = ["complete", "--checkpoint", CKPT, "--partial", tmp_path / "p.jsonl", "-k", "2"]
    argv += ["--seed", "7", "--steps", "5", "--out", tmp_path / "out.jsonl", "--require", "stand"]
    rc, out, _ = run_main(capsys, argv)
    assert rc == 0
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["rooms"] == 4 and summary["partial_rooms"] == 2
    rooms = load_scenes(tmp_path / "out.jsonl")
    assert_completes(partials[0], rooms[:2])
    assert_completes(partials[1], rooms[2:])
    assert all(any(o.category == "stand" for o in r.furniture) for r in rooms)
    train = load_scenes(ROOT / "data_samples/bedroom/train.jsonl")[:60]
    save_scenes(tmp_path / "train.jsonl", train)
    argv += ["--train", tmp_path / "train.jsonl"]
    rc, out, _ = run_main(capsys, [*argv[:-2], "--out", tmp_path / "out2.jsonl", *argv[-2:]])
    assert rc == 0 and json.loads(out.strip().splitlines()[-1])["retrieved_codes"] is True
    assert_completes(partials[0], load_scenes(tmp_path / "out2.jsonl")[:2])


def test_retrieved_codes_are_the_nearest_rooms_codes(model, test_rooms):
    from grains_lite.model.sample import encode_scenes

    train = load_scenes(ROOT / "data_samples/bedroom/train.jsonl")[:100]
    partial = partial_of(test_rooms[3])
    picked = C.nearest_rooms(partial, train, 5)
    assert len(set(picked)) == 5
    costs = [
        C.assignment_cost(C.Partial.of(partial).fixed, C.Partial.of(train[i]).fixed)
        + C.W_FLOOR
        * float(((C.Partial.of(train[i]).floor_size - C.Partial.of(partial).floor_size) ** 2).sum())
        for i in range(len(train))
    ]
    assert sorted(costs)[:5] == [costs[i] for i in picked]
    z = C.retrieved_codes(model, partial, train, 5)
    want = encode_scenes(model, [train[i] for i in picked])
    assert np.allclose(z.numpy(), want, atol=1e-6)
    res = C.complete(model, partial, k=2, seed=0, steps=0, pool=8, extra_codes=z)
    assert res.drawn == 13


def terminal_lines(err: str) -> list[str]:
    """What a terminal shows of stderr: each line as its last carriage return left it (the
    progress bar rewrites its line and wipes it when it closes)."""
    return [x.split("\r")[-1] for x in err.split("\n") if x.split("\r")[-1].strip()]


def bad_partials(test_rooms) -> dict[str, tuple[list[Scene], list[str], str]]:
    """Bad partial rooms (and flags): what the one-line error must name."""
    good = partial_of(test_rooms[0])
    furn = good.furniture
    room = [o for o in good.objects if o.category in (FLOOR, WALL)]
    bed = next(o for o in furn if o.category == "bed")
    out = Box(bed.category, (bed.center[0] + 20.0, *bed.center[1:]), bed.size, bed.yaw)
    on_bed = Box("wardrobe_cabinet", bed.center, (0.6, 1.0, 2.0), bed.yaw)
    stove = Box("stove", bed.center, bed.size, bed.yaw)
    kitchen = Scene("kitchen", "k", room + [Box("sink", (0.0, 0.0, 0.4), (0.5, 0.5, 0.8))])
    n = len(room)
    return {
        "outside the floor": (
            [Scene("bedroom", "o", room + [out])],
            [],
            f"scene 'o': objects[{n}].center",
        ),
        "overlapping fixed objects": (
            [Scene("bedroom", "v", room + [bed, on_bed])],
            [],
            f"scene 'v': objects[{n + 1}].center: the wardrobe_cabinet overlaps the bed",
        ),
        "label of another room type": (
            [Scene("bedroom", "l", room + [stove])],
            [],
            "scene 'l': objects",
        ),
        "another room type": ([kitchen], [], "room_type"),
        "conflicting constraints": (
            [good],
            ["--require", "desk", "--forbid", "desk"],
            "both name desk",
        ),
        "forbidding a fixed object": (
            [good],
            ["--forbid", "bed"],
            f"scene {good.id!r}: --forbid bed",
        ),
        "malformed count": ([good], ["--require", "chair:two"], "--require 'chair:two'"),
        "an impossible count": (
            [good],
            ["--require", "chair:50", "--steps", "0"],
            "only 0 of 2 rooms",
        ),
    }


@pytest.mark.parametrize(
    "case",
    [
        "outside the floor",
        "overlapping fixed objects",
        "label of another room type",
        "another room type",
        "conflicting constraints",
        "forbidding a fixed object",
        "malformed count",
        "an impossible count",
    ],
)
def test_bad_partial_rooms(tmp_path, capsys, test_rooms, case):
    scenes, flags, must = bad_partials(test_rooms)[case]
    path = tmp_path / "p.jsonl"
    path.write_text("".join(json.dumps(s.to_dict()) + "\n" for s in scenes))
    old = tmp_path / "old.jsonl"
    old.write_text("old\n")
    for target in ("new.jsonl", "old.jsonl"):
        argv = ["complete", "--checkpoint", CKPT, "--partial", path, "-k", "2", *flags]
        rc, _, err = run_main(capsys, [*argv, "--out", tmp_path / target])
        lines_ = terminal_lines(err)
        assert rc == 2 and len(lines_) == 1 and "Traceback" not in err, err
        assert must in lines_[0], lines_[0]
        if case not in ("conflicting constraints", "malformed count"):  # flags, not the file
            assert str(path) in lines_[0]
    assert not (tmp_path / "new.jsonl").exists() and old.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.jsonl", "p.jsonl"]


def test_assignment_cost_is_optimal_per_label():
    a = Box("stand", (0.0, 0.0, 0.25), (0.5, 0.5, 0.5))
    b = Box("stand", (1.0, 0.0, 0.25), (0.5, 0.5, 0.5))
    near_b = Box("stand", (0.9, 0.0, 0.25), (0.5, 0.5, 0.5))
    bed = Box("bed", (0.0, 0.0, 0.3), (2.0, 1.6, 0.6))
    assert C.assignment_cost([a, b], [b, a]) == 0.0
    # each fixed stand takes its own partner: b the nearby near_b, a itself
    assert math.isclose(C.assignment_cost([b, a], [near_b, a]), 0.01, abs_tol=1e-12)
    assert (
        C.assignment_cost([bed, a], [a]) == C.UNMATCHED
    )  # no bed: charged, not matched to a stand
    turned = Box("bed", (0.0, 0.0, 0.3), (2.0, 1.6, 0.6), math.pi)
    assert math.isclose(C.assignment_cost([bed], [turned]), 2 * C.W_YAW)
