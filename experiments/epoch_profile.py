"""Where a training epoch's time goes, at the paper's widths and at the shipped ones.

    python experiments/epoch_profile.py [--threads 1] [--widths paper shipped]

One epoch of the training loop (:func:`grains_lite.model.train.run_epoch`'s steps, written out
here so that each can be timed) on ``data_samples/bedroom/train.jsonl`` (3,000 rooms, batch
``DEFAULT_BATCH_SIZE``, an untrained model of seed 0), timed two ways:

1. by phase, with ``time.perf_counter``: building the batch (``make_batch``), the forward loss
   (``batch_loss``), the backward pass, the optimizer step;
2. by operator, with ``torch.profiler`` on a second epoch: the self CPU time of every aten
   operator, summed into matrix products (``addmm``, ``mm``, ``bmm``: forward and backward),
   element-wise work (activations, their gradients, adds and multiplies), gathers and scatters
   (indexing a level's children, ``cat``, ``stack``), reductions (the loss terms' sums and
   means), the fused optimizer, and the rest; whatever the operators do not account for is the
   Python and autograd bookkeeping between them.

The profiler slows the operators it records a little, so the by-operator shares are of the
profiled epoch, the phase times of the unprofiled one. Prints one markdown table per width and a
JSON object last. ``grains-lite bench --json`` reports the epoch times themselves
(``epoch_ms_per_room``, ``epoch_paper_widths_ms_per_room``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict

import numpy as np
import torch
from torch.profiler import ProfilerActivity, profile

from grains_lite.bench import paper_widths
from grains_lite.lesson import DATA
from grains_lite.model.batched import batch_loss
from grains_lite.model.config import shipped_config
from grains_lite.model.data import fit_normalisation, flatten_trees, make_batch
from grains_lite.model.network import GrainsVAE
from grains_lite.model.train import DEFAULT_BATCH_SIZE, load_training_trees, make_optimizer
from grains_lite.scenes.labels import labels_for

ROOM = "bedroom"
# aten operator name -> the group it is counted in (anything else: "other operators")
GROUPS = {
    "matrix products": ("addmm", "mm", "bmm", "matmul", "linear", "baddbmm"),
    "element-wise": (
        "tanh",
        "tanh_backward",
        "mul",
        "add",
        "add_",
        "sub",
        "div",
        "neg",
        "exp",
        "log",
        "pow",
        "sigmoid",
        "relu",
        "threshold_backward",
        "clamp",
        "where",
        "mul_",
        "sqrt",
        "square",
        "abs",
        "sign",
        "maximum",
        "minimum",
        "softplus",
        "log_softmax",
        "_log_softmax",
        "_log_softmax_backward_data",
        "fill_",
        "zero_",
        "copy_",
        "gelu",
        "lerp_",
        "addcmul_",
        "addcdiv_",
        "sgn",
        "rsub",
        "reciprocal",
        "ones_like",
        "zeros_like",
    ),
    "gathers and scatters": (
        "index",
        "index_select",
        "index_put_",
        "index_add_",
        "scatter_add_",
        "scatter_",
        "gather",
        "cat",
        "stack",
        "split",
        "slice",
        "select",
        "narrow",
        "embedding",
        "_index_put_impl_",
        "index_select_backward",
        "slice_backward",
        "select_backward",
        "masked_fill",
        "masked_select",
        "nonzero",
        "take",
        "_unsafe_index",
        "unbind",
    ),
    "reductions": (
        "sum",
        "mean",
        "nll_loss",
        "nll_loss_forward",
        "nll_loss_backward",
        "norm",
        "mse_loss",
        "mse_loss_backward",
        "amax",
        "max",
        "cross_entropy",
    ),
    "optimizer": ("_fused_adam_", "_fused_adam", "_foreach_add_", "_foreach_mul_"),
}
GROUP_OF = {op: g for g, ops in GROUPS.items() for op in ops}


def model_of(widths: str, trees) -> GrainsVAE:
    cfg = shipped_config(len(labels_for(ROOM)))
    if widths == "paper":
        cfg = paper_widths(cfg)
    torch.manual_seed(0)
    model = GrainsVAE(cfg, ROOM)
    model.set_normalisation(fit_normalisation(trees, cfg.norm, cfg.scale, model.labels))
    return model


def epoch(model: GrainsVAE, flat, opt, seed: int, phases: dict | None) -> None:
    """One epoch, as run_epoch does it; ``phases`` collects the seconds of each step."""
    model.train()
    gen = torch.Generator().manual_seed(seed)
    perm = torch.randperm(flat.n_trees, generator=gen).numpy()
    tick = time.perf_counter
    for lo in range(0, flat.n_trees, DEFAULT_BATCH_SIZE):
        ids = perm[lo : lo + DEFAULT_BATCH_SIZE]
        t0 = tick()
        batch = make_batch(flat, ids)
        eps = torch.randn(len(ids), model.cfg.root_code, generator=gen)
        z_prior = None
        if model.cfg.w_close > 0:
            z_prior = torch.randn(len(ids), model.cfg.top_code, generator=gen)
        t1 = tick()
        terms = batch_loss(model, batch, eps, z_prior)
        t2 = tick()
        opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        t3 = tick()
        opt.step()
        t4 = tick()
        if phases is not None:
            for name, dt in zip(
                ("batch", "forward", "backward", "optimizer"),
                (t1 - t0, t2 - t1, t3 - t2, t4 - t3),
                strict=True,
            ):
                phases[name] += dt


def profile_widths(widths: str, trees) -> dict:
    model = model_of(widths, trees)
    flat = flatten_trees(trees, model.labels, model.normalisation())
    opt = make_optimizer(model)
    phases: dict = defaultdict(float)
    t0 = time.perf_counter()
    epoch(model, flat, opt, 0, phases)
    wall = time.perf_counter() - t0
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        t0 = time.perf_counter()
        epoch(model, flat, opt, 1, None)
        profiled_wall = time.perf_counter() - t0
    groups: dict = defaultdict(float)
    for ev in prof.key_averages():
        name = ev.key.removeprefix("aten::")
        if not ev.key.startswith("aten::"):
            continue
        groups[GROUP_OF.get(name, "other operators")] += ev.self_cpu_time_total / 1e6
    groups["Python and autograd between operators"] = max(0.0, profiled_wall - sum(groups.values()))
    n = flat.n_trees
    return {
        "widths": widths,
        "parameters": model.n_parameters(),
        "rooms": n,
        "epoch_s": wall,
        "epoch_ms_per_room": 1e3 * wall / n,
        "phases_ms_per_room": {k: 1e3 * v / n for k, v in phases.items()},
        "profiled_epoch_s": profiled_wall,
        "operators_share": {k: v / profiled_wall for k, v in groups.items()},
        "operators_ms_per_room": {k: 1e3 * v / n for k, v in groups.items()},
    }


def table(r: dict) -> str:
    lines = [
        f"{r['widths']} widths ({r['parameters']:,} parameters): {r['epoch_s']:.2f} s per epoch, "
        f"{r['epoch_ms_per_room']:.2f} ms per room",
        "",
        "| phase | ms per room |",
        "|---|---|",
        *(f"| {k} | {v:.3f} |" for k, v in r["phases_ms_per_room"].items()),
        "",
        "| where (profiled epoch) | share | ms per room |",
        "|---|---|---|",
        *(
            f"| {k} | {r['operators_share'][k]:.0%} | {v:.3f} |"
            for k, v in sorted(r["operators_ms_per_room"].items(), key=lambda kv: -kv[1])
        ),
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument(
        "--widths", nargs="+", choices=("paper", "shipped"), default=["paper", "shipped"]
    )
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    np.random.seed(0)
    trees = load_training_trees(DATA / ROOM / "train.jsonl", ROOM)
    results = []
    for widths in args.widths:
        r = profile_widths(widths, trees)
        print(table(r) + "\n", flush=True)
        results.append(r)
    print(json.dumps({"threads": torch.get_num_threads(), "results": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
