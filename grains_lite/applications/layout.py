"""From a 2-D box layout to labelled 3-D scenes (the paper's first application, Section 6.4).

Taught in ``notebooks/09_layout_to_scene.ipynb``. The input is a room (a floor size, or a
scene's floor and walls) and a list of unlabelled rectangles seen from above; the output is a
handful of labelled 3-D scenes whose layout follows the rectangles. Nothing is trained for
this: the encoder and decoder are the RvNN-VAE's, trained on 3-D scenes.

1. **Rectangles.** A :class:`Rect` is ``(x, y, width, depth, yaw)``: its centre, its extent
   along its own x axis (the axis at angle ``yaw``; for a box this is the front extent) and
   along its own y axis (the side extent). :func:`layout_from_scene` takes the top view of a
   scene with its labels hidden (the labels are kept aside, only for scoring).
2. **Overlap replaces support.** Heights are unknown. Rectangles are taken largest first
   (by area); a rectangle that overlaps a larger one by more than
   :data:`grains_lite.structure.hierarchy.SUPPORT_OVERLAP` on both of the larger one's axes is put on
   top of it (on the highest such one, then the one with the nearest centre, as the builder
   chooses). Every rectangle gets the same neutral height, :func:`neutral_height`: the mean
   furniture height of the room type's training scenes (0.80 to 0.94 m for the shipped
   data). This turns the layout into a pseudo-scene that
   :func:`grains_lite.structure.hierarchy.build_hierarchy` reads as usual: overlapping rectangles form
   SUPPORT nodes, the larger one first. Smaller overlaps stay side by side on the floor.
   The pseudo-scene's objects all carry one placeholder label, so the builder's surround test
   ("same label") reduces to its size test: two rectangles of similar size flanking a third.
3. **Leaves with a uniform label.** An object leaf's vector is its three sizes (the neutral
   height as the third) followed by ``1/K`` on each of the K object labels (the label set
   minus floor and wall), 0 on floor and wall; floor and walls keep their one-hot labels.
   :func:`encode_layout` runs the recursive encoder (:mod:`grains_lite.model.encode`) on
   these leaves, up to the root code, and the VAE sampler gives ``mu`` and ``logvar``.
4. **Decoding.** :func:`layout_to_scenes` decodes ``mu`` and ``n_samples`` codes
   ``z = mu + temperature * sigma * eps`` (``eps ~ N(0, I)``, seeded) with the batched
   sampler (:func:`grains_lite.model.sample.decode_codes`, walls snapped to a rectangle).
5. **Scores.** :func:`match` pairs output footprints with input rectangles by the Hungarian
   method (``scipy.optimize.linear_sum_assignment`` on ``1 - IoU`` of the oriented
   rectangles, computed exactly by polygon clipping). Pairs with zero overlap do not count as
   matched. :func:`matched_iou` is the sum of the matched IoUs divided by
   ``max(#inputs, #outputs)``: missing and extra objects both count as 0. For layouts taken
   from scenes, the label accuracy is the fraction of matched pairs whose output label is the
   hidden one (:func:`evaluate_layouts`, also with the labels shown and with a majority-label
   baseline, for scale).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment

from grains_lite.lesson import DATA
from grains_lite.model.data import leaf_vector, normalise_leaf
from grains_lite.model.encode import rel_input
from grains_lite.model.network import GrainsVAE
from grains_lite.model.sample import decode_codes, encode_scene
from grains_lite.scenes.format import Box, Scene, load_scenes
from grains_lite.scenes.geometry import (
    FLOOR_THICKNESS,
    SUPPORT_OVERLAP,
    WALL_THICKNESS,
    axis_overlaps,
    clip_convex,
    footprints,
    overlap_area,
    polygon_area,
)
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.tree import ROOT_CONVENTION, Node
from grains_lite.viz.render import plot_top_down

WALL_HEIGHT = 2.8  # m: walls of a room given by its floor size only (the data has 2.6-3.0)
PLACEHOLDER = "object"  # the one label every rectangle carries in the pseudo-scene
DEFAULT_TEMPERATURE = 1.0  # samples around mu: z = mu + temperature * sigma * eps


@dataclass(frozen=True)
class Rect:
    """An unlabelled rectangle seen from above: centre, extents along its own axes, angle.

    ``width`` is the extent along the rectangle's x axis (direction ``yaw``; a box's front
    extent), ``depth`` the extent along its y axis (a box's side extent).
    """

    x: float
    y: float
    width: float
    depth: float
    yaw: float = 0.0

    @property
    def area(self) -> float:
        return self.width * self.depth

    def box(self, height: float = 1.0, bottom: float = 0.0, category: str = PLACEHOLDER) -> Box:
        """The rectangle as a 3-D box standing at ``bottom``."""
        return Box(
            category,
            (self.x, self.y, bottom + height / 2),
            (self.width, self.depth, height),
            self.yaw,
        )

    def corners(self) -> np.ndarray:
        """The four corners, shape (4, 2), anticlockwise."""
        return self.box().corners2d()


@dataclass
class Layout2D:
    """A room (floor and walls only), its rectangles and, when known, their hidden labels."""

    room: Scene
    rects: list[Rect]
    labels: list[str] | None = None


# ---------------------------------------------------------------- input


def rect_of_box(box: Box) -> Rect:
    """The top view of a box."""
    return Rect(
        float(box.center[0]),
        float(box.center[1]),
        float(box.size[0]),
        float(box.size[1]),
        float(box.yaw),
    )


def as_rects(rects: Sequence[Rect | Sequence[float]]) -> list[Rect]:
    """Rectangles from :class:`Rect` objects or ``(x, y, width, depth[, yaw])`` tuples, checked."""
    out = []
    for i, r in enumerate(rects):
        if not isinstance(r, Rect):
            vals = list(r)
            if len(vals) not in (4, 5):
                raise ValueError(f"rects[{i}]: expected (x, y, width, depth[, yaw]), got {r!r}")
            r = Rect(*(float(v) for v in vals))
        for name in ("x", "y", "width", "depth", "yaw"):
            v = getattr(r, name)
            if not math.isfinite(v):
                raise ValueError(f"rects[{i}].{name}: non-finite number {v!r}")
        for name in ("width", "depth"):
            if getattr(r, name) <= 0:
                raise ValueError(f"rects[{i}].{name}: must be positive, got {getattr(r, name)!r}")
        out.append(r)
    return out


def room_scene(
    room_type: str, length: float, width: float, wall_height: float = WALL_HEIGHT
) -> Scene:
    """An empty room by the geometry contract: floor ``length`` (x) by ``width`` (y), four walls."""
    if not (length > 0 and width > 0 and wall_height > 0):
        raise ValueError(f"room: sizes must be positive, got {length}, {width}, {wall_height}")
    h, t = wall_height, WALL_THICKNESS
    floor = Box(FLOOR, (0.0, 0.0, -FLOOR_THICKNESS / 2), (length, width, FLOOR_THICKNESS), 0.0)
    walls = [
        Box(WALL, (-length / 2 - t / 2, 0.0, h / 2), (t, width, h), 0.0),
        Box(WALL, (0.0, -width / 2 - t / 2, h / 2), (t, length, h), math.pi / 2),
        Box(WALL, (length / 2 + t / 2, 0.0, h / 2), (t, width, h), math.pi),
        Box(WALL, (0.0, width / 2 + t / 2, h / 2), (t, length, h), -math.pi / 2),
    ]
    return Scene(room_type, f"{room_type}_room", [floor, *walls])


def as_room(room: Scene | tuple[float, float], room_type: str) -> Scene:
    """The floor and walls of ``room``: a scene (its furniture is ignored) or (length, width)."""
    if isinstance(room, Scene):
        if room.room_type != room_type:
            raise ValueError(
                f"scene {room.id!r}: room_type: the model is for {room_type!r}, "
                f"the room is a {room.room_type!r}"
            )
        objs = [o for o in room.objects if o.category in (FLOOR, WALL)]
        return Scene(room.room_type, room.id, objs)
    length, width = room
    return room_scene(room_type, float(length), float(width))


def layout_from_scene(scene: Scene) -> Layout2D:
    """The top view of a scene with its labels hidden (kept in ``.labels`` for scoring)."""
    furniture = scene.furniture
    return Layout2D(
        as_room(scene, scene.room_type),
        [rect_of_box(b) for b in furniture],
        [b.category for b in furniture],
    )


@cache
def training_furniture(room_type: str) -> tuple[np.ndarray, tuple[str, ...]]:
    """Sizes (N, 3) and labels of every piece of furniture in the room type's training scenes."""
    path = DATA / room_type / "train.jsonl"
    if not path.exists():
        raise FileNotFoundError(f"{path}: no training scenes (neutral height, size baseline)")
    boxes = [o for s in load_scenes(path) for o in s.furniture]
    return np.array([o.size for o in boxes], dtype=float), tuple(o.category for o in boxes)


def neutral_height(room_type: str) -> float:
    """The mean height of furniture in the room type's shipped training scenes (m)."""
    return float(training_furniture(room_type)[0][:, 2].mean())


def nearest_size_labels(room_type: str, rects: Sequence[Rect]) -> list[str]:
    """A baseline without context: each rectangle gets the label of the training object whose
    (front, side) extents are nearest to its (width, depth)."""
    from scipy.spatial import cKDTree

    sizes, labels = training_furniture(room_type)
    if not len(rects):
        return []
    _, idx = cKDTree(sizes[:, :2]).query([(r.width, r.depth) for r in rects])
    return [labels[int(i)] for i in np.atleast_1d(idx)]


# ---------------------------------------------------------------- overlap -> support


def overlaps_for_support(upper: Rect, lower: Rect) -> bool:
    """``upper`` overlaps ``lower`` by more than SUPPORT_OVERLAP on both of ``lower``'s axes."""
    return bool(np.all(axis_overlaps(lower.box(), upper.box()) > SUPPORT_OVERLAP))


def stack_levels(rects: list[Rect]) -> tuple[list[int], list[int | None]]:
    """Each rectangle's level (0 on the floor) and the rectangle it is put on (or None).

    Largest first (ties by index); a rectangle goes on the highest larger rectangle it
    overlaps (:func:`overlaps_for_support`), among those the one with the nearest centre.
    """
    order = sorted(range(len(rects)), key=lambda i: (-rects[i].area, i))
    level: list[int] = [0] * len(rects)
    on: list[int | None] = [None] * len(rects)
    for k, i in enumerate(order):
        below = [j for j in order[:k] if overlaps_for_support(rects[i], rects[j])]
        if below:
            top = max(level[j] for j in below)
            cands = [j for j in below if level[j] == top]
            j = min(
                cands,
                key=lambda j: (math.dist((rects[i].x, rects[i].y), (rects[j].x, rects[j].y)), j),
            )
            level[i], on[i] = top + 1, j
    return level, on


def pseudo_scene(room: Scene, rects: list[Rect], height: float) -> Scene:
    """Floor, walls, then one box per rectangle (objects 5, 6, ...), stacked where they overlap."""
    level, _ = stack_levels(rects)
    boxes = [r.box(height, level[i] * height) for i, r in enumerate(rects)]
    floor = [o for o in room.objects if o.category == FLOOR]
    walls = [o for o in room.objects if o.category == WALL]
    return Scene(room.room_type, room.id, floor + walls + boxes)


def layout_hierarchy(
    room: Scene, rects: list[Rect], height: float, convention: str = ROOT_CONVENTION
) -> Node:
    """The ROOT of the layout's hierarchy (object leaves keep the placeholder label; its ROOT
    vectors in ``convention``, a model's ``cfg.root_convention``)."""
    scene = pseudo_scene(room, rects, height)
    h = build_hierarchy(scene, convention=convention)
    if h.dropped:
        d = h.dropped[0]
        raise ValueError(f"layout {room.id!r}: object {d.object_index} dropped: {d.reason}")
    return h.root


# ---------------------------------------------------------------- encoding


def uniform_leaf(model: GrainsVAE, node: Node) -> np.ndarray:
    """A leaf vector: sizes, then one-hot for floor/wall, 1/K over the K object labels otherwise."""
    if node.box.category in (FLOOR, WALL):
        return leaf_vector(node, model.labels)
    v = np.zeros(3 + len(model.labels))
    v[:3] = node.box.size
    objs = model.object_labels()
    v[3 + np.asarray(objs)] = 1.0 / len(objs)
    return v


def _encode(model: GrainsVAE, node: Node) -> torch.Tensor:
    if node.is_leaf:
        v = normalise_leaf(uniform_leaf(model, node), model.normalisation())
        p = next(model.parameters())
        return model.box_enc(torch.as_tensor(v, dtype=p.dtype, device=p.device)[None])
    codes = [_encode(model, c) for c in node.children]
    return model.encoder(node.type)(codes, rel_input(model, node))


@torch.no_grad()
def encode_layout(
    model: GrainsVAE,
    room: Scene | tuple[float, float],
    rects: Sequence[Rect | Sequence[float]],
    height: float | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``mu`` and ``logvar`` (root_code,) of a layout, through its hierarchy."""
    room = as_room(room, model.room_type)
    rects = as_rects(rects)
    h = neutral_height(model.room_type) if height is None else float(height)
    root = layout_hierarchy(room, rects, h, model.cfg.root_convention)
    mu, logvar = model.sampler(_encode(model, root))
    return mu[0], logvar[0]


def layout_codes(
    mu: torch.Tensor, logvar: torch.Tensor, n_samples: int, seed: int, temperature: float
) -> torch.Tensor:
    """``mu`` then ``n_samples`` codes ``mu + temperature * sigma * eps``, shape (1 + n, d)."""
    gen = torch.Generator().manual_seed(int(seed))
    eps = torch.randn(n_samples, mu.shape[0], generator=gen).to(mu.device, mu.dtype)
    z = mu[None] + temperature * torch.exp(0.5 * logvar)[None] * eps
    return torch.cat([mu[None], z])


def layout_to_scenes(
    model: GrainsVAE,
    room: Scene | tuple[float, float],
    rects: Sequence[Rect | Sequence[float]],
    n_samples: int = 4,
    seed: int = 0,
    temperature: float = DEFAULT_TEMPERATURE,
    height: float | None = None,
) -> list[Scene]:
    """Labelled 3-D scenes from a 2-D layout: first decoded from ``mu``, then ``n_samples``
    from codes around it (same seed, same scenes). ``room`` is a scene or (length, width)."""
    room = as_room(room, model.room_type)
    mu, logvar = encode_layout(model, room, rects, height)
    z = layout_codes(mu, logvar, n_samples, seed, temperature)
    ids = [f"{room.id}_mu"] + [f"{room.id}_s{k}" for k in range(n_samples)]
    return decode_codes(model, z, ids)[0]


# ---------------------------------------------------------------- scores


def rect_iou(a: Rect, b: Rect) -> float:
    """Intersection over union of two oriented rectangles."""
    inter = overlap_area(a.box(), b.box())
    union = a.area + b.area - inter
    return float(inter / union) if union > 0 else 0.0


def iou_matrix(a: Sequence[Rect], b: Sequence[Rect]) -> np.ndarray:
    """IoU of every pair, shape (len(a), len(b)); pairs too far apart to touch are skipped."""
    out = np.zeros((len(a), len(b)))
    if not len(a) or not len(b):
        return out
    ca, cb = footprints([r.box() for r in a]), footprints([r.box() for r in b])
    area_a, area_b = [r.area for r in a], [r.area for r in b]
    ra = np.array([math.hypot(r.width, r.depth) / 2 for r in a])
    rb = np.array([math.hypot(r.width, r.depth) / 2 for r in b])
    centre_a = np.array([(r.x, r.y) for r in a])
    centre_b = np.array([(r.x, r.y) for r in b])
    d = np.linalg.norm(centre_a[:, None] - centre_b[None], axis=-1)
    for i, j in zip(*np.nonzero(d < ra[:, None] + rb[None]), strict=True):
        inter = polygon_area(clip_convex(ca[i], cb[j]))
        union = area_a[i] + area_b[j] - inter
        out[i, j] = inter / union if union > 0 else 0.0
    return out


def match(
    inputs: Sequence[Rect], outputs: Sequence[Rect]
) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Hungarian matching on ``1 - IoU``: the (input, output) pairs that overlap, and the IoUs."""
    iou = iou_matrix(inputs, outputs)
    if iou.size == 0:
        return [], iou
    rows, cols = linear_sum_assignment(1.0 - iou)
    pairs = [(int(i), int(j)) for i, j in zip(rows, cols, strict=True) if iou[i, j] > 0]
    return pairs, iou


def matched_iou(inputs: Sequence[Rect], outputs: Sequence[Rect]) -> float:
    """Sum of the matched IoUs over ``max(#inputs, #outputs)`` (1 for two empty layouts)."""
    n = max(len(inputs), len(outputs))
    if n == 0:
        return 1.0
    pairs, iou = match(inputs, outputs)
    return float(sum(iou[i, j] for i, j in pairs) / n)


def footprints_of(scene: Scene) -> tuple[list[Rect], list[str]]:
    """The furniture's top views and labels."""
    return [rect_of_box(b) for b in scene.furniture], [b.category for b in scene.furniture]


def score(lay: Layout2D, scene: Scene) -> dict[str, float]:
    """Matched IoU of ``scene``'s furniture against the layout, and label hits over matches."""
    rects, labels = footprints_of(scene)
    pairs, iou = match(lay.rects, rects)
    n = max(len(lay.rects), len(rects))
    out = {
        "iou": float(sum(iou[i, j] for i, j in pairs) / n) if n else 1.0,
        "matched": len(pairs),
        "inputs": len(lay.rects),
        "outputs": len(rects),
        "room_iou": rect_iou(rect_of_box(lay.room.floor), rect_of_box(scene.floor)),
    }
    if lay.labels is not None:
        out["label_pairs"] = [(lay.labels[i], labels[j]) for i, j in pairs]
    return out


def summarise(scores: list[dict]) -> dict:
    """Means over scenes of :func:`score` results; label accuracy over all matched pairs,
    overall and per hidden label (``per_label``: label -> [recovered, matched])."""
    matched = sum(s["matched"] for s in scores)
    pairs = [p for s in scores for p in s.get("label_pairs", [])]
    per_label: dict[str, list[int]] = {}
    for hidden, out in pairs:
        hits = per_label.setdefault(hidden, [0, 0])
        hits[0] += hidden == out
        hits[1] += 1
    hits = sum(h for h, _ in per_label.values())
    inputs = sum(s["inputs"] for s in scores)
    return {
        "mean_iou": round(float(np.mean([s["iou"] for s in scores])), 4),
        "matched_pairs": matched,
        "label_accuracy": round(hits / len(pairs), 4) if pairs else 0.0,
        "label_recovery_all": round(hits / inputs, 4) if inputs else 0.0,
        "objects_in": round(float(np.mean([s["inputs"] for s in scores])), 3),
        "objects_out": round(float(np.mean([s["outputs"] for s in scores])), 3),
        "floor_iou": round(float(np.mean([s["room_iou"] for s in scores])), 4),
        "per_label": dict(sorted(per_label.items())),
    }


def _scene_seed(seed: int, i: int) -> int:
    return int(np.random.SeedSequence([seed, i]).generate_state(1)[0])


@torch.no_grad()
def evaluate_layouts(
    model: GrainsVAE,
    scenes: Sequence[Scene],
    n: int | None = None,
    seed: int = 0,
    n_samples: int = 4,
    temperature: float = DEFAULT_TEMPERATURE,
    height: float | None = None,
    with_labels: bool = True,
    size_baseline: bool = True,
    progress: bool = False,
) -> dict:
    """Hide the labels of the first ``n`` scenes, decode from mu and ``n_samples`` samples, score.

    Returns ``{"scenes", "mu": {...}, "samples": {...}, "labels_shown": {...},
    "majority_label_accuracy", ...}`` where each block has ``mean_iou`` (mean over scenes of
    :func:`matched_iou`), ``label_accuracy`` (over matched pairs), ``matched_pairs`` and the
    mean object counts in and out, ``label_recovery_all`` (hits over all input rectangles,
    unmatched ones counting as misses) and ``floor_iou`` (decoded floor against the input's).
    ``labels_shown`` (with ``with_labels``) decodes mu of the scene's own hierarchy, labels
    included: the autoencoder's score, for scale. Baselines over all input rectangles: the
    majority label of these scenes for every object, and (with ``size_baseline``)
    :func:`nearest_size_labels`, which knows sizes but no context.
    """
    scenes = list(scenes)[: len(scenes) if n is None else n]
    if not scenes:
        raise ValueError("evaluate_layouts: no scenes")
    h = neutral_height(model.room_type) if height is None else float(height)
    lays = [layout_from_scene(s) for s in scenes]
    it = range(len(scenes))
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc="layouts", unit="scene")
    codes, shown = [], []
    for i in it:
        mu, logvar = encode_layout(model, lays[i].room, lays[i].rects, h)
        codes.append(layout_codes(mu, logvar, n_samples, _scene_seed(seed, i), temperature))
        if with_labels:
            shown.append(encode_scene(model, scenes[i]))
    z = torch.cat(codes)
    ids = [f"{s.id}_{k}" for s in scenes for k in range(1 + n_samples)]
    out_scenes = decode_codes(model, z, ids)[0]
    per = 1 + n_samples
    mu_scores = [score(lays[i], out_scenes[i * per]) for i in range(len(scenes))]
    sample_scores = [
        score(lays[i], out_scenes[i * per + k]) for i in range(len(scenes)) for k in range(1, per)
    ]
    labels = Counter(c for lay in lays for c in lay.labels)
    majority, count = labels.most_common(1)[0]
    result = {
        "room_type": model.room_type,
        "scenes": len(scenes),
        "n_samples": n_samples,
        "temperature": temperature,
        "seed": seed,
        "neutral_height_m": round(h, 4),
        "mu": summarise(mu_scores),
        "samples": summarise(sample_scores) if sample_scores else None,
        "majority_label": majority,
        "majority_label_accuracy": round(count / sum(labels.values()), 4),
    }
    if size_baseline:
        guess = [c for lay in lays for c in nearest_size_labels(model.room_type, lay.rects)]
        hidden = [c for lay in lays for c in lay.labels]
        result["nearest_size_label_accuracy"] = round(
            float(np.mean([a == b for a, b in zip(hidden, guess, strict=True)])), 4
        )
    if with_labels:
        rec = decode_codes(model, torch.stack(shown), [f"{s.id}_rec" for s in scenes])[0]
        result["labels_shown"] = summarise([score(lays[i], rec[i]) for i in range(len(scenes))])
    return result


# ---------------------------------------------------------------- pictures


def plot_rects(
    rects: Sequence[Rect], ax, color: str = "black", linestyle: str = "--", numbers: bool = True
):
    """Outlines of rectangles (with a front tick and their index) on matplotlib axes."""
    from matplotlib.patches import Polygon

    for i, r in enumerate(rects):
        ax.add_patch(
            Polygon(r.corners(), closed=True, fill=False, edgecolor=color, linestyle=linestyle,
                    linewidth=1.6, zorder=30)
        )  # fmt: skip
        c, s = math.cos(r.yaw), math.sin(r.yaw)
        ax.plot(
            [r.x, r.x + c * r.width / 2], [r.y, r.y + s * r.width / 2], color=color, lw=1, zorder=31
        )
        if numbers:
            ax.text(r.x, r.y, str(i), color=color, fontsize=8, ha="center", va="center", zorder=32)
    return ax


def plot_layout(room: Scene, rects: Sequence[Rect], ax=None, title: str = "input layout"):
    """The room's floor and walls with the unlabelled rectangles on top."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(4, 4))
    plot_top_down(Scene(room.room_type, title, list(room.objects)), ax=ax, legend=False)
    plot_rects(rects, ax)
    return ax


def plot_over(scene: Scene, rects: Sequence[Rect], ax=None, title: str | None = None):
    """An output scene's top view with the input rectangles drawn over it (dashed)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(4, 4))
    plot_top_down(scene, ax=ax, legend=False)
    plot_rects(rects, ax, numbers=False)
    if len(rects):  # widen the view to the rectangles that fall outside the decoded room
        pts = np.concatenate([r.corners() for r in rects])
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        ax.set_xlim(min(x0, pts[:, 0].min() - 0.1), max(x1, pts[:, 0].max() + 0.1))
        ax.set_ylim(min(y0, pts[:, 1].min() - 0.1), max(y1, pts[:, 1].max() + 0.1))
    iou = matched_iou(list(rects), footprints_of(scene)[0])
    ax.set_title(f"{title or scene.id}  IoU {iou:.2f}", fontsize=9)
    ax.set_xlabel("")
    ax.set_ylabel("")
    return ax
