"""What the shipped checkpoints deliver, on 200 samples each (one thread, about 10 s a room type).

These bars used to be asserted inside lessons 06 and 11; a lesson shows the figures, the tests
keep them. The full figures (1,000 samples) are in ``data_samples/checkpoints/<room>.eval.json``.

- Walls close before snapping in at least 90% of the rooms (the closure term, ``w_close``).
- Guided sampling (:mod:`grains_lite.model.guide`, ``GUIDE_STEPS`` steps) brings the rooms with
  overlapping floor objects to at most 10%, from more than that as drawn, without making any
  room worse, while objects stay inside the room (at least 97%) and the category frequencies
  stay close to the real rooms' (KL at most 0.05). On these 200 codes the guided rooms overlap
  in 3-5% of the cases, with 99.4-99.8% of the objects inside and a KL of 0.030-0.043.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from grains_lite.evaluation.metrics import evaluate
from grains_lite.lesson import DATA
from grains_lite.model.guide import GUIDE_STEPS, guide_codes
from grains_lite.model.sample import decode_codes, latent, load_model
from grains_lite.scenes.format import load_scenes

N = 200
ROOMS = ("bedroom", "living_room", "kitchen", "office")


@pytest.fixture(scope="module", params=ROOMS)
def shipped(request):
    room = request.param
    path = DATA / "checkpoints" / f"{room}.pt"
    if not path.exists():
        pytest.skip(f"no shipped checkpoint {path.name}")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model = load_model(path)
        z0 = latent(model, N, seed=0)
        ids = [f"{room}_{i}" for i in range(N)]
        drawn, _, report = decode_codes(model, z0, ids)
        z, guidance = guide_codes(model, z0, steps=GUIDE_STEPS)
        guided, _, _ = decode_codes(model, z, ids)
    finally:
        torch.set_num_threads(threads)
    test = load_scenes(DATA / room / "test.jsonl")[:200]
    train = load_scenes(DATA / room / "train.jsonl")[:300]
    return {
        "room": room,
        "report": report,
        "guidance": guidance,
        "drawn": evaluate(drawn, test, train),
        "guided": evaluate(guided, test, train),
    }


def test_shipped_rooms_close_before_snapping(shipped):
    closed = shipped["report"].summary()["closed_within_5cm_before_snap"]
    assert closed >= 0.9, f"{shipped['room']}: walls closed in {closed:.1%} of the rooms"


def test_guidance_never_makes_a_room_worse(shipped):
    g = shipped["guidance"]
    assert np.all(g.energy_after <= g.energy_before)
    assert g.energy_after.mean() < g.energy_before.mean()


def test_guided_rooms_keep_their_objects_apart(shipped):
    drawn, guided = shipped["drawn"], shipped["guided"]
    assert guided["valid"] == 1.0 and guided["samples"] == N
    assert guided["overlap_scenes"] <= 0.10 < drawn["overlap_scenes"], (
        shipped["room"],
        drawn["overlap_scenes"],
        guided["overlap_scenes"],
    )


def test_guided_rooms_stay_plausible(shipped):
    guided = shipped["guided"]
    assert guided["inside"] >= 0.97, (shipped["room"], guided["inside"])
    assert guided["category_kl"] <= 0.05, (shipped["room"], guided["category_kl"])
