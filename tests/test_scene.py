"""The scene format: reading, writing and every bad-input case."""

import json
import subprocess
import sys

import pytest

from grains_lite.scenes.format import (
    Box,
    Scene,
    SceneFormatError,
    check_file,
    load_scenes,
    save_scenes,
)
from grains_lite.scenes.labels import LABELS, ROOM_TYPES, label_index


def room(room_type="bedroom", sid="s0", extra=()):
    objs = [Box("floor", (0.0, 0.0, -0.05), (4.0, 3.0, 0.1), 0.0)]
    for yaw, c in (
        (0.0, (-2.05, 0, 1.3)),
        (1.5708, (0, -1.55, 1.3)),
        (3.1416, (2.05, 0, 1.3)),
        (-1.5708, (0, 1.55, 1.3)),
    ):
        objs.append(Box("wall", c, (0.1, 4.0, 2.6), yaw))
    objs += list(extra)
    return Scene(room_type, sid, objs)


def test_label_sets_match_spec():
    assert {k: len(v) for k, v in LABELS.items()} == {
        "bedroom": 20,
        "living_room": 24,
        "kitchen": 15,
        "office": 16,
    }
    assert LABELS["bedroom"][0] == "bed" and LABELS["bedroom"][-2:] == ("floor", "wall")
    assert LABELS["living_room"][-2:] == ("wall", "floor")
    assert set(ROOM_TYPES) == set(LABELS)
    assert label_index("office", "whiteboard") == 13
    with pytest.raises(KeyError, match="not in the kitchen label set"):
        label_index("kitchen", "bed")


def test_round_trip(tmp_path):
    scenes = [
        room(sid=f"s{i}", extra=[Box("bed", (0.5, 0.2, 0.39), (2.1, 1.6, 0.78), 0.3)])
        for i in range(3)
    ]
    for name in ("a.jsonl", "a.jsonl.gz"):
        save_scenes(tmp_path / name, scenes)
        back = load_scenes(tmp_path / name, room="bedroom")
        assert [s.to_dict() for s in back] == [s.to_dict() for s in scenes]
    save_scenes(tmp_path / "b.jsonl.gz", scenes)
    assert (tmp_path / "a.jsonl.gz").read_bytes() == (tmp_path / "b.jsonl.gz").read_bytes()


def test_failed_write_keeps_old_file(tmp_path):
    path = tmp_path / "a.jsonl"
    save_scenes(path, [room()])
    before = path.read_bytes()

    def broken():
        yield room()
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        save_scenes(path, broken())
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.jsonl"]


def bad_file(tmp_path):
    good = room(sid="good").to_dict()
    lines = [json.dumps(good), "{not json"]
    d = room(sid="no_floor").to_dict()
    d["objects"] = d["objects"][1:]
    lines.append(json.dumps(d))
    d = room(sid="three_walls").to_dict()
    del d["objects"][1]
    lines.append(json.dumps(d))
    d = room(sid="nan").to_dict()
    d["objects"][0]["center"][1] = float("nan")
    lines.append(json.dumps(d))
    d = room(sid="neg").to_dict()
    d["objects"][2]["size"][0] = -1
    lines.append(json.dumps(d))
    d = room(sid="label", extra=[Box("fireplace", (0, 0, 0.5), (0.4, 1.4, 1.0), 0.0)]).to_dict()
    lines.append(json.dumps(d))
    d = room(sid="two_floors").to_dict()
    d["objects"].append(dict(d["objects"][0]))
    lines.append(json.dumps(d))
    path = tmp_path / "bad.jsonl"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_every_problem_is_reported(tmp_path):
    path = bad_file(tmp_path)
    scenes, problems = check_file(path, room="bedroom")
    assert [s.id for s in scenes] == ["good"]
    text = [str(p) for p in problems]
    expect = [
        (2, None, "json", "malformed JSON"),
        (3, "no_floor", "objects", "exactly one floor, found 0"),
        (4, "three_walls", "objects", "exactly four walls, found 3"),
        (5, "nan", "objects[0].center[1]", "non-finite"),
        (6, "neg", "objects[2].size[0]", "non-positive"),
        (7, "label", "objects[5].category", "not in the bedroom label set"),
        (8, "two_floors", "objects", "exactly one floor, found 2"),
    ]
    for line, sid, fld, msg in expect:
        hits = [
            p
            for p in problems
            if p.line == line and p.scene_id == sid and p.field == fld and msg in p.message
        ]
        assert hits, f"missing problem {line} {sid} {fld} {msg}: {text}"
    assert all(str(path) in t for t in text)
    with pytest.raises(SceneFormatError) as err:
        load_scenes(path)
    assert len(err.value.problems) >= 7 and "three_walls" in err.value.details()


def test_room_filter_and_types(tmp_path):
    path = tmp_path / "k.jsonl"
    save_scenes(path, [room("kitchen")])
    _, problems = check_file(path, room="bedroom")
    assert [p.field for p in problems] == ["room_type"]
    path.write_text(json.dumps({"room_type": "attic", "id": 3, "objects": [], "x": 1}) + "\n")
    _, problems = check_file(path)
    fields = {p.field for p in problems}
    assert {"room_type", "id", "x", "objects"} <= fields


def test_cli_validate(tmp_path):
    path = bad_file(tmp_path)
    r = subprocess.run(
        [sys.executable, "-m", "grains_lite.cli", "validate", str(path), "--room", "bedroom"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    for word in ("no_floor", "three_walls", "nan", "neg", "label", "malformed JSON"):
        assert word in r.stdout
    good = tmp_path / "good.jsonl"
    save_scenes(good, [room()])
    r = subprocess.run(
        [sys.executable, "-m", "grains_lite.cli", "validate", str(good)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stdout


def test_written_files_have_the_usual_mode(tmp_path):
    import os

    path = tmp_path / "a.jsonl"
    save_scenes(path, [room()])
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
