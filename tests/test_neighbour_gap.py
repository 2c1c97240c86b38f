"""``GrainsConfig.wall_gap="neighbour"`` (grains_lite/model/neighbour_gap.py): a wall group's gap
along its wall measured from the earlier group at its corner. Training rooms come back exactly,
the reach is what keeps two groups apart, sampling slides the groups by it (batched as the
reference path does, the occupancy maps of the slid rooms), and the paper's gap is unchanged."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from model_helpers import (
    ROOM,
    assert_train_flag,
    furnishing_model,
    sampled_from_trees,
    tiny_config,
    train_argv,
)

from grains_lite.lesson import DATA
from grains_lite.model import neighbour_gap as ng
from grains_lite.model.data import fit_normalisation, prepare_trees
from grains_lite.model.encode import decode_tree
from grains_lite.model.network import GrainsVAE
from grains_lite.model.place import build_scenes, place_samples
from grains_lite.model.sample import decode_codes, place_trees
from grains_lite.model.stepwise import decoded_occupancy, maps_for, placed_maps, sample_trees
from grains_lite.model.train import trees_of_scenes
from grains_lite.scenes.format import Box, Scene, box_array, load_scenes
from grains_lite.scenes.geometry import overlapping
from grains_lite.scenes.labels import labels_for
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.tree import NodeType

torch.set_num_threads(1)
ROOMS = ("bedroom", "living_room", "kitchen", "office")


def furnished(seed: int, **kw) -> GrainsVAE:
    """:func:`model_helpers.furnishing_model` with the sizes and gaps of real bedrooms, so that
    its rooms have floors to slide on."""
    model = furnishing_model(seed=seed, **kw)
    trees = trees_of_scenes(load_scenes(DATA / ROOM / "train.jsonl", ROOM)[:50])
    model.set_normalisation(fit_normalisation(prepare_trees(trees, model.cfg), "standard", 7.0))
    return model


def wall_boxes(lx: float, ly: float) -> list[Box]:
    t, h = 0.1, 2.6
    return [
        Box("floor", (0.0, 0.0, -0.05), (lx, ly, 0.1), 0.0),
        Box("wall", (-lx / 2 - t / 2, 0.0, h / 2), (t, ly, h), 0.0),
        Box("wall", (0.0, -ly / 2 - t / 2, h / 2), (t, lx, h), float(np.pi / 2)),
        Box("wall", (lx / 2 + t / 2, 0.0, h / 2), (t, ly, h), float(np.pi)),
        Box("wall", (0.0, ly / 2 + t / 2, h / 2), (t, lx, h), float(-np.pi / 2)),
    ]


def corner_room(clear: float) -> Scene:
    """A 4 x 3 m room: a wardrobe 0.6 deep and 1.0 wide in the corner of walls 1 and 2 (against
    wall 1), a desk 0.7 deep against wall 2, ``clear`` metres from the wardrobe."""
    wardrobe = Box("wardrobe", (-2.0 + 0.3, -1.5 + 0.5, 1.0), (0.6, 1.0, 2.0), 0.0)
    x = -2.0 + 0.6 + clear + 0.6  # the desk's centre: 1.2 wide
    desk = Box("desk", (x, -1.5 + 0.35, 0.375), (0.7, 1.2, 0.75), float(np.pi / 2))
    return Scene("office", "corner", [*wall_boxes(4.0, 3.0), wardrobe, desk])


def test_the_gap_is_measured_from_the_neighbours_far_edge():
    """A desk against wall 2 near wall 1's wardrobe: its gap counts from the wardrobe's front, so
    flush against it is a gap of zero (and attached), 10 cm clear is 10 cm; a wardrobe out of the
    desk's depth band would not count."""
    cfg = tiny_config(wall_gap="neighbour")
    for clear in (0.0, 0.1):
        tree = build_hierarchy(corner_room(clear)).root
        wall2 = tree.children[2]
        assert wall2.type == NodeType.WALL and ng.pair_ends(wall2.relpos)[0] != 0
        before = np.array(wall2.relpos[0])
        (after_tree,) = prepare_trees([tree], cfg)
        after = after_tree.children[2].relpos[0]
        end = ng.pair_ends(wall2.relpos)[0]
        assert abs(-end * after[2]) == pytest.approx(clear, abs=1e-9)
        assert abs(after[2] - before[2]) == pytest.approx(0.6, abs=1e-9)  # the wardrobe's depth
        attached = int(np.argmax(after[19:23])) in (2, 3)
        assert attached == (clear == 0.0)
    # a wardrobe 0.8 m from wall 2 lies beyond the desk's 0.7 m: no reach
    boxes = box_array(corner_room(0.0).objects)
    group = np.array([0, 1, 2, 3, 4, 1, 2])
    walls = boxes[1:5][None]
    objects = np.array([0, 5, 6])
    far = boxes.copy()
    far[5, 1] += 0.8
    for arr, want in ((boxes, 0.6), (far, 0.0)):
        got = ng.corner_reach(
            arr[objects], np.zeros(3, int), group[objects], walls, np.array([1]), 2
        )
        assert got[0] == pytest.approx(want, abs=1e-9)


@pytest.mark.parametrize("room,on_floor", [(r, False) for r in ROOMS] + [("bedroom", True)])
def test_training_rooms_come_back_exactly(room, on_floor):
    """The training targets of the switch, placed by the sampler's placement and by the
    reference path, give every object of the rooms back (to 1e-5 m), and they did change;
    ``on_floor`` changes none of them (their objects stand on their floors)."""
    scenes = load_scenes(DATA / room / "train.jsonl", room)[:150]
    trees = trees_of_scenes(scenes)
    cfg = tiny_config(
        n_labels=len(labels_for(room)), wall_gap="neighbour", norm="standard", on_floor=on_floor
    )
    prepared = prepare_trees(trees, cfg)
    changed = sum(
        not np.array_equal(a.children[k].relpos, b.children[k].relpos)
        for a, b in zip(trees, prepared, strict=True)
        for k in ng.SLOTS
        if a.children[k].type == NodeType.WALL
    )
    assert changed >= 10
    model = GrainsVAE(cfg, room)
    model.set_normalisation(fit_normalisation(prepared, cfg.norm, cfg.scale))
    ids = [str(i) for i in range(len(prepared))]
    batched, _ = build_scenes(
        model, place_samples(model, sampled_from_trees(model, prepared)), ids, False
    )
    reference = place_trees(model, prepared, ids)
    for got, ref, tree in zip(batched, reference, prepared, strict=True):
        want = box_array([n.box for n in tree.leaves()])
        np.testing.assert_allclose(box_array(got.objects)[:, :2], want[:, :2], atol=1e-5)
        np.testing.assert_allclose(box_array(ref.objects)[:, :2], want[:, :2], atol=1e-5)


@pytest.mark.parametrize("on_floor", [False, True])
def test_sampling_slides_the_groups_batched_as_the_reference_does(on_floor):
    """Untrained rooms decoded all at once and one at a time (recursive decoder, reconstruct,
    the reference slide) agree; the slide moved groups, and only along their walls."""
    model = furnished(seed=2, wall_gap="neighbour", on_floor=on_floor)
    z = torch.randn(16, model.cfg.root_code, generator=torch.Generator().manual_seed(1))
    ids = [f"s{i}" for i in range(len(z))]
    batched, _, _ = decode_codes(model, z, ids, snap=False)
    maps = maps_for(model, z)
    trees = [decode_tree(model, z[i : i + 1], maps[i : i + 1])[0] for i in range(len(z))]
    reference = place_trees(model, trees, ids)
    for a, b in zip(batched, reference, strict=True):
        np.testing.assert_allclose(box_array(a.objects), box_array(b.objects), atol=1e-4)
    paper = furnished(seed=2, wall_gap="wall")
    paper.load_state_dict(model.state_dict())
    st = sample_trees(model, z)
    slid = place_samples(model, st).boxes
    unslid = place_samples(paper, st).boxes
    moved = np.abs(slid - unslid).max(1) > 1e-9
    assert moved.any()
    np.testing.assert_array_equal(slid[:, 2:], unslid[:, 2:])


@pytest.mark.parametrize("on_floor", [False, True])
def test_the_maps_of_a_sampled_room_are_those_of_the_slid_room(on_floor):
    model = furnished(seed=3, wall_gap="neighbour", rel_offsets="per_class", on_floor=on_floor)
    z = torch.randn(12, model.cfg.root_code, generator=torch.Generator().manual_seed(0))
    maps = decoded_occupancy(model, z)
    placed = place_samples(model, sample_trees(model, z))
    np.testing.assert_array_equal(placed_maps(model, placed, len(z)), maps.numpy())


def test_a_flush_corner_decodes_clear_of_the_neighbour():
    """The point of the switch: a gap of zero from the neighbour decodes to two groups that
    touch and do not overlap, whatever the wardrobe's depth (the paper's gap would need it),
    as long as the desk still fits on the floor."""
    cfg = tiny_config(wall_gap="neighbour", norm="standard")
    tree = build_hierarchy(corner_room(0.0)).root
    (prepared,) = prepare_trees([tree], cfg)
    deeper = build_hierarchy(corner_room(0.0)).root
    # the same desk vector on a room whose wardrobe is 0.3 m deeper
    wardrobe = deeper.children[1].children[1]
    wardrobe.box = Box("wardrobe", (-2.0 + 0.45, -1.0, 1.0), (0.9, 1.0, 2.0), 0.0)
    deeper.children[2].relpos = prepared.children[2].relpos
    model = GrainsVAE(cfg, ROOM)
    model.set_normalisation(fit_normalisation([prepared], cfg.norm, cfg.scale))
    (scene,) = place_trees(model, [deeper], ["deeper"])
    assert not overlapping(scene)
    desk = next(o for o in scene.objects if o.category == "desk")
    assert desk.center[0] - 0.6 == pytest.approx(-2.0 + 0.9, abs=1e-6)
    # a wardrobe 3 m deep leaves the desk too little of wall 2: it slides to the floor's far
    # edge and no further, and overlaps the wardrobe rather than stand outside the room
    deeper.children[1].children[1].box = Box("wardrobe", (-0.5, -1.0, 1.0), (3.0, 1.0, 2.0), 0.0)
    (scene,) = place_trees(model, [deeper], ["deepest"])
    desk = next(o for o in scene.objects if o.category == "desk")
    assert desk.center[0] + 0.6 == pytest.approx(2.0, abs=1e-6)
    assert overlapping(scene)


def test_the_switch_needs_the_walls_convention():
    with pytest.raises(ValueError, match="wall_gap"):
        tiny_config(wall_gap="corner")
    with pytest.raises(ValueError, match="wall_gap='neighbour'"):
        tiny_config(wall_gap="neighbour", wall_root="none")
    with pytest.raises(ValueError, match="on_floor=True needs wall_gap='neighbour'"):
        tiny_config(on_floor=True)


def test_on_floor_brings_a_group_past_the_floor_back_along_its_wall():
    """A wardrobe against wall 1 standing 0.3 m past the floor's edge: the paper's gap and the
    neighbour's place it there; ``on_floor`` moves it back to the edge, along wall 1 only."""
    cat = "wardrobe_cabinet"
    wardrobe = Box(cat, (-2.0 + 0.3, 1.5 - 0.5 + 0.3, 1.0), (0.6, 1.0, 2.0), 0.0)
    room = Scene(ROOM, "past", [*wall_boxes(4.0, 3.0), wardrobe])
    tree = build_hierarchy(room).root
    assert any(leaf.box.category == cat for leaf in tree.children[1].leaves())
    got = {}
    for on_floor in (False, True):
        cfg = tiny_config(wall_gap="neighbour", norm="standard", on_floor=on_floor)
        (prepared,) = prepare_trees([tree], cfg)
        model = GrainsVAE(cfg, ROOM)
        model.set_normalisation(fit_normalisation([prepared], cfg.norm, cfg.scale))
        ids = ["past"]
        (ref,) = place_trees(model, [prepared], ids)
        (batched,), _ = build_scenes(
            model, place_samples(model, sampled_from_trees(model, [prepared])), ids, False
        )
        np.testing.assert_allclose(box_array(batched.objects), box_array(ref.objects), atol=1e-6)
        got[on_floor] = next(o for o in ref.objects if o.category == cat)
    assert got[False].center[1] == pytest.approx(1.3, abs=1e-6)
    assert got[True].center[1] == pytest.approx(1.0, abs=1e-6)
    assert got[True].center[0] == pytest.approx(got[False].center[0], abs=1e-9)


def test_training_and_encoding_read_the_neighbour_gaps(tmp_path):
    """``train_model`` and the encoders of rooms (editing, completion, the sliders) give the
    network the switch's vectors, whether the trees come built or already prepared."""
    from grains_lite.model.encode import encode_tree
    from grains_lite.model.sample import encode_scene, encode_scenes
    from grains_lite.model.train import train_model

    scenes = load_scenes(DATA / ROOM / "train.jsonl", ROOM)[:20]
    trees = trees_of_scenes(scenes)
    cfg = tiny_config(wall_gap="neighbour", norm="standard")
    prepared = prepare_trees(trees, cfg)
    logs = []
    for given in (trees, prepared, None):
        c = cfg if given is not None else tiny_config(norm="standard")
        _, log = train_model(
            given or trees, ROOM, tmp_path / "m.pt", 1, cfg=c, batch_size=10, show_progress=False
        )
        logs.append(log[-1]["relpos"])
    assert logs[0] == logs[1] != logs[2]
    model = GrainsVAE(cfg, ROOM).eval()
    model.set_normalisation(fit_normalisation(prepared, cfg.norm, cfg.scale))
    i = next(
        i
        for i, (a, b) in enumerate(zip(trees, prepared, strict=True))
        if any(not np.array_equal(a.children[k].relpos, b.children[k].relpos) for k in ng.SLOTS)
    )
    with torch.no_grad():
        want = model.sampler(encode_tree(model, prepared[i]))[0][0]
        raw = model.sampler(encode_tree(model, trees[i]))[0][0]
    torch.testing.assert_close(encode_scene(model, scenes[i]), want)
    np.testing.assert_allclose(encode_scenes(model, scenes)[i], want.numpy(), atol=1e-5)
    assert float((raw - want).abs().max()) > 1e-6


@pytest.mark.parametrize("on_floor", [False, True])
def test_guided_sampling_sees_the_slid_rooms(on_floor):
    """Guidance scores the rooms as sampling places them: its placement, slid, is the sampler's."""
    from grains_lite.model.batched import grow_trees
    from grains_lite.model.overlap import place_grown

    model = furnished(seed=2, wall_gap="neighbour", on_floor=on_floor)
    z = torch.randn(8, model.cfg.root_code, generator=torch.Generator().manual_seed(1))
    maps = maps_for(model, z)
    with torch.no_grad():
        grown = place_grown(model, grow_trees(model, z, maps))
    placed = place_samples(model, sample_trees(model, z))
    got = grown["boxes"].double().numpy()
    np.testing.assert_allclose(got[:, :6], placed.boxes[:, :6], atol=1e-4)  # yaws wrap apart
    paper = furnished(seed=2, wall_gap="wall")
    paper.load_state_dict(model.state_dict())
    with torch.no_grad():
        unslid = place_grown(paper, grow_trees(paper, z, maps))["boxes"].double().numpy()
    assert np.abs(unslid[:, :2] - got[:, :2]).max() > 1e-3


def test_the_train_command_takes_the_wall_gap(tmp_path, capsys):
    assert_train_flag(tmp_path, capsys, "--wall-gap", "corner", "neighbour", "wall_gap")


def test_the_sample_command_takes_on_floor(tmp_path, capsys):
    """``grains-lite sample --on-floor`` samples as ``on_floor=True`` does; on a checkpoint of
    the paper's gap it (and ``report --on-floor``) fails with one line naming the field and
    writes nothing."""
    import dataclasses

    from grains_lite.cli import main
    from grains_lite.model.sample import load_model, sample_scenes
    from grains_lite.scenes.format import save_scenes

    ckpt = tmp_path / "m.pt"
    assert main([*train_argv(tmp_path, ckpt), "--wall-gap", "neighbour"]) == 0
    out = tmp_path / "s.jsonl"
    sample = ["sample", "--checkpoint", str(ckpt), "-n", "30", "--seed", "3", "--out", str(out)]
    assert main([*sample, "--on-floor"]) == 0
    model = load_model(ckpt)
    model.cfg = dataclasses.replace(model.cfg, on_floor=True)
    want = tmp_path / "want.jsonl"
    save_scenes(want, sample_scenes(model, 30, 3))
    assert out.read_bytes() == want.read_bytes()
    capsys.readouterr()
    paper = tmp_path / "p.jsonl"
    shipped = DATA / "checkpoints" / f"{ROOM}.pt"
    argv = ["sample", "--checkpoint", str(shipped), "-n", "3", "--out", str(paper), "--on-floor"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--on-floor" in err and "wall_gap" in err and len(err.splitlines()) == 1
    assert not paper.exists()
    report = tmp_path / "report"
    test = str(DATA / ROOM / "test.jsonl")
    argv = ["report", "--checkpoint", str(shipped), "--reference", test, "--out", str(report)]
    assert main([*argv, "--on-floor"]) == 2
    err = capsys.readouterr().err
    assert "--on-floor" in err and "wall_gap" in err and len(err.splitlines()) == 1
    assert not report.exists()
