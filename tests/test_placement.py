"""The package's one placement (grains_lite.structure.placement) against its references:
relpos.decode_many for one vector, reconstruct for whole trees, in every ROOT convention."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from grains_lite.lesson import DATA
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.synth import generate_scenes
from grains_lite.structure import placement, relpos
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.reconstruct import reconstruct
from grains_lite.structure.tree import ROOT_CONVENTIONS

torch.set_num_threads(1)


def _vectors(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """References, target sizes and vectors: encoded pairs, raw reals and non-finite ones."""
    ref, tgt = relpos.random_pairs(n, seed)
    vec = relpos.encode_many(ref, tgt)
    rng = np.random.default_rng(seed)
    raw = rng.normal(0, 2, (n // 2, relpos.DIM))  # any network output decodes
    raw[rng.random(raw.shape) < 0.01] = np.nan
    raw[rng.random(raw.shape) < 0.01] = np.inf
    vec[: n // 2] = raw
    return ref, tgt[:, 3:5], vec


def test_hard_decoding_is_relpos_decode_many():
    ref, size, vec = _vectors(6000, 3)
    want = relpos.decode_many(ref, size, vec)
    got = placement.decode_hard(*(torch.from_numpy(a) for a in (ref, size, vec))).numpy()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_a_sharp_soft_reading_is_the_hard_one_and_straight_through_is_exact():
    ref, tgt = relpos.random_pairs(2000, 4)  # one-hot blocks: no near ties
    ref, size = torch.from_numpy(ref), torch.from_numpy(tgt[:, 3:5])
    vec = torch.from_numpy(relpos.encode_many(ref.numpy(), tgt))
    hard = placement.decode_hard(ref, size, vec)
    sharp = placement.soft_decoder(1e6)(ref, size, vec)
    assert (hard - sharp).abs().max() < 1e-6
    assert torch.equal(placement.soft_decoder(2.0, straight=True)(ref, size, vec), hard)


def _rooms() -> list:
    shipped = load_scenes(DATA / "bedroom" / "test.jsonl")[:60]
    messy = [s for room in ("bedroom", "office") for s in generate_scenes(room, 40, 5, messy=True)]
    return shipped + messy


@pytest.mark.parametrize("convention", ROOT_CONVENTIONS)
def test_every_tree_is_placed_as_reconstruct_places_it(convention):
    roots = [build_hierarchy(s, convention=convention).root for s in _rooms()]
    flat, nodes = placement.flatten(roots)
    placed = placement.place_flat(flat, convention)
    boxes = placed.leaf_boxes().numpy()
    want = [reconstruct(r, "bedroom", "x", convention=convention).objects for r in roots]
    want = np.array([[*b.center, *b.size, b.yaw] for objs in want for b in objs])
    assert [nodes[i].box.category for i in placed.order] == [
        leaf.box.category for r in roots for leaf in r.leaves()
    ]
    diff = np.abs(boxes - want)
    diff[:, 6] = np.abs(np.remainder(diff[:, 6] + np.pi, 2 * np.pi) - np.pi)
    assert diff.max() < 1e-9


def test_float32_placement_is_float64_placement_to_rounding():
    roots = [build_hierarchy(s).root for s in _rooms()]
    flat, _ = placement.flatten(roots)
    wide = placement.place_flat(flat, "walls").leaf_boxes()
    flat.size, flat.rel = flat.size.float(), flat.rel.float()
    narrow = placement.place_flat(flat, "walls").leaf_boxes()
    assert narrow.dtype == torch.float32
    assert (narrow.double() - wide)[:, :6].abs().max() < 1e-4


def test_gradients_reach_the_vectors_and_sizes():
    roots = [build_hierarchy(s).root for s in _rooms()[:10]]
    flat, _ = placement.flatten(roots)
    flat.rel.requires_grad_(True)
    flat.size.requires_grad_(True)
    boxes = placement.place_flat(flat, "walls", placement.soft_decoder(5.0)).leaf_boxes()
    boxes[:, :2].sum().backward()
    assert flat.rel.grad[..., 1:3].abs().sum() > 0  # offsets
    assert flat.rel.grad[..., relpos.EDGE_CLASS].abs().sum() > 0  # soft edge classes
    assert flat.size.grad.abs().sum() > 0


def test_deep_trees_keep_their_left_to_right_order():
    from grains_lite.scenes.format import Box
    from grains_lite.structure.tree import Node, NodeType

    def leaf(k: int) -> Node:
        return Node(
            NodeType.BOX, box=Box("bed", (0.0, 0.0, 0.0), (0.5, 0.4, 0.3), 0.0), object_index=k
        )

    node = leaf(0)
    for k in range(1, 40):  # 39 levels: beyond any fixed-width integer key of 6^depth
        vec = np.zeros((1, relpos.DIM))
        vec[0, relpos.EDGE_CLASS.start], vec[0, relpos.ATTACH.start] = 1, 1
        vec[0, relpos.ALIGN.start] = 1
        node = Node(
            NodeType.COOC, children=[leaf(k), node] if k % 2 else [node, leaf(k)], relpos=vec
        )
    flat, nodes = placement.flatten([node])
    placed = placement.place_flat(flat, "walls")
    got = [nodes[i].object_index for i in placed.order]
    assert got == [x.object_index for x in node.leaves()]
    want = reconstruct(node, "bedroom", "deep").objects
    boxes = placed.leaf_boxes().numpy()
    np.testing.assert_allclose(boxes[:, :2], [b.center[:2] for b in want], atol=1e-9)
