"""Objects of one group kept apart (:mod:`grains_lite.model.apart`, ``GrainsConfig.apart``)."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import torch
from model_helpers import sampled_from_trees, tiny_config

from grains_lite.cli import main
from grains_lite.evaluation.collision_pairs import pairs_by_node
from grains_lite.lesson import DATA
from grains_lite.model import apart, occupancy, stepwise
from grains_lite.model.batched import sample_batch
from grains_lite.model.checkpoint import save_checkpoint
from grains_lite.model.data import denormalise_rel, fit_normalisation, prepare_trees
from grains_lite.model.network import GrainsVAE
from grains_lite.model.place import build_scenes, place_samples
from grains_lite.model.sample import latent, load_model, sample_scenes
from grains_lite.model.train import trees_of_scenes
from grains_lite.scenes.format import box_array, load_scenes
from grains_lite.scenes.geometry import overlapping
from grains_lite.scenes.labels import labels_for
from grains_lite.structure import relpos
from grains_lite.structure.tree import NodeType

ROOMS = ("bedroom", "living_room", "kitchen", "office")
CHECKPOINTS = DATA / "checkpoints"


def model_for(room: str, trees, **kw) -> tuple[GrainsVAE, list]:
    cfg = tiny_config(n_labels=len(labels_for(room)), norm="standard", apart=True, **kw)
    prepared = prepare_trees(trees, cfg)
    model = GrainsVAE(cfg, room)
    model.set_normalisation(fit_normalisation(prepared, cfg.norm, cfg.scale))
    return model, prepared


def kept_apart_rows(st) -> np.ndarray:
    return np.flatnonzero(np.isin(st.type, [int(t) for t in apart.KEPT_APART]))


@pytest.mark.parametrize("room", ROOMS)
def test_training_rooms_are_read_as_they_are(room):
    """The training rooms' own vectors, read with the rule, stay as they are and place every
    object where it stands: no group of theirs stacks one object on another."""
    trees = trees_of_scenes(load_scenes(DATA / room / "train.jsonl", room)[:150])
    model, prepared = model_for(room, trees)
    st = sampled_from_trees(model, prepared)
    assert len(kept_apart_rows(st)) >= 100
    before = st.rel.copy()
    ids = [str(i) for i in range(len(prepared))]
    scenes, _ = build_scenes(model, place_samples(model, st), ids, False)
    np.testing.assert_allclose(st.rel, before, atol=1e-6)
    for got, tree in zip(scenes, prepared, strict=True):
        want = box_array([n.box for n in tree.leaves()])
        np.testing.assert_allclose(box_array(got.objects)[:, :2], want[:, :2], atol=1e-5)


def stacked_room(room: str = "bedroom"):
    """A training room whose first COOC of two objects is given a vector whose most probable
    edge pair lines both objects up on both axes (the true pair second), and the pair."""
    scenes = load_scenes(DATA / room / "train.jsonl", room)[:200]
    trees = trees_of_scenes(scenes)
    for tree in trees:
        for node in tree.postorder():
            if node.type == NodeType.COOC and all(c.is_leaf for c in node.children):
                vec = np.asarray(node.relpos[0], dtype=float)
                true = int(np.argmax(vec[relpos.EDGE_CLASS]))
                lined_up = relpos.edge_class_index(1, 1)  # both boxes' low edges aligned
                if true == lined_up:
                    continue
                vec[relpos.OFFSETS] = 0.0
                vec[relpos.EDGE_CLASS] = 0.0
                vec[relpos.EDGE_CLASS.start + lined_up] = 0.9
                vec[relpos.EDGE_CLASS.start + true] = 0.5
                node.relpos = vec[None]
                return tree, true
    raise AssertionError("no COOC of two objects in the training rooms")


def test_a_stacked_pair_is_read_with_the_next_best_one():
    """Where the most probable edge pair puts one object onto the other, the rule reads the
    vector with the next one that keeps them apart (here the true pair), and only there."""
    tree, true = stacked_room()
    model, prepared = model_for("bedroom", [tree])
    plain = dataclasses.replace(model.cfg, apart=False)
    loose = copy.deepcopy(model)
    loose.cfg = plain
    st = sampled_from_trees(model, prepared)
    rooms = {}
    for name, m in (("argmax", loose), ("apart", model)):
        s = copy.deepcopy(st)
        rooms[name] = (build_scenes(m, place_samples(m, s), ["0"], False)[0][0], s)
    assert overlapping(rooms["argmax"][0])  # the stacked pair collides as decoded
    assert not overlapping(rooms["apart"][0])
    changed = np.flatnonzero(np.any(rooms["apart"][1].rel != st.rel, axis=(1, 2)))
    assert len(changed) == 1 and st.type[changed[0]] == NodeType.COOC
    read = rooms["apart"][1].rel[changed[0], 0]
    assert int(np.argmax(read[relpos.EDGE_CLASS])) == true


def test_each_pair_gets_its_own_offsets():
    """With one offset per edge pair the candidates carry the offsets the decoder gave each
    pair (the class 0 ones at entries 1, 2, classes 1..3 after the 28-D vector), the most
    probable first, and that one is the vector as decoded."""
    torch.manual_seed(0)
    model = GrainsVAE(tiny_config(rel_offsets="per_class"), "bedroom").eval()
    z = torch.randn(8, model.cfg.root_code, generator=torch.Generator().manual_seed(3))
    st = sample_batch(model, z)
    assert st.rel_head is not None and st.rel_head.shape[-1] == model.cfg.rel_out
    stats = model.normalisation()
    rows = np.flatnonzero(st.type != NodeType.BOX)
    for i in rows[:20]:
        head, rel = st.rel_head[i, 0], st.rel[i, 0]
        options = apart.candidates(model, rel, head)
        np.testing.assert_allclose(options[0], denormalise_rel(rel, stats), atol=1e-5)
        order = np.argsort(-rel[relpos.EDGE_CLASS], kind="stable")
        for option, pair in zip(options, order, strict=True):
            assert int(np.argmax(option[relpos.EDGE_CLASS])) == pair
            c1, c2 = pair % 4, pair // 4
            want = [
                head[1] if c1 == 0 else head[relpos.DIM + c1 - 1],
                head[2] if c2 == 0 else head[relpos.DIM + 3 + c2 - 1],
            ]
            metres = np.asarray(want) * stats["off_std"] + stats["off_mean"]
            np.testing.assert_allclose(option[relpos.OFFSETS], metres, atol=1e-5)


def test_sampled_groups_of_the_shipped_bedroom_model_keep_apart():
    """The shipped bedroom model's rooms collide within groups as decoded, never with the
    rule (what is left is between wall groups, which the rule does not touch)."""
    model = load_model(CHECKPOINTS / "bedroom.pt")
    scenes, trees, _ = sample_scenes(model, 200, 12345, with_report=True)
    plain = pairs_by_node(trees, "bedroom", scenes)
    plain_rate = np.mean([overlapping(s) for s in scenes])
    assert sum(v for k, v in plain.items() if k != "ROOT") >= 10
    model.cfg = dataclasses.replace(model.cfg, apart=True)
    scenes, trees, _ = sample_scenes(model, 200, 12345, with_report=True)
    kept = pairs_by_node(trees, "bedroom", scenes)
    assert set(kept) <= {"ROOT"}
    assert np.mean([overlapping(s) for s in scenes]) < plain_rate


@pytest.mark.parametrize("room", ["bedroom", "living_room"])
def test_only_the_nodes_that_may_stack_are_read_again(room, monkeypatch):
    """Re-reading only the nodes ``stacked_nodes`` names, and those above them, gives the
    vectors and rooms that re-reading every node gives, bit for bit, on 300 rooms of a shipped
    model, with far fewer nodes read."""
    model = load_model(CHECKPOINTS / f"{room}.pt")
    model.cfg = dataclasses.replace(model.cfg, apart=True)
    st = sample_batch(model, latent(model, 300, 7))
    decoded = st.rel.copy()
    reads = {"some": 0, "every": 0}
    read = apart.read_apart

    def counted(name):
        def f(*args):
            reads[name] += 1
            return read(*args)

        return f

    monkeypatch.setattr(apart, "read_apart", counted("some"))
    some = place_samples(model, st)
    every_st = sample_batch(model, latent(model, 300, 7))
    monkeypatch.setattr(apart, "stacked_nodes", lambda *args: None)  # every node read again
    monkeypatch.setattr(apart, "read_apart", counted("every"))
    every = place_samples(model, every_st)
    assert np.any(st.rel != decoded)  # the rule changed some vectors
    assert st.rel.tobytes() == every_st.rel.tobytes()
    assert some.boxes.tobytes() == every.boxes.tobytes()
    assert reads["some"] < reads["every"] / 3


def test_the_occupancy_sampler_gives_the_rooms_of_the_reference_parts(monkeypatch):
    """The shipped occupancy bedroom variant with the rule, sampled with the fast parts (maps
    from the cells near each box, only the nodes that may stack read again) and with the
    readable ones (every box against every point, every node read): the same rooms, bit for
    bit, and the rule changed some of them."""
    model = load_model(CHECKPOINTS / "variants" / "bedroom_occupancy.pt")
    plain = sample_scenes(model, 150, 4)
    model.cfg = dataclasses.replace(model.cfg, apart=True)
    fast = sample_scenes(model, 150, 4)
    monkeypatch.setattr(stepwise, "coverage", occupancy.coverage_reference)
    monkeypatch.setattr(apart, "stacked_nodes", lambda *args: None)
    readable = sample_scenes(model, 150, 4)

    def boxes(scenes):
        return np.concatenate([box_array(s.objects) for s in scenes]).tobytes()

    assert boxes(fast) == boxes(readable)
    assert boxes(fast) != boxes(plain)


def test_sample_apart_flag(tmp_path):
    """``grains-lite sample --apart`` samples the same codes with the rule: the same rooms'
    labels and sizes, objects moved apart within groups, fewer rooms with an overlap."""
    ckpt = str(CHECKPOINTS / "bedroom.pt")
    rooms = {}
    for name, flags in (("plain", []), ("apart", ["--apart"])):
        out = tmp_path / f"{name}.jsonl"
        args = ["sample", "--checkpoint", ckpt, "-n", "100", "--seed", "3", "--out", str(out)]
        assert main([*args, *flags]) == 0
        rooms[name] = load_scenes(out, "bedroom")
    for a, b in zip(rooms["plain"], rooms["apart"], strict=True):
        assert [o.category for o in a.objects] == [o.category for o in b.objects]
        np.testing.assert_allclose(box_array(a.objects)[:, 3:6], box_array(b.objects)[:, 3:6])
    rate = {k: np.mean([overlapping(s) for s in v]) for k, v in rooms.items()}
    assert rate["apart"] < rate["plain"]


def test_apart_refuses_a_model_without_relative_positions(tmp_path, capsys):
    """``--apart`` on a model whose vectors are not relative positions: one line naming the
    flag and the field, nothing written."""
    ckpt = tmp_path / "centre.pt"
    save_checkpoint(ckpt, GrainsVAE(tiny_config(position="center"), "bedroom"))
    out = tmp_path / "s.jsonl"
    argv = ["sample", "--checkpoint", str(ckpt), "-n", "3", "--out", str(out), "--apart"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--apart" in err and "position" in err and len(err.splitlines()) == 1
    assert not out.exists()
