"""The ROOT decoder switch (``GrainsConfig.root_decoder``): the paper's RootDec and the
coordinated CoordRootDec both train and sample, the coordinated one on the recursive and the
batched path alike, through checkpoints, and configs that predate the switch load as the paper's."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from model_helpers import (
    ROOM,
    assert_recursive_equals_batched,
    assert_sampling_recursive_equals_batched,
    assert_train_flag,
    random_trees,
    tiny_config,
)

from grains_lite.lesson import DATA
from grains_lite.model import modules as m
from grains_lite.model.checkpoint import (
    CheckpointError,
    check_compatible,
    model_from_checkpoint,
    read_checkpoint,
    save_checkpoint,
    stored_config,
)
from grains_lite.model.config import ROOT_DECODERS, GrainsConfig, shipped_config
from grains_lite.model.network import ROOT_DECODER_CLASSES, GrainsVAE
from grains_lite.model.sample import sample_scenes
from grains_lite.model.train import train_model
from grains_lite.scenes.format import check_scene_dict
from grains_lite.structure.tree import NodeType

torch.set_num_threads(1)  # tiny matrices: one thread avoids OpenMP spinning on a busy machine
DECODERS = {"paper": m.RootDec, "coordinated": m.CoordRootDec, "occupancy": m.OccupancyRootDec}


def make_model(root_decoder: str, seed: int = 0, **kw) -> GrainsVAE:
    torch.manual_seed(seed)
    return GrainsVAE(tiny_config(root_decoder=root_decoder, **kw), ROOM)


def test_default_is_the_papers_and_the_switch_picks_the_class():
    assert tuple(ROOT_DECODER_CLASSES) == ROOT_DECODERS == tuple(DECODERS)
    assert tiny_config().root_decoder == "paper"
    assert shipped_config(20).root_decoder == "paper"
    for name, cls in DECODERS.items():
        model = make_model(name)
        assert type(model.decoder(NodeType.ROOT)) is cls
        assert type(model.encoder(NodeType.ROOT)) is m.RootEnc  # the encoder is shared


def test_check_config_names_the_field():
    with pytest.raises(ValueError, match="root_decoder='sequential'"):
        tiny_config(root_decoder="sequential")
    with pytest.raises(ValueError, match="needs the ROOT node"):
        tiny_config(root_decoder="coordinated", wall_root="none")


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_decoder_interface(name):
    cfg = tiny_config(root_decoder=name)
    torch.manual_seed(0)
    with torch.no_grad():
        codes, rel = DECODERS[name](cfg)(torch.randn(3, cfg.root_code))
    assert len(codes) == 5 and all(c.shape == (3, cfg.code) for c in codes)
    assert all(float(c.abs().max()) <= 1.0 for c in codes)  # tanh codes
    assert rel.shape == (3, 4, 28)


def test_coordinated_walls_depend_on_what_was_decoded_before():
    """Changing how the floor is emitted changes the walls of the coordinated decoder only:
    in the paper's, the floor's output rows feed nothing else."""
    cfg = tiny_config()
    z = torch.randn(4, cfg.root_code, generator=torch.Generator().manual_seed(1))
    torch.manual_seed(0)
    paper, coord = m.RootDec(cfg), m.CoordRootDec(cfg)
    with torch.no_grad():
        before = [paper(z), coord(z)]
        paper.out.weight[: cfg.code] += 0.5  # the floor code's rows
        coord.floor.weight += 0.5
        after = [paper(z), coord(z)]
    (p0, pr0), (c0, cr0) = before
    (p1, pr1), (c1, cr1) = after
    assert not torch.allclose(p0[0], p1[0]) and not torch.allclose(c0[0], c1[0])
    for k in range(1, 5):
        torch.testing.assert_close(p0[k], p1[k], atol=0, rtol=0)
        assert float((c0[k] - c1[k]).abs().max()) > 1e-4
    torch.testing.assert_close(pr0, pr1, atol=0, rtol=0)
    assert float((cr0 - cr1).abs().max()) > 1e-4


def _train(tmp_path, name: str, epochs: int = 15):
    return train_model(
        random_trees(12, seed=7),
        ROOM,
        tmp_path / f"{name}.pt",
        epochs,
        cfg=tiny_config(root_decoder=name),
        batch_size=5,
        seed=0,
        show_progress=False,
        lr_schedule="constant",
    )


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_trains_and_samples(tmp_path, name):
    model, log = _train(tmp_path, name)
    assert type(model.decoder(NodeType.ROOT)) is DECODERS[name]
    assert log[-1]["total"] < 0.8 * log[0]["total"]
    assert log[-1]["relpos"] < log[0]["relpos"]  # the ROOT's vectors are part of it
    scenes = sample_scenes(model, 12, seed=3)
    assert len(scenes) == 12
    for s in scenes:
        assert check_scene_dict(s.to_dict(), ROOM) == []
        assert len(s.walls) == 4 and s.floor is not None


def test_coordinated_recursive_loss_equals_batched():
    model = make_model("coordinated", seed=2, label_loss="ce", w_room=3.0)
    terms, grads = assert_recursive_equals_batched(model, random_trees(7, seed=1))
    assert float(terms["relpos"]) > 0
    assert float(grads["dec.root.cell.weight_hh"].abs().sum()) > 0  # the state is trained


def test_coordinated_sampling_recursive_equals_batched():
    model = make_model("coordinated", seed=4, max_depth=4, max_nodes=10_000)
    z = torch.randn(6, model.cfg.root_code, generator=torch.Generator().manual_seed(0))
    # more internal nodes than the roots: the walls' groups were compared too
    assert assert_sampling_recursive_equals_batched(model, z) > len(z)


@pytest.mark.parametrize("release", [False, True], ids=["full", "release"])
def test_coordinated_checkpoint_saves_loads_and_samples_the_same(tmp_path, release):
    model = make_model("coordinated", seed=5).eval()
    path = tmp_path / "coord.pt"
    save_checkpoint(path, model, release=release)
    loaded = model_from_checkpoint(path)
    assert loaded.cfg == model.cfg and loaded.cfg.root_decoder == "coordinated"
    assert type(loaded.decoder(NodeType.ROOT)) is m.CoordRootDec
    if release:  # float16 weights: the loaded model is what a release samples with
        model = loaded
        loaded = model_from_checkpoint(path)
    a = [s.to_json() for s in sample_scenes(model, 10, seed=1)]
    b = [s.to_json() for s in sample_scenes(loaded, 10, seed=1)]
    assert a == b


def test_resume_refuses_the_other_root_decoder(tmp_path):
    _train(tmp_path, "coordinated", epochs=1)
    path = tmp_path / "coordinated.pt"
    ckpt = read_checkpoint(path)
    check_compatible(path, ckpt, ROOM, tiny_config(root_decoder="coordinated"))
    with pytest.raises(CheckpointError, match="root_decoder: coordinated"):
        check_compatible(path, ckpt, ROOM, tiny_config())


def test_config_without_the_field_loads_as_paper(tmp_path):
    d = tiny_config().to_dict()
    del d["root_decoder"]
    assert GrainsConfig.from_dict(d).root_decoder == "paper"
    model = make_model("paper", seed=6).eval()
    path = tmp_path / "old.pt"
    save_checkpoint(path, model)
    ckpt = read_checkpoint(path)
    del ckpt["config"]["root_decoder"]  # as written before the switch existed
    old = model_from_checkpoint(path, ckpt)
    assert old.cfg.root_decoder == "paper" and type(old.decoder(NodeType.ROOT)) is m.RootDec
    for k, v in model.state_dict().items():
        torch.testing.assert_close(old.state_dict()[k], v, atol=0, rtol=0)
    # the shipped checkpoints predate the field: they load with the paper's decoder
    shipped = read_checkpoint(DATA / "checkpoints" / "bedroom.pt")
    assert "root_decoder" not in shipped["config"]
    assert type(model_from_checkpoint("bedroom.pt", shipped).decoder(NodeType.ROOT)) is m.RootDec


def test_the_train_command_takes_the_root_decoder(tmp_path, capsys):
    assert_train_flag(tmp_path, capsys, "--root-decoder", "sideways", "coordinated", "root_decoder")


def test_the_shipped_coordinated_bedroom_is_the_shipped_recipe_with_the_other_root():
    """Lesson 13's second model: the shipped bedroom config but for the ROOT decoder; its
    recursive and batched sampling agree to 1e-5 at full size, as the tiny models' do."""
    path = DATA / "checkpoints" / "variants" / "bedroom_coordinated.pt"
    shipped = DATA / "checkpoints" / "bedroom.pt"
    ckpt = read_checkpoint(path)
    coord = stored_config(path, ckpt)
    paper = stored_config(shipped, read_checkpoint(shipped))
    assert coord.root_decoder == "coordinated" and paper.root_decoder == "paper"
    assert dataclasses.replace(coord, root_decoder="paper") == paper
    assert ckpt["extra"]["seed"] == 1 and len(ckpt["extra"]["log"]) == 200
    model = model_from_checkpoint(path, ckpt)
    assert type(model.decoder(NodeType.ROOT)) is m.CoordRootDec
    z = torch.randn(12, model.cfg.root_code, generator=torch.Generator().manual_seed(4))
    with torch.no_grad():
        assert assert_sampling_recursive_equals_batched(model, z) > 12
