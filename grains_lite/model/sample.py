"""Sampling scenes: ``grains-lite sample`` and the Python API used by the lessons.

Taught in ``notebooks/06_sampling.ipynb``. N root codes z ~ N(0, I) are decoded together by
:func:`grains_lite.model.batched.sample_batch` (the classifier picks each node's decoder;
caps on depth and node count), leaves get an argmax label (objects only from the label set minus floor
and wall) and sizes in metres, relative positions are turned back into metres, and
:func:`grains_lite.model.place.place_samples` places all trees at once (the vectorised twin
of :func:`grains_lite.structure.reconstruct.reconstruct`, tested equal; docs/method.md, section 6).

Walls are snapped to a rectangle after placement, as the authors did: the floor is moved to
the origin (yaw 0, thickness 0.1) and every wall is set to the exact contract pose on its
side of the floor. The closure error before snapping (how far the placed walls' inner faces
are from the floor's edges) is kept per scene and reported.

``resolve=True`` (``grains-lite sample --resolve``) then clears collisions with
:func:`grains_lite.model.collisions.resolve_scenes` (objects moved apart and into the room, removed
where nothing fits); the report counts what it changed and how many rooms overlapped before.
It is off by default: the metrics of a model score the rooms the network itself builds.

``guide=STEPS`` (``grains-lite sample --guide [STEPS]``) first nudges the drawn codes in latent
space (:mod:`grains_lite.model.guide`) until their decoded rooms keep floor objects apart and
inside the floor; every room is still the decoder's own room for its code, and the report
gives the energy before and after and how far the codes moved.

The command streams: it draws and decodes :data:`SAMPLE_CHUNK` rooms at a time and writes
them as it goes, so its memory does not grow with ``-n`` (at most
:data:`grains_lite.scenes.format.MAX_SCENES`); the rooms are the very ones of one call to
:func:`sample_scenes`. With ``--trees``, ``--guide`` or ``--resolve`` it keeps every room
in memory, and ``-n`` is at most :data:`grains_lite.scenes.format.MAX_SCENES_IN_MEMORY`.

API: :func:`load_model`, :func:`sample_scenes`, :func:`encode_scene`, :func:`decode_latent`,
and :class:`LatentPCA` (the principal directions of the training codes: the knobs of the
latent-space sliders of lesson 06).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import torch

from grains_lite.model import collisions
from grains_lite.model.batched import SampledTrees, encode_batch
from grains_lite.model.checkpoint import model_from_checkpoint
from grains_lite.model.data import (
    MIN_SIZE,
    denormalise_rel,
    denormalise_size,
    flatten_trees,
    make_batch,
    prepare_trees,
)
from grains_lite.model.encode import encode_tree
from grains_lite.model.guide import guide_codes
from grains_lite.model.neighbour_gap import slide_scene
from grains_lite.model.network import GrainsVAE
from grains_lite.model.place import (
    build_scenes,
    leaf_labels,
    move_with_walls,
    place_samples,
    snap_wall_arrays,
)
from grains_lite.model.prior import draw, draw_chunks
from grains_lite.model.stepwise import sample_trees
from grains_lite.model.train import trees_of_scenes
from grains_lite.scenes.format import Box, Scene, box_array
from grains_lite.scenes.geometry import overlapping, wall_gap
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.structure import placement
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.reconstruct import reconstruct
from grains_lite.structure.tree import Node

SAMPLE_CHUNK = 4096  # rooms decoded at once when streaming (a multiple of 16: see draw_chunks)


def load_model(path: str | os.PathLike, device: str = "cpu") -> GrainsVAE:
    """A model (float32, eval mode) from a checkpoint file."""
    return model_from_checkpoint(path).to(device)


def trees_from_samples(model: GrainsVAE, st: SampledTrees) -> list[Node]:
    """Node trees from the flat arrays of :func:`sample_batch` (leaves with boxes, relpos in m)."""
    stats = model.normalisation()
    label = leaf_labels(model, st)
    sizes = np.clip(denormalise_size(st.leaf[:, :3], stats, label), MIN_SIZE, None)
    names = [model.labels[i] for i in label]  # floor and walls by role, objects by argmax
    rel = denormalise_rel(st.rel, stats)
    return placement.unflatten(st.type, st.parent, st.slot, names, sizes, rel)[: st.n_trees]


def wall_closure_error(scene: Scene) -> float:
    """The closure gap (m) of :func:`grains_lite.scenes.geometry.wall_gap`, measured before snapping."""
    return float(wall_gap(scene))


def leaf_groups(tree: Node) -> np.ndarray:
    """For each leaf of a ROOT tree (left to right), its ROOT slot: 0 floor, 1-4 a wall's group."""
    return np.concatenate([np.full(len(c.leaves()), k) for k, c in enumerate(tree.children)])


def snap_walls(scene: Scene, tree: Node | None = None) -> Scene:
    """One scene with its floor and walls snapped (as :func:`place.snap_wall_arrays`).

    ``tree``: the ROOT tree the scene was built from (leaves in the scene's order); each
    object then moves with the wall it stands against, as in sampling
    (:func:`grains_lite.model.place.move_with_walls`). Without it objects stay put.
    """
    boxes = box_array(scene.objects)
    cats = [o.category for o in scene.objects]
    floor_row = cats.index(FLOOR)
    wall_rows = np.array([i for i, c in enumerate(cats) if c == WALL])
    before = boxes[wall_rows][None]
    f, w = snap_wall_arrays(boxes[[floor_row]], before)
    boxes[floor_row], boxes[wall_rows] = f[0], w[0]
    if tree is not None:  # one scene: tree 0 for every box
        one = np.zeros(len(boxes), dtype=np.int64)
        move_with_walls(boxes, one, leaf_groups(tree), one[:1], wall_rows[None], before)
    objects = [
        Box(c, tuple(r[:3]), tuple(r[3:6]), float(r[6]))
        for c, r in zip(cats, boxes.tolist(), strict=True)
    ]
    return Scene(scene.room_type, scene.id, objects)


@dataclass
class SampleReport:
    """What happened while sampling: caps hit and wall closure before snapping."""

    n: int
    hit_depth: int
    hit_nodes: int
    closure_before_snap: list[float] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    resolved: dict | None = None  # collisions.summary, with the overlap before resolving
    guided: dict | None = None  # guide.Guidance.summary, when the codes were guided

    def merge(self, other: SampleReport) -> None:
        """Add the counts of another chunk's report (no ``resolved`` or ``guided``)."""
        self.n += other.n
        self.hit_depth += other.hit_depth
        self.hit_nodes += other.hit_nodes
        self.closure_before_snap = np.concatenate(
            [
                np.asarray(self.closure_before_snap, np.float32),
                np.float32(other.closure_before_snap),
            ]
        )
        for k, v in other.seconds.items():
            self.seconds[k] = self.seconds.get(k, 0.0) + v

    def summary(self) -> dict:
        cl = np.asarray(self.closure_before_snap)
        return {
            "n": self.n,
            "hit_depth_cap": self.hit_depth,
            "hit_node_cap": self.hit_nodes,
            "closure_before_snap_median_m": float(np.median(cl)) if len(cl) else None,
            "closed_within_5cm_before_snap": float(np.mean(cl <= 0.05)) if len(cl) else None,
            "seconds": self.seconds,
            **({} if self.guided is None else {"guided": self.guided}),
            **({} if self.resolved is None else {"resolved": self.resolved}),
        }


def place_trees(model: GrainsVAE, trees: list[Node], ids: list[str]) -> list[Scene]:
    """Scenes from decoded trees, one at a time, with :func:`grains_lite.structure.reconstruct.reconstruct`
    (the reference for :func:`grains_lite.model.place.place_samples`)."""
    convention = model.cfg.root_convention
    scenes = [
        reconstruct(t, model.room_type, i, convention=convention)
        for t, i in zip(trees, ids, strict=True)
    ]
    if model.cfg.wall_gap == "neighbour":
        on_floor = model.cfg.on_floor
        scenes = [slide_scene(t, s, on_floor) for t, s in zip(trees, scenes, strict=True)]
    return scenes


def decode_codes(
    model: GrainsVAE,
    z: torch.Tensor,
    ids: list[str],
    snap: bool = True,
    trees: bool = False,
    resolve: bool = False,
) -> tuple[list[Scene], list[Node] | None, SampleReport]:
    """Root codes -> trees -> placed scenes (walls snapped), with a report.

    ``trees``: also build the Node trees (slower; for ``--trees`` and the lessons; they
    describe the decoded rooms, before any ``resolve``). ``resolve``: clear collisions
    afterwards (:mod:`grains_lite.model.collisions`).
    """
    t0 = time.perf_counter()
    st = sample_trees(model, z)
    t1 = time.perf_counter()
    placed = place_samples(model, st)
    scenes, gaps = build_scenes(model, placed, ids, snap)
    t2 = time.perf_counter()
    nodes = trees_from_samples(model, st) if trees else None
    report = SampleReport(
        n=len(scenes),
        hit_depth=int(st.hit_depth.sum()),
        hit_nodes=int(st.hit_nodes.sum()),
        closure_before_snap=gaps.tolist(),
        seconds={"decode": t1 - t0, "place": t2 - t1},
    )
    if resolve:
        scenes, report.resolved = resolve_with_report(scenes)
        report.seconds["resolve"] = time.perf_counter() - t2
    return scenes, nodes, report


def resolve_with_report(scenes: list[Scene]) -> tuple[list[Scene], dict]:
    """:func:`grains_lite.model.collisions.resolve_scenes`, and its summary with the fraction of
    rooms that had overlapping floor objects before (as ``evaluate`` counts them)."""
    before = float(np.mean([overlapping(s) for s in scenes])) if scenes else 0.0
    out, changes = collisions.resolve_scenes(scenes)
    return out, {"overlap_scenes_before": before, **collisions.summary(changes)}


def latent(model: GrainsVAE, n: int, seed: int, prior: str | None = None) -> torch.Tensor:
    """n root codes from the model's prior (:func:`grains_lite.model.prior.draw`; ``prior``
    overrides it), from their own seeded generator (top codes for an ablation without ROOT)."""
    return draw(model, n, seed, prior)


def sample_scenes(
    model: GrainsVAE,
    n: int,
    seed: int = 0,
    with_report: bool = False,
    prior: str | None = None,
    resolve: bool = False,
    guide: int = 0,
    progress: bool = False,
) -> list[Scene] | tuple[list[Scene], list[Node], SampleReport]:
    """n new scenes (same seed, same scenes); ``with_report`` also returns trees and report;
    ``prior``: "standard" or "fitted" instead of the model's own; ``guide``: steps of latent
    guidance (:mod:`grains_lite.model.guide`, 0: none; ``progress`` shows a bar);
    ``resolve``: clear collisions afterwards (:mod:`grains_lite.model.collisions`)."""
    ids = [f"{model.room_type}_{seed}_{i:06d}" for i in range(n)]
    z = latent(model, n, seed, prior)
    guidance = None
    if guide:
        z, guidance = guide_codes(model, z, steps=guide, progress=progress)
    out = decode_codes(model, z, ids, trees=with_report, resolve=resolve)
    if guidance is not None:
        out[2].guided = guidance.summary()
        out[2].seconds["guide"] = guidance.seconds
    return out if with_report else out[0]


def stream_scenes(
    model: GrainsVAE,
    n: int,
    seed: int,
    report: SampleReport,
    prior: str | None = None,
    chunk: int = SAMPLE_CHUNK,
) -> Iterator[Scene]:
    """The scenes of :func:`sample_scenes` (no guide, no resolve), ``chunk`` at a time;
    ``report`` gathers the counts as they come."""
    from tqdm.auto import tqdm

    with tqdm(total=n, unit="room", desc="sample", disable=n <= chunk, file=sys.stderr) as bar:
        lo = 0
        for z in draw_chunks(model, n, seed, prior, chunk):
            ids = [f"{model.room_type}_{seed}_{i:06d}" for i in range(lo, lo + len(z))]
            scenes, _, rep = decode_codes(model, z, ids)
            report.merge(rep)
            yield from scenes
            lo += len(z)
            bar.update(len(z))


@torch.no_grad()
def encode_scene(model: GrainsVAE, scene: Scene) -> torch.Tensor:
    """The latent mean mu (root_code,) of a scene, through its hierarchy."""
    root = build_hierarchy(scene, convention=model.cfg.root_convention).root
    (root,) = prepare_trees([root], model.cfg)
    mu, _ = model.sampler(encode_tree(model, root))
    return mu[0]


def decode_latent(model: GrainsVAE, z: torch.Tensor, scene_id: str = "decoded") -> Scene:
    """One placed scene from one latent vector (root_code,)."""
    p = next(model.parameters())
    z = torch.as_tensor(z, dtype=p.dtype, device=p.device).reshape(1, -1)
    return decode_codes(model, z, [scene_id])[0][0]


def encode_scenes(model: GrainsVAE, scenes: list[Scene]) -> np.ndarray:
    """The latent means mu of many scenes at once (batched encoder), ``(len(scenes), root_code)``
    in float64; the same codes as :func:`encode_scene`, one room after another."""
    trees = prepare_trees(trees_of_scenes(scenes, model.cfg.root_convention), model.cfg)
    flat = flatten_trees(trees, model.labels, model.normalisation())
    with torch.no_grad():
        mu, _ = model.sampler(encode_batch(model, make_batch(flat, np.arange(len(scenes)))))
    return mu.cpu().numpy().astype(np.float64)


def pc_id(values) -> str:
    """The scene id of the room at slider ``values``: ``"pc 0.00 1.25 ..."``."""
    return "pc " + " ".join(f"{float(v):.2f}" for v in values)


@dataclass
class LatentPCA:
    """The principal directions of a model's training codes, and rooms along them.

    Fitted by :meth:`fit` on the encoded means mu of real rooms: ``centre`` is their mean,
    ``components`` (rows, unit length, largest variance first) the directions of a PCA, ``std``
    the codes' standard deviation along each and ``explained`` its share of the variance.
    :meth:`code_at` puts a code ``values`` standard deviations along the first directions from
    a base code (the centre by default); :meth:`split` is its inverse. Lesson 06 builds its
    latent-space sliders on it.
    """

    model: GrainsVAE
    centre: np.ndarray
    components: np.ndarray
    std: np.ndarray
    explained: np.ndarray

    @classmethod
    def fit(cls, model: GrainsVAE, scenes: list[Scene]) -> LatentPCA:
        """PCA (an SVD of the centred codes) of the encoded ``scenes``."""
        mu = encode_scenes(model, scenes)
        centre = mu.mean(0)
        _, singular, components = np.linalg.svd(mu - centre, full_matrices=False)
        std = singular / np.sqrt(max(len(mu) - 1, 1))
        explained = std**2 / max(float((std**2).sum()), 1e-300)
        return cls(model, centre, components, std, explained)

    def code_at(self, values, base: np.ndarray | None = None) -> torch.Tensor:
        """The code ``base + sum_i values[i] * std[i] * components[i]`` (``base``: the centre)."""
        v = np.asarray(values, dtype=np.float64)
        z = self.centre if base is None else np.asarray(base, dtype=np.float64)
        z = z + (v * self.std[: len(v)]) @ self.components[: len(v)]
        return torch.as_tensor(z, dtype=torch.float32)

    def split(self, z, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(values, base)`` with ``code_at(values, base) == z``: the first ``k`` coordinates of
        ``z`` in standard deviations from the centre, and what is left of ``z`` without them."""
        z = np.asarray(torch.as_tensor(z).detach().cpu(), dtype=np.float64).reshape(-1)
        values = (self.components[:k] @ (z - self.centre)) / self.std[:k]
        return values, z - (values * self.std[:k]) @ self.components[:k]

    def room_at(self, values, base: np.ndarray | None = None) -> Scene:
        """The decoded room (:func:`decode_latent`) at :meth:`code_at`, with id :func:`pc_id`."""
        return decode_latent(self.model, self.code_at(values, base), pc_id(values))


def tree_to_dict(node: Node) -> dict:
    """A JSON-able nested dict of a tree (types, leaf boxes, relpos rows)."""
    d: dict = {"type": node.type.name}
    if node.is_leaf:
        d["box"] = node.box.to_dict()
    else:
        d["relpos"] = np.round(np.asarray(node.relpos), 6).tolist()
        d["children"] = [tree_to_dict(c) for c in node.children]
    return d
