"""The scene generator: the geometry contract over many seeds, determinism, calibration."""

import subprocess
import sys

import numpy as np
import pytest

from grains_lite.cli import main
from grains_lite.scenes.format import Box, load_scenes
from grains_lite.scenes.geometry import (
    clip_convex,
    contract_problems,
    footprints,
    inside_room,
    is_floor_standing,
    overlap_area,
    penetration,
    polygon_area,
    supports,
)
from grains_lite.scenes.labels import LABELS, ROOM_TYPES
from grains_lite.scenes.stats import CALIBRATION, category_table, objects_per_room
from grains_lite.scenes.synth import generate_scene, generate_scenes

N = 120  # scenes per room type and seed in the invariant tests


@pytest.fixture(scope="module")
def scenes():
    return {room: generate_scenes(room, N, seed=7) for room in ROOM_TYPES}


def test_geometry_predicates():
    a = Box("desk", (0.0, 0.0, 0.375), (0.7, 1.4, 0.75), 0.0)
    lamp = Box("table_lamp", (0.2, 0.5, 0.94), (0.2, 0.2, 0.38), 0.0)
    assert supports(a, lamp) and not supports(lamp, a)
    assert not supports(a, Box("x", (0.2, 0.5, 0.97), (0.2, 0.2, 0.38), 0.0))  # 2 cm above
    assert not supports(a, Box("x", (0.41, 0.5, 0.94), (0.2, 0.2, 0.38), 0.0))  # 4 cm overlap
    b = Box("x", (0.5, 0.0, 0.5), (0.7, 1.4, 1.0), np.pi / 4)
    area = overlap_area(a, b)
    # the same area by brute force on a fine grid
    xs, ys = np.meshgrid(np.linspace(-1, 1, 801), np.linspace(-1, 1, 801))
    pts = np.stack([xs.ravel(), ys.ravel()], -1)

    def inside(box):
        c, s = np.cos(box.yaw), np.sin(box.yaw)
        loc = (pts - box.center[:2]) @ np.array([[c, s], [-s, c]]).T
        return (np.abs(loc[:, 0]) <= box.size[0] / 2) & (np.abs(loc[:, 1]) <= box.size[1] / 2)

    assert area == pytest.approx((inside(a) & inside(b)).mean() * 4, rel=0.02)
    touching = Box("x", (0.7, 0.0, 0.5), (0.7, 1.4, 1.0), 0.0)
    assert penetration([a, touching])[0, 1] == pytest.approx(0.0, abs=1e-12)
    assert penetration([a, b])[0, 1] > 0
    assert is_floor_standing(a) and not is_floor_standing(lamp)


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_contract_holds(scenes, room):
    for s in scenes[room]:
        assert contract_problems(s) == [], s.id
        furn = s.furniture
        assert 3 <= len(furn) <= 10
        assert {o.category for o in furn} <= set(LABELS[room])
        assert inside_room(s).all()
        # independent overlap check: exact intersection areas of floor-standing footprints
        solid = [o for o in furn if is_floor_standing(o) and o.category != "rug"]
        fp = footprints(solid)
        for i in range(len(solid)):
            for j in range(i + 1, len(solid)):
                assert polygon_area(clip_convex(fp[i], fp[j])) < 1e-6, (s.id, i, j)
        for b in furn:
            if not is_floor_standing(b):
                assert any(
                    a is not b and supports(a, b) and abs(b.bottom - a.top) < 1e-9 for a in furn
                )
        # the grid, in integer arithmetic
        for o in furn:
            mm = np.array(o.size) * 1000
            assert np.allclose(mm, np.round(mm), atol=1e-6) and np.all(np.round(mm) % 2 == 0)
            c = np.array(o.center) * 1000
            assert np.allclose(c, np.round(c), atol=1e-6)
            dev = abs(o.yaw - round(o.yaw / (np.pi / 2)) * np.pi / 2)
            assert dev < 1e-12 or dev >= np.radians(2) - 1e-9
        lx, ly = (round(v * 1000) for v in s.floor.size[:2])
        assert lx % 20 == 0 and ly % 20 == 0


def test_relations_present(scenes):
    """The relations GRAINS learns occur: support, flanking stands, walls attachment."""
    bed_rooms = scenes["bedroom"]
    lamps_on_stands = sum(
        1
        for s in bed_rooms
        for b in s.furniture
        if b.category == "table_lamp"
        and any(a.category == "stand" and supports(a, b) for a in s.furniture)
    )
    assert lamps_on_stands > 0.1 * N
    tv = [b for s in scenes["living_room"] for b in s.furniture if b.category == "television"]
    assert len(tv) > 0.3 * N and all(not is_floor_standing(b) for b in tv)
    # beds have their headboard on a wall: back face on the floor's edge, facing in
    for s in bed_rooms:
        hx, hy = s.floor.size[0] / 2, s.floor.size[1] / 2
        for b in s.furniture:
            if b.category == "bed":
                back = np.array(b.center[:2]) - b.size[0] / 2 * b.front
                assert min(abs(abs(back[0]) - hx), abs(abs(back[1]) - hy)) < 1e-6
                assert np.dot(b.front, -back) > 0


def test_determinism_and_validate(tmp_path, capsys):
    """The same seed gives byte-identical files; the files pass `grains-lite validate`."""
    outs = []
    for name in ("a.jsonl", "b.jsonl"):
        path = tmp_path / name
        cmd = [sys.executable, "-m", "grains_lite.cli", "synth", "--room", "kitchen"]
        subprocess.run(cmd + ["-n", "40", "--seed", "3", "--out", str(path)], check=True)
        outs.append(path.read_bytes())
    assert outs[0] == outs[1] and len(outs[0]) > 0
    r = subprocess.run(
        [sys.executable, "-m", "grains_lite.cli", "validate", str(tmp_path / "a.jsonl")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "40 valid scene(s), 0 problem(s)" in r.stdout, r.stdout
    assert (
        main(
            [
                "synth",
                "--room",
                "kitchen",
                "-n",
                "40",
                "--seed",
                "4",
                "--out",
                str(tmp_path / "c.jsonl"),
            ]
        )
        == 0
    )
    assert (tmp_path / "c.jsonl").read_bytes() != outs[0]
    for room in ROOM_TYPES:
        path = tmp_path / f"{room}.jsonl"
        assert main(["synth", "--room", room, "-n", "20", "--seed", "1", "--out", str(path)]) == 0
        assert main(["validate", str(path), "--room", room]) == 0
        back = load_scenes(path, room)
        assert [s.id for s in back][:2] == [f"{room}_1_000000", f"{room}_1_000001"]
        assert all(contract_problems(s) == [] for s in back)  # still exact after rounding
    assert "0 problem(s)" in capsys.readouterr().out


def test_scene_regenerates_alone():
    s = generate_scenes("office", 5, seed=9)[3]
    again = generate_scene("office", np.random.default_rng([9, 3]), "office_9_000003")
    assert again.to_json() == s.to_json()
    with pytest.raises(KeyError, match="unknown room type"):
        generate_scene("garage", np.random.default_rng(0), "x")


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_statistics_match_calibration(room):
    scenes = generate_scenes(room, 300, seed=11)
    cal = CALIBRATION[room]
    _, mean = objects_per_room(scenes)
    assert abs(mean - cal["objects_mean"]) < 1.0
    ours = category_table(scenes)
    top = sorted(cal["categories"].items(), key=lambda kv: -kv[1][0])[:6]
    for cat, (pres, count, size) in top:
        assert abs(ours[cat][0] - pres) < 15, (cat, ours[cat][0], pres)
        assert abs(ours[cat][1] - count) < max(0.5, 0.35 * count), (cat, ours[cat][1], count)
        assert np.allclose(ours[cat][2], size, rtol=0.35, atol=0.05), (cat, ours[cat][2], size)
    fl = np.median([s.floor.size[:2] for s in scenes], axis=0)
    assert np.allclose(fl, cal["floor"]["median"], atol=0.35)


def test_shipped_data_is_what_the_generator_makes():
    """data_samples/ holds what scripts/make_data.py writes: regenerate a few scenes of each file
    (this fails when the generator changed and the data was not made again)."""
    from grains_lite.lesson import REPO
    from grains_lite.scenes.synth import SHIPPED_SEEDS, SHIPPED_SPLITS

    for room, seeds in SHIPPED_SEEDS.items():
        for split, seed in zip(SHIPPED_SPLITS, seeds, strict=True):
            path = REPO / "data_samples" / room / f"{split}.jsonl"
            with open(path, encoding="utf-8") as f:
                head = [next(f).rstrip("\n") for _ in range(3)]
            assert head == [s.to_json() for s in generate_scenes(room, 3, seed)], path
            assert sum(1 for _ in open(path, encoding="utf-8")) == SHIPPED_SPLITS[split]
