"""Guided sampling: root codes nudged in latent space until their rooms keep objects apart.

Taught in ``notebooks/11_beyond_the_paper.ipynb``, section 5. Codes z ~ N(0, I) decode to rooms whose
floor objects overlap in 35-46% of cases, most often two objects of different walls (a chair
of the desk wall inside the bed of the next one): the ROOT decoder gives each wall group its
own code, and nothing in the loss of docs/method.md, section 5 looks at two groups together. This module
changes where the decoder is asked, not what it builds. Each drawn code takes a few steps of
Adam on an energy of its own decoded room,

    E(z) = sum over pairs of floor objects cost(overlap depth) + sum over objects cost(distance
           outside the floor)

(:func:`grains_lite.model.overlap.room_penalties`, m^2; depths and distances counted beyond
:data:`GUIDE_MARGIN`, so zero for a clean room), through the
differentiable placement :func:`grains_lite.model.overlap.place_grown`. Its forward pass is
exactly the sampled room (argmax per one-hot block); its gradient reads the edge-pair and
attachment blocks as a softmax (straight-through), so that the step can change which edges
touch as well as how far apart things are. Each room keeps the code of lowest energy it
reached, so guidance never makes a room worse, a room that was already clean keeps its code
(its energy has no gradient), and every guided room is the decoder's own room for its code:
nothing is moved by hand (compare :mod:`grains_lite.model.collisions`, which edits boxes). Guiding
a generator's sampling with collision and room-layout terms is also what recent scene
generators do, for instance PhyScene (Yang et al., CVPR 2024) with a diffusion model.

Each room is guided on its own (the energy is a sum over rooms and Adam's steps are per
coordinate), so the result depends on how the codes are batched only through float rounding,
and the same seed gives the same rooms. What it does to the shipped models' rooms (overlaps
from 35-46% to 3-5% at the default steps) is in each ``<room>.eval.json`` under ``guided``
and, against the number of steps, in ``experiments/results.md``.

API: :func:`guide_codes` -> (codes, :class:`Guidance`); ``sample_scenes(..., guide=steps)``;
``grains-lite sample --guide [STEPS]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from grains_lite.model.batched import grow_trees
from grains_lite.model.network import GrainsVAE
from grains_lite.model.overlap import check_layout_config, place_grown, room_penalties
from grains_lite.model.stepwise import maps_for

GUIDE_STEPS = 50  # Adam steps per code (the module docstring's figures)
GUIDE_LR = 0.05  # Adam's step size, in units of the N(0, I) code
GUIDE_SOFT = 10.0  # the softmax sharpness of the straight-through gradient
GUIDE_MARGIN = 0.01  # m: overlaps and overhangs up to 1 cm cost nothing (touching objects)
GUIDE_BATCH = 1000  # codes guided at once (for memory; the rooms depend on it only by rounding)


@dataclass
class Guidance:
    """What guidance did, per code: the energy before and after (m^2), how far each code moved
    (Euclidean norm, in units of N(0, I)), and the mean best energy after each step."""

    steps: int
    energy_before: np.ndarray
    energy_after: np.ndarray
    shift: np.ndarray
    curve: list[float] = field(default_factory=list)
    seconds: float = 0.0

    def summary(self) -> dict:
        """A JSON-ready digest (as in the sample report)."""
        before, after, moved = self.energy_before, self.energy_after, self.shift > 0
        out = {"steps": self.steps, "rooms": len(before), "seconds": round(self.seconds, 3)}
        if not len(before):
            return {
                **out,
                "clean_before": 1.0,
                "clean_after": 1.0,
                "energy_before": 0.0,
                "energy_after": 0.0,
                "codes_moved": 0.0,
                "median_shift": 0.0,
            }
        return {
            **out,
            "clean_before": float(np.mean(before == 0)),
            "clean_after": float(np.mean(after == 0)),
            "energy_before": float(before.mean()),
            "energy_after": float(after.mean()),
            "codes_moved": float(moved.mean()),
            "median_shift": float(np.median(self.shift[moved])) if moved.any() else 0.0,
        }


def room_energy(model: GrainsVAE, z: torch.Tensor, soft: float = GUIDE_SOFT) -> torch.Tensor:
    """E(z) of the module docstring for codes z (n, root_code): (n,) in m^2, the energy of the
    sampled rooms, differentiable in z when autograd is on (straight-through, sharpness
    ``soft``)."""
    grown = grow_trees(model, z, maps_for(model, z.detach()))  # maps: occupancy models only
    placed = place_grown(model, grown, soft, straight=True)
    return room_penalties(model, placed, z.shape[0], GUIDE_MARGIN)


def _guide_chunk(
    model: GrainsVAE, z0: torch.Tensor, steps: int, lr: float, soft: float, bar=None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
    """Guide one chunk of codes: (best codes, energy at z0, best energy, summed best energy
    after each step)."""
    z = z0.detach().clone().requires_grad_(True)
    opt = torch.optim.Adam([z], lr=lr)
    best_z = z0.detach().clone()
    curve = []
    for step in range(steps + 1):
        with torch.set_grad_enabled(step < steps):  # the last codes are scored, not stepped
            energy = room_energy(model, z, soft)
        e = energy.detach()
        if step == 0:
            first = best = e
        else:
            better = e < best
            best = torch.where(better, e, best)
            best_z[better] = z.detach()[better]
        curve.append(float(best.sum()))
        if step < steps:
            (z.grad,) = torch.autograd.grad(energy.sum(), z)
            opt.step()
            if bar is not None:
                bar.update(1)
    return best_z, first, best, np.asarray(curve)


def guide_codes(
    model: GrainsVAE,
    z: torch.Tensor,
    steps: int = GUIDE_STEPS,
    lr: float = GUIDE_LR,
    soft: float = GUIDE_SOFT,
    batch: int = GUIDE_BATCH,
    progress: bool = False,
) -> tuple[torch.Tensor, Guidance]:
    """Codes z (n, root_code) guided as in the module docstring -> (guided codes, Guidance).
    ``steps`` 0 only scores them. ``progress``: a tqdm bar over the steps."""
    if steps < 0:
        raise ValueError(f"guide: steps must be at least 0, got {steps}")
    check_layout_config(model)
    t0 = time.perf_counter()
    was_training = model.training
    model.eval()
    chunks = [z[lo : lo + batch] for lo in range(0, z.shape[0], batch)]
    bar = None
    if progress and steps:
        from tqdm.auto import tqdm

        bar = tqdm(total=steps * len(chunks), desc="guiding codes", unit="step")
    out, before, after = [], [], []
    curve = np.zeros(steps + 1)
    try:
        for chunk in chunks:
            best_z, first, best, summed = _guide_chunk(model, chunk, steps, lr, soft, bar)
            out.append(best_z)
            before.append(first)
            after.append(best)
            curve += summed
    finally:
        if bar is not None:
            bar.close()
        model.train(was_training)
    guided = torch.cat(out) if out else z.detach().clone()

    def as_np(xs: list[torch.Tensor]) -> np.ndarray:
        return torch.cat(xs).cpu().numpy().astype(np.float64) if xs else np.zeros(0)

    return guided, Guidance(
        steps=steps,
        energy_before=as_np(before),
        energy_after=as_np(after),
        shift=(guided - z.detach()).norm(dim=1).cpu().numpy().astype(np.float64),
        curve=(curve / max(z.shape[0], 1)).tolist(),
        seconds=time.perf_counter() - t0,
    )
