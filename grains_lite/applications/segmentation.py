"""Data enhancement for segmentation: points from scene meshes, patches, a small PointNet.

Taught in ``notebooks/10_data_enhancement.ipynb``; the committed experiment is
``scripts/seg_experiment.py`` (Section 6.4 of the paper and its Table 2, the PointNet table).

Points. A scene becomes one mesh (:func:`grains_lite.viz.meshes.scene_as_single_mesh`, the
retrieved procedural mesh of every box) and points are drawn uniformly over its surface with
``trimesh.sample.sample_surface`` and a seed. A point's semantic label is the category of the
object its face belongs to. Walls are dropped (they would take most of the points and are
trivial to recognise); the floor is a class, and only its top face is sampled (the underside
and the edges of the floor slab are never seen). So the classes of a room type are its label
set minus ``wall`` (:func:`seg_classes`; 19 for bedrooms), in the authors' order.

Patches. The paper slices each scene into 16 patches of 4,096 points, as PointNet does for
S3DIS. Here (CPU-sized) the floor rectangle is cut into a ``grid x grid`` array of equal cells
(default 2 x 2 = 4 patches) and each patch holds ``points`` points (default 512) of the
surface above its cell: ``OVERSAMPLE`` times as many points as needed are drawn over the whole
scene, each goes to the cell under it (points outside the floor go to the nearest cell), and
every cell keeps a seeded random choice of ``points`` of its own, with replacement only when
it has fewer. Coordinates are normalised per patch: x and y relative to the cell's centre, z
the height above the floor, all in metres (so sizes keep their meaning).

Network (Qi et al. 2017, segmentation branch, small): a shared per-point MLP
3 -> 64 -> 128 -> 256 with batch norm and ReLU, a max-pool over the patch's points giving a
global 256-vector, that vector concatenated to every point's 64-feature, and a per-point
head 320 -> 128 -> 64 -> classes. The first head layer on the concatenation
``[local, global]`` is written as ``A local + B global``, which is the same linear map; the
global half is then computed once per patch instead of once per point.

Training: Adam on the per-point cross-entropy, the learning rate annealed (cosine) to a
twentieth over the run, patches shuffled with a seeded generator. Metrics:
overall per-point accuracy and the mean IoU over the classes present in the ground truth or
in the prediction (a class absent from both says nothing and is left out).

API: :func:`seg_classes`, :func:`sample_scene_points`, :func:`scene_patches`,
:func:`make_patches`, :class:`PatchSet`, :class:`PointNetSeg`, :func:`train_pointnet`,
:func:`predict`, :func:`segmentation_metrics`, :func:`class_frequencies`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import trimesh
from torch import nn

from grains_lite.scenes.format import Scene
from grains_lite.scenes.labels import FLOOR, WALL, labels_for
from grains_lite.viz.meshes import scene_as_single_mesh

DROPPED: tuple[str, ...] = (WALL,)  # categories whose surfaces are not sampled
GRID = 2  # patches per side of the floor: GRID * GRID patches per scene
POINTS = 512  # points per patch
OVERSAMPLE = 4  # points drawn per scene = OVERSAMPLE * GRID**2 * POINTS
UP = 0.5  # a floor face is its top when its normal's z exceeds this


def seg_classes(room_type: str) -> tuple[str, ...]:
    """The segmentation classes of a room type: its label set minus the dropped categories."""
    return tuple(c for c in labels_for(room_type) if c not in DROPPED)


def _object_classes(scene: Scene, classes: Sequence[str]) -> np.ndarray:
    """Class index of every object of ``scene`` (-1 for dropped categories)."""
    out = np.full(len(scene.objects), -1, dtype=np.int64)
    for i, box in enumerate(scene.objects):
        if box.category in DROPPED:
            continue
        if box.category not in classes:
            raise KeyError(
                f"scene {scene.id!r}: object {i} has category {box.category!r}, "
                f"not a {scene.room_type} segmentation class"
            )
        out[i] = classes.index(box.category)
    return out


def sample_scene_points(
    scene: Scene, n: int, seed: int, classes: Sequence[str] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points on the scene's surface (walls dropped, floor top only) and their labels.

    Returns ``points`` (n, 3) float32 in scene coordinates and ``labels`` (n,) int64, indices
    into ``classes`` (default :func:`seg_classes` of the scene's room type). Same seed, same
    points.
    """
    classes = tuple(classes or seg_classes(scene.room_type))
    mesh = scene_as_single_mesh(scene)
    face_object = np.asarray(mesh.face_attributes["object"])
    face_class = _object_classes(scene, classes)[face_object]
    keep = face_class >= 0
    floor_faces = face_class == classes.index(FLOOR) if FLOOR in classes else np.zeros_like(keep)
    keep &= ~floor_faces | (mesh.face_normals[:, 2] > UP)
    if not keep.any():
        raise ValueError(f"scene {scene.id!r}: no surface left to sample")
    points, faces = trimesh.sample.sample_surface(
        mesh, n, face_weight=mesh.area_faces * keep, seed=seed
    )
    return points.astype(np.float32), face_class[faces]


def _cells(scene: Scene, grid: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower corner (2,) and size (2,) of the grid cells over the scene's floor rectangle."""
    floor = scene.floor
    if floor is None:
        raise ValueError(f"scene {scene.id!r}: no floor, cannot cut it into patches")
    lx, ly = floor.size[0], floor.size[1]  # the floor has yaw 0 (geometry contract)
    lo = np.array([floor.center[0] - lx / 2, floor.center[1] - ly / 2])
    return lo, np.array([lx, ly]) / grid


def scene_patches(
    scene: Scene,
    seed: int,
    grid: int = GRID,
    points: int = POINTS,
    classes: Sequence[str] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The ``grid * grid`` patches of a scene: normalised points and labels.

    Returns ``xyz`` (grid*grid, points, 3) float32 (x, y relative to the cell centre, z
    above the floor, metres) and ``labels`` (grid*grid, points) int64. Cells are numbered
    row-major from the floor's (-x, -y) corner.
    """
    rng = np.random.default_rng(seed)
    pts, lab = sample_scene_points(
        scene, OVERSAMPLE * grid * grid * points, int(rng.integers(2**31)), classes
    )
    lo, cell = _cells(scene, grid)
    ij = np.clip(np.floor((pts[:, :2] - lo) / cell).astype(int), 0, grid - 1)
    which = ij[:, 0] * grid + ij[:, 1]
    xyz = np.empty((grid * grid, points, 3), dtype=np.float32)
    labels = np.empty((grid * grid, points), dtype=np.int64)
    for k in range(grid * grid):
        idx = np.flatnonzero(which == k)
        if len(idx) == 0:  # cannot happen with a floor under every cell; guard anyway
            raise ValueError(f"scene {scene.id!r}: patch {k} received no points")
        pick = rng.choice(idx, points, replace=len(idx) < points)
        centre = lo + (np.array([k // grid, k % grid]) + 0.5) * cell
        xyz[k] = pts[pick] - np.array([centre[0], centre[1], 0.0], dtype=np.float32)
        labels[k] = lab[pick]
    return xyz, labels


@dataclass
class PatchSet:
    """Patches of many scenes: ``points`` (P, N, 3) float32, ``labels`` (P, N) int64,
    ``scene_ids`` (P,) the scene each patch comes from, ``classes`` the label names."""

    points: np.ndarray
    labels: np.ndarray
    scene_ids: list[str]
    classes: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.points)

    def __add__(self, other: PatchSet) -> PatchSet:
        if self.classes != other.classes:
            raise ValueError("cannot join patch sets with different classes")
        return PatchSet(
            np.concatenate([self.points, other.points]),
            np.concatenate([self.labels, other.labels]),
            self.scene_ids + other.scene_ids,
            self.classes,
        )

    def subset(self, index: np.ndarray) -> PatchSet:
        """The patches at ``index``."""
        index = np.asarray(index)
        return PatchSet(
            self.points[index],
            self.labels[index],
            [self.scene_ids[i] for i in index],
            self.classes,
        )


def make_patches(
    scenes: Sequence[Scene],
    seed: int,
    grid: int = GRID,
    points: int = POINTS,
    classes: Sequence[str] | None = None,
    progress: bool = False,
    desc: str = "patches",
) -> PatchSet:
    """Patches of every scene; scene ``i`` uses the seed sequence ``[seed, i]``."""
    if not scenes:
        raise ValueError("make_patches: no scenes")
    classes = tuple(classes or seg_classes(scenes[0].room_type))
    items = enumerate(scenes)
    if progress:
        from tqdm.auto import tqdm

        items = tqdm(items, total=len(scenes), desc=desc)
    xs, ys, ids = [], [], []
    for i, scene in items:
        s = int(np.random.default_rng([seed, i]).integers(2**31))
        x, y = scene_patches(scene, s, grid, points, classes)
        xs.append(x)
        ys.append(y)
        ids += [scene.id] * len(x)
    return PatchSet(np.concatenate(xs), np.concatenate(ys), ids, classes)


def _mlp(*widths: int) -> nn.Sequential:
    """Linear + batch norm + ReLU for each consecutive pair of widths (points as rows)."""
    layers: list[nn.Module] = []
    for a, b in zip(widths[:-1], widths[1:], strict=True):
        layers += [nn.Linear(a, b), nn.BatchNorm1d(b), nn.ReLU()]
    return nn.Sequential(*layers)


class PointNetSeg(nn.Module):
    """PointNet for per-point labels: (B, N, 3) points -> (B, N, n_classes) logits."""

    def __init__(self, n_classes: int, local: int = 64, mid: int = 128, glob: int = 256):
        super().__init__()
        self.n_classes = n_classes
        self.local = _mlp(3, local)  # per-point features kept for the head
        self.deep = _mlp(local, mid, glob)  # per-point features max-pooled into the global one
        self.head_local = nn.Linear(local, 128)  # [local, global] -> 128, as two halves
        self.head_global = nn.Linear(glob, 128, bias=False)
        self.head = nn.Sequential(
            nn.BatchNorm1d(128), nn.ReLU(), *_mlp(128, 64), nn.Linear(64, n_classes)
        )

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        b, n, _ = points.shape
        feat = self.local(points.reshape(b * n, 3))  # (B*N, 64)
        glob = self.deep(feat).reshape(b, n, -1).max(dim=1).values  # (B, 256)
        h = self.head_local(feat).reshape(b, n, -1) + self.head_global(glob)[:, None, :]
        return self.head(h.reshape(b * n, -1)).reshape(b, n, self.n_classes)


def train_pointnet(
    model: PointNetSeg,
    data: PatchSet,
    epochs: int,
    seed: int,
    batch_size: int = 16,
    lr: float = 1e-3,
    progress: bool = True,
) -> list[float]:
    """Adam (cosine-annealed learning rate) on the per-point cross-entropy.

    Returns the mean training loss of every epoch; leaves the model in eval mode."""
    if len(data) < 2:
        raise ValueError("train_pointnet: need at least two patches (batch norm)")
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    x_all = torch.from_numpy(data.points)
    y_all = torch.from_numpy(data.labels)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    steps = epochs * (len(data) // batch_size + 1)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=steps, eta_min=lr / 20)
    loss_fn = nn.CrossEntropyLoss()
    losses = []
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=epochs * ((len(data) + batch_size - 1) // batch_size), desc="pointnet")
    model.train()
    for _ in range(epochs):
        order = torch.randperm(len(data), generator=gen)
        if len(order) % batch_size == 1:  # batch norm cannot take a batch of one patch
            order = order[:-1]
        total, count = 0.0, 0
        for start in range(0, len(order), batch_size):
            idx = order[start : start + batch_size]
            logits = model(x_all[idx])
            loss = loss_fn(logits.reshape(-1, model.n_classes), y_all[idx].reshape(-1))
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(idx)
            count += len(idx)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{loss.item():.3f}")
        losses.append(total / count)
    if bar is not None:
        bar.close()
    model.eval()
    return losses


@torch.no_grad()
def predict(model: PointNetSeg, points: np.ndarray, batch_size: int = 64) -> np.ndarray:
    """Predicted labels (P, N) int64 of patches (P, N, 3), in eval mode."""
    model.eval()
    x = torch.from_numpy(np.asarray(points, dtype=np.float32))
    out = [model(x[i : i + batch_size]).argmax(-1) for i in range(0, len(x), batch_size)]
    return torch.cat(out).numpy()


def segmentation_metrics(pred: np.ndarray, true: np.ndarray, n_classes: int) -> dict:
    """Overall per-point accuracy, mean IoU and per-class IoU (NaN where a class is absent).

    IoU of class c = |pred = c and true = c| / |pred = c or true = c|; the mean runs over the
    classes present in ``true`` or ``pred``.
    """
    pred = np.asarray(pred).ravel()
    true = np.asarray(true).ravel()
    if pred.shape != true.shape or len(true) == 0:
        raise ValueError(f"segmentation_metrics: shapes {pred.shape} and {true.shape}")
    conf = np.bincount(true * n_classes + pred, minlength=n_classes**2).reshape(
        n_classes, n_classes
    )
    inter = np.diag(conf).astype(float)
    union = conf.sum(0) + conf.sum(1) - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(union > 0, inter / union, np.nan)
    return {
        "accuracy": float(inter.sum() / len(true)),
        "miou": float(np.nanmean(iou)),
        "iou": iou,
        "confusion": conf,
    }


def class_frequencies(labels: np.ndarray, n_classes: int) -> np.ndarray:
    """The fraction of points of each class, shape (n_classes,), summing to 1.

    Its largest entry is the accuracy of the majority-class baseline (always answer the most
    frequent class), against which every segmentation accuracy is read.
    """
    counts = np.bincount(np.asarray(labels, dtype=np.int64).ravel(), minlength=n_classes)
    if counts.sum() == 0:
        raise ValueError("class_frequencies: no labels")
    return counts / counts.sum()
