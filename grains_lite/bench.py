"""Speed of the model: ``grains-lite bench --json [--checkpoint model.pt]``.

Taught in ``notebooks/06_sampling.ipynb`` (timing against the paper's figures). One run
measures, as medians of repeats:

- ``sample_10k_s``: wall time to sample 10,000 bedrooms into placed boxes (decoding, argmax,
  vectorised placement, wall snapping, Scene objects), against the paper's 94 s on a GPU
  for the hierarchies alone plus 933 s of MATLAB to place them;
- ``resolve_10k_s``: the collision clean-up of ``sample --resolve``
  (:mod:`grains_lite.model.collisions`) on those rooms, once (it is plain Python, room by room);
- ``guide_1k_s``: sampling 1,000 bedrooms with latent guidance (``sample --guide``,
  :mod:`grains_lite.model.guide`, ``guide_steps`` Adam steps through the decoder), once;
- ``sampling_speedup``: batched decoding + vectorised placement versus the plain recursive
  decoder + :func:`grains_lite.structure.reconstruct.reconstruct`, per scene;
- ``training_speedup``: one batched forward + backward versus the recursive loss of the same
  trees, per tree;
- ``decode_one_ms``: one latent vector to one placed scene (the lessons' sliders);
- ``epoch_s``: time of a training epoch on ``data_samples/bedroom/train.jsonl``, the median
  of ``TIMED_EPOCHS`` after a first one (``epoch_first_s``: that first one, which also sets up the
  optimizer's state; ``epoch_cpu_s``: the CPU time of this process, which a busy machine does
  not inflate), and per room (``epoch_ms_per_room``); ``epoch_paper_widths_ms_per_room``: the
  same recipe at the paper's widths (codes 250, hidden 750, root 350 / 1050), an untrained
  model (``epoch_paper_widths_first_ms_per_room``: its first epoch);
- ``peak_rss_mb``: peak resident memory (``resource.getrusage``).

``--threads 2`` uses both cores of a 2-core machine (on an idle one: decoding is matrix work,
the recursive baseline mostly Python, so the speed-ups grow). The last line printed is a JSON
object. Without ``--checkpoint`` the shipped bedroom model
is used when present, else an untrained model of the shipped widths.
"""

from __future__ import annotations

import dataclasses
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from grains_lite.lesson import DATA
from grains_lite.model.batched import batch_loss
from grains_lite.model.collisions import resolve_scenes
from grains_lite.model.config import GrainsConfig, shipped_config
from grains_lite.model.data import fit_normalisation, flatten_trees, make_batch
from grains_lite.model.encode import decode_tree, tree_loss
from grains_lite.model.guide import GUIDE_STEPS
from grains_lite.model.network import GrainsVAE
from grains_lite.model.sample import decode_latent, latent, load_model, place_trees, sample_scenes
from grains_lite.model.train import (
    DEFAULT_BATCH_SIZE,
    load_training_trees,
    make_optimizer,
    run_epoch,
)

TIMED_EPOCHS = 3  # training epochs timed after a first one (their median is the figure)


def _say(what: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {what}", file=sys.stderr, flush=True)


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _model(checkpoint: str | None):
    path = Path(checkpoint) if checkpoint else DATA / "checkpoints" / "bedroom.pt"
    if path.exists():
        return load_model(path), str(path)
    torch.manual_seed(0)
    return GrainsVAE(shipped_config(20), "bedroom").eval(), None


def _epoch(model: GrainsVAE, flat) -> tuple[float, float, float]:
    """Wall and CPU seconds of a training epoch of ``model`` on ``flat``, the medians of
    ``TIMED_EPOCHS`` epochs after a first one, and the wall seconds of that first one (seed 0).

    A training run is hundreds of epochs: the first one also pays for the optimizer's state
    and the allocator's first buffers, so the epoch time is the following epochs'."""
    opt = make_optimizer(model)
    gen = torch.Generator().manual_seed(0)
    walls, cpus = [], []
    for _ in range(1 + TIMED_EPOCHS):
        t0, c0 = time.perf_counter(), time.process_time()
        run_epoch(model, flat, opt, gen, DEFAULT_BATCH_SIZE, "cpu")
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls[1:]), statistics.median(cpus[1:]), walls[0]


def paper_widths(cfg: GrainsConfig) -> GrainsConfig:
    """``cfg`` with the paper's code and hidden widths (GrainsConfig's defaults)."""
    paper = GrainsConfig(n_labels=cfg.n_labels)
    widths = ("code", "hidden", "root_code", "root_hidden")
    return dataclasses.replace(cfg, **{k: getattr(paper, k) for k in widths})


def run_bench(
    checkpoint: str | None = None, n_sample: int = 10_000, repeats: int = 3, threads: int = 1
) -> dict:
    """Every figure of the module docstring, as a dict.

    ``threads``: torch threads. One by default: on a busy shared machine two OpenMP threads
    spin-wait on each other and small matrix work gets many times slower.
    """
    torch.set_num_threads(threads)
    model, used = _model(checkpoint)
    out: dict = {"checkpoint": used, "threads": torch.get_num_threads()}
    _say("sampling")
    sample_scenes(model, 100, seed=0)  # warm-up
    c0 = time.process_time()
    rooms: list = []  # the last run's rooms, for the clean-up below

    def sample() -> None:
        rooms[:] = sample_scenes(model, n_sample, seed=1)

    out["sample_10k_s"] = _median_time(sample, repeats)
    out["sample_10k_cpu_s"] = (time.process_time() - c0) / repeats
    out["sample_n"] = n_sample
    _say("collision clean-up")
    out["resolve_10k_s"] = _median_time(lambda: resolve_scenes(rooms), 1)
    out["paper_sample_10k_s"] = {"hierarchies_gpu": 94.0, "placement_matlab": 933.0}
    _say("guided sampling")
    n_guide = min(1000, n_sample)
    out["guide_1k_s"] = _median_time(
        lambda: sample_scenes(model, n_guide, seed=1, guide=GUIDE_STEPS), 1
    ) * (1000 / n_guide)
    out["guide_steps"] = GUIDE_STEPS

    _say("one latent")
    z1 = latent(model, 1, seed=3)[0]
    out["decode_one_ms"] = 1e3 * _median_time(lambda: decode_latent(model, z1), 5 * repeats)

    _say("recursive sampling")
    n_rec = 100
    z = latent(model, n_rec, seed=2)

    def recursive_sampling() -> None:
        trees = [decode_tree(model, z[i : i + 1])[0] for i in range(n_rec)]
        place_trees(model, trees, [str(i) for i in range(n_rec)])

    rec_per_scene = _median_time(recursive_sampling, repeats) / n_rec
    bat_per_scene = out["sample_10k_s"] / n_sample
    out["sampling_recursive_ms_per_scene"] = rec_per_scene * 1e3
    out["sampling_batched_ms_per_scene"] = bat_per_scene * 1e3
    out["sampling_speedup"] = rec_per_scene / bat_per_scene

    _say("training trees")
    train_file = DATA / "bedroom" / "train.jsonl"
    trees = load_training_trees(train_file, "bedroom")
    flat = flatten_trees(trees, model.labels, model.normalisation())
    b = 256
    ids = np.arange(b)
    eps = torch.randn(b, model.cfg.root_code, generator=torch.Generator().manual_seed(0))
    model.train()

    _say("training steps")

    def batched_step() -> None:
        model.zero_grad()
        batch_loss(model, make_batch(flat, ids), eps)["total"].backward()

    def recursive_step(k: int = 32) -> None:
        model.zero_grad()
        loss = sum(tree_loss(model, trees[i], eps[i : i + 1])["total"] for i in range(k)) / k
        loss.backward()

    batched_per_tree = _median_time(batched_step, repeats) / b
    recursive_per_tree = _median_time(recursive_step, repeats) / 32
    out["training_batched_ms_per_tree"] = batched_per_tree * 1e3
    out["training_recursive_ms_per_tree"] = recursive_per_tree * 1e3
    out["training_speedup"] = recursive_per_tree / batched_per_tree

    _say("one epoch")
    out["epoch_s"], out["epoch_cpu_s"], out["epoch_first_s"] = _epoch(model, flat)
    out["epoch_trees"] = flat.n_trees
    out["epoch_batch_size"] = DEFAULT_BATCH_SIZE
    out["epoch_ms_per_room"] = 1e3 * out["epoch_s"] / flat.n_trees
    _say("one epoch at the paper's widths")
    paper = paper_widths(model.cfg)
    torch.manual_seed(0)
    wide = GrainsVAE(paper, model.room_type)
    wide.set_normalisation(fit_normalisation(trees, paper.norm, paper.scale, wide.labels))
    wide_flat = flatten_trees(trees, wide.labels, wide.normalisation())
    seconds, _, first = _epoch(wide, wide_flat)
    out["epoch_paper_widths_ms_per_room"] = 1e3 * seconds / wide_flat.n_trees
    out["epoch_paper_widths_first_ms_per_room"] = 1e3 * first / wide_flat.n_trees
    out["paper_widths_parameters"] = wide.n_parameters()
    model.eval()
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out
