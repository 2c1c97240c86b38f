"""Training speed of this checkout against an earlier revision, measured side by side.

    python benchmarks/bench_epoch_pair.py --base REV [--widths paper|shipped] [--threads 1]
        [--rounds 4] [--set FIELD=VALUE ...]

On a shared machine the speed of one process drifts by a third from one minute to the next,
so two timings taken minutes apart compare the minutes, not the code. This script loads the
package of ``REV`` (``git archive``, renamed ``grains_base`` so that both live in one process)
beside this checkout's, builds the same model (seed 0, the shipped recipe at ``--widths``, with
``--set`` overrides as ``scripts/train_all.py`` reads them) and the same minibatches of
``data_samples/bedroom/train.jsonl`` in both, and times them in turns: each round trains half
an epoch with one then the other (the order alternating). Prints the medians per room and the
median of the paired ratios (this checkout / ``REV``), which a drifting machine moves little.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import io
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from grains_lite.lesson import DATA, REPO

sys.path.insert(0, str(REPO / "scripts"))
from train_all import parse_overrides  # noqa: E402

ROOM = "bedroom"
BASE_NAME = "grains_base"


def unpack_base(rev: str, into: Path) -> None:
    """The package of ``rev`` under ``into / BASE_NAME``, its own imports renamed to match."""
    archive = subprocess.run(
        ["git", "-C", str(REPO), "archive", rev, "grains_lite"], check=True, capture_output=True
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    (into / "grains_lite").rename(into / BASE_NAME)
    for path in (into / BASE_NAME).rglob("*.py"):
        path.write_text(path.read_text().replace("grains_lite", BASE_NAME))


def trainer(package: str, widths: str, overrides: dict) -> dict:
    """A model, its optimizer, the training trees and the loss of one package."""

    def mod(name: str):
        return importlib.import_module(f"{package}.{name}")

    train, data = mod("model.train"), mod("model.data")
    np.random.seed(0)
    trees = train.load_training_trees(DATA / ROOM / "train.jsonl", ROOM)
    cfg = mod("model.config").shipped_config(len(mod("scenes.labels").labels_for(ROOM)))
    if widths == "paper":
        cfg = mod("bench").paper_widths(cfg)
    cfg = dataclasses.replace(cfg, **overrides)
    torch.manual_seed(0)
    model = mod("model.network").GrainsVAE(cfg, ROOM)
    model.set_normalisation(data.fit_normalisation(trees, cfg.norm, cfg.scale, model.labels))
    grid = mod("model.occupancy").grid_of(cfg)
    flat = data.flatten_trees(trees, model.labels, model.normalisation(), occupancy_grid=grid)
    return {
        "model": model,
        "opt": train.make_optimizer(model),
        "flat": flat,
        "make_batch": data.make_batch,
        "loss": mod("model.batched").batch_loss,
    }


def train_on(t: dict, chunks: list[np.ndarray], seed: int) -> float:
    """Seconds to train ``t`` on the minibatches ``chunks`` (as run_epoch steps)."""
    model, opt = t["model"], t["opt"]
    model.train()
    gen = torch.Generator().manual_seed(seed)
    t0 = time.perf_counter()
    for ids in chunks:
        batch = t["make_batch"](t["flat"], ids)
        eps = torch.randn(len(ids), model.cfg.root_code, generator=gen)
        z_prior = None
        if model.cfg.w_close > 0:
            z_prior = torch.randn(len(ids), model.cfg.top_code, generator=gen)
        terms = t["loss"](model, batch, eps, z_prior)
        opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        opt.step()
    return time.perf_counter() - t0


def compare(args: argparse.Namespace, base: dict, overrides: dict) -> str:
    """The paired timing of ``base`` and this checkout's trainer, as one line."""
    here = trainer("grains_lite", args.widths, overrides)
    n = base["flat"].n_trees
    order = np.random.default_rng(0).permutation(n)
    chunks = [order[lo : lo + args.batch_size] for lo in range(0, n, args.batch_size)]
    halves = (chunks[: len(chunks) // 2], chunks[len(chunks) // 2 :])
    train_on(base, chunks, 0)  # a first epoch each: the optimizer's state, the allocator
    train_on(here, chunks, 0)
    times: dict[str, list[float]] = {"base": [], "here": []}
    for r in range(args.rounds):
        for half in halves:
            for name in ("base", "here") if r % 2 == 0 else ("here", "base"):
                times[name].append(train_on(base if name == "base" else here, half, r + 1))
    per_room = {k: 1e3 * 2 * statistics.median(v) / n for k, v in times.items()}
    ratios = [h / b for h, b in zip(times["here"], times["base"], strict=True)]
    return (
        f"{args.widths} widths {' '.join(args.set)}, {args.threads} thread(s), {n} rooms: "
        f"{args.base} {per_room['base']:.3f} ms per room, this checkout "
        f"{per_room['here']:.3f} ms per room; this checkout / {args.base}: median "
        f"{statistics.median(ratios):.3f} of {len(ratios)} pairs "
        f"(range {min(ratios):.3f}-{max(ratios):.3f})"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", required=True, help="the git revision to compare with")
    p.add_argument("--widths", choices=("paper", "shipped"), default="paper")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--rounds", type=int, default=4, help="rounds of two half epochs each")
    p.add_argument("--batch-size", type=int, default=100)
    p.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    overrides = parse_overrides(args.set)
    with tempfile.TemporaryDirectory() as tmp:  # kept while both run (imports inside calls)
        unpack_base(args.base, Path(tmp))
        sys.path.insert(0, tmp)
        print(compare(args, trainer(BASE_NAME, args.widths, overrides), overrides))
    return 0


if __name__ == "__main__":
    sys.exit(main())
