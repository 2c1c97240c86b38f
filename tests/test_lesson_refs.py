"""The reference helpers behind the graded exercises of lessons 02 and 03."""

import numpy as np

from grains_lite.scenes.format import Box, box_array
from grains_lite.structure import relpos
from grains_lite.structure.tree import Node, NodeType, leaf_depths


def test_random_pairs_cover_every_class_and_are_deterministic():
    ref, tgt = relpos.random_pairs(2000, seed=3)
    again = relpos.random_pairs(2000, seed=3)
    assert np.array_equal(ref, again[0]) and np.array_equal(tgt, again[1])
    vec = relpos.encode_many(ref, tgt)
    for block, width in ((relpos.EDGE_CLASS, 16), (relpos.ATTACH, 4), (relpos.ALIGN, 5)):
        assert set(np.argmax(vec[:, block], axis=1)) == set(range(width))
    # decoding gives back the targets (they were decoded from vectors in the first place)
    pose = relpos.decode_many(ref, tgt[:, 3:6], vec)
    assert np.abs(pose[:, :2] - tgt[:, :2]).max() < 1e-4


def test_unambiguous_flags_ties_only():
    ref = Box("stand", (0.0, 0.0, 0.25), (0.5, 0.5, 0.5), 0.0)
    same_depth = Box("stand", (0.0, 0.6, 0.25), (0.5, 0.4, 0.5), 0.0)  # backs and fronts on a line
    apart = Box("stand", (0.1, 0.6, 0.25), (0.4, 0.4, 0.5), 0.0)
    flags = relpos.unambiguous(box_array([ref, ref]), box_array([same_depth, apart]))
    assert flags.tolist() == [False, True]
    ref_arr, tgt_arr = relpos.random_pairs(500, seed=4)
    assert relpos.unambiguous(ref_arr, tgt_arr).all()


def test_leaf_depths_left_to_right():
    def leaf(name):
        return Node(NodeType.BOX, box=Box(name, (0, 0, 0), (1, 1, 1), 0.0))

    tree = Node(NodeType.COOC, [Node(NodeType.SUPPORT, [leaf("a"), leaf("b")]), leaf("c")])
    assert leaf_depths(tree) == [2, 2, 1]
    assert leaf_depths(leaf("x")) == [0]
