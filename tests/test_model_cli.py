"""The train and sample commands end to end on a few synthetic scenes."""

from __future__ import annotations

import json

import pytest
import torch

from grains_lite.cli import main
from grains_lite.scenes.format import save_scenes
from grains_lite.scenes.synth import generate_scenes

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    save_scenes(d / "bed.jsonl", generate_scenes("bedroom", 6, seed=3))
    save_scenes(d / "office.jsonl", generate_scenes("office", 3, seed=4))
    return d


def test_train_resume_sample_validate(data, capsys):
    ckpt = data / "m.pt"
    base = ["train", "--room", "bedroom", "--data", str(data / "bed.jsonl"), "--out", str(ckpt)]
    assert main([*base, "--epochs", "1", "--batch-size", "4", "--seed", "2"]) == 0
    assert main([*base, "--epochs", "1", "--batch-size", "4", "--seed", "2", "--resume"]) == 0
    log = [json.loads(x) for x in (data / "m.log.jsonl").read_text().splitlines()]
    assert [e["epoch"] for e in log] == [1, 2]
    assert all(k in log[0] for k in ("total", "leaf", "relpos", "class", "kl"))
    out = data / "s.jsonl"
    assert main(["sample", "--checkpoint", str(ckpt), "-n", "5", "--out", str(out)]) == 0
    assert main(["validate", str(out), "--room", "bedroom"]) == 0
    capsys.readouterr()
    # a checkpoint of another room type, and data of another room type
    other = ["train", "--room", "office", "--data", str(data / "office.jsonl"), "--out", str(ckpt)]
    assert main([*other, "--epochs", "1", "--resume"]) == 2
    assert "room type 'bedroom', not 'office'" in capsys.readouterr().err
    wrong = ["train", "--room", "bedroom", "--data", str(data / "office.jsonl")]
    assert main([*wrong, "--out", str(data / "x.pt"), "--epochs", "1"]) == 2
    err = capsys.readouterr().err
    assert "office.jsonl" in err and "room_type" in err


def test_encode_then_decode_a_scene(data):
    from grains_lite.model.sample import decode_latent, encode_scene, load_model
    from grains_lite.scenes.format import check_scene_dict, load_scenes

    model = load_model(data / "m.pt")
    scene = load_scenes(data / "bed.jsonl")[0]
    z = encode_scene(model, scene)
    assert z.shape == (model.cfg.root_code,) and torch.isfinite(z).all()
    out = decode_latent(model, z, scene_id="again")
    assert out.id == "again" and check_scene_dict(out.to_dict(), "bedroom") == []
