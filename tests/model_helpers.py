"""Small hand-built hierarchies and tiny configs for the model tests."""

from __future__ import annotations

import numpy as np

from grains_lite.model.config import GrainsConfig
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
