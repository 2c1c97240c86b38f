"""The paper's analyses of generated scenes: co-occurrence similarity, relative positions.

Taught in ``notebooks/07_evaluation.ipynb``. Both compare a set of generated scenes with the
training scenes of the same room type (Section 6.1 of the paper and the supplementary material's
sections on object co-occurrence and on relative positions):

- **Co-occurrence.** ``P(c1 | c2) = N(c1, c2) / N(c2)``, where ``N(c1, c2)`` counts the scenes
  with at least one ``c1`` and at least one ``c2`` and ``N(c)`` the scenes with at least one
  ``c`` (:func:`grains_lite.scenes.stats.cooccurrence`). The similarity map is
  ``s(c1 | c2) = 1 - |P_train(c1 | c2) - P_gen(c1 | c2)|``. Its summary
  ``mean_similarity`` is the mean of ``s`` over the *frequent pairs*: ordered pairs of two
  different labels that each occur in at least :data:`FREQUENT_SCENES` (5%) of the training
  scenes. (The paper plots only "pairs of categories with sufficiently high levels of
  co-occurrences" without a number; this is ours.) A label the generated set never produces
  has ``P_gen(. | c2) = 0``, which counts against the similarity.
- **Relative positions.** For a (target, reference) pair of labels, e.g. stands and beds,
  every target object's centre is expressed in the frame of the *nearest* reference object
  of its scene (nearest by centre distance in top view): x along the reference's front axis,
  y along its side axis, in metres. Scenes without both labels contribute nothing.
  Two distances compare the training and the generated point clouds:
  :func:`energy_distance` (the 2-D energy distance, in metres; 0 for identical
  distributions) and :func:`histogram_tv` (total variation between 2-D histograms on a fixed
  grid, between 0 and 1).

Figures are matplotlib functions that return the figure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.distance import cdist

from grains_lite.scenes.format import Scene
from grains_lite.scenes.labels import FLOOR, WALL, labels_for
from grains_lite.scenes.stats import cooccurrence

FREQUENT_SCENES = 0.05  # a label is frequent when at least this fraction of training scenes has it

# (target, reference) label pairs whose relative positions the reports compare, per room type.
RELPOS_PAIRS: dict[str, tuple[tuple[str, str], ...]] = {
    "bedroom": (("stand", "bed"), ("chair", "desk")),
    "living_room": (("table", "sofa"),),
    "kitchen": (("chair", "table"),),
    "office": (("chair", "desk"),),
}

HIST_EXTENT = 3.0  # m: histogram_tv covers [-3, 3]^2 around the reference centre
HIST_BINS = 12  # per axis (50 cm cells)
ENERGY_MAX_POINTS = 2000  # energy_distance subsamples larger clouds (seeded)


# ---------------------------------------------------------------------------------------------
# Co-occurrence
# ---------------------------------------------------------------------------------------------


@dataclass
class Cooccurrence:
    """Co-occurrence of training and generated scenes and their similarity map."""

    labels: list[str]  # furniture labels of the room type, authors' order
    p_train: np.ndarray  # (L, L): [i, j] = P(labels[i] | labels[j]) over the training scenes
    p_gen: np.ndarray  # (L, L): the same over the generated scenes
    similarity: np.ndarray  # (L, L): 1 - |p_train - p_gen|
    frequent: np.ndarray  # (L,) bool: label in >= FREQUENT_SCENES of the training scenes
    mean_similarity: float  # mean similarity over frequent pairs of different labels
    n_pairs: int  # number of those pairs

    def frequent_labels(self) -> list[str]:
        return [c for c, f in zip(self.labels, self.frequent, strict=True) if f]

    def summary(self) -> dict:
        """JSON-able numbers (the mean, the pair count, the worst frequent pairs)."""
        idx = np.flatnonzero(self.frequent)
        worst = []
        for i in idx:
            for j in idx:
                if i != j:
                    worst.append((float(self.similarity[i, j]), self.labels[i], self.labels[j]))
        worst.sort()
        return {
            "mean_similarity": self.mean_similarity,
            "frequent_pairs": self.n_pairs,
            "frequent_labels": self.frequent_labels(),
            "worst_pairs": [{"c1": a, "c2": b, "similarity": round(s, 4)} for s, a, b in worst[:5]],
        }


def furniture_labels(room_type: str) -> list[str]:
    """The room type's label set without floor and wall."""
    return [c for c in labels_for(room_type) if c not in (FLOOR, WALL)]


def cooccurrence_similarity(
    train: list[Scene], generated: list[Scene], min_frac: float = FREQUENT_SCENES
) -> Cooccurrence:
    """P(c1 | c2) of both sets, the similarity map and its mean over frequent pairs."""
    if not train or not generated:
        raise ValueError("cooccurrence_similarity: both scene lists must be non-empty")
    labels = furniture_labels(train[0].room_type)
    p_train, _ = cooccurrence(train, labels)
    p_gen, _ = cooccurrence(generated, labels)
    sim = 1.0 - np.abs(p_train - p_gen)
    counts = np.zeros(len(labels))
    index = {c: i for i, c in enumerate(labels)}
    for s in train:
        for c in {o.category for o in s.furniture}:
            if c in index:
                counts[index[c]] += 1
    frequent = counts / len(train) >= min_frac
    mask = frequent[:, None] & frequent[None, :] & ~np.eye(len(labels), dtype=bool)
    n_pairs = int(mask.sum())
    mean = float(sim[mask].mean()) if n_pairs else float("nan")
    return Cooccurrence(labels, p_train, p_gen, sim, frequent, mean, n_pairs)


def plot_cooccurrence(co: Cooccurrence, title: str = ""):
    """Three heat maps over the frequent labels: P_train, P_generated, similarity."""
    import matplotlib.pyplot as plt

    idx = np.flatnonzero(co.frequent)
    names = [co.labels[i].replace("_", " ") for i in idx]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4), constrained_layout=True)
    panels = (
        (co.p_train, "P_train(row | column)"),
        (co.p_gen, "P_generated(row | column)"),
        (co.similarity, f"similarity, mean {co.mean_similarity:.3f}"),
    )
    for ax, (m, name) in zip(axes, panels, strict=True):
        im = ax.imshow(m[np.ix_(idx, idx)], vmin=0, vmax=1, cmap="viridis")
        ax.set_xticks(range(len(idx)), names, rotation=90, fontsize=7)
        ax.set_yticks(range(len(idx)), names, fontsize=7)
        ax.set_title(name, fontsize=9)
    fig.colorbar(im, ax=axes, shrink=0.8)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


# ---------------------------------------------------------------------------------------------
# Relative positions
# ---------------------------------------------------------------------------------------------


def relative_positions(
    scenes: list[Scene], target: str, reference: str
) -> tuple[np.ndarray, np.ndarray]:
    """Target centres in the nearest reference object's frame, over all scenes.

    Returns ``(points, ref_sizes)``: ``points`` (M, 2) = (along the reference's front, along
    its side) in metres, one row per target object whose scene has a reference object;
    ``ref_sizes`` (M, 2) = that reference's (front, side) extents.
    """
    pts, sizes = [], []
    for s in scenes:
        refs = [o for o in s.furniture if o.category == reference]
        if not refs:
            continue
        rc = np.array([o.center[:2] for o in refs])
        for t in s.furniture:
            if t.category != target or (target == reference and len(refs) < 2):
                continue
            d = np.linalg.norm(rc - np.array(t.center[:2]), axis=1)
            if target == reference:  # not itself
                d[[r is t for r in refs]] = np.inf
            r = refs[int(np.argmin(d))]
            front = r.front
            side = np.array([-front[1], front[0]])
            v = np.array(t.center[:2]) - np.array(r.center[:2])
            pts.append((float(v @ front), float(v @ side)))
            sizes.append(r.size[:2])
    return np.array(pts, dtype=float).reshape(-1, 2), np.array(sizes, dtype=float).reshape(-1, 2)


def energy_distance(
    a: np.ndarray, b: np.ndarray, max_points: int = ENERGY_MAX_POINTS, seed: int = 0
) -> float:
    """2-D energy distance sqrt(2 E|X-Y| - E|X-X'| - E|Y-Y'|) (metres); nan if a set is empty.

    Sets larger than ``max_points`` are subsampled (seeded). 0 for identical distributions.
    """
    a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
    if len(a) == 0 or len(b) == 0:
        return float("nan")
    rng = np.random.default_rng(seed)
    if len(a) > max_points:
        a = a[rng.choice(len(a), max_points, replace=False)]
    if len(b) > max_points:
        b = b[rng.choice(len(b), max_points, replace=False)]
    e = 2 * cdist(a, b).mean() - cdist(a, a).mean() - cdist(b, b).mean()
    return float(np.sqrt(max(e, 0.0)))


def histogram_tv(
    a: np.ndarray, b: np.ndarray, extent: float = HIST_EXTENT, bins: int = HIST_BINS
) -> float:
    """Total variation (0..1) between 2-D histograms of two point sets on a fixed grid.

    Points outside ``[-extent, extent]^2`` go to the border cells (clipped), so every point
    counts. nan if a set is empty.
    """
    a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
    if len(a) == 0 or len(b) == 0:
        return float("nan")
    edges = np.linspace(-extent, extent, bins + 1)
    lim = extent * (1 - 1e-9)
    ha, _, _ = np.histogram2d(*np.clip(a, -lim, lim).T, bins=[edges, edges])
    hb, _, _ = np.histogram2d(*np.clip(b, -lim, lim).T, bins=[edges, edges])
    return float(0.5 * np.abs(ha / ha.sum() - hb / hb.sum()).sum())


def compare_relative_positions(
    train: list[Scene], generated: list[Scene], pairs=None
) -> dict[str, dict]:
    """Per pair ``"target_in_reference"``: counts and both distances (training vs generated)."""
    room = train[0].room_type
    pairs = RELPOS_PAIRS.get(room, ()) if pairs is None else pairs
    out = {}
    for target, ref in pairs:
        pt, _ = relative_positions(train, target, ref)
        pg, _ = relative_positions(generated, target, ref)
        out[f"{target}_in_{ref}"] = {
            "target": target,
            "reference": ref,
            "n_train": len(pt),
            "n_generated": len(pg),
            "energy_distance_m": energy_distance(pt, pg),
            "histogram_tv": histogram_tv(pt, pg),
        }
    return out


def plot_relative_positions(
    train: list[Scene],
    generated: list[Scene],
    target: str,
    reference: str,
    extent: float = HIST_EXTENT,
    max_points: int = 1500,
    names: tuple[str, str] = ("training", "generated"),
):
    """Scatter plots of target centres in the reference's frame, training beside generated.

    The reference's median footprint is drawn at the origin with an arrow along its front
    (+x). At most ``max_points`` points per panel (the first ones) keep the figure light.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, axes = plt.subplots(1, 2, figsize=(8, 4), sharex=True, sharey=True)
    for ax, scenes, name in zip(axes, (train, generated), names, strict=True):
        pts, sizes = relative_positions(scenes, target, reference)
        if len(sizes):
            f, s = np.median(sizes, axis=0)
            ax.add_patch(Rectangle((-f / 2, -s / 2), f, s, fc="#f4a6a6", ec="red", lw=1))
            ax.annotate("", xy=(f / 2 + 0.4, 0), xytext=(0, 0),
                        arrowprops=dict(arrowstyle="->", color="red"))  # fmt: skip
        shown = pts[:max_points]
        ax.scatter(shown[:, 0], shown[:, 1], s=4, c="tab:blue", alpha=0.5)
        ax.set_title(f"{name}: {target} in {reference} frame (n={len(pts)})", fontsize=9)
        ax.set_xlim(-extent, extent)
        ax.set_ylim(-extent, extent)
        ax.set_aspect("equal")
        ax.set_xlabel(f"along {reference} front (m)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"along {reference} side (m)")
    fig.tight_layout()
    return fig
