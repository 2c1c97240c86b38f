"""The ablation switches of GrainsConfig (grains_lite/model/config.py; each layer implements its part)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from model_helpers import sampled_from_trees

from grains_lite.evaluation.metrics import evaluate
from grains_lite.evaluation.report import make_report
from grains_lite.model.batched import batch_loss, sample_batch
from grains_lite.model.checkpoint import model_from_checkpoint, read_checkpoint
from grains_lite.model.config import ABLATIONS, GrainsConfig, is_default, rel_mask
from grains_lite.model.data import (
    fit_normalisation,
    flatten_trees,
    make_batch,
    prepare_trees,
)
from grains_lite.model.encode import decode_tree, encode_tree
from grains_lite.model.network import GrainsVAE
from grains_lite.model.place import build_scenes, place_samples
from grains_lite.model.sample import decode_codes, latent, place_trees
from grains_lite.model.train import train_model, trees_of_scenes
from grains_lite.scenes.format import Scene, load_scenes
from grains_lite.scenes.labels import labels_for
from grains_lite.structure.tree import Node, NodeType

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data_samples" / "bedroom"
CKPT = REPO / "data_samples" / "checkpoints" / "bedroom.pt"
ROOM = "bedroom"
VARIANTS = ABLATIONS
# tiny matrices: one thread avoids OpenMP spinning on a busy machine
torch.set_num_threads(1)
TINY = dict(code=32, hidden=64, root_code=48, root_hidden=64, norm="standard")


def config(switches: dict) -> GrainsConfig:
    return GrainsConfig(n_labels=len(labels_for(ROOM)), **TINY, **switches)


@pytest.fixture(scope="module")
def scenes() -> list[Scene]:
    return load_scenes(DATA / "train.jsonl", ROOM)[:20]


@pytest.fixture(scope="module")
def trees(scenes) -> list[Node]:
    return trees_of_scenes(scenes)


def types_of(tree: Node) -> list[NodeType]:
    return [n.type for n in tree.postorder()]


def test_defaults_are_the_full_model():
    cfg = GrainsConfig(n_labels=20)
    assert (cfg.wall_root, cfg.position, cfg.attach_align, cfg.labels) == (
        "full",
        "relative",
        True,
        True,
    )
    assert is_default(cfg) and cfg.top_code == cfg.root_code and cfg.leaf_dim == 23
    assert not is_default(dataclasses.replace(cfg, labels=False))
    with pytest.raises(ValueError, match="wall_root"):
        GrainsConfig(n_labels=20, wall_root="walls")
    with pytest.raises(ValueError, match="labels=False"):
        GrainsConfig(n_labels=20, labels=False, norm="label")


def test_old_checkpoint_loads_and_default_path_matches_reference(tmp_path):
    """A checkpoint written before the switches existed (the shipped one with the switch
    fields removed) gives the full model, and its batched samples equal the recursive
    reference path's (decode_tree + reconstruct)."""
    ckpt = read_checkpoint(CKPT)
    for name in ("wall_root", "position", "attach_align", "labels"):
        ckpt["config"].pop(name, None)
    old = tmp_path / "old.pt"
    torch.save(ckpt, old)
    model = model_from_checkpoint(old)
    assert is_default(model.cfg)
    assert set(model.enc) == {"supp", "cooc", "surr", "wall", "root"}
    assert set(model.state_dict()) == set(ckpt["model"])
    z = latent(model, 8, 0)
    batched, _, _ = decode_codes(model, z, [f"s{i}" for i in range(8)], snap=False)
    trees = [decode_tree(model, z[i : i + 1])[0] for i in range(8)]
    reference = place_trees(model, trees, [f"s{i}" for i in range(8)])
    for a, b in zip(batched, reference, strict=True):
        assert [o.category for o in a.objects] == [o.category for o in b.objects]
        for p, q in zip(a.objects, b.objects, strict=True):
            assert np.allclose(p.center, q.center, atol=1e-6)
            assert np.allclose(p.size, q.size, atol=1e-6)


def test_full_model_trees_are_untouched(trees):
    out = prepare_trees(trees, config({}))
    assert all(a is b for a, b in zip(out, trees, strict=True))
    # labels=False keeps the trees too: the label is dropped at the network's input
    out = prepare_trees(trees, config({"labels": False}))
    assert all(a is b for a, b in zip(out, trees, strict=True))


@pytest.mark.parametrize("name", list(VARIANTS))
def test_data_transform(name, trees):
    cfg = config(VARIANTS[name])
    before = [n.relpos.copy() for n in trees[0].postorder() if not n.is_leaf]
    out = prepare_trees(trees, cfg)
    after = [n.relpos for n in trees[0].postorder() if not n.is_leaf]
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))  # input kept
    for t, src in zip(out, trees, strict=True):
        types = types_of(t)
        cats = sorted(n.box.category for n in t.leaves())
        assert cats == sorted(n.box.category for n in src.leaves())
        rel = np.concatenate([n.relpos for n in t.postorder() if not n.is_leaf])
        if cfg.wall_root == "none":
            assert NodeType.WALL not in types and NodeType.ROOT not in types
            assert t.type == NodeType.SUPPORT and t.children[0].box.category == "floor"
        elif cfg.wall_root == "wall_only":
            assert NodeType.ROOT not in types
            assert t.type == NodeType.SUPPORT and t.children[1].type == NodeType.WALL
            assert [c.type for c in t.children[1].children] == [NodeType.WALL] * 2
        else:
            assert t.type == NodeType.ROOT
        if cfg.position == "absolute":
            assert not rel[:, 3:].any()
        elif cfg.position == "center":
            assert not rel[:, 3:23].any() and np.all(rel[:, 23:].sum(1) == 1)
        else:
            assert np.all(rel[:, 3:19].sum(1) == 1)
        if not cfg.attach_align:
            assert not rel[:, 19:].any()


@pytest.mark.parametrize("name", list(VARIANTS))
def test_placement_inverts_the_data_transform(name, trees):
    """Every variant's trees placed by the sampler's placement give the scenes back."""
    cfg = config(VARIANTS[name])
    prepared = prepare_trees(trees, cfg)
    model = GrainsVAE(cfg, ROOM)
    model.set_normalisation(fit_normalisation(prepared, cfg.norm, cfg.scale))
    st = sampled_from_trees(model, prepared)
    scenes, gaps = build_scenes(model, place_samples(model, st), [str(i) for i in range(20)], False)
    assert np.all(gaps < 1e-4)
    for s, t in zip(scenes, prepared, strict=True):
        want = [n.box for n in t.leaves()]
        assert len(s.objects) == len(want)
        for got, w in zip(s.objects, want, strict=True):
            if cfg.labels:
                assert got.category == w.category
            assert np.allclose(got.center, w.center, atol=1e-4), (name, w.category)
            d = (got.yaw - w.yaw + np.pi) % (2 * np.pi) - np.pi
            assert abs(d) < 1e-4


def test_mismatched_trees_are_refused(trees):
    model = GrainsVAE(config({"wall_root": "none"}), ROOM)
    model.set_normalisation(fit_normalisation(trees, "standard", 7.0))
    flat = flatten_trees(trees, model.labels, model.normalisation())
    with pytest.raises(ValueError, match="prepare_trees"):
        batch_loss(model, make_batch(flat, np.arange(4)))


@pytest.mark.parametrize("name", list(VARIANTS))
def test_train_sample_evaluate(name, trees, tmp_path):
    cfg = config(VARIANTS[name])
    prepared = prepare_trees(trees, cfg)
    model, log = train_model(
        prepared, ROOM, tmp_path / "m.pt", 2, cfg=cfg, batch_size=10, show_progress=False
    )
    assert len(log) == 2 and np.isfinite(log[-1]["total"])
    names = set(model.enc)
    assert ("root" in names) == (cfg.wall_root == "full")
    assert ("wall" in names) == (cfg.wall_root != "none")
    assert model.sampler.mu.out_features == cfg.top_code
    assert model.box_dec.linear.out_features == (23 if cfg.labels else 3)
    if not cfg.labels:  # mean sizes fitted in training, stored with the checkpoint
        n_leaves = sum(len(t.leaves()) for t in prepared)
        assert int(model.label_count.sum()) == 2 * n_leaves
        again = model_from_checkpoint(tmp_path / "m.pt")
        assert torch.equal(again.label_size, model.label_size)
    st = sample_batch(model, latent(model, 20, 0))
    out_rel = st.rel[st.type != NodeType.BOX]
    assert not (out_rel * (1 - rel_mask(cfg))).any()  # masked entries not predicted
    ids = [f"{ROOM}_{name}_{i:06d}" for i in range(20)]
    samples, _, rep = decode_codes(model, latent(model, 20, 0), ids, snap=False)
    assert len(samples) == 20 and all(isinstance(s, Scene) for s in samples)
    if cfg.wall_root != "none":
        assert all(len(s.walls) == 4 and s.floor is not None for s in samples)
    res = evaluate(samples, load_scenes(DATA / "test.jsonl", ROOM)[:30])
    assert res["samples"] == 20 and 0.0 <= res["valid"] <= 1.0
    assert rep.summary()["n"] == 20
    if cfg.labels:
        return
    objs = {o.category for s in samples for o in s.furniture}
    assert objs <= set(labels_for(ROOM)) - {"floor", "wall"}


def test_rooms_without_four_walls_still_score(tmp_path):
    """A "none" sample set with missing walls and floors: Scenes, evaluate and make_report."""
    cfg = config({"wall_root": "none"})
    torch.manual_seed(0)
    model = GrainsVAE(cfg, ROOM).eval()  # untrained: any number of walls, often no floor
    samples, _, rep = decode_codes(
        model, latent(model, 12, 1), [f"x{i}" for i in range(12)], snap=True
    )
    walls = [len(s.walls) for s in samples]
    assert any(w != 4 for w in walls)
    assert all(np.isinf(g) for g, w in zip(rep.closure_before_snap, walls, strict=True) if w != 4)
    ref = load_scenes(DATA / "test.jsonl", ROOM)[:10]
    res = evaluate(samples, ref)
    assert res["valid"] < 1.0
    report = make_report(samples, ref, ref, tmp_path, figures=False)
    assert report["metrics"]["samples"] == 12 and (tmp_path / "report.json").exists()


def test_recursive_path_names_the_variant(trees):
    model = GrainsVAE(config({"wall_root": "wall_only"}), ROOM)
    with pytest.raises(NotImplementedError, match="wall_root='wall_only'"):
        encode_tree(model, prepare_trees(trees[:1], model.cfg)[0])
    with pytest.raises(NotImplementedError, match="labels=False"):
        decode_tree(GrainsVAE(config({"labels": False}), ROOM), torch.zeros(1, 48))
