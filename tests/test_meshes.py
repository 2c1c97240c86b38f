"""Procedural meshes: one per category, inside its box, chosen by proportions; export."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import trimesh
from render_scenes import HAND, bedroom, scenes

from grains_lite.cli import main
from grains_lite.lesson import DATA
from grains_lite.scenes.format import Box, load_scenes, save_scenes
from grains_lite.scenes.labels import LABELS, ROOM_TYPES
from grains_lite.viz import meshes as M

COMMON = ("bed", "chair", "table", "sofa", "desk", "floor_lamp", "table_lamp",
          "wardrobe_cabinet", "shelving", "kitchen_cabinet", "plant")  # fmt: skip


def local_vertices(mesh: trimesh.Trimesh, box: Box) -> np.ndarray:
    """Vertices in the box's own frame (front, side, up), origin at its centre."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    v = mesh.vertices - np.array(box.center)
    return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]], axis=1)


@pytest.mark.parametrize("room_type", ROOM_TYPES)
def test_every_category_has_meshes_that_fill_the_unit_box(room_type):
    for category in LABELS[room_type]:
        for variant in M.variants(category):
            mesh = M.unit_mesh(category, variant.name)
            lo, hi = mesh.bounds
            where = f"{room_type}/{category}/{variant.name}"
            assert len(mesh.faces) > 0, where
            assert np.all(lo >= -0.5 - 1e-9) and np.all(hi <= 0.5 + 1e-9), where
            assert np.all(hi - lo >= 0.85), f"{where} fills only {hi - lo}"
            assert len(mesh.visual.face_colors) == len(mesh.faces), where


def test_placed_meshes_fit_their_boxes():
    rng = np.random.default_rng(0)
    for category in M.ALL_CATEGORIES:
        for _ in range(3):
            size = tuple(rng.uniform(0.05, 3.0, size=3))
            box = Box(category, tuple(rng.uniform(-3, 3, size=3)), size, rng.uniform(-4, 4))
            local = local_vertices(M.box_mesh(box), box)
            half = np.array(size) / 2
            assert np.all(np.abs(local) <= half + 1e-6), category
            extent = local.max(axis=0) - local.min(axis=0)
            assert np.all(extent >= 0.85 * np.array(size)), category


def test_meshes_of_generated_scenes_stay_in_their_boxes():
    for room_type in ROOM_TYPES:
        for scene in scenes(room_type, 5, seed=3):
            for box in scene.objects:
                local = local_vertices(M.box_mesh(box), box)
                assert np.all(np.abs(local) <= np.array(box.size) / 2 + 1e-6), (scene.id, box)


@pytest.mark.parametrize("room_type", ROOM_TYPES)
def test_meshes_of_shipped_scenes_stay_in_their_boxes(room_type):
    path = DATA / room_type / "test.jsonl"
    for scene in load_scenes(path)[:25]:
        for box in scene.objects:
            local = local_vertices(M.box_mesh(box), box)
            assert np.all(np.abs(local) <= np.array(box.size) / 2 + 1e-6), (scene.id, box)


def test_common_categories_have_several_variants():
    for category in COMMON:
        assert len(M.variants(category)) >= 2, category


def test_each_variant_is_retrieved_for_its_own_proportions_at_any_scale():
    for category in M.ALL_CATEGORIES:
        for variant in M.variants(category):
            for scale in (0.5, 1.0, 1.7):
                size = tuple(scale * np.array(variant.nominal))
                assert M.choose_variant(category, size).name == variant.name, (category, scale)


def test_retrieval_follows_proportions():
    assert M.choose_variant("bed", (2.0, 0.95, 0.8)).name == "single"
    assert M.choose_variant("bed", (2.1, 1.8, 0.9)).name == "double"
    assert M.choose_variant("table", (0.9, 0.92, 0.75)).name == "round"
    assert M.choose_variant("table", (0.66, 1.06, 0.45)).name == "coffee"
    assert M.choose_variant("wardrobe_cabinet", (0.5, 0.55, 2.0)).name == "narrow"
    assert M.choose_variant("kitchen_cabinet", (0.6, 0.6, 2.2)).name == "tall"
    assert M.choose_variant("plant", (0.5, 0.6, 0.55)).name == "bush"
    assert M.shape_distance((1, 2, 3), (2, 4, 6)) == pytest.approx(0.0)
    assert M.shape_distance((2, 2, 3), (1, 2, 3)) > 0.1


def test_unit_meshes_are_cached_but_handed_out_as_copies():
    a = M.unit_mesh("bed")
    a.vertices += 10.0
    b = M.unit_mesh("bed")
    assert np.all(b.bounds[1] <= 0.5 + 1e-9)


def test_colours_are_distinct_within_each_room_type():
    for room_type in ROOM_TYPES:
        colors = [M.CATEGORY_COLORS[c] for c in LABELS[room_type]]
        assert len(set(colors)) == len(colors), room_type


def test_unknown_category_is_a_clear_error():
    with pytest.raises(KeyError, match="spaceship"):
        M.box_mesh(Box("spaceship", (0, 0, 0.5), (1, 1, 1), 0.0))


def test_scene_mesh_has_one_named_node_per_object():
    scene = bedroom()
    tm = M.scene_mesh(scene)
    names = [M.node_name(i, b) for i, b in enumerate(scene.objects)]
    assert sorted(tm.geometry) == sorted(names)
    assert sorted(tm.graph.nodes_geometry) == sorted(names)
    assert "000_floor" in names and "005_bed" in names


@pytest.mark.parametrize("room_type", ROOM_TYPES)
def test_glb_round_trip(tmp_path, room_type):
    scene = HAND[room_type]()
    path = M.export_scene(scene, tmp_path / "room.glb")
    back = trimesh.load_scene(path)
    assert len(back.graph.nodes_geometry) == len(scene.objects)
    assert sorted(back.geometry) == sorted(M.node_name(i, b) for i, b in enumerate(scene.objects))
    bed_like = back.geometry[M.node_name(5, scene.objects[5])]
    assert bed_like.visual.kind == "vertex"  # colours survive
    lo, hi = back.bounds
    floor = scene.floor
    assert hi[0] - lo[0] == pytest.approx(floor.size[0] + 0.2, abs=1e-4)  # two walls of 0.1


def test_obj_round_trip(tmp_path):
    scene = bedroom()
    path = M.export_scene(scene, tmp_path / "room.obj")
    back = trimesh.load_scene(path, split_objects=True, group_material=False)
    assert len(back.geometry) == len(scene.objects)
    assert all(g.visual.kind == "vertex" for g in back.geometry.values())


def test_ply_round_trip(tmp_path):
    scene = bedroom()
    path = M.export_scene(scene, tmp_path / "room.ply")
    back = trimesh.load(path, process=False)
    ids = back.metadata["_ply_raw"]["face"]["data"]["object"]
    assert len(np.unique(ids)) == len(scene.objects)
    assert back.visual.kind == "face"
    assert len(np.unique(back.visual.face_colors, axis=0)) > 10


def test_export_rejects_unknown_extension_and_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match=r"\.stl"):
        M.export_scene(bedroom(), tmp_path / "room.stl")
    assert os.listdir(tmp_path) == []


def test_cli_export(tmp_path, capsys):
    data = tmp_path / "rooms.jsonl"
    save_scenes(data, [bedroom(), HAND["office"]()])
    out = tmp_path / "out" / "office.glb"
    assert main(["export", str(data), "--index", "1", "--out", str(out)]) == 0
    assert len(trimesh.load_scene(out).geometry) == len(HAND["office"]().objects)

    assert main(["export", str(data), "--index", "5", "--out", str(tmp_path / "x.glb")]) == 2
    assert "counting from the end" in capsys.readouterr().err
    assert main(["export", str(data), "--out", str(tmp_path / "x.fbx")]) == 2
    assert "unknown extension" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "missing.jsonl"), "--out", str(tmp_path / "x.glb")]) == 2
    assert not (tmp_path / "x.glb").exists()
