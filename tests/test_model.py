"""The RvNN-VAE modules, the recursive and batched paths, training, resume and checkpoints."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from model_helpers import (
    ROOM,
    assert_recursive_equals_batched,
    assert_sampling_recursive_equals_batched,
    random_trees,
    tiny_config,
)

from grains_lite.model import modules as m
from grains_lite.model.batched import encode_batch, levels, sample_batch
from grains_lite.model.checkpoint import (
    CheckpointError,
    check_compatible,
    model_from_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from grains_lite.model.data import (
    denormalise_size,
    fit_normalisation,
    flatten_trees,
    leaf_vector,
    make_batch,
    normalise_leaf,
)
from grains_lite.model.encode import decode_tree, encode_tree
from grains_lite.model.network import GrainsVAE
from grains_lite.model.train import (
    FINAL_LEARNING_RATE,
    LEARNING_RATE,
    learning_rate,
    train_model,
)

# tiny matrices: one thread avoids OpenMP spinning on a busy machine
torch.set_num_threads(1)


def make_model(seed: int = 0, **kw) -> GrainsVAE:
    torch.manual_seed(seed)
    return GrainsVAE(tiny_config(**kw), ROOM)


def test_module_shapes():
    cfg = tiny_config()
    b, n = 3, cfg.code
    assert m.BoxEnc(cfg)(torch.zeros(b, cfg.leaf_dim)).shape == (b, n)
    assert m.BoxDec(cfg)(torch.zeros(b, n)).shape == (b, cfg.leaf_dim)
    for enc, dec, k in [
        (m.SuppEnc, m.SuppDec, 2),
        (m.CoocEnc, m.CoocDec, 2),
        (m.WallEnc, m.WallDec, 2),
        (m.SurrEnc, m.SurrDec, 3),
    ]:
        y = enc(cfg)([torch.zeros(b, n)] * k, torch.zeros(b, k - 1, 28))
        assert y.shape == (b, n)
        codes, rel = dec(cfg)(y)
        assert len(codes) == k and all(c.shape == (b, n) for c in codes)
        assert rel.shape == (b, k - 1, 28)
    root = m.RootEnc(cfg)([torch.zeros(b, n)] * 5, torch.zeros(b, 4, 28))
    assert root.shape == (b, cfg.root_code)
    codes, rel = m.RootDec(cfg)(root)
    assert len(codes) == 5 and codes[0].shape == (b, n) and rel.shape == (b, 4, 28)
    assert m.NodeClassifier(cfg)(torch.zeros(b, n)).shape == (b, 5)
    mu, logvar = m.Sampler(cfg)(root)
    assert mu.shape == logvar.shape == (b, cfg.root_code)


def test_paper_sizes_by_default():
    from grains_lite.model.config import GrainsConfig

    cfg = GrainsConfig(n_labels=20)
    assert (cfg.code, cfg.hidden, cfg.root_code, cfg.root_hidden) == (250, 750, 350, 1050)
    assert (cfg.w_leaf, cfg.w_relpos, cfg.w_class, cfg.w_kl) == (0.5, 0.5, 0.5, 0.1)
    model = GrainsVAE(cfg, ROOM)
    assert model.enc["root"].hidden.out_features == 1050
    assert model.dec["supp"].out.out_features == 2 * 250 + 28


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"label_loss": "ce", "w_room": 3.0},
        {"label_loss": "ce", "rel_loss": "ce"},
        {"rel_offsets": "per_class"},
        {"rel_offsets": "per_class", "rel_loss": "ce"},
    ],
    ids=[
        "authors-loss",
        "ce-and-room-weight",
        "ce-on-the-vectors-blocks",
        "offsets-per-class",
        "offsets-per-class-and-ce",
    ],
)
def test_recursive_equals_batched(kw):
    assert_recursive_equals_batched(make_model(**kw), random_trees(7, seed=1))


def test_batch_order_does_not_matter():
    model = make_model()
    trees = random_trees(6, seed=2)
    flat = flatten_trees(trees, model.labels, model.normalisation())
    a = encode_batch(model, make_batch(flat, np.arange(6)))
    b = encode_batch(model, make_batch(flat, np.array([5, 4, 3, 2, 1, 0])))
    torch.testing.assert_close(a, b.flip(0), atol=1e-6, rtol=0)


def test_no_group_reads_what_its_level_writes():
    """The batched path reads and writes the code buffer once per level: within a level no
    group may read a node another group writes (up: the children; down: the nodes decoded,
    written by the level above). Here some levels hold several groups."""
    model = make_model()
    trees = random_trees(12, seed=6, depth=4)
    batch = make_batch(flatten_trees(trees, model.labels, model.normalisation()), np.arange(12))
    for groups, reads in ((batch.enc_groups, "child"), (batch.dec_groups, "ids")):
        runs = levels(groups)
        assert [g for run in runs for g in run] == groups
        assert len(runs) < len(groups)
        for run in runs:
            assert len({g.level for g in run}) == 1
            writes = "ids" if reads == "child" else "child"
            written = torch.cat([getattr(g, writes).reshape(-1) for g in run])
            read = torch.cat([getattr(g, reads).reshape(-1) for g in run])
            assert not torch.isin(read, written).any()
        assert [run[0].level for run in runs] == sorted({g.level for g in groups})


@pytest.mark.parametrize("offsets,seed", [("shared", 4), ("per_class", 5)])
def test_sampling_recursive_equals_batched(offsets, seed):
    # seeds whose untrained decoders grow trees below the walls
    model = make_model(seed=seed, max_depth=4, max_nodes=10_000, rel_offsets=offsets)
    z = torch.randn(5, model.cfg.root_code, generator=torch.Generator().manual_seed(0))
    assert assert_sampling_recursive_equals_batched(model, z) > len(z)


@pytest.mark.parametrize("max_depth,max_nodes", [(2, 64), (3, 12), (12, 9)])
def test_sampling_caps(max_depth, max_nodes):
    # an untrained model that always wants to grow: bias the classifier towards SURROUND/WALL
    model = make_model(seed=5, max_depth=max_depth, max_nodes=max_nodes)
    with torch.no_grad():
        model.classifier.out.bias[:] = torch.tensor([-50.0, 0, 0, 50.0, 50.0])
    z = torch.randn(8, model.cfg.root_code, generator=torch.Generator().manual_seed(1))
    st = sample_batch(model, z)
    from grains_lite.model.sample import trees_from_samples

    trees = trees_from_samples(model, st)
    for t in trees:
        assert t.depth() <= max_depth
        assert sum(1 for _ in t.postorder()) <= max_nodes
        assert t.children[0].is_leaf and t.children[0].box.category == "floor"
        for w in t.children[1:]:
            wall = w if w.is_leaf else w.children[0]
            assert wall.is_leaf and wall.box.category == "wall"
        for n in t.postorder():
            if n.is_leaf and n not in (t.children[0], *t.children[1:]):
                assert n.box.category != "floor"
    assert st.hit_depth.sum() + st.hit_nodes.sum() > 0


def _train(tmp_path, name, epochs, resume=False, seed=0, trees=None, schedule="cosine"):
    trees = trees or random_trees(12, seed=7)
    return train_model(
        trees,
        ROOM,
        tmp_path / name,
        epochs,
        cfg=tiny_config(),
        batch_size=5,
        seed=seed,
        resume=resume,
        show_progress=False,
        lr_schedule=schedule,
    )


def test_loss_decreases(tmp_path):
    _, log = _train(tmp_path, "a.pt", 15, schedule="constant")
    assert log[-1]["total"] < 0.8 * log[0]["total"]
    lines = (tmp_path / "a.log.jsonl").read_text().splitlines()
    assert len(lines) == 15 and all(k in lines[0] for k in ("leaf", "relpos", "class", "kl", "lr"))


def test_learning_rate_schedule():
    lrs = [learning_rate(e, 10) for e in range(10)]
    assert lrs[0] == LEARNING_RATE and abs(lrs[-1] - FINAL_LEARNING_RATE) < 1e-12
    assert all(a > b for a, b in zip(lrs[:-1], lrs[1:], strict=True))
    assert learning_rate(7, 10, "constant") == LEARNING_RATE
    with pytest.raises(ValueError, match="schedule"):
        learning_rate(0, 10, "linear")


def test_resume_continues_exactly(tmp_path):
    full, _ = _train(tmp_path, "full.pt", 2)
    _train(tmp_path, "part.pt", 1)
    part, log = _train(tmp_path, "part.pt", 1, resume=True)
    assert [e["epoch"] for e in log] == [1, 2]
    for (k, a), (_, b) in zip(full.state_dict().items(), part.state_dict().items(), strict=True):
        torch.testing.assert_close(a, b, atol=1e-6, rtol=0, msg=k)
    assert len((tmp_path / "part.log.jsonl").read_text().splitlines()) == 2


def test_same_seed_same_run(tmp_path):
    a, _ = _train(tmp_path, "a.pt", 1, seed=3)
    b, _ = _train(tmp_path, "b.pt", 1, seed=3)
    c, _ = _train(tmp_path, "c.pt", 1, seed=4)
    pa, pb, pc = (torch.cat([p.flatten() for p in x.parameters()]) for x in (a, b, c))
    assert torch.equal(pa, pb)
    assert not torch.equal(pa, pc)


def test_checkpoint_round_trip_and_release(tmp_path):
    model = make_model()
    save_checkpoint(tmp_path / "m.pt", model)
    save_checkpoint(tmp_path / "r.pt", model, release=True)
    full = model_from_checkpoint(tmp_path / "m.pt")
    rel = model_from_checkpoint(tmp_path / "r.pt")
    for (k, a), b, c in zip(
        model.state_dict().items(),
        full.state_dict().values(),
        rel.state_dict().values(),
        strict=True,
    ):
        assert torch.equal(a, b), k
        assert c.dtype == torch.float32
        torch.testing.assert_close(a, c, atol=2e-3, rtol=1e-3)
    assert read_checkpoint(tmp_path / "r.pt")["model"]["box_enc.linear.weight"].dtype == torch.half


def test_bad_checkpoints(tmp_path):
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"this is not a checkpoint" * 10)
    with pytest.raises(CheckpointError, match="garbage.pt"):
        model_from_checkpoint(garbage)
    with pytest.raises(CheckpointError, match="no such"):
        model_from_checkpoint(tmp_path / "missing.pt")
    torch.save({"hello": 1}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="not a grains_lite"):
        model_from_checkpoint(tmp_path / "foreign.pt")
    model = make_model()
    save_checkpoint(tmp_path / "m.pt", model, optimizer=torch.optim.Adam(model.parameters()))
    ckpt = read_checkpoint(tmp_path / "m.pt")
    with pytest.raises(CheckpointError, match="room type 'bedroom', not 'office'"):
        check_compatible(tmp_path / "m.pt", ckpt, "office", tiny_config(n_labels=16))
    with pytest.raises(CheckpointError, match="hidden: 24"):
        check_compatible(tmp_path / "m.pt", ckpt, ROOM, tiny_config(hidden=32))
    ckpt["model"]["box_enc.linear.weight"] = torch.zeros(3, 3)
    torch.save(ckpt, tmp_path / "broken.pt")
    with pytest.raises(CheckpointError, match="do not match"):
        model_from_checkpoint(tmp_path / "broken.pt")
    trees = random_trees(4)
    with pytest.raises(CheckpointError, match="config differs"):
        train_model(
            trees, ROOM, tmp_path / "m.pt", 1, cfg=tiny_config(code=8), resume=True,
            show_progress=False,
        )  # fmt: skip


def test_checkpoint_keeps_its_root_convention(tmp_path):
    from grains_lite.structure.tree import ROOT_CONVENTION

    model = make_model()
    assert model.cfg.root_convention == ROOT_CONVENTION
    chain = GrainsVAE(dataclasses.replace(model.cfg, root_convention="chain"), ROOM)
    save_checkpoint(tmp_path / "m.pt", chain, optimizer=torch.optim.Adam(chain.parameters()))
    assert read_checkpoint(tmp_path / "m.pt")["root_convention"] == "chain"
    assert model_from_checkpoint(tmp_path / "m.pt").cfg.root_convention == "chain"
    with pytest.raises(CheckpointError, match="root_convention"):  # resuming as another model
        check_compatible(tmp_path / "m.pt", read_checkpoint(tmp_path / "m.pt"), ROOM, model.cfg)
    ckpt = read_checkpoint(tmp_path / "m.pt")
    ckpt["config"].pop("root_convention")
    del ckpt["root_convention"]  # a checkpoint written before the key: the chain
    torch.save(ckpt, tmp_path / "old.pt")
    assert model_from_checkpoint(tmp_path / "old.pt").cfg.root_convention == "chain"
    ckpt["config"]["root_convention"] = "floor"
    ckpt["root_convention"] = "walls"
    torch.save(ckpt, tmp_path / "odd.pt")
    with pytest.raises(CheckpointError, match="ROOT convention 'floor' is not"):
        model_from_checkpoint(tmp_path / "odd.pt")


def test_bad_data_file(tmp_path, capsys):
    from grains_lite.cli import main

    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"room_type": "bedroom", "id": "b_1", "objects": [{"category": "bed"}]}\n')
    rc = main(["train", "--room", ROOM, "--data", str(bad), "--epochs", "1", "--out",
               str(tmp_path / "x.pt")])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2
    assert "bad.jsonl" in err and "b_1" in err and "objects[0].center" in err
    assert not (tmp_path / "x.pt").exists()


def test_flatten_rejects_bad_trees():
    model = make_model()
    tree = random_trees(1)[0]
    tree.relpos = np.zeros((3, 28))
    with pytest.raises(ValueError, match="ROOT node relpos has shape"):
        flatten_trees([tree], model.labels, model.normalisation())
    with pytest.raises(ValueError, match="must have a ROOT"):
        flatten_trees([tree.children[0]], model.labels, model.normalisation())


def test_room_weight_and_label_loss():
    from grains_lite.model.losses import leaf_error, room_leaves

    model = make_model(label_loss="ce", w_room=4.0)
    target = torch.zeros(3, model.cfg.leaf_dim)
    target[0, 3 + model.floor_label] = 1
    target[1, 3 + model.wall_label] = 1
    target[2, 3 + model.object_labels()[0]] = 1
    assert room_leaves(model, target).tolist() == [True, True, False]
    out = target.clone()
    out[:, :3] = 0.5  # the same size error on every leaf, labels exact
    scores = torch.full((3, model.cfg.n_labels), -30.0)
    scores[target[:, 3:] > 0] = 30.0
    out[:, 3:] = scores
    room = room_leaves(model, target)
    err = float(leaf_error(model, out, target, room))
    assert err == pytest.approx(0.75 * (4 + 4 + 1), rel=1e-5)  # 3 x 0.25 per leaf, x4 for room
    plain = make_model(label_loss="ce")
    assert float(leaf_error(plain, out, target, room)) == pytest.approx(0.75 * 3, rel=1e-5)
    with pytest.raises(ValueError, match="label_loss"):
        leaf_error(make_model(label_loss="hinge"), out, target, room)


def test_rel_loss_on_the_blocks():
    from grains_lite.model.losses import rel_error
    from grains_lite.structure import relpos

    target = torch.zeros(2, relpos.DIM)
    target[:, :3] = torch.tensor([0.3, -0.2, 0.1])
    for block, k in ((relpos.EDGE_CLASS, 5), (relpos.ATTACH, 1), (relpos.ALIGN, 2)):
        target[:, block.start + k] = 1.0
    out = target.clone()
    out[:, :3] += 0.5  # 3 x 0.25 per vector from the numbers
    out[:, 3:] = torch.where(target[:, 3:] > 0, 30.0, -30.0)  # every block right, confidently
    mse, ce = make_model(), make_model(rel_loss="ce")
    assert float(rel_error(ce, out, target)) == pytest.approx(2 * 0.75, rel=1e-5)
    assert float(rel_error(mse, out, target)) > 100  # squared error reads the logits as values
    wrong = out.clone()
    wrong[0, relpos.EDGE_CLASS] = wrong[0, relpos.EDGE_CLASS].roll(1)  # one wrong edge pair
    assert float(rel_error(ce, wrong, target)) == pytest.approx(2 * 0.75 + 60, rel=1e-4)
    assert float(rel_error(mse, target, target)) == 0.0
    with pytest.raises(ValueError, match="rel_loss='hinge'"):
        tiny_config(rel_loss="hinge")
    with pytest.raises(ValueError, match="one-hot block"):
        tiny_config(rel_loss="ce", attach_align=False)


def test_offsets_per_edge_pair_class():
    from grains_lite.model.losses import rel_error
    from grains_lite.model.network import pick_offsets
    from grains_lite.structure import relpos

    model = make_model(rel_offsets="per_class")
    assert model.cfg.rel_out == relpos.DIM + 6
    head = torch.zeros(3, model.cfg.rel_out)
    head[:, relpos.OFFSETS] = torch.tensor([0.1, 0.2])  # class 0 on axes 1 and 2
    head[:, relpos.DIM :] = torch.tensor([1.1, 1.2, 1.3, 2.1, 2.2, 2.3])  # classes 1..3
    for row, (c1, c2) in enumerate(((0, 0), (3, 1), (2, 3))):
        head[row, relpos.EDGE_CLASS.start + int(relpos.edge_class_index(c1, c2))] = 5.0
    vec = pick_offsets(model.cfg, head)
    assert vec.shape == (3, relpos.DIM)
    expect = torch.tensor([[0.1, 0.2], [1.3, 2.1], [1.2, 2.3]])
    torch.testing.assert_close(vec[:, relpos.OFFSETS], expect)
    torch.testing.assert_close(vec[:, relpos.EDGE_CLASS], head[:, relpos.EDGE_CLASS])
    # in the loss the target's edge pair picks the offsets: here the pair of row 1 for all
    target = vec[1:2].expand(3, -1).clone()
    target[:, relpos.OFFSETS] = torch.tensor([1.3, 2.1])
    picked = pick_offsets(model.cfg, head, target)
    torch.testing.assert_close(picked[:, relpos.OFFSETS], target[:, relpos.OFFSETS])
    rest = (head[:, : relpos.DIM] - target) ** 2
    rest[:, relpos.OFFSETS] = 0.0  # the target's pairs' offsets are exact: no offset error
    assert float(rel_error(model, head, target)) == pytest.approx(float(rest.sum()))
    shared = head[:, : relpos.DIM]
    assert torch.equal(pick_offsets(make_model().cfg, shared), shared)
    with pytest.raises(ValueError, match="rel_offsets='some'"):
        tiny_config(rel_offsets="some")
    with pytest.raises(ValueError, match="edge-pair block"):
        tiny_config(rel_offsets="per_class", position="absolute")


def test_label_normalisation_round_trip():
    trees = random_trees(12, seed=7)
    labels = GrainsVAE(tiny_config(), ROOM).labels
    stats = fit_normalisation(trees, "label", 7.0, labels)
    assert stats["size_mean"].shape == (len(labels), 3)
    assert (stats["size_std"] >= 0.01 - 1e-12).all()
    leaves = [n for t in trees for n in t.leaves()]
    floors = np.array([n.box.size for n in leaves if n.box.category == "floor"])
    np.testing.assert_allclose(stats["size_mean"][labels.index("floor")], floors.mean(0))
    for n in leaves[:30]:
        v = normalise_leaf(leaf_vector(n, labels), stats)
        back = denormalise_size(v[:3], stats, labels.index(n.box.category))
        np.testing.assert_allclose(back, n.box.size, atol=1e-9)
    with pytest.raises(ValueError, match="label set"):
        fit_normalisation(trees, "label", 7.0)


def test_label_normalisation_model_paths_agree(tmp_path):
    import dataclasses

    cfg = dataclasses.replace(tiny_config(), norm="label")
    trees = random_trees(6, seed=3)
    model, _ = train_model(
        trees, ROOM, tmp_path / "l.pt", 1, cfg=cfg, batch_size=3, show_progress=False
    )
    assert tuple(model.size_mean.shape) == (cfg.n_labels, 3)
    flat = flatten_trees(trees, model.labels, model.normalisation())
    with torch.no_grad():
        batched = encode_batch(model, make_batch(flat, np.arange(len(trees))))
        for i, t in enumerate(trees):
            torch.testing.assert_close(batched[i : i + 1], encode_tree(model, t), atol=1e-5, rtol=0)
    reloaded = model_from_checkpoint(tmp_path / "l.pt")
    torch.testing.assert_close(reloaded.size_std, model.size_std)
    z = torch.randn(4, cfg.root_code, generator=torch.Generator().manual_seed(2))
    from grains_lite.model.sample import trees_from_samples

    batched = trees_from_samples(model, sample_batch(model, z))
    for i in range(4):  # relative positions back in metres the same way on both paths
        rec, _ = decode_tree(model, z[i : i + 1])
        for x, y in zip(rec.postorder(), batched[i].postorder(), strict=True):
            if not x.is_leaf:
                np.testing.assert_allclose(x.relpos, y.relpos, atol=1e-5)
