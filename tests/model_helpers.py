"""Small hand-built hierarchies and tiny configs for the model tests."""

from __future__ import annotations

import numpy as np
import torch

from grains_lite.model.batched import SampledTrees
from grains_lite.model.config import GrainsConfig
from grains_lite.model.data import leaf_vector, normalise_leaf, normalise_rel
from grains_lite.model.network import GrainsVAE
from grains_lite.model.roles import FLOOR_ROLE, OBJECT, WALL_LEAF
from grains_lite.scenes.format import Box
from grains_lite.scenes.labels import labels_for
from grains_lite.structure.tree import ARITY, Node, NodeType

ROOM = "bedroom"


def tiny_config(**kw) -> GrainsConfig:
    base = dict(n_labels=len(labels_for(ROOM)), code=16, hidden=24, root_code=20, root_hidden=32)
    base.update(kw)
    return GrainsConfig(**base)


def _leaf(rng: np.random.Generator, category: str) -> Node:
    size = tuple(float(v) for v in rng.uniform(0.1, 2.0, 3))
    return Node(NodeType.BOX, box=Box(category, (0.0, 0.0, 0.0), size, 0.0))


def _rel(rng: np.random.Generator, k: int) -> np.ndarray:
    r = np.zeros((k - 1, 28))
    r[:, 0] = rng.uniform(-1, 1, k - 1)
    r[:, 1:3] = rng.uniform(-1.5, 1.5, (k - 1, 2))
    for i in range(k - 1):
        r[i, 3 + rng.integers(16)] = 1
        r[i, 19 + rng.integers(4)] = 1
        r[i, 23 + rng.integers(5)] = 1
    return r


def _group(rng: np.random.Generator, depth: int) -> Node:
    objects = [c for c in labels_for(ROOM) if c not in ("floor", "wall")]
    if depth <= 0 or rng.random() < 0.4:
        return _leaf(rng, str(rng.choice(objects)))
    t = NodeType(int(rng.choice([NodeType.SUPPORT, NodeType.COOC, NodeType.SURROUND])))
    kids = [_group(rng, depth - 1) for _ in range(ARITY[t])]
    return Node(t, children=kids, relpos=_rel(rng, ARITY[t]))


def random_tree(rng: np.random.Generator, depth: int = 3) -> Node:
    """A ROOT over a floor and four walls, some walls with random object groups."""
    walls = []
    for _ in range(4):
        if rng.random() < 0.3:
            walls.append(_leaf(rng, "wall"))
        else:
            w = Node(NodeType.WALL, children=[_leaf(rng, "wall"), _group(rng, depth)])
            w.relpos = _rel(rng, 2)
            walls.append(w)
    return Node(NodeType.ROOT, children=[_leaf(rng, "floor"), *walls], relpos=_rel(rng, 5))


def random_trees(n: int, seed: int = 0, depth: int = 3) -> list[Node]:
    rng = np.random.default_rng(seed)
    return [random_tree(rng, depth) for _ in range(n)]


def assert_recursive_equals_batched(model, trees: list) -> tuple[dict, dict]:
    """The recursive and the batched paths of ``model`` on ``trees``: the same root codes, loss
    terms and gradients (to 1e-5). Returns the batched loss terms and gradients."""
    import torch

    from grains_lite.model.batched import batch_loss, encode_batch
    from grains_lite.model.data import flatten_trees, make_batch
    from grains_lite.model.encode import encode_tree, tree_loss
    from grains_lite.model.occupancy import grid_of

    grid = grid_of(model.cfg)
    flat = flatten_trees(trees, model.labels, model.normalisation(), occupancy_grid=grid)
    batch = make_batch(flat, np.arange(len(trees)))
    rec_codes = torch.cat([encode_tree(model, t) for t in trees])
    torch.testing.assert_close(encode_batch(model, batch), rec_codes, atol=1e-5, rtol=0)
    eps = torch.randn(len(trees), model.cfg.root_code, generator=torch.Generator().manual_seed(3))
    batched = batch_loss(model, batch, eps)
    batched["total"].backward()
    grads = {k: p.grad.clone() for k, p in model.named_parameters()}
    model.zero_grad()
    per_tree = [tree_loss(model, t, eps[i : i + 1]) for i, t in enumerate(trees)]
    rec = {k: sum(t[k] for t in per_tree) / len(trees) for k in batched}
    rec["total"].backward()
    for k in batched:
        b, r = float(batched[k].detach()), float(rec[k].detach())
        assert abs(b - r) <= 1e-5 * max(1.0, abs(r)), k
    for k, p in model.named_parameters():
        torch.testing.assert_close(grads[k], p.grad, atol=1e-5, rtol=1e-4, msg=k)
    return {k: v.detach() for k, v in batched.items()}, grads


def assert_sampling_recursive_equals_batched(model, z) -> int:
    """Codes ``z`` decoded one tree at a time and all at once: the same trees (types, labels,
    sizes and vectors to 1e-5). Returns the number of internal nodes compared."""
    from grains_lite.model.batched import sample_batch
    from grains_lite.model.encode import decode_tree
    from grains_lite.model.sample import trees_from_samples
    from grains_lite.model.stepwise import maps_for

    maps = maps_for(model, z)  # the occupancy ROOT decoder's maps (None for the others)
    batched = trees_from_samples(model, sample_batch(model, z, maps))
    internal = 0
    for i in range(len(z)):
        rec, _ = decode_tree(model, z[i : i + 1], None if maps is None else maps[i : i + 1])
        a, b = list(rec.postorder()), list(batched[i].postorder())
        assert [n.type for n in a] == [n.type for n in b]
        for x, y in zip(a, b, strict=True):
            if x.is_leaf:
                assert x.box.category == y.box.category
                np.testing.assert_allclose(x.box.size, y.box.size, atol=1e-5)
            else:
                internal += 1
                np.testing.assert_allclose(x.relpos, y.relpos, atol=1e-5)
    return internal


def sampled_from_trees(model: GrainsVAE, trees: list[Node]) -> SampledTrees:
    """Ground-truth trees as if the sampler had decoded them (network units, creation order)."""
    stats = model.normalisation()
    rows = []  # (node, tree, parent, slot, role, depth), parents before children
    frontier = [(t, i, -1, 0, -1, 0) for i, t in enumerate(trees)]
    while frontier:
        rows += frontier
        base = len(rows) - len(frontier)
        frontier = [
            (c, tr, base + k, s, role_of(model, c), d + 1)
            for k, (n, tr, _, _, _, d) in enumerate(frontier)
            for s, c in enumerate(n.children)
        ]
    m = len(rows)
    leaf = np.zeros((m, model.cfg.leaf_dim))
    rel = np.zeros((m, 4, 28))
    for i, (n, *_) in enumerate(rows):
        if n.is_leaf:
            leaf[i] = normalise_leaf(leaf_vector(n, model.labels), stats)[: model.cfg.leaf_dim]
        else:
            rel[i, : len(n.children) - 1] = normalise_rel(np.asarray(n.relpos), stats)
    col = list(zip(*rows, strict=True))
    return SampledTrees(
        tree=np.array(col[1]),
        parent=np.array(col[2]),
        slot=np.array(col[3]),
        type=np.array([int(n.type) for n in col[0]]),
        role=np.array(col[4]),
        depth=np.array(col[5]),
        leaf=leaf,
        rel=rel,
        hit_depth=np.zeros(len(trees), bool),
        hit_nodes=np.zeros(len(trees), bool),
        n_trees=len(trees),
    )


def role_of(model: GrainsVAE, node: Node) -> int:
    """A leaf's role as the sampler would give it (floor and walls fixed unless "none")."""
    if model.cfg.wall_root == "none" or not node.is_leaf:
        return OBJECT
    return {"floor": FLOOR_ROLE, "wall": WALL_LEAF}.get(node.box.category, OBJECT)


def furnishing_model(seed: int = 0, **kw) -> GrainsVAE:
    """An untrained occupancy model whose classifier gives every wall a group and makes every
    object a leaf, so that its rooms have objects to map."""
    torch.manual_seed(seed)
    cfg = tiny_config(root_decoder="occupancy", max_nodes=10_000, **kw)
    model = GrainsVAE(cfg, ROOM).eval()
    with torch.no_grad():
        model.classifier.out.bias.zero_()
        model.classifier.out.bias[int(NodeType.WALL)] = 50.0  # wall slots: a WALL node
        model.classifier.out.bias[int(NodeType.BOX)] = 40.0  # objects: leaves
    return model


def train_argv(tmp_path, out) -> list[str]:
    """``grains-lite train`` arguments for one epoch on 40 rooms of ``ROOM`` (written under
    ``tmp_path``), the checkpoint to ``out``."""
    from grains_lite.lesson import DATA

    data = tmp_path / "rooms.jsonl"
    data.write_text("".join((DATA / ROOM / "test.jsonl").open().readlines()[:40]))
    return ["train", "--room", ROOM, "--data", str(data), "--epochs", "1", "--out", str(out)]


def assert_train_flag(tmp_path, capsys, flag: str, bad: str, good: str, field: str) -> None:
    """``grains-lite train FLAG BAD`` fails with one line naming ``field`` and writes nothing;
    ``FLAG GOOD`` trains one epoch and stores ``field=GOOD`` in the checkpoint's config."""
    from grains_lite.cli import main
    from grains_lite.model.checkpoint import read_checkpoint, stored_config

    out = tmp_path / "m.pt"
    argv = train_argv(tmp_path, out)
    assert main([*argv, flag, bad]) == 2
    err = capsys.readouterr().err
    assert f"{field}={bad!r}" in err and good in err and len(err.splitlines()) == 1
    assert not out.exists()
    assert main([*argv, flag, good]) == 0
    assert getattr(stored_config(out, read_checkpoint(out)), field) == good
