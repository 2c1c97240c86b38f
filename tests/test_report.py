"""Real-vs-generated classifier, the baseline without hierarchy, and report.json."""

import json

import pytest

from grains_lite.evaluation.baseline import fit_baseline, sample_baseline
from grains_lite.evaluation.metrics import evaluate
from grains_lite.evaluation.realfake import CHANNELS, rasterize, real_vs_fake
from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.geometry import contract_problems
from grains_lite.scenes.synth import generate_scenes


@pytest.fixture(scope="module")
def beds():
    return generate_scenes("bedroom", 160, seed=51)


def emptied(scenes):
    """Every scene with its furniture removed but one wardrobe-sized box in a corner."""
    out = []
    for s in scenes:
        lx, ly = s.floor.size[:2]
        box = Box("rug", (-lx / 2 + 0.8, -ly / 2 + 0.8, 0.01), (1.6, 1.6, 0.02), 0.0)
        out.append(Scene(s.room_type, s.id, [s.floor, *s.walls, box]))
    return out


def test_rasterize_shapes_and_contents(beds):
    img = rasterize(beds[:3], size=32)
    assert img.shape == (3, CHANNELS, 32, 32)
    assert img.min() >= 0 and img.max() <= 2
    assert (img[:, 0] > 0).mean() > 0.1  # the floor
    assert img[:, 1].max() == pytest.approx(1.0, abs=0.1)  # beds, front edge near 1


def test_classifier_separates_clearly_different_sets(beds):
    res = real_vs_fake(beds[:60], emptied(beds[100:]), repeats=1, epochs=5, size=32)
    assert res.mean > 0.85


def test_classifier_is_near_chance_on_two_halves(beds):
    res = real_vs_fake(beds[:60], beds[100:], repeats=2, epochs=4, size=32)
    assert abs(res.mean - 0.5) < 0.2
    s = res.summary()
    assert s["repeats"] == 2 and len(s["accuracies"]) == 2 and s["n_per_class"] == 60


def test_baseline_scenes_are_valid(beds):
    scenes = sample_baseline(beds, 50, seed=3)
    assert len(scenes) == 50
    assert scenes[0].id != scenes[1].id
    m = evaluate(scenes, beds)
    assert m["valid"] == 1.0 and m["walls_closed"] == 1.0
    assert m["inside"] > 0.98
    lo, hi = fit_baseline(beds).total_range
    assert all(lo <= len(s.furniture) <= hi for s in scenes)
    # floor and walls follow the contract exactly
    for s in scenes[:10]:
        assert not [
            p for p in contract_problems(s, 0, 99) if p.startswith(("floor not", "wall with"))
        ]
    again = sample_baseline(beds, 50, seed=3)
    assert [s.to_json() for s in again] == [s.to_json() for s in scenes]
    assert m["category_kl"] < 0.2


def test_baseline_lacks_relations(beds):
    scenes = sample_baseline(beds, 100, seed=4)
    assert evaluate(scenes, beds)["supported"] < 0.5


def test_report_json_has_every_key(beds, tmp_path):
    from grains_lite.evaluation.baseline import sample_baseline
    from grains_lite.evaluation.report import REPORT_KEYS, make_report

    samples = sample_baseline(beds[:100], 24, seed=1)
    rep = make_report(
        samples,
        beds[100:124],
        beds[:60],
        tmp_path / "rep",
        name="baseline",
        realfake=dict(repeats=1, epochs=2, size=32),
    )
    on_disk = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert set(REPORT_KEYS) <= set(on_disk)
    assert on_disk["metrics"]["valid"] == 1.0
    assert 0 <= on_disk["cooccurrence"]["mean_similarity"] <= 1
    assert set(on_disk["relative_positions"]) == {"stand_in_bed", "chair_in_desk"}
    assert 0 <= on_disk["kernel"]["nearest_train_similarity_mean"] <= 1
    assert on_disk["real_vs_fake"]["repeats"] == 1
    assert set(on_disk["reference"]) >= {"cooccurrence", "kernel", "relative_positions"}
    for name in on_disk["figures"]:
        assert (tmp_path / "rep" / name).stat().st_size > 1000
    assert rep["name"] == "baseline"


def test_report_command(beds, tmp_path):
    from model_helpers import tiny_config

    from grains_lite.cli import main
    from grains_lite.evaluation.report import REPORT_KEYS
    from grains_lite.model.train import train_model, trees_of_scenes
    from grains_lite.scenes.format import save_scenes

    ckpt = tmp_path / "tiny.pt"
    train_model(
        trees_of_scenes(beds[:20]), "bedroom", ckpt, 1, cfg=tiny_config(), show_progress=False
    )
    save_scenes(tmp_path / "test.jsonl", beds[100:120])
    save_scenes(tmp_path / "train.jsonl", beds[:40])
    out = tmp_path / "out"
    args = ["report", "--checkpoint", str(ckpt), "--reference", str(tmp_path / "test.jsonl")]
    args += ["--train", str(tmp_path / "train.jsonl"), "-n", "8", "--out", str(out)]
    args += ["--realfake-repeats", "1", "--realfake-epochs", "1", "--device", "cpu"]
    assert main(args) == 0
    rep = json.loads((out / "report.json").read_text())
    assert set(REPORT_KEYS) - {"figures"} <= set(rep) and rep["metrics"]["samples"] == 8
    assert "guided" not in rep["extra"]["sampler"]
    assert main([*args, "--guide", "2"]) == 0  # the same rooms' codes, guided first
    rep = json.loads((out / "report.json").read_text())
    assert rep["extra"]["sampler"]["guided"]["steps"] == 2 and rep["metrics"]["samples"] == 8
    assert main([*args, "--guide", "-3"]) == 2
    assert main(["report", "--checkpoint", str(tmp_path / "missing.pt"), "--reference",
                 str(tmp_path / "test.jsonl"), "--out", str(out)]) == 2  # fmt: skip


def test_ablation_switches_fail_clearly():
    import importlib.util
    from pathlib import Path

    from model_helpers import tiny_config

    path = Path(__file__).resolve().parent.parent / "scripts" / "train_ablations.py"
    spec = importlib.util.spec_from_file_location("train_ablations", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    base = tiny_config()
    assert mod.variant_config(base, "full") == base
    for variant, switches in mod.VARIANTS.items():
        missing = [k for k in switches if not hasattr(base, k)]
        if missing:
            with pytest.raises(SystemExit, match="not available"):
                mod.variant_config(base, variant)
        else:
            cfg = mod.variant_config(base, variant)
            assert all(getattr(cfg, k) == v for k, v in switches.items())
