"""Bars on the shipped checkpoints that lessons 05 and 11 show (the lessons print, these check).

- every sampled room is a valid scene (lesson 05, section 6);
- with this repository's closure term, the shipped bedroom model's sampled rooms close within
  5 cm before the walls are snapped in at least 90% of rooms (lesson 11).
"""

from __future__ import annotations

import pytest
import torch

from grains_lite.evaluation.metrics import evaluate
from grains_lite.lesson import DATA
from grains_lite.model.sample import load_model, sample_scenes
from grains_lite.scenes.format import load_scenes

CHECKPOINT = DATA / "checkpoints" / "bedroom.pt"
N_SAMPLES = 200


@pytest.fixture(scope="module")
def shipped():
    if not CHECKPOINT.exists():
        pytest.skip(f"{CHECKPOINT} not trained yet (scripts/train_all.py writes it)")
    torch.set_num_threads(1)
    return load_model(CHECKPOINT)


def test_shipped_bedroom_samples_are_valid(shipped):
    reference = load_scenes(DATA / "bedroom" / "test.jsonl")[:100]
    summary = evaluate(sample_scenes(shipped, N_SAMPLES, seed=0), reference)
    assert summary["samples"] == N_SAMPLES
    assert summary["valid"] == 1.0


def test_shipped_bedroom_rooms_close_before_snapping(shipped):
    assert shipped.cfg.w_close > 0  # trained with the closure term
    _, _, report = sample_scenes(shipped, N_SAMPLES, seed=0, with_report=True)
    closed = report.summary()["closed_within_5cm_before_snap"]
    assert closed >= 0.9, f"only {closed:.1%} of sampled rooms close within 5 cm"
