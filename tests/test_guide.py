"""Guided sampling (grains_lite.model.guide): codes nudged in latent space."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from grains_lite.cli import main
from grains_lite.evaluation.metrics import overlapping
from grains_lite.lesson import DATA
from grains_lite.model.batched import grow_trees
from grains_lite.model.guide import GUIDE_SOFT, guide_codes, room_energy
from grains_lite.model.overlap import place_grown
from grains_lite.model.sample import latent, load_model, sample_scenes
from grains_lite.scenes.format import check_file
from grains_lite.structure import relpos

torch.set_num_threads(1)
CKPT = DATA / "checkpoints" / "bedroom.pt"


@pytest.fixture(scope="module")
def model():
    return load_model(CKPT)


@pytest.fixture(scope="module")
def guided(model):
    z = latent(model, 48, seed=5)
    return z, *guide_codes(model, z, steps=15)


def test_no_room_gets_worse_and_clean_rooms_keep_their_codes(model, guided):
    z, out, g = guided
    assert out.shape == z.shape
    assert np.all(g.energy_after <= g.energy_before)
    clean = g.energy_before == 0
    assert clean.any() and (~clean).any()  # the sample has both kinds
    assert torch.equal(out[torch.from_numpy(clean)], z[torch.from_numpy(clean)])
    assert np.all(g.shift[clean] == 0)
    assert g.energy_after.mean() < 0.5 * g.energy_before.mean()
    assert len(g.curve) == 16 and np.all(np.diff(g.curve) <= 1e-12)  # best so far: never up


def test_the_reported_energy_is_that_of_the_returned_codes(model, guided):
    _, out, g = guided
    with torch.no_grad():
        again = room_energy(model, out).double().numpy()
    np.testing.assert_allclose(again, g.energy_after, rtol=1e-5, atol=1e-9)


def test_guided_rooms_overlap_less(model):
    plain = sample_scenes(model, 60, seed=8)
    steered = sample_scenes(model, 60, seed=8, guide=20)
    before = np.mean([overlapping(s) for s in plain])
    after = np.mean([overlapping(s) for s in steered])
    assert before > 0.2 and after < before / 2


def test_same_seed_same_rooms_and_batching_changes_only_rounding(model, guided):
    z, out, g = guided
    again, _ = guide_codes(model, z, steps=15)
    assert torch.equal(again, out)
    chunked, gc = guide_codes(model, z, steps=15, batch=16)
    # The decoder's matrix products round differently for another batch size; where such a
    # rounding flips one argmax of a straight-through step, that code goes another way. So
    # almost every code agrees to rounding, and the rooms are as clean either way.
    same = (chunked - out).abs().max(1).values < 1e-4
    assert same.float().mean() >= 0.9
    assert abs(gc.energy_after.mean() - g.energy_after.mean()) < 0.25 * g.energy_before.mean()


def test_zero_steps_change_nothing_and_negative_steps_are_refused(model):
    z = latent(model, 8, seed=1)
    out, g = guide_codes(model, z, steps=0)
    assert torch.equal(out, z) and np.all(g.shift == 0) and len(g.curve) == 1
    with pytest.raises(ValueError, match="at least 0"):
        guide_codes(model, z, steps=-1)


def test_straight_through_keeps_the_rooms_and_reaches_the_blocks(model):
    z = latent(model, 20, seed=2)
    g = grow_trees(model, z)
    hard = place_grown(model, g)["boxes"]
    st = place_grown(model, g, GUIDE_SOFT, straight=True)["boxes"]
    assert torch.equal(hard, st)  # the forward pass is the sampled room
    rel = g.rel
    (grad_hard,) = torch.autograd.grad(hard[:, :2].sum(), rel, retain_graph=True)
    (grad_st,) = torch.autograd.grad(st[:, :2].sum(), rel)
    blocks = slice(relpos.EDGE_CLASS.start, relpos.ATTACH.stop)  # edge pairs, attachments
    assert grad_hard[..., blocks].abs().sum() == 0
    assert grad_st[..., blocks].abs().sum() > 0


def test_cli_sample_guide(tmp_path, capsys):
    out = tmp_path / "s.jsonl"
    base = ["sample", "--checkpoint", str(CKPT), "-n", "6", "--seed", "3", "--out", str(out)]
    assert main([*base, "--guide", "4"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["guided"]["steps"] == 4 and summary["guided"]["rooms"] == 6
    assert check_file(out, "bedroom")[1] == []
    assert main([*base, "--guide", "-1"]) == 2
    assert "at least 0" in capsys.readouterr().err
