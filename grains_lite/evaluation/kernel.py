"""A graph kernel between scenes (after Fisher et al. 2011), for novelty and diversity.

Taught in ``notebooks/07_evaluation.ipynb``. The paper measures how new its scenes are by the
nearest training scene, and how varied by the nearest other generated scene, under the graph
kernel of Fisher, Savva and Hanrahan ("Characterizing structural relationships in scenes
using graph kernels", SIGGRAPH 2011). Ours, precisely:

**Graph of a scene.** One node per furniture object (floor and walls are not nodes; touching
a wall is a node attribute). Node attributes: label, size (front, side, height) and
``at_wall`` (footprint within :data:`NEAR_WALL` of the floor's edge). Directed edges of
:data:`N_RELATIONS` types, from the geometry of :mod:`grains_lite.scenes.geometry`:
``support`` (i supports j, the contract's relation), ``on`` (its reverse), ``touch``
(footprint gap at most :data:`TOUCH` = 0.15 m, the hierarchy's "touching", support pairs
excepted; symmetric) and ``near`` (gap in (0.15, 0.5] m; symmetric). The gap is the
separating-axis distance between footprints (:func:`grains_lite.scenes.geometry.penetration`).
Scenes with more than :data:`MAX_NODES` objects keep the largest :data:`MAX_NODES` by
footprint area.

**Node kernel.** ``kv(u, v) = [label(u) = label(v)] * exp(-|log size(u) - log size(v)|^2 /
(2 sigma^2)) * (1 if at_wall agrees else WALL_MISMATCH)`` with sigma = :data:`SIGMA` (0.25:
a box 25% larger in every dimension keeps about 2/3 of the similarity).

**Walk kernel.** With ``K`` the (n x m) matrix of node kernels between the two graphs and
``A_r``, ``B_r`` their adjacency matrices of relation r, walks of length p in the product
graph are summed by ``X_0 = K``, ``X_{p+1} = K * sum_r A_r X_p B_r^T`` (elementwise product),
and ``k(G, H) = sum_{p=0..P} LAMBDA^p sum(X_p)``, P = :data:`WALK_LENGTH` = 2: objects that
match, related by the same relation to objects that match, two steps deep. (Fisher et al.
compare walks of a fixed length and sum node and edge kernels over them; the edge kernel here
is the indicator of equal relation types.) Normalised: ``k(G, H) / sqrt(k(G, G) k(H, H))``,
so ``k(G, G) = 1`` and values lie in [0, 1]. Two scenes with no common label have 0.

**Speed.** A walk kernel with a delta kernel on labels and relation types only compares
walks of the same *type* (the sequence label, relation, label, ...). So every scene's walks up
to length P are listed once (:func:`build_walks`), grouped by type, and for each type present
in both sets the Gaussians of all pairs of walks are one matrix product; sums per scene pair
are ``np.add.reduceat`` over runs of the same scene. This is exactly the product-graph
recursion (:func:`walk_kernel_dense` computes it the slow way; the tests compare them) and
takes seconds for 1,000 x 3,000 scenes (``benchmarks/bench_kernel.py``).

**Novelty and diversity** (:func:`nearest`): for each generated scene, the most similar
training scene (novelty: 1 - similarity) and the most similar *other* generated scene
(diversity). Exact copies have similarity 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grains_lite.scenes.format import MIN_LENGTH, Scene, box_array
from grains_lite.scenes.geometry import (
    box_axes,
    footprints,
    penetration,
    room_extent,
    support_matrix,
)
from grains_lite.scenes.labels import labels_for
from grains_lite.viz.render import plot_top_down

MAX_NODES = 16
NEAR_WALL = 0.15  # m
TOUCH = 0.15  # m
NEAR = 0.5  # m
SIGMA = 0.25  # in log size
WALL_MISMATCH = 0.5
WALK_LENGTH = 2
LAMBDA = 1.0
WALL_SCALE = math.sqrt(2 * math.log(1 / WALL_MISMATCH))  # at_wall coordinate of a node vector
RELATIONS = ("support", "on", "touch", "near")
N_RELATIONS = len(RELATIONS)


def node_features(scene: Scene, label_index: dict[str, int]) -> tuple:
    """(labels (n,), node vectors (n, 4), adjacency (R, n, n) bool) of one scene's graph.

    A node vector is ``[log sizes / SIGMA, at_wall * sqrt(2 ln 2)]``, so that the node
    kernel of two nodes with the same label is ``exp(-|z_u - z_v|^2 / 2)`` (a wall mismatch
    multiplies it by exp(-ln 2) = WALL_MISMATCH = 0.5).
    """
    furn = [o for o in scene.furniture if o.category in label_index]
    if len(furn) > MAX_NODES:
        order = np.argsort([-(o.size[0] * o.size[1]) for o in furn], kind="stable")
        furn = [furn[i] for i in sorted(order[:MAX_NODES])]
    n = len(furn)
    adj = np.zeros((N_RELATIONS, n, n), dtype=bool)
    if n == 0:
        return np.zeros(0, int), np.zeros((0, 4)), adj
    arr = box_array(furn)
    lab = np.array([label_index[o.category] for o in furn])
    logsize = np.log(np.maximum(arr[:, 3:6], MIN_LENGTH))  # no size is smaller in a file
    corners = footprints(arr)
    axes = box_axes(arr)
    hx, hy = room_extent(scene)
    margin = np.minimum(hx - np.abs(corners[..., 0]), hy - np.abs(corners[..., 1])).min(1)
    at_wall = (margin <= NEAR_WALL).astype(float)
    z = np.concatenate([logsize / SIGMA, at_wall[:, None] * WALL_SCALE], axis=1)
    sup = support_matrix(arr, corners=corners, axes=axes)
    gap = -penetration(arr, corners=corners, axes=axes)  # >= 0 apart; diagonal +inf
    both = sup | sup.T
    adj[0] = sup
    adj[1] = sup.T
    adj[2] = (gap <= TOUCH) & ~both
    adj[3] = (gap > TOUCH) & (gap <= NEAR) & ~both
    return lab, z, adj


def scene_walks(lab: np.ndarray, z: np.ndarray, adj: np.ndarray, length: int) -> list:
    """Every walk with ``length`` edges: (type key, concatenated node vectors).

    The type key is (label_0, relation_1, label_1, ...); a walk may revisit a node.
    """
    walks = [((int(lab[i]),), [i]) for i in range(len(lab))]
    nbrs = [[(r, j) for r in range(N_RELATIONS) for j in np.flatnonzero(adj[r, i])]
            for i in range(len(lab))]  # fmt: skip
    for _ in range(length):
        walks = [(key + (r, int(lab[j])), path + [j]) for key, path in walks
                 for r, j in nbrs[path[-1]]]  # fmt: skip
    return [(key, z[path].reshape(-1)) for key, path in walks]


@dataclass
class WalkSet:
    """The walks of a list of scenes, grouped by length and type, and their self-kernels."""

    n: int  # number of scenes
    # walks[p][type key] = (scene indices (w,), vectors (w, 4 (p + 1)))
    walks: list[dict[tuple, tuple[np.ndarray, np.ndarray]]]
    self_k: np.ndarray  # (n,) unnormalised k(G, G)
    n_nodes: np.ndarray  # (n,) nodes per graph

    def __len__(self) -> int:
        return self.n


def build_walks(scenes: list[Scene]) -> WalkSet:
    """Graphs of all scenes, their walks up to WALK_LENGTH, and the self-kernels."""
    if not scenes:
        raise ValueError("build_walks: no scenes")
    index = {c: i for i, c in enumerate(labels_for(scenes[0].room_type))}
    groups: list[dict[tuple, tuple[list, list]]] = [{} for _ in range(WALK_LENGTH + 1)]
    n_nodes = np.zeros(len(scenes), int)
    self_k = np.zeros(len(scenes))
    type_id: dict[tuple, int] = {}
    for si, s in enumerate(scenes):
        lab, z, adj = node_features(s, index)
        n_nodes[si] = len(lab)
        for p in range(WALK_LENGTH + 1):
            walks = scene_walks(lab, z, adj, p)
            if not walks:
                continue
            for key, vec in walks:
                g = groups[p].setdefault(key, ([], []))
                g[0].append(si)
                g[1].append(vec)
            # k(G, G): pairs of this scene's walks of the same type
            ids = np.array([type_id.setdefault(key, len(type_id)) for key, _ in walks])
            vecs = np.array([vec for _, vec in walks])
            same = ids[:, None] == ids[None, :]
            self_k[si] += LAMBDA**p * (_gauss(vecs, vecs) * same).sum()
    walks = [
        {k: (np.array(i), np.array(v, dtype=np.float64)) for k, (i, v) in g.items()} for g in groups
    ]
    return WalkSet(len(scenes), walks, self_k, n_nodes)


def _gauss(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """exp(-|u_i - v_j|^2 / 2) for all rows, shape (len(u), len(v))."""
    d2 = (u**2).sum(1)[:, None] + (v**2).sum(1)[None, :] - 2 * u @ v.T
    return np.exp(-0.5 * np.clip(d2, 0.0, None))


def _runs(si: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct scene indices, start of each run) of a sorted index array."""
    starts = np.r_[0, np.flatnonzero(np.diff(si)) + 1]
    return si[starts], starts


def _raw_kernel(wa: WalkSet, wb: WalkSet, block: int = 4_000_000) -> np.ndarray:
    """Unnormalised kernel of all pairs: for each walk type in both sets, the Gaussians of
    all pairs of walks, summed per (scene a, scene b). Walks are stored sorted by scene, so
    the sums are ``np.add.reduceat`` over runs of the same scene."""
    out = np.zeros((wa.n, wb.n))
    for p in range(WALK_LENGTH + 1):
        ga, gb = wa.walks[p], wb.walks[p]
        for key in ga.keys() & gb.keys():
            sa, va = ga[key]
            sb, vb = gb[key]
            ub, starts_b = _runs(sb)
            step = max(1, block // len(sb))
            for lo in range(0, len(sa), step):
                ua, starts_a = _runs(sa[lo : lo + step])
                g = _gauss(va[lo : lo + step], vb)
                g = np.add.reduceat(np.add.reduceat(g, starts_a, axis=0), starts_b, axis=1)
                out[np.ix_(ua, ub)] += LAMBDA**p * g
    return out


def kernel_matrix(
    a: list[Scene] | WalkSet,
    b: list[Scene] | WalkSet | None = None,
) -> np.ndarray:
    """Normalised kernel between every scene of ``a`` and every scene of ``b`` (default a).

    Shape (len(a), len(b)), values in [0, 1], 1 on the diagonal when ``b`` is ``a``
    (0 for a scene without furniture).
    """
    wa = a if isinstance(a, WalkSet) else build_walks(a)
    wb = wa if b is None else (b if isinstance(b, WalkSet) else build_walks(b))
    raw = _raw_kernel(wa, wb)
    norm = np.sqrt(wa.self_k[:, None] * wb.self_k[None, :])
    res = np.clip(np.divide(raw, norm, out=np.zeros_like(raw), where=norm > 0), 0.0, 1.0)
    if b is None:
        np.fill_diagonal(res, (wa.self_k > 0).astype(float))
    return res


def walk_kernel_dense(a: Scene, b: Scene, length: int = WALK_LENGTH) -> float:
    """The same kernel by the product-graph recursion (slow, for checking and teaching).

    ``X_0 = K``, ``X_{p+1} = K * sum_r A_r X_p B_r^T``, ``k = sum_p LAMBDA^p sum(X_p)`` for
    p = 0 .. ``length``; normalised by the same recursion on (a, a) and (b, b). With the
    default ``length`` (:data:`WALK_LENGTH`) it is :func:`kernel_matrix`'s value; other
    lengths are for teaching (0: node kernels only; 1: one relation deep).
    """
    index = {c: i for i, c in enumerate(labels_for(a.room_type))}

    def raw(g, h) -> float:
        (la, za, aa), (lb, zb, ab) = g, h
        K = (la[:, None] == lb[None, :]) * _gauss(za, zb)
        X, total = K, K.sum()
        for p in range(1, length + 1):
            X = K * sum(aa[r].astype(float) @ X @ ab[r].T.astype(float) for r in range(N_RELATIONS))
            total += LAMBDA**p * X.sum()
        return float(total)

    ga, gb = node_features(a, index), node_features(b, index)
    den = math.sqrt(raw(ga, ga) * raw(gb, gb))
    return raw(ga, gb) / den if den > 0 else 0.0


def scene_kernel(a: Scene, b: Scene) -> float:
    """The normalised kernel of two scenes."""
    return float(kernel_matrix([a], [b])[0, 0])


@dataclass
class Nearest:
    """Nearest training and nearest other generated scene of every generated scene."""

    train_index: np.ndarray  # (N,) index into the training list
    train_similarity: np.ndarray  # (N,)
    gen_index: np.ndarray  # (N,) index of the nearest *other* generated scene
    gen_similarity: np.ndarray  # (N,)
    train_subset: np.ndarray  # indices of the training scenes compared against

    def summary(self) -> dict:
        ts, gs = self.train_similarity, self.gen_similarity
        return {
            "nearest_train_similarity_mean": float(ts.mean()),
            "nearest_train_similarity_median": float(np.median(ts)),
            "novelty_mean": float(1 - ts.mean()),
            "nearest_generated_similarity_mean": float(gs.mean()),
            "nearest_generated_similarity_median": float(np.median(gs)),
            "diversity_mean": float(1 - gs.mean()),
            "near_duplicates_of_train": float(np.mean(ts > 0.999)),
            "near_duplicates_within_generated": float(np.mean(gs > 0.999)),
            "n_generated": int(len(ts)),
            "n_train_compared": int(len(self.train_subset)),
        }


def nearest(
    generated: list[Scene],
    train: list[Scene],
    max_train: int | None = None,
    seed: int = 0,
    train_walks: WalkSet | None = None,
) -> Nearest:
    """Nearest neighbours under the kernel.

    ``max_train`` compares with a seeded random subset of the training set;
    ``train_walks`` passes the training set's walks when already built (then every
    training scene is compared).
    """
    if len(generated) < 2:
        raise ValueError("nearest: need at least two generated scenes")
    sub = np.arange(len(train))
    if train_walks is None and max_train is not None and len(train) > max_train:
        sub = np.sort(np.random.default_rng(seed).choice(len(train), max_train, replace=False))
    wt = train_walks if train_walks is not None else build_walks([train[i] for i in sub])
    wg = build_walks(generated)
    kt = kernel_matrix(wg, wt)
    ti = kt.argmax(1)
    gi, gs = nearest_other(wg)
    return Nearest(sub[ti], kt[np.arange(len(generated)), ti], gi, gs, sub)


def nearest_other(scenes: list[Scene] | WalkSet) -> tuple[np.ndarray, np.ndarray]:
    """Index and similarity of every scene's most similar *other* scene of the same set."""
    k = kernel_matrix(scenes)
    np.fill_diagonal(k, -1.0)
    index = k.argmax(1)
    return index, k[np.arange(len(index)), index]


def diversity(scenes: list[Scene]) -> float:
    """One minus the mean similarity of each scene to its nearest other scene of the set: the
    ``diversity_mean`` of :meth:`Nearest.summary`, without a training set. It falls as the set
    grows, so compare sets of one size."""
    if len(scenes) < 2:
        raise ValueError("diversity: need at least two scenes")
    return float(1 - nearest_other(scenes)[1].mean())


def plot_nearest_gallery(
    generated: list[Scene], train: list[Scene], nn: Nearest, indices: list[int]
):
    """Rows: a generated scene, its nearest training scene, its nearest other generated one."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(indices), 3, figsize=(9, 3 * len(indices)), squeeze=False)
    for row, i in zip(axes, indices, strict=True):
        panels = (
            (generated[i], "generated"),
            (train[nn.train_index[i]], f"nearest training, k={nn.train_similarity[i]:.2f}"),
            (generated[nn.gen_index[i]], f"nearest generated, k={nn.gen_similarity[i]:.2f}"),
        )
        for ax, (s, name) in zip(row, panels, strict=True):
            plot_top_down(s, ax=ax, labels=False, legend=False)
            ax.set_title(name, fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_xlabel("")
            ax.set_ylabel("")
    fig.tight_layout()
    return fig


def plot_similarity_histograms(nn: Nearest, reference: Nearest | None = None):
    """Histograms of nearest-training and nearest-generated similarities.

    ``reference``: the same for held-out real scenes (test vs train, test vs test), drawn
    as outlines: what "as novel and as diverse as real data" looks like.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), sharey=True)
    bins = np.linspace(0, 1, 26)
    for ax, key, name in (
        (axes[0], "train_similarity", "nearest training scene (novelty)"),
        (axes[1], "gen_similarity", "nearest other scene of the set (diversity)"),
    ):
        ax.hist(getattr(nn, key), bins=bins, density=True, alpha=0.7, label="generated")
        if reference is not None:
            ax.hist(getattr(reference, key), bins=bins, density=True, histtype="step", lw=2,
                    color="black", label="held-out real")  # fmt: skip
        ax.set_xlabel("kernel similarity")
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
