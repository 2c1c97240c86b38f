"""Train the paper's ablations on bedrooms with the full model's budget and tabulate them.

    python scripts/train_ablations.py                      # every variant, train_all's epochs
    python scripts/train_ablations.py --epochs 40          # a fixed epoch budget for all
    python scripts/train_ablations.py --variants full no_labels --minutes 5
    python scripts/train_ablations.py --table-only         # the table from the saved reports

Two runs with different ``--variants`` can go side by side (one per core); each rewrites the
table from every report on disk. The "full" row reuses the shipped bedroom checkpoint when it
is that very run (same config, seed and epochs, no time limit; training is deterministic).

Each variant is the shipped bedroom configuration (``grains_lite.model.config``: the shipped recipe, same batch size,
seed and budget) with one switch of :class:`grains_lite.model.config.GrainsConfig` changed
(:data:`VARIANTS`). The budget is the same for every variant, the full model included: either
a fixed number of epochs (``--epochs N``, default train_all's) or a wall-clock budget
(``--minutes M``). The model code decides what a switch does to the
data (:func:`grains_lite.model.data.prepare_trees`: hierarchies, relative positions; leaf
vectors at the network's input) and to the network; this script only sets it, and stops with
"switch X not available" when the config has no such field. (``labels=False`` cannot use a
per-label size normalisation; if the shipped config has one, that variant uses "standard"
and its report says so. The closure term, ``w_close``, needs the ROOT and WALL nodes: the two
variants without a ROOT train without it.)

Every variant is sampled *without* snapping the walls (so misplaced walls show), 1,000 scenes
with seed 0, and evaluated like the full model: the plausibility metrics against the test
split (copies against the training split), the fraction of scenes with exactly four walls
(the paper: 36.9% without wall and root encoders), co-occurrence similarity, relative-position
distances and real-vs-generated accuracy (:func:`grains_lite.evaluation.report.make_report`). Writes
``data_samples/results/ablations/<variant>/report.json``, a typical scene per variant
(``typical_<variant>.png``: the sample whose object count is the median) and the side-by-side
table ``data_samples/results/ablations.md`` and ``ablations.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

from grains_lite.atomic import atomic_write
from grains_lite.model.config import (
    ABLATIONS,
    SHIPPED_BATCH_SIZE,
    SHIPPED_EPOCHS,
    SHIPPED_SEED,
    shipped_config,
)
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.labels import labels_for

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data_samples"
RESULTS = DATA / "results"
ROOM = "bedroom"

VARIANTS = ABLATIONS  # variant -> GrainsConfig fields it changes (grains_lite.model.config)

ROWS = (
    ("exactly four walls", ("extra", "exactly_four_walls"), "higher"),
    ("walls closed (not snapped)", ("metrics", "walls_closed"), "higher"),
    ("valid scenes", ("metrics", "valid"), "higher"),
    ("objects inside the room", ("metrics", "inside"), "higher"),
    ("scenes with an overlap", ("metrics", "overlap_scenes"), "lower"),
    ("raised objects supported", ("metrics", "supported"), "higher"),
    ("category KL (nats)", ("metrics", "category_kl"), "lower"),
    ("co-occurrence similarity", ("cooccurrence", "mean_similarity"), "higher"),
    ("stand in bed frame: energy dist. (m)",
     ("relative_positions", "stand_in_bed", "energy_distance_m"), "lower"),
    ("chair in desk frame: energy dist. (m)",
     ("relative_positions", "chair_in_desk", "energy_distance_m"), "lower"),
    ("real-vs-generated accuracy", ("real_vs_fake", "accuracy_mean"), "lower"),
)  # fmt: skip


def variant_config(base, variant: str):
    """The base config with the variant's switches; a clear error if one does not exist."""
    known = {f.name for f in dataclasses.fields(base)}
    for name in VARIANTS[variant]:
        if name not in known:
            raise SystemExit(
                f"switch {name!r} not available: GrainsConfig (grains_lite/model/config.py) "
                f"has no field {name!r}, needed by the ablation {variant!r}"
            )
    switches = dict(VARIANTS[variant])
    if switches.get("labels") is False and base.norm not in ("scale", "standard"):
        switches["norm"] = "standard"  # per-label sizes would tell the network the label
    if switches.get("wall_root", "full") != "full":
        switches["w_close"] = 0.0  # the closure term needs the ROOT and WALL nodes
    return dataclasses.replace(base, **switches)


def get(d, path):
    """``d[path[0]][path[1]]...``, or None when missing or not a finite number."""
    for k in path:
        if not isinstance(d, dict) or d.get(k) is None:
            return None
        d = d[k]
    return d if isinstance(d, (int, float)) and math.isfinite(d) else None


def write_table(results: dict[str, dict], budget: str, n: int) -> None:
    lines = [
        "# Ablations on bedrooms",
        "",
        "Written by `python scripts/train_ablations.py`: each variant trained like the full",
        f"model (same batch, seed and budget: {budget}), {n:,} samples with seed 0, walls not",
        "snapped. The closure term on sampled rooms (`w_close`) needs the ROOT, so `no_wall_root`",
        "and `no_root` train without it.",
        "",
        "| quantity | better | " + " | ".join(results) + " |",
        "|---|---|" + "---|" * len(results),
    ]
    js = {"budget": budget, "samples": n, "rows": []}
    for label, path, better in ROWS:
        vals = [get(r, path) for r in results.values()]
        row = {"quantity": label, "better": better, "values": dict(zip(results, vals, strict=True))}
        js["rows"].append(row)
        shown = ["-" if v is None else f"{v:.3f}" for v in vals]
        lines.append(f"| {label} | {better} | " + " | ".join(shown) + " |")
    md = "\n".join(lines) + "\n"
    atomic_write(RESULTS / "ablations.md", lambda tmp: Path(tmp).write_text(md))
    atomic_write(
        RESULTS / "ablations.json", lambda tmp: Path(tmp).write_text(json.dumps(js, indent=1))
    )


def shipped_full_model(variant: str, cfg, epochs: int, minutes: float | None):
    """The shipped bedroom model for the "full" row when it is that very run (same config,
    seed and epochs, no time limit: training is deterministic), else (None, None, None)."""
    from grains_lite.model.checkpoint import read_checkpoint, stored_config
    from grains_lite.model.sample import load_model

    path = DATA / "checkpoints" / f"{ROOM}.pt"
    if variant != "full" or minutes is not None or not path.exists():
        return None, None, None
    ckpt = read_checkpoint(path)
    log = ckpt["extra"].get("log", [])
    same = stored_config(path, ckpt) == cfg and len(log) == epochs
    if not same:
        return None, None, None
    print(f"full: the shipped {path.name} is this run ({epochs} epochs, same config); reused")
    return load_model(path), log, str(path.relative_to(ROOT))


def saved_results() -> dict[str, dict]:
    """Every variant's report.json on disk, in table order (runs may go side by side)."""
    out = {}
    for v in VARIANTS:
        path = RESULTS / "ablations" / v / "report.json"
        if path.exists():
            out[v] = json.loads(path.read_text())
    return out


def run_variant(variant: str, epochs: int, minutes: float | None, work: Path, n: int) -> dict:
    """Train one variant for ``epochs`` (or until ``minutes`` pass), sample, report."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    import torch

    from grains_lite.evaluation.report import make_report, valid_scenes
    from grains_lite.model.data import prepare_trees
    from grains_lite.model.sample import decode_codes, latent
    from grains_lite.model.train import load_training_trees, train_model
    from grains_lite.viz.render import plot_top_down

    cfg = variant_config(shipped_config(len(labels_for(ROOM))), variant)
    out = RESULTS / "ablations" / variant
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    model, log, reused = shipped_full_model(variant, cfg, epochs, minutes)
    if model is None:
        trees = prepare_trees(load_training_trees(DATA / ROOM / "train.jsonl", ROOM), cfg)
        model, log = train_model(
            trees,
            ROOM,
            work / f"{variant}.pt",
            epochs,
            cfg=cfg,
            batch_size=SHIPPED_BATCH_SIZE,
            seed=SHIPPED_SEED[ROOM],
            max_seconds=None if minutes is None else 60 * minutes,
            show_progress=True,
        )
    ids = [f"{ROOM}_ablation_{variant}_{i:06d}" for i in range(n)]
    samples, _, srep = decode_codes(model, latent(model, n, 0), ids, snap=False)
    four = float(np.mean([len(s.walls) == 4 for s in samples]))
    train = load_scenes(DATA / ROOM / "train.jsonl", ROOM)
    test = load_scenes(DATA / ROOM / "test.jsonl", ROOM)
    extra = {
        "variant": variant,
        "switches": VARIANTS[variant],
        "config": cfg.to_dict(),
        "exactly_four_walls": four,
        "epochs": len(log),
        "budget": {"epochs": epochs, "minutes": minutes},
        "reused_checkpoint": reused,
        "train_seconds": float(sum(e["seconds"] for e in log)),
        "sampler": srep.summary(),
    }
    rep = make_report(samples, test, train, out, name=variant, figures=False, extra=extra)
    pool = valid_scenes(samples) or samples  # a typical *room* when there are any
    counts = np.array([len(s.furniture) for s in pool])
    typical = pool[int(np.argsort(counts, kind="stable")[len(counts) // 2])]
    ax = plot_top_down(typical, legend=False)
    ax.set_title(f"{variant}: a typical sample", fontsize=9)
    ax.figure.savefig(RESULTS / "ablations" / f"typical_{variant}.png", dpi=60)
    plt.close(ax.figure)
    return rep


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    p.add_argument(
        "--epochs", type=int, help="a fixed epoch budget for every variant (no time limit)"
    )
    p.add_argument(
        "--minutes", type=float, help="wall-clock budget per variant (default: the full model's)"
    )
    p.add_argument("-n", type=int, default=1000, help="samples per variant (at least 4)")
    p.add_argument("--work", default="/tmp/grains_lite_ablations")
    p.add_argument("--table-only", action="store_true", help="rewrite the table from the reports")
    args = p.parse_args(argv)
    if args.epochs is not None and args.epochs < 1 or args.n < 4:
        p.error("--epochs must be at least 1 and -n at least 4")
    base = shipped_config(len(labels_for(ROOM)))
    for v in args.variants:  # fail before any training if a switch is missing
        variant_config(base, v)
    assert base.n_labels == len(labels_for(ROOM))
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    if args.epochs is not None:  # a fixed number of epochs, unless --minutes is given too
        epochs, minutes = args.epochs, args.minutes
    else:
        epochs, minutes = SHIPPED_EPOCHS[ROOM], args.minutes
    budget = (
        f"{epochs} epochs" if minutes is None else f"{minutes:g} minutes, at most {epochs} epochs"
    )
    if args.table_only:
        write_table(saved_results(), budget, args.n)
        return 0
    for v in args.variants:
        run_variant(v, epochs, minutes, work, args.n)
        write_table(saved_results(), budget, args.n)  # with the variants of other runs
        print(f"{v}: done", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
