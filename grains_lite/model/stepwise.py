"""Sampling with the occupancy ROOT decoder: the maps of what stands, found one step at a time.

This repository's, not the paper's (taught in ``notebooks/13_why_rooms_collide.ipynb``).
``OccupancyRootDec`` emits wall group k after reading a map of the floor covered by the objects
of groups 0..k-1 (:mod:`grains_lite.model.occupancy`). While sampling, those objects exist only
once the groups are decoded and placed, so :func:`decoded_occupancy` decodes the whole batch
once per step, each time with the maps found so far, and places it with the package's one
placement (:func:`grains_lite.model.place.place_samples`). Groups before k read only maps before
k, so every pass decodes the earlier groups exactly as the last one did, and the rooms finally
decoded were decoded with their own maps. With ``wall_gap="neighbour"`` a group's place along
its wall depends on the groups before it (:mod:`grains_lite.model.neighbour_gap`), so each pass
decodes and places all of groups 0..k-1; the groups before k - 1 stand where the pass before put
them, and only group k - 1's objects are added to the map. Three passes more than the paper's
ROOT needs; no gradient flows through the maps.
"""

from __future__ import annotations

import numpy as np
import torch

from grains_lite.model.batched import SampledTrees, sample_batch
from grains_lite.model.network import GrainsVAE
from grains_lite.model.occupancy import (
    STEPS,
    counted,
    coverage,
    needs_occupancy,
    step_maps,
    sum_rows,
)
from grains_lite.model.place import PlacedLeaves, place_samples
from grains_lite.model.roles import FLOOR_ROLE, OBJECT


def mapped_objects(model: GrainsVAE, placed: PlacedLeaves, n_trees: int):
    """The placed leaves the maps show (floor-standing objects, rugs aside), as a mask, and the
    floor half-lengths (n_trees, 2) of every tree (the floor at the origin, yaw 0)."""
    floor = placed.role == FLOOR_ROLE
    half = np.zeros((n_trees, 2))
    half[placed.tree[floor]] = placed.boxes[floor, 3:5] / 2
    b = placed.boxes
    rug = model.rug_label
    return (placed.role == OBJECT) & counted(b[:, 2] - b[:, 5] / 2, placed.label == rug), half


def placed_maps(model: GrainsVAE, placed: PlacedLeaves, n_trees: int) -> np.ndarray:
    """(n_trees, STEPS, cells) maps of placed leaves, every step at once."""
    objects, half = mapped_objects(model, placed, n_trees)
    cover = coverage(placed.boxes[objects], half[placed.tree[objects]], model.cfg.occupancy_grid)
    return step_maps(cover, placed.tree[objects], placed.group[objects], n_trees)


@torch.no_grad()
def decoded_occupancy(model: GrainsVAE, z: torch.Tensor) -> torch.Tensor:
    """(N, STEPS, cells) maps of the rooms that root codes z decode to, step by step:
    the map of step k is that of step k - 1 and the objects of group k - 1, decoded with the
    maps of steps before k (equal to :func:`placed_maps` of the rooms finally decoded)."""
    n = z.shape[0]
    grid = model.cfg.occupancy_grid
    maps = np.zeros((n, STEPS, grid * grid), dtype=np.float32)
    summed = np.zeros((n, grid * grid))  # groups before k, summed as step_maps sums them
    for k in range(2, STEPS):  # group 0 is the floor alone: steps 0 and 1 see an empty floor
        if model.cfg.wall_gap == "neighbour":  # group k - 1 slides from the groups before it
            st = sample_batch(model, z, torch.from_numpy(maps).to(z), slots=tuple(range(k)))
            placed = place_samples(model, st)  # groups before k - 1 where the last pass put them
            objects, half = mapped_objects(model, placed, n)
            for g in (0, 1) if k == 2 else (k - 1,):
                new = objects & (placed.group == g)
                cover = coverage(placed.boxes[new], half[placed.tree[new]], grid)
                summed += sum_rows(cover, placed.tree[new], n)
            maps[:, k] = np.clip(summed, 0.0, 1.0)
            continue
        st = sample_batch(model, z, torch.from_numpy(maps).to(z), slots=(0, k - 1))
        placed = place_samples(model, st)  # the floor and group k - 1 only
        objects, half = mapped_objects(model, placed, n)
        cover = coverage(placed.boxes[objects], half[placed.tree[objects]], grid)
        added = sum_rows(cover, placed.tree[objects], n).astype(np.float32)
        maps[:, k] = np.clip(maps[:, k - 1] + added, 0.0, 1.0)
    return torch.from_numpy(maps).to(z)


def maps_for(model: GrainsVAE, z: torch.Tensor) -> torch.Tensor | None:
    """The occupancy maps codes z need: :func:`decoded_occupancy` for a model that reads them,
    None for any other."""
    return decoded_occupancy(model, z) if needs_occupancy(model.cfg) else None


def sample_trees(model: GrainsVAE, z: torch.Tensor) -> SampledTrees:
    """:func:`grains_lite.model.batched.sample_batch` of codes z with the maps they need."""
    return sample_batch(model, z, maps_for(model, z))
