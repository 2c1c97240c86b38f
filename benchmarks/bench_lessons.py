"""The timings lessons 04 and 05 print, measured here instead (printed, never asserted).

    python benchmarks/bench_lessons.py [--trees 128] [--seconds 6]

- Lesson 04, section 10: encoding a batch of bedroom trees recursively (one module call per
  node) and batched (one call per group of nodes), and one training step (forward and
  backward) each way, at the paper's sizes with random weights.
- Lesson 05, section 5: trees per second that ``train_model`` gets through in the same
  wall-clock budget with a batch of 2 and a batch of 50.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from common import training_set

from grains_lite.model.batched import batch_loss, encode_batch
from grains_lite.model.config import GrainsConfig
from grains_lite.model.data import fit_normalisation, flatten_trees, make_batch
from grains_lite.model.encode import encode_tree, tree_loss
from grains_lite.model.network import GrainsVAE
from grains_lite.model.train import train_model, trees_of_scenes
from grains_lite.scenes.labels import labels_for


def seconds(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def lesson04(trees, model) -> None:
    flat = flatten_trees(trees, model.labels, model.normalisation())
    with torch.no_grad():
        t_rec = seconds(lambda: [encode_tree(model, t) for t in trees])
        t_bat = seconds(lambda: encode_batch(model, make_batch(flat, np.arange(len(trees)))))
    print(f"encoding {len(trees)} trees: recursive {t_rec * 1e3:.0f} ms, batched "
          f"{t_bat * 1e3:.0f} ms ({t_rec / t_bat:.1f}x)")  # fmt: skip

    def recursive_step() -> None:
        model.zero_grad()
        terms = [tree_loss(model, t)["total"] for t in trees]
        (sum(terms) / len(terms)).backward()

    def batched_step() -> None:
        model.zero_grad()
        batch_loss(model, make_batch(flat, np.arange(len(trees))))["total"].backward()

    t_rec, t_bat = seconds(recursive_step), seconds(batched_step)
    print(f"one training step on {len(trees)} trees: recursive {t_rec:.2f} s, batched "
          f"{t_bat:.2f} s ({t_rec / t_bat:.1f}x)")  # fmt: skip


def lesson05(trees, budget: float) -> None:
    cfg = GrainsConfig(
        n_labels=len(labels_for("bedroom")), code=64, hidden=128, root_code=64, root_hidden=128
    )
    with tempfile.TemporaryDirectory() as work:
        for bs in (2, 50):
            _, log = train_model(trees, "bedroom", Path(work) / f"b{bs}.pt", epochs=10_000,
                                 cfg=cfg, batch_size=bs, seed=0, show_progress=False,
                                 max_seconds=budget)  # fmt: skip
            spent = sum(e["seconds"] for e in log)
            print(f"batch {bs:2d}: {len(log)} epochs in {spent:.1f} s, "
                  f"{len(log) * len(trees) / spent:.0f} trees per second")  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--trees", type=int, default=128)
    p.add_argument("--seconds", type=float, default=6.0, help="training budget per batch size")
    args = p.parse_args()
    torch.set_num_threads(1)
    scenes, source = training_set("bedroom", max(args.trees, 100))
    trees = trees_of_scenes(scenes)
    print(f"bedrooms: {source}")
    cfg = GrainsConfig(n_labels=len(labels_for("bedroom")))
    torch.manual_seed(0)
    model = GrainsVAE(cfg, "bedroom")
    model.set_normalisation(fit_normalisation(trees, cfg.norm, cfg.scale, model.labels))
    lesson04(trees[: args.trees], model)
    lesson05(trees[:100], args.seconds)


if __name__ == "__main__":
    main()
