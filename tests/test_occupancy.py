"""The occupancy maps of ``OccupancyRootDec`` (``GrainsConfig.root_decoder="occupancy"``): what
they cover, that child k reads only the maps before it, that the maps a sampled room was decoded
with are the sampled room's own, and that its recursive and batched paths agree."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from model_helpers import (
    ROOM,
    assert_recursive_equals_batched,
    assert_sampling_recursive_equals_batched,
    furnishing_model,
    random_trees,
    tiny_config,
)

from grains_lite.lesson import DATA
from grains_lite.model import modules as m
from grains_lite.model import occupancy as oc
from grains_lite.model.batched import decode_terms, sample_batch
from grains_lite.model.checkpoint import model_from_checkpoint, read_checkpoint, stored_config
from grains_lite.model.config import GrainsConfig
from grains_lite.model.data import flatten_trees, make_batch
from grains_lite.model.network import GrainsVAE
from grains_lite.model.place import place_samples
from grains_lite.model.roles import OBJECT
from grains_lite.model.stepwise import decoded_occupancy, placed_maps, sample_trees
from grains_lite.model.train import trees_of_scenes
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.geometry import RAISED
from grains_lite.scenes.labels import RUG
from grains_lite.structure.tree import NodeType

torch.set_num_threads(1)
GRID = tiny_config().occupancy_grid
CELLS = GRID * GRID


def test_cell_points_fill_each_cell_evenly():
    pts = oc.cell_points(GRID).reshape(GRID, GRID, oc.SUBSAMPLE**2, 2)
    step = 2.0 / GRID
    for i, j in [(0, 0), (3, 7), (GRID - 1, GRID - 1)]:
        lo = np.array([-1 + i * step, -1 + j * step])
        assert np.all((pts[i, j] > lo) & (pts[i, j] < lo + step))
        np.testing.assert_allclose(pts[i, j].mean(0), lo + step / 2, atol=1e-6)
    assert len(np.unique(oc.cell_points(GRID).round(6), axis=0)) == CELLS * oc.SUBSAMPLE**2


def test_coverage_of_a_box_over_the_left_half():
    half = np.array([[2.0, 2.0], [2.0, 2.0]])
    boxes = np.array(
        [
            [-1.0, 0.0, 0.0, 2.0, 4.0, 1.0, 0.0],  # x in [-2, 0], every y
            [-1.0, 0.0, 0.0, 4.0, 2.0, 1.0, math.pi / 2],  # the same footprint, turned
        ]
    )
    for grid in (GRID, 24):
        cover = oc.coverage(boxes, half, grid).reshape(2, grid, grid)
        for c in cover:
            np.testing.assert_array_equal(c[: grid // 2], 1.0)
            np.testing.assert_array_equal(c[grid // 2 :], 0.0)


@pytest.mark.parametrize("grid", [GRID, 24])
def test_windowed_coverage_equals_the_reference_bit_for_bit(grid):
    """Each box tested only against the cells near it gives what every box against every point
    gives: small, large, turned, off the floor, and with a non-finite size."""
    rng = np.random.default_rng(grid)
    n = 400
    half = rng.uniform(1.0, 3.5, (n, 2))
    boxes = np.zeros((n, 7))
    boxes[:, :2] = rng.uniform(-1.3, 1.3, (n, 2)) * half
    boxes[:, 3:5] = rng.uniform(0.01, 1.0, (n, 2)) * rng.choice([0.1, 1.0, 3.0, 9.0], (n, 1))
    boxes[:, 5] = 1.0
    boxes[:, 6] = rng.choice([0.0, math.pi / 2, -math.pi, 0.3, -2.1, 5.0], n)
    boxes[0, 3] = np.nan
    fast, reference = oc.coverage(boxes, half, grid), oc.coverage_reference(boxes, half, grid)
    assert fast.dtype == reference.dtype == np.float32 and fast.any()
    assert fast.tobytes() == reference.tobytes()


def test_step_maps_hold_the_groups_before_each_step():
    cover = np.zeros((3, CELLS))
    cover[0, 0] = cover[1, 1] = cover[2, 1] = 0.75  # groups 1, 3 and 3 of tree 0
    maps = oc.step_maps(cover, np.array([0, 0, 0]), np.array([1, 3, 3]), 2)
    assert maps.shape == (2, oc.STEPS, CELLS) and not maps[1].any()
    assert not maps[0, :2].any()  # the floor and wall 1 come first: nothing before them
    assert maps[0, 2, 0] == maps[0, 3, 0] == maps[0, 4, 0] == 0.75
    assert maps[0, 3, 1] == 0 and maps[0, 4, 1] == 1.0  # 1.5 covered, clipped to 1


def test_training_maps_cover_the_floor_standing_objects_of_the_groups_before():
    """Training rooms keep floor-standing objects apart, so step 4's map adds up to the area of
    the floor-standing objects (rugs aside) under walls 1-3, to the maps' resolution."""
    scenes = load_scenes(DATA / "bedroom" / "train.jsonl", ROOM)[:40]
    trees = trees_of_scenes(scenes)
    for root in trees:
        maps = oc.tree_occupancy(root, GRID)
        assert maps.shape == (oc.STEPS, CELLS) and not maps[:2].any()
        assert np.all(np.diff(maps, axis=0) >= 0)  # each step adds what the group before had
        floor = root.children[0].box
        cell_area = floor.size[0] * floor.size[1] / CELLS
        area = 0.0
        for child in root.children[1:4]:
            for leaf in child.leaves()[1:] if child.type == NodeType.WALL else []:
                b = leaf.box
                if b.bottom <= RAISED and b.category != RUG:
                    area += b.size[0] * b.size[1]
        assert maps[4].sum() * cell_area == pytest.approx(area, rel=0.2, abs=0.1)


def test_the_wall_frame_turns_each_walls_map_to_the_side_of_wall_1():
    """Row k of ``wall_frame_order`` turns the map before wall k a quarter turn per wall after
    the first: the cells along wall k (wall 2 at y = -1, wall 3 at x = +1, wall 4 at y = +1)
    land along wall 1's side (x = -1), and wall k's corner with wall k - 1 where wall 1's with
    wall 4 is (x = -1, y = +1)."""
    for grid in (GRID, 5, 24):
        order = oc.wall_frame_order(grid)
        cells = np.arange(grid * grid).reshape(grid, grid)
        along = {1: cells[0], 2: cells[:, 0], 3: cells[-1], 4: cells[:, -1]}  # each wall's cells
        corner = {1: cells[0, -1], 2: cells[0, 0], 3: cells[-1, 0], 4: cells[-1, -1]}
        for k in range(oc.STEPS):
            assert sorted(order[k]) == list(range(grid * grid))  # a permutation
        np.testing.assert_array_equal(order[0], order[1])
        np.testing.assert_array_equal(order[1], cells.ravel())
        for k in range(1, oc.STEPS):
            turned = order[k].reshape(grid, grid)
            assert sorted(turned[0]) == sorted(along[k])  # wall k's cells along x = -1
            assert turned[0, -1] == corner[k]  # with wall k - 1 at (-1, +1)
    cfg = tiny_config(root_decoder="occupancy")
    floor, wall = (
        m.OccupancyRootDec(dataclasses.replace(cfg, occupancy_frame=f)) for f in ("floor", "wall")
    )
    wall.load_state_dict(floor.state_dict())  # the same weights: the turn is not a parameter
    z = torch.randn(3, cfg.root_code, generator=torch.Generator().manual_seed(1))
    maps = torch.rand(3, oc.STEPS, CELLS, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        (a, _), (b, _) = floor(z, maps), wall(z, maps)
    for k in range(2):  # the floor and wall 1 read maps the turn leaves as they are
        torch.testing.assert_close(a[k], b[k], atol=0, rtol=0)
    for k in range(2, oc.STEPS):
        assert float((a[k] - b[k]).abs().max()) > 1e-4


@pytest.mark.parametrize("frame", ["floor", "wall"])
def test_child_k_reads_only_the_maps_before_it(frame):
    """Changing the map of step 3 leaves the floor and walls 1-2 as they were and changes walls
    3 and 4: what lets sampling fill the maps in one step at a time."""
    cfg = tiny_config(occupancy_frame=frame)
    torch.manual_seed(0)
    dec = m.OccupancyRootDec(cfg)
    z = torch.randn(4, cfg.root_code, generator=torch.Generator().manual_seed(1))
    maps = torch.rand(4, oc.STEPS, CELLS, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        codes0, rel0 = dec(z, maps)
        other = maps.clone()
        other[:, 3] = torch.rand(4, CELLS, generator=torch.Generator().manual_seed(3))
        codes1, rel1 = dec(z, other)
    for k in range(3):
        torch.testing.assert_close(codes0[k], codes1[k], atol=0, rtol=0)
    for k in (3, 4):
        assert float((codes0[k] - codes1[k]).abs().max()) > 1e-4
    torch.testing.assert_close(rel0[:, :2], rel1[:, :2], atol=0, rtol=0)
    assert float((rel0[:, 2:] - rel1[:, 2:]).abs().max()) > 1e-4
    empty = torch.zeros(4, oc.STEPS, CELLS)
    with torch.no_grad():
        torch.testing.assert_close(dec(z)[1], dec(z, empty)[1], atol=0, rtol=0)


def test_the_wall_decoder_reads_its_own_walls_map_turned():
    """MapWallDec of slot k reads row k of its tree's maps turned to wall k's frame: the same
    code with a map and its slot gives what the same map turned by hand with slot 1 gives."""
    cfg = tiny_config(root_decoder="occupancy", wall_maps=True)
    torch.manual_seed(0)
    dec = m.MapWallDec(cfg)
    code = torch.randn(4, cfg.code, generator=torch.Generator().manual_seed(1))
    maps = torch.rand(4, CELLS, generator=torch.Generator().manual_seed(2))
    order = torch.from_numpy(oc.wall_frame_order(GRID))
    with torch.no_grad():
        for k in range(1, oc.STEPS):
            slots = torch.full((4,), k)
            (a, b), rel = dec(code, maps, slots)
            (a1, b1), rel1 = dec(code, maps[:, order[k]], torch.ones(4, dtype=torch.long))
            torch.testing.assert_close(rel, rel1, atol=0, rtol=0)
            torch.testing.assert_close(b, b1, atol=0, rtol=0)
        other = dec(code, torch.zeros_like(maps), slots)[1]
    assert float((other - rel).abs().max()) > 1e-4  # the map changes the vector
    with pytest.raises(ValueError, match="wall_maps"):
        tiny_config(wall_maps=True)  # no occupancy ROOT, no maps


@pytest.mark.parametrize(
    "offsets,wall_maps", [("shared", False), ("per_class", False), ("per_class", True)]
)
def test_sampled_rooms_were_decoded_with_their_own_maps(offsets, wall_maps):
    model = furnishing_model(rel_offsets=offsets, wall_maps=wall_maps)
    z = torch.randn(20, model.cfg.root_code, generator=torch.Generator().manual_seed(0))
    maps = decoded_occupancy(model, z)
    assert maps[:, 4].sum() > 0  # the rooms have floor-standing objects under walls 1-3
    st = sample_trees(model, z)
    placed = place_samples(model, st)
    assert (placed.role == OBJECT).sum() >= 40
    np.testing.assert_array_equal(placed_maps(model, placed, len(z)), maps.numpy())
    again = sample_batch(model, z, maps)
    np.testing.assert_array_equal(again.rel, st.rel)
    np.testing.assert_array_equal(again.leaf, st.leaf)
    with pytest.raises(ValueError, match="occupancy maps"):
        sample_batch(model, z)


@pytest.mark.parametrize(
    "rel_loss,offsets,frame,wall_maps",
    [
        ("mse", "shared", "floor", False),
        ("ce", "shared", "floor", False),
        ("mse", "per_class", "floor", False),
        ("mse", "per_class", "wall", False),
        ("mse", "per_class", "floor", True),
    ],
)
def test_occupancy_recursive_loss_equals_batched(rel_loss, offsets, frame, wall_maps):
    cfg = tiny_config(
        root_decoder="occupancy",
        label_loss="ce",
        rel_loss=rel_loss,
        rel_offsets=offsets,
        occupancy_frame=frame,
        wall_maps=wall_maps,
    )
    model = GrainsVAE(cfg, ROOM)
    trees = random_trees(7, seed=1)
    terms, grads = assert_recursive_equals_batched(model, trees)
    assert float(terms["relpos"]) > 0
    assert float(grads["dec.root.seen.weight"].abs().sum()) > 0  # the maps are read
    if wall_maps:  # by the WALL decoder too
        assert type(model.decoder(NodeType.WALL)) is m.MapWallDec
        assert float(grads["dec.wall.seen.weight"].abs().sum()) > 0
    flat = flatten_trees(trees, model.labels, model.normalisation())  # without the maps
    with pytest.raises(ValueError, match="occupancy_grid"):
        decode_terms(model, make_batch(flat, np.arange(7)), torch.zeros(7, model.cfg.root_code))


@pytest.mark.parametrize(
    "grid,frame,wall_maps",
    [(12, "floor", False), (5, "floor", False), (5, "wall", False), (5, "floor", True)],
)
def test_occupancy_sampling_recursive_equals_batched(grid, frame, wall_maps):
    model = furnishing_model(
        seed=4, occupancy_grid=grid, occupancy_frame=frame, wall_maps=wall_maps
    )
    z = torch.randn(6, model.cfg.root_code, generator=torch.Generator().manual_seed(0))
    assert assert_sampling_recursive_equals_batched(model, z) > len(z)


def test_the_shipped_occupancy_bedroom_is_the_shipped_recipe_with_the_other_root():
    """Lesson 13's model with the occupancy ROOT: the shipped bedroom config but for the ROOT
    decoder; its recursive and batched sampling agree to 1e-5, and its rooms were decoded with
    their own maps."""
    path = DATA / "checkpoints" / "variants" / "bedroom_occupancy.pt"
    shipped = DATA / "checkpoints" / "bedroom.pt"
    ckpt = read_checkpoint(path)
    cfg = stored_config(path, ckpt)
    assert cfg.root_decoder == "occupancy" and cfg.occupancy_grid == 24  # the finer maps
    paper = dataclasses.replace(
        cfg, root_decoder="paper", occupancy_grid=GrainsConfig.occupancy_grid
    )
    assert paper == stored_config(shipped, read_checkpoint(shipped))
    assert ckpt["extra"]["seed"] == 1 and len(ckpt["extra"]["log"]) == 200
    model = model_from_checkpoint(path, ckpt)
    assert type(model.decoder(NodeType.ROOT)) is m.OccupancyRootDec
    z = torch.randn(40, model.cfg.root_code, generator=torch.Generator().manual_seed(4))
    assert assert_sampling_recursive_equals_batched(model, z[:12]) > 12
    maps = decoded_occupancy(model, z)
    placed = place_samples(model, sample_batch(model, z, maps))
    np.testing.assert_array_equal(placed_maps(model, placed, len(z)), maps.numpy())
    assert maps[:, 4].sum() > 0


def test_guided_sampling_and_completion_take_the_occupancy_model():
    """Guided sampling and scene completion decode with the maps too (found anew at each step)."""
    from grains_lite.applications.completion import complete
    from grains_lite.model.sample import load_model, sample_scenes
    from grains_lite.scenes.format import Scene

    model = load_model(DATA / "checkpoints" / "variants" / "bedroom_occupancy.pt")
    drawn = sample_scenes(model, 8, seed=3)
    guided = sample_scenes(model, 8, seed=3, guide=5)
    assert len(guided) == 8 and [s.to_json() for s in guided] != [s.to_json() for s in drawn]
    room = load_scenes(DATA / "bedroom" / "test.jsonl", ROOM)[0]
    kept = [o for o in room.objects if o.category in ("floor", "wall")] + room.furniture[:1]
    partial = Scene(room.room_type, room.id, kept)
    done = complete(model, partial, k=2, seed=0, steps=5, pool=8)
    assert len(done.rooms) == 2
