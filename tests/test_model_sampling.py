"""Sampling: valid scenes with one floor and four walls, placement, snapping, the command,
the Python API and the shipped checkpoints."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from model_helpers import ROOM, tiny_config

from grains_lite.evaluation.metrics import wall_gap
from grains_lite.lesson import DATA
from grains_lite.model.batched import sample_batch
from grains_lite.model.checkpoint import save_checkpoint
from grains_lite.model.network import GrainsVAE
from grains_lite.model.place import build_scenes, place_samples
from grains_lite.model.sample import (
    decode_latent,
    latent,
    leaf_groups,
    load_model,
    place_trees,
    sample_scenes,
    snap_walls,
    trees_from_samples,
)
from grains_lite.scenes.format import box_array, check_file, check_scene_dict
from grains_lite.scenes.labels import ROOM_TYPES
from grains_lite.structure.tree import ROOT_CONVENTIONS

torch.set_num_threads(1)
CHECKPOINTS = Path(__file__).resolve().parent.parent / "data_samples" / "checkpoints"


@pytest.fixture(scope="module")
def model() -> GrainsVAE:
    torch.manual_seed(11)
    return GrainsVAE(tiny_config(), ROOM).eval()


def test_samples_are_valid_rooms(model):
    scenes = sample_scenes(model, 60, seed=1)
    assert len(scenes) == 60
    objects = set(model.labels) - {"floor", "wall"}
    for s in scenes:
        assert check_scene_dict(s.to_dict(), ROOM) == []
        assert sum(o.category == "floor" for o in s.objects) == 1
        assert len(s.walls) == 4
        assert all(o.category in objects for o in s.furniture)
        assert wall_gap(s) < 1e-9  # snapped
        f = s.floor
        assert f.center == (0.0, 0.0, -0.05) and f.yaw == 0.0 and f.size[2] == 0.1


def test_no_codes_no_scenes(model):
    assert sample_scenes(model, 0) == []
    scenes, trees, report = sample_scenes(model, 0, with_report=True)
    assert scenes == [] and trees == [] and report.n == 0


def test_same_seed_same_scenes(model):
    a = [s.to_json() for s in sample_scenes(model, 20, seed=5)]
    b = [s.to_json() for s in sample_scenes(model, 20, seed=5)]
    c = [s.to_json() for s in sample_scenes(model, 20, seed=6)]
    assert a == b and a != c


@pytest.mark.parametrize("convention", ROOT_CONVENTIONS)
def test_vectorised_placement_equals_reconstruct(model, convention):
    same = GrainsVAE(dataclasses.replace(model.cfg, root_convention=convention), ROOM).eval()
    same.load_state_dict(model.state_dict())  # the same weights, read in another convention
    model = same
    st = sample_batch(model, latent(model, 40, seed=2))
    ids = [f"s{i}" for i in range(40)]
    reference = place_trees(model, trees_from_samples(model, st), ids)
    scenes, gaps = build_scenes(model, place_samples(model, st), ids, snap=False)
    for r, s, g in zip(reference, scenes, gaps, strict=True):
        assert [o.category for o in r.objects] == [o.category for o in s.objects]
        np.testing.assert_allclose(box_array(r.objects), box_array(s.objects), atol=1e-9)
        assert g == pytest.approx(wall_gap(r), abs=1e-9)
    snapped, _ = build_scenes(model, place_samples(model, st), ids, snap=True)
    trees = trees_from_samples(model, st)
    for r, s, t in zip(reference, snapped, trees, strict=True):
        np.testing.assert_allclose(
            box_array(snap_walls(r, t).objects), box_array(s.objects), atol=1e-9
        )
        moved = box_array(s.objects) - box_array(snap_walls(r).objects)
        groups = leaf_groups(t)
        assert np.allclose(moved[groups == 0], 0)  # the floor is already at the origin


def test_objects_move_with_their_wall():
    from grains_lite.model.place import wall_gaps
    from grains_lite.scenes.format import Box, Scene, load_scenes
    from grains_lite.structure.hierarchy import build_hierarchy

    scene = load_scenes(DATA / "bedroom" / "test.jsonl", "bedroom")[0]
    tree = build_hierarchy(scene).root
    from grains_lite.structure.reconstruct import reconstruct

    placed = reconstruct(tree, "bedroom", scene.id)
    groups = leaf_groups(tree)
    # push wall 1 and everything against it 0.2 m away from the room, then snap back
    objs = [
        Box(o.category, (o.center[0] - 0.2, o.center[1], o.center[2]), o.size, o.yaw)
        if g == 1
        else o
        for o, g in zip(placed.objects, groups, strict=True)
    ]
    broken = Scene("bedroom", "broken", objs)
    walls = box_array(broken.walls)[None]
    assert wall_gaps(walls, np.zeros((1, 2)))[0] > 0.1
    fixed, want = box_array(snap_walls(broken, tree).objects), box_array(placed.objects)
    np.testing.assert_allclose(fixed[:, :6], want[:, :6], atol=1e-6)
    np.testing.assert_allclose(np.cos(fixed[:, 6] - want[:, 6]), 1.0, atol=1e-9)
    kept = snap_walls(broken)  # without the tree, objects stay where they were
    assert not np.allclose(box_array(kept.objects), box_array(placed.objects), atol=1e-3)


def test_decode_latent_is_one_scene(model):
    z = torch.zeros(model.cfg.root_code)
    s = decode_latent(model, z)
    assert check_scene_dict(s.to_dict(), ROOM) == [] and len(s.walls) == 4


def test_sample_command(model, tmp_path, capsys):
    from grains_lite.cli import main

    ckpt = tmp_path / "m.pt"
    save_checkpoint(ckpt, model, release=True)
    out, trees = tmp_path / "s.jsonl", tmp_path / "t.json"
    args = ["sample", "--checkpoint", str(ckpt), "-n", "12", "--seed", "3", "--out", str(out)]
    assert main([*args, "--trees", str(trees)]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["n"] == 12 and "hit_depth_cap" in summary and "hit_node_cap" in summary
    scenes, problems = check_file(out, ROOM)
    assert problems == [] and len(scenes) == 12
    assert len(json.loads(trees.read_text())) == 12
    resolved = tmp_path / "r.jsonl"
    assert main([*args[:-1], str(resolved), "--resolve"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(summary["resolved"]) >= {"overlap_scenes_before", "objects_moved"}
    assert check_file(resolved, ROOM)[1] == []
    assert main([*args, "--resolve", "--trees", str(trees)]) == 2  # trees would not match
    assert "--trees" in capsys.readouterr().err
    (tmp_path / "junk.pt").write_text("junk")
    assert main(["sample", "--checkpoint", str(tmp_path / "junk.pt"), "-n", "2", "--out",
                 str(tmp_path / "x.jsonl")]) == 2  # fmt: skip
    assert "junk.pt" in capsys.readouterr().err


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_shipped_checkpoint_samples(room):
    path = CHECKPOINTS / f"{room}.pt"
    model = load_model(path)
    assert model.room_type == room
    scenes = sample_scenes(model, 20, seed=0)
    for s in scenes:
        assert check_scene_dict(s.to_dict(), room) == [] and len(s.walls) == 4
    assert np.mean([len(s.furniture) for s in scenes]) >= 2
