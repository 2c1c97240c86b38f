"""Plausibility metrics: the reference against itself is perfect; corruptions move each number."""

import dataclasses
import json
import math

import numpy as np
import pytest

from grains_lite.cli import main
from grains_lite.evaluation.metrics import evaluate, is_copy, wall_gap
from grains_lite.scenes.format import Box, Scene, save_scenes
from grains_lite.scenes.synth import generate_scenes


@pytest.fixture(scope="module")
def ref():
    return generate_scenes("bedroom", 60, seed=21)


def shifted(scene: Scene, dx: float) -> Scene:
    """Every piece of furniture moved by dx along x (some leave the room)."""
    objs = [
        o
        if o.category in ("floor", "wall")
        else dataclasses.replace(o, center=(o.center[0] + dx, *o.center[1:]))
        for o in scene.objects
    ]
    return Scene(scene.room_type, scene.id, objs)


def test_reference_against_itself(ref):
    m = evaluate(ref, ref)
    assert m["valid"] == 1 and m["inside"] == 1 and m["walls_closed"] == 1
    assert m["overlap_scenes"] == 0 and m["supported"] == 1
    assert m["category_kl"] == pytest.approx(0, abs=1e-12)
    assert m["copies"] == 1  # every scene copies itself
    assert m["wall_gap_max"] < 1e-5
    assert m["objects_per_scene"] == m["reference_objects"]
    other = generate_scenes("bedroom", 60, seed=22)
    m2 = evaluate(other, ref)
    assert m2["copies"] == 0 and 0 < m2["category_kl"] < 0.1


def test_corruptions_move_each_metric(ref):
    base = evaluate(ref, ref)
    # shifted furniture: objects leave the room, raised objects leave nothing (all move together)
    m = evaluate([shifted(s, 1.5) for s in ref], ref)
    assert m["inside"] < base["inside"] - 0.2 and m["copies"] == 0
    # a deleted wall: invalid scenes
    broken = [
        Scene(s.room_type, s.id, [o for o in s.objects if o is not s.walls[0]]) for s in ref[:20]
    ]
    m = evaluate(broken + ref[20:], ref)
    assert m["valid"] == pytest.approx(40 / 60)
    # a moved wall: the closure gap grows
    s = ref[0]
    w = s.walls[1]
    moved = Scene(
        s.room_type,
        s.id,
        [
            dataclasses.replace(o, center=(o.center[0] + 0.3, *o.center[1:])) if o is w else o
            for o in s.objects
        ],
    )
    assert wall_gap(moved) == pytest.approx(0.3, abs=1e-4)
    assert evaluate([moved], ref)["walls_closed"] == 0
    # overlapping boxes: a second bed on top of the first's footprint
    over = []
    for s in ref:
        bed = next(o for o in s.furniture if o.category in ("bed", "wardrobe_cabinet"))
        twin = dataclasses.replace(
            bed, center=(bed.center[0] + 0.1, bed.center[1] + 0.1, bed.center[2])
        )
        over.append(Scene(s.room_type, s.id, s.objects + [twin]))
    m = evaluate(over, ref)
    assert m["overlap_scenes"] == 1 and m["category_kl"] > base["category_kl"]
    # floating objects: raised boxes with no supporter
    fl = [
        Scene(
            s.room_type,
            s.id,
            s.objects + [Box("table_lamp", (0.0, 0.0, 1.5), (0.2, 0.2, 0.4), 0.0)],
        )
        for s in ref
    ]
    assert evaluate(fl, ref)["supported"] < base["supported"]
    # a category-skewed set: KL grows
    beds_only = [
        Scene(s.room_type, s.id, [o for o in s.objects if o.category in ("floor", "wall", "bed")])
        for s in ref
    ]
    assert evaluate(beds_only, ref)["category_kl"] > 0.5


def test_copy_definition(ref):
    s = ref[0]
    near = shifted(s, 0.03)  # 3 cm: still a copy
    far = shifted(s, 0.08)  # 8 cm: not a copy
    assert is_copy(near, s) and not is_copy(far, s)
    turned = [
        dataclasses.replace(o, yaw=o.yaw + math.radians(8)) if o.category == "bed" else o
        for o in s.objects
    ]
    assert not is_copy(Scene(s.room_type, s.id, turned), s)


def test_cli_last_line_is_json(ref, tmp_path, capsys):
    save_scenes(tmp_path / "r.jsonl", ref)
    save_scenes(tmp_path / "s.jsonl", [shifted(s, 0.5) for s in ref])
    (tmp_path / "bad.jsonl").write_text((tmp_path / "s.jsonl").read_text() + "{not json\n")
    assert (
        main(
            [
                "evaluate",
                "--samples",
                str(tmp_path / "bad.jsonl"),
                "--reference",
                str(tmp_path / "r.jsonl"),
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["samples"] == 61 and out["valid"] == pytest.approx(60 / 61)
    assert out["inside"] < 1 and np.isfinite(out["category_kl"])
    missing = ["evaluate", "--samples", str(tmp_path / "none.jsonl")]
    assert main([*missing, "--reference", str(tmp_path / "r.jsonl")]) == 2
    assert "no such file" in capsys.readouterr().err
