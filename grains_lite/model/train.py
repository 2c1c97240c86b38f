"""Training the RvNN-VAE: ``grains-lite train`` and :func:`train_model`.

Taught in ``notebooks/05_training.ipynb``. Scenes -> hierarchies -> flat arrays (once), then
epochs of shuffled minibatches through the batched path, Adam with a learning rate that starts
at 1e-3 and decays along a cosine to 1e-5 by the last epoch (:func:`learning_rate`). The paper
states Adam, a batch of a tenth of the training set and 500 epochs (Section 6), but no learning
rate: 1e-3 is the authors' code's, and the cosine decay this repository's choice (with far
fewer steps, the decay is what brings room sizes from tens of centimetres to a few). The loss
is that of :func:`grains_lite.model.encode.tree_loss` (every term is logged per epoch, on the
progress bar and in a JSON lines file next to the checkpoint). After every epoch the checkpoint is written atomically
with the optimizer and RNG state, so ``--resume`` continues exactly where it stopped:
``--epochs E`` then means E more epochs. The same seed gives the same run, and the same bytes:
the timings of an epoch are shown and returned, but neither the log file nor the checkpoint
stores them. The command writes both only when the whole run succeeds
(:func:`grains_lite.atomic.transaction`): an interrupted run leaves the old files as they were.

The command trains the shipped widths (:func:`grains_lite.model.config.shipped_config`);
``--paper-sizes`` trains the paper's. Batch size: the authors' code warns that too small a
batch collapses the model (the paper does not say so); ours defaults to :data:`DEFAULT_BATCH_SIZE` trees (chosen by
measurement, see ``scripts/train_all.py``).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import torch

from grains_lite.atomic import write_text
from grains_lite.model.batched import batch_loss
from grains_lite.model.checkpoint import (
    TIMING_KEYS,
    check_compatible,
    model_from_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from grains_lite.model.config import GrainsConfig
from grains_lite.model.data import (
    FlatTrees,
    fit_normalisation,
    flatten_trees,
    make_batch,
    prepare_trees,
)
from grains_lite.model.network import GrainsVAE
from grains_lite.model.occupancy import grid_of
from grains_lite.model.prior import fit_prior
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.labels import labels_for
from grains_lite.structure.hierarchy import build_hierarchy
from grains_lite.structure.tree import ROOT_CONVENTION, Node

DEFAULT_BATCH_SIZE = 100
LEARNING_RATE = 1e-3
FINAL_LEARNING_RATE = 1e-5
TERMS = ("total", "leaf", "relpos", "class", "kl")


def log_path_for(checkpoint: str | os.PathLike) -> Path:
    """``model.pt`` -> ``model.log.jsonl`` beside it."""
    p = Path(checkpoint)
    return p.with_name(p.stem + ".log.jsonl")


def trees_of_scenes(scenes: list, convention: str = ROOT_CONVENTION) -> list[Node]:
    """Training hierarchies of scenes, their ROOT vectors in ``convention`` (scenes whose
    hierarchy cannot be built are an error)."""
    trees = []
    for s in scenes:
        try:
            trees.append(build_hierarchy(s, convention=convention).root)
        except Exception as e:
            raise ValueError(f"scene {s.id!r}: no hierarchy could be built ({e})") from e
    return trees


def load_training_trees(
    path: str | os.PathLike, room: str, convention: str = ROOT_CONVENTION
) -> list[Node]:
    """Validate a scene file (SceneFormatError names file, scene and field), build hierarchies
    (their ROOT vectors in ``convention``: the model's ``cfg.root_convention``)."""
    scenes = load_scenes(path, room)
    if not scenes:
        raise ValueError(f"{path}: no scenes")
    try:
        return trees_of_scenes(scenes, convention)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def write_log(path: str | os.PathLike, log: list[dict]) -> None:
    """The JSON-lines log, one epoch a line, without the timings (reruns give equal bytes)."""
    lines = [{k: v for k, v in e.items() if k not in TIMING_KEYS} for e in log]
    write_text(path, "".join(json.dumps(e) + "\n" for e in lines))


def round_log_value(v: float) -> float:
    """A log number to 6 significant digits (the logs ship beside the checkpoints)."""
    return v if isinstance(v, int) else float(f"{v:.6g}")


def learning_rate(epoch: int, total: int, schedule: str = "cosine") -> float:
    """The learning rate of epoch ``epoch`` (0-based) of ``total``: constant or cosine decay."""
    if schedule == "constant":
        return LEARNING_RATE
    if schedule != "cosine":
        raise ValueError(f"unknown learning-rate schedule {schedule!r}; expected constant/cosine")
    t = epoch / max(total - 1, 1)
    return FINAL_LEARNING_RATE + 0.5 * (LEARNING_RATE - FINAL_LEARNING_RATE) * (
        1 + math.cos(math.pi * t)
    )


def make_optimizer(model: GrainsVAE) -> torch.optim.Adam:
    """Adam at :data:`LEARNING_RATE`, fused: one kernel updates every parameter, about three
    times faster than a loop over the parameters at the paper's widths on a CPU."""
    return torch.optim.Adam(model.parameters(), lr=LEARNING_RATE, fused=True)


def run_epoch(
    model: GrainsVAE,
    flat: FlatTrees,
    optimizer: torch.optim.Optimizer,
    gen: torch.Generator,
    batch_size: int,
    device: str,
    progress: Callable | None = None,
) -> dict[str, float]:
    """One pass over the trees in a random order; returns the mean of every loss term."""
    model.train()
    n = flat.n_trees
    perm = torch.randperm(n, generator=gen).numpy()
    names = TERMS + (("close",) if model.cfg.w_close > 0 else ())
    sums = dict.fromkeys(names, 0.0)
    for lo in range(0, n, batch_size):
        ids = perm[lo : lo + batch_size]
        batch = make_batch(flat, ids).to(device)
        eps = torch.randn(len(ids), model.cfg.root_code, generator=gen).to(device)
        z_prior = None
        if model.cfg.w_close > 0:  # closure.py
            z_prior = torch.randn(len(ids), model.cfg.top_code, generator=gen).to(device)
        terms = batch_loss(model, batch, eps, z_prior)
        optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()
        optimizer.step()
        for k in names:
            sums[k] += float(terms[k].detach()) * len(ids)
        if progress is not None:
            progress(len(ids), {k: float(terms[k].detach()) for k in ("total", "kl")})
    return {k: v / n for k, v in sums.items()}


def train_model(
    trees: list[Node],
    room: str,
    out: str | os.PathLike,
    epochs: int,
    cfg: GrainsConfig | None = None,
    batch_size: int | None = None,
    seed: int = 0,
    device: str = "cpu",
    resume: bool = False,
    show_progress: bool = True,
    release_out: str | os.PathLike | None = None,
    log_file: str | os.PathLike | None = None,
    max_seconds: float | None = None,
    lr_schedule: str = "cosine",
) -> tuple[GrainsVAE, list[dict]]:
    """Train (or resume) and write the checkpoint ``out`` after every epoch.

    Returns the model and the log (one dict per epoch, earlier runs included on resume).
    ``release_out``: also write a float16 release checkpoint there at the end.
    ``log_file``: the JSON-lines log (default: ``<out stem>.log.jsonl`` beside ``out``).
    ``max_seconds``: stop after the epoch that passes this wall-clock budget (the log says
    how many epochs ran; ``--resume`` can continue later).
    ``lr_schedule``: "cosine" (default) decays the learning rate over the epochs of this call,
    counted from the first epoch of the run (so a run stopped at epoch k and resumed for the
    remaining epochs follows the same schedule), or "constant" (1e-3, the authors' code's; the paper states no rate).
    """
    from tqdm.auto import tqdm

    ckpt = None
    if resume and Path(out).exists():
        ckpt = read_checkpoint(out)
        cfg = cfg or GrainsConfig.from_dict(ckpt["config"])
        check_compatible(out, ckpt, room, cfg)
    cfg = cfg or GrainsConfig(n_labels=len(labels_for(room)))
    batch_size = DEFAULT_BATCH_SIZE if batch_size is None else batch_size
    if batch_size < 1 or epochs < 1:
        raise ValueError(f"epochs ({epochs}) and batch size ({batch_size}) must be at least 1")
    log_file = Path(log_file) if log_file is not None else log_path_for(out)
    if cfg.wall_gap == "neighbour":  # built or prepared trees alike: the vectors are re-encoded
        trees = prepare_trees(trees, cfg)  # from the boxes, so preparing twice changes nothing
    torch.manual_seed(seed)
    model = GrainsVAE(cfg, room)
    optimizer = make_optimizer(model)
    gen = torch.Generator().manual_seed(seed)
    log: list[dict] = []
    start = 0
    if ckpt is not None:
        model = model_from_checkpoint(out, ckpt)
        optimizer = make_optimizer(model)
        optimizer.load_state_dict(ckpt["optimizer"])
        gen.set_state(ckpt["rng"]["generator"])
        start = int(ckpt["epoch"])
        log = list(ckpt["extra"].get("log", []))
    else:
        model.set_normalisation(fit_normalisation(trees, cfg.norm, cfg.scale, model.labels))
    model.to(device)
    flat = flatten_trees(
        trees, model.labels, model.normalisation(), occupancy_grid=grid_of(model.cfg)
    )
    began = time.perf_counter()
    for epoch in range(start, start + epochs):
        if max_seconds is not None and time.perf_counter() - began > max_seconds:
            break
        t0, c0 = time.perf_counter(), time.process_time()
        lr = learning_rate(epoch, start + epochs, lr_schedule)
        for group in optimizer.param_groups:
            group["lr"] = lr
        with tqdm(
            total=flat.n_trees,
            desc=f"epoch {epoch + 1}/{start + epochs}",
            unit="tree",
            disable=not show_progress,
            leave=False,
        ) as bar:

            def progress(k: int, shown: dict) -> None:
                bar.update(k)
                bar.set_postfix({k: f"{v:.3g}" for k, v in shown.items()})

            means = run_epoch(model, flat, optimizer, gen, batch_size, device, progress)
        entry = {"epoch": epoch + 1, **means, "seconds": time.perf_counter() - t0}
        entry["cpu_seconds"] = time.process_time() - c0  # this process only, all threads
        entry["batch_size"] = batch_size
        entry["lr"] = lr
        entry = {k: round_log_value(v) for k, v in entry.items()}
        log.append(entry)
        write_log(log_file, log)
        if show_progress:
            terms = " ".join(f"{k}={v:.4f}" for k, v in means.items())
            tqdm.write(f"epoch {epoch + 1}: {terms} ({entry['seconds']:.1f}s)")
        save_checkpoint(
            out,
            model,
            optimizer=optimizer,
            epoch=epoch + 1,
            rng={"generator": gen.get_state()},
            extra={"log": log, "seed": seed, "batch_size": batch_size},
        )
    if cfg.prior == "fitted" and log:  # the sampling prior, from the final weights
        fit_prior(model, flat)
        save_checkpoint(
            out,
            model,
            optimizer=optimizer,
            epoch=len(log),
            rng={"generator": gen.get_state()},
            extra={"log": log, "seed": seed, "batch_size": batch_size},
        )
    if release_out is not None:
        save_checkpoint(
            release_out,
            model,
            epoch=len(log),
            extra={"log": log, "seed": seed, "batch_size": batch_size},
            release=True,
        )
    model.eval()
    return model, log


__all__ = ["train_model", "load_training_trees", "DEFAULT_BATCH_SIZE"]
