"""The closure term on sampled rooms (model/closure.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from model_helpers import ROOM, random_trees, tiny_config

from grains_lite.model.batched import sample_batch
from grains_lite.model.closure import closure_loss, sampled_wall_lengths
from grains_lite.model.data import denormalise_size
from grains_lite.model.network import GrainsVAE
from grains_lite.model.roles import FLOOR_ROLE, WALL_LEAF, WALL_SLOT
from grains_lite.model.train import train_model
from grains_lite.structure.tree import NodeType


def wall_rows(st, tree: int) -> list[int]:
    """The four wall leaves of one sampled tree, in ROOT slot order."""
    rows = []
    for k in np.flatnonzero((st.tree == tree) & (st.role == WALL_SLOT)):
        if st.type[k] == NodeType.BOX:
            rows.append(k)
        else:  # a WALL node: its first child is the wall leaf
            rows.append(np.flatnonzero((st.parent == k) & (st.role == WALL_LEAF))[0])
    return rows


@pytest.mark.parametrize("norm", ["label", "standard"])
def test_lengths_are_those_of_the_sampled_walls(norm):
    torch.manual_seed(0)
    model = GrainsVAE(
        tiny_config(norm=norm, root_convention="chain"), ROOM
    ).eval()  # opposite walls
    with torch.no_grad():  # a spread of sizes so that the normalisation matters
        model.size_std.uniform_(0.5, 2.0)
        model.size_mean.uniform_(-1.0, 1.0)
    z = torch.randn(16, model.cfg.root_code, generator=torch.Generator().manual_seed(1))
    st = sample_batch(model, z)
    with torch.no_grad():
        units = sampled_wall_lengths(model, z).numpy()
    stats = model.normalisation()
    metres = []
    for i in range(16):
        rows = wall_rows(st, i)
        np.testing.assert_allclose(units[i], st.leaf[rows, 1], atol=1e-5)
        sizes = denormalise_size(st.leaf[rows, :3], stats, [model.wall_label] * 4)
        metres.append(sizes[:, 1])
    metres = np.array(metres)
    expected = ((metres[:, 0] - metres[:, 2]) ** 2 + (metres[:, 1] - metres[:, 3]) ** 2).mean()
    with torch.no_grad():
        assert float(closure_loss(model, z)) == pytest.approx(expected, rel=1e-4)
    assert {int(t) for t in st.type[st.role == WALL_SLOT]} <= {NodeType.BOX, NodeType.WALL}


def test_only_for_the_full_model():
    with pytest.raises(ValueError, match="w_close"):
        tiny_config(wall_root="none", w_close=1.0)
    model = GrainsVAE(tiny_config(wall_root="none"), ROOM)
    with pytest.raises(ValueError, match="wall_root"):
        closure_loss(model, torch.zeros(2, model.cfg.top_code))


def test_training_with_the_term_closes_sampled_rooms(tmp_path):
    trees = random_trees(12, seed=5)
    z = torch.randn(256, 20, generator=torch.Generator().manual_seed(9))
    after = {}
    for w in (0.0, 10.0):
        model, log = train_model(
            trees,
            ROOM,
            tmp_path / f"w{w}.pt",
            20,
            cfg=tiny_config(w_close=w),
            batch_size=6,
            seed=2,
            show_progress=False,
        )
        assert ("close" in log[-1]) == (w > 0)
        with torch.no_grad():
            after[w] = float(closure_loss(model, z))
    assert after[10.0] < 0.5 * after[0.0], after


@pytest.mark.parametrize("convention", ["floor", "walls"])
@pytest.mark.parametrize("norm", ["label", "standard"])
def test_floor_closure_is_that_of_the_sampled_room(norm, convention):
    torch.manual_seed(0)
    model = GrainsVAE(tiny_config(norm=norm, root_convention=convention), ROOM).eval()
    with torch.no_grad():
        model.size_std.uniform_(0.5, 2.0)
        model.size_mean.uniform_(-1.0, 1.0)
    z = torch.randn(16, model.cfg.root_code, generator=torch.Generator().manual_seed(3))
    st = sample_batch(model, z)
    stats = model.normalisation()
    gaps = []
    for i in range(16):
        floor_row = np.flatnonzero((st.tree == i) & (st.role == FLOOR_ROLE))
        floor = denormalise_size(st.leaf[floor_row, :3], stats, [model.floor_label])[0]
        walls = denormalise_size(st.leaf[wall_rows(st, i), :3], stats, [model.wall_label] * 4)
        target = np.array([floor[1], floor[0], floor[1], floor[0]])  # wall 1 faces +x, ...
        gaps.append(((walls[:, 1] - target) ** 2).sum())
    with torch.no_grad():
        assert float(closure_loss(model, z)) == pytest.approx(np.mean(gaps), rel=1e-4)


@pytest.mark.parametrize("wall_maps", [False, True])
def test_walls_in_one_batch_equal_wall_by_wall(wall_maps):
    """The closure term decodes the four walls as one batch, and only the WALL nodes' wall
    leaves (``wall_leaf``): the same lengths, and the same gradients, as each wall through the
    full WALL decoder."""
    torch.manual_seed(0)
    model = GrainsVAE(tiny_config(root_decoder="occupancy", wall_maps=wall_maps), ROOM)
    n, gen = 7, torch.Generator().manual_seed(4)
    z = torch.randn(n, model.cfg.root_code, generator=gen)
    maps = (torch.rand(n, 5, model.cfg.occupancy_grid**2, generator=gen) > 0.6).float()
    weights = torch.rand(n, 4, generator=gen)  # a loss that reads every length differently
    with torch.no_grad():  # about half the walls WALL nodes, the others leaves
        codes = torch.cat(model.root_children(z, maps)[0][1:])
        scores = model.classifier(codes)
        wall, box = int(NodeType.WALL), int(NodeType.BOX)
        model.classifier.out.bias[wall] -= (scores[:, wall] - scores[:, box]).median() + 1e-4
        scores = model.classifier(codes)
        assert 0 < int((scores[:, wall] > scores[:, box]).sum()) < 4 * n

    def wall_by_wall() -> torch.Tensor:
        kids, _ = model.root_children(z, maps)
        lengths = []
        for k in range(1, 5):
            code, slots = kids[k], torch.full((n,), k)
            with torch.no_grad():
                scores = model.classifier(code)[:, [int(NodeType.BOX), int(NodeType.WALL)]]
            leaf = model.wall_children(code, maps[:, k], slots)[0][0]
            torch.testing.assert_close(model.wall_leaf(code, maps[:, k], slots), leaf)
            lengths.append(
                torch.where(
                    scores.argmax(1) == 1, model.box_dec(leaf)[:, 1], model.box_dec(code)[:, 1]
                )
            )
        return torch.stack(lengths, 1)

    results = []
    for lengths_of in (wall_by_wall, lambda: sampled_wall_lengths(model, z, maps)):
        model.zero_grad()
        lengths = lengths_of()
        (lengths * weights).sum().backward()
        grads = {k: p.grad.clone() for k, p in model.named_parameters() if p.grad is not None}
        results.append((lengths.detach(), grads))
    (want, want_grads), (got, got_grads) = results
    torch.testing.assert_close(got, want, rtol=0, atol=1e-6)
    assert want_grads.keys() == got_grads.keys()
    for k in want_grads:
        torch.testing.assert_close(got_grads[k], want_grads[k], rtol=1e-4, atol=1e-6, msg=k)
