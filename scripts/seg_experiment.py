"""Data enhancement for segmentation: the paper's PointNet table, CPU-sized, one command.

    nice python scripts/seg_experiment.py [--room bedroom] [--checkpoint PATH]

"Real" scenes are the shipped synthetic sets (``data_samples/<room>/{train,test}.jsonl``,
standing in for SUNCG); "generated" scenes are sampled from the trained RvNN-VAE
(``data_samples/checkpoints/<room>.pt`` by default). A small PointNet
(:mod:`grains_lite.applications.segmentation`) is trained from scratch, with the same seed and epochs, on
each training set of the paper's table and tested on three test sets:

    rows (training)                      columns (test)
    Real N                               Real M
    Generated N                          Generated M
    Real N/2 + Generated N/2             Real M/2 + Generated M/2
    Real N + Generated N

The defaults are CPU-sized: N = 200 training scenes per pure set (the paper: 12K), M = 80 test
scenes per pure set (the paper: 4K, i.e. 1/50), 4 patches of 512 points per scene (the paper:
16 of 4,096), 4 epochs and two PointNet seeds per cell (the mean is shown, and each run): 8
minutes in the committed run, up to about 15 on a busy shared 2-core CPU. The last row is
tested on the same 80-scene sets as the others (the paper used 8K). Real training scenes are a
seeded random choice from ``train.jsonl``, real test scenes one from ``test.jsonl`` (disjoint
files); generated training and test scenes come from different sampling seeds. The
half-and-half sets are the first halves of the pure sets.

Writes ``data_samples/results/segmentation.md`` (the table) and ``segmentation.json``
(command, sizes, seeds, the model used, accuracies, mean IoUs, loss curves, timing).
``--stand-in`` replaces the model by generator scenes from other seeds (development only;
the files then say so).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from grains_lite.applications.segmentation import (
    GRID,
    POINTS,
    PatchSet,
    PointNetSeg,
    make_patches,
    predict,
    seg_classes,
    segmentation_metrics,
    train_pointnet,
)
from grains_lite.atomic import atomic_write
from grains_lite.scenes.format import Scene, load_scenes

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data_samples"
OUT = DATA / "results" / "segmentation"

SEED = 0  # subsets, patches, PointNet initialisation and shuffling
GEN_TRAIN_SEED = 1000  # latent codes of the generated training scenes
GEN_TEST_SEED = 2000  # latent codes of the generated test scenes
STAND_IN_SEEDS = (901, 902)  # generator seeds of the stand-in "generated" sets (--stand-in)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", default="bedroom")
    p.add_argument("--checkpoint", help="default: data_samples/checkpoints/<room>.pt")
    p.add_argument("--stand-in", action="store_true", help="generator scenes instead of a model")
    p.add_argument("--train", type=int, default=200, help="N: scenes per pure training set")
    p.add_argument("--test", type=int, default=80, help="M: scenes per pure test set")
    p.add_argument("--grid", type=int, default=GRID, help="patches per side of the floor")
    p.add_argument("--points", type=int, default=POINTS, help="points per patch")
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--runs", type=int, default=2, help="PointNet seeds per cell (seed, seed+1..)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest shared)")
    p.add_argument("--out", default=str(OUT), help="output path without extension")
    return p.parse_args(argv)


def file_digest(path: Path) -> str:
    """First 16 hex digits of a file's sha256."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def real_scenes(room: str, n_train: int, n_test: int, seed: int) -> tuple[list, list]:
    """Seeded random choices of training and test scenes from the shipped files."""
    rng = np.random.default_rng([seed, 1])
    train = load_scenes(DATA / room / "train.jsonl")
    test = load_scenes(DATA / room / "test.jsonl")
    if n_train > len(train) or n_test > len(test):
        raise ValueError(
            f"{room}: asked for {n_train}/{n_test} scenes, have {len(train)}/{len(test)}"
        )
    pick_train = np.sort(rng.choice(len(train), n_train, replace=False))
    pick_test = np.sort(rng.choice(len(test), n_test, replace=False))
    return [train[i] for i in pick_train], [test[i] for i in pick_test]


def generated_scenes(args, n_train: int, n_test: int) -> tuple[list, list, dict]:
    """Generated training and test scenes, and a description of where they come from."""
    if args.stand_in:
        from grains_lite.scenes.synth import generate_scenes

        a, b = STAND_IN_SEEDS
        source = {"kind": "stand-in: grains_lite.scenes.synth scenes", "seeds": [a, b]}
        return generate_scenes(args.room, n_train, a), generate_scenes(args.room, n_test, b), source
    from grains_lite.model.checkpoint import read_checkpoint
    from grains_lite.model.sample import load_model, sample_scenes

    path = Path(args.checkpoint or DATA / "checkpoints" / f"{args.room}.pt")
    model = load_model(path)
    with torch.no_grad():
        train = sample_scenes(model, n_train, seed=GEN_TRAIN_SEED)
        test = sample_scenes(model, n_test, seed=GEN_TEST_SEED)
    try:
        shown = str(path.resolve().relative_to(REPO))
    except ValueError:
        shown = str(path)
    source = {
        "kind": "RvNN-VAE samples",
        "checkpoint": shown,
        "sha256_16": file_digest(path),
        "seeds": [GEN_TRAIN_SEED, GEN_TEST_SEED],
    }
    source["checkpoint_epochs"] = read_checkpoint(path).get("epoch")
    return train, test, source


def patches(scenes: list[Scene], tag: int, args, desc: str) -> PatchSet:
    return make_patches(
        scenes, seed=args.seed * 100 + tag, grid=args.grid, points=args.points, progress=True,
        desc=desc,
    )  # fmt: skip


def train_seeds(args) -> list[int]:
    """The PointNet seeds (initialisation and shuffling): one per run."""
    return [args.seed + r for r in range(args.runs)]


def first(ps: PatchSet, n_scenes: int, grid: int) -> PatchSet:
    """The patches of the first ``n_scenes`` scenes of a patch set."""
    return ps.subset(np.arange(n_scenes * grid * grid))


def _row(row: dict, metric: str, cols: list[str]) -> str:
    """One table row: the mean over runs, each run's value in brackets."""
    cells = []
    for c in cols:
        each = ", ".join(f"{100 * v:.1f}" for v in row[metric + "_runs"][c])
        cells.append(f"{100 * row[metric][c]:.2f}% ({each})")
    return f"| {row['train']} | " + " | ".join(cells) + " |"


def markdown(result: dict) -> str:
    """The table in the paper's layout: rows training sets, columns test sets."""
    cols = result["test_sets"]
    lines = [
        f"# PointNet semantic segmentation, {result['room']}: real, generated and mixed data",
        "",
        "Made by (from the repository root):",
        "",
        f"    {result['command']}",
        "",
        f"Generated scenes: {result['generated']['kind']}"
        + (
            f" from `{result['generated']['checkpoint']}` (trained "
            f"{result['generated'].get('checkpoint_epochs')} epochs)"
            if "checkpoint" in result["generated"]
            else ""
        )
        + f", seeds {result['generated']['seeds']}. Real scenes: the shipped synthetic "
        "`train.jsonl` / `test.jsonl` (standing in for SUNCG).",
        "",
        f"Protocol: {result['grid'] ** 2} patches per scene ({result['grid']} x {result['grid']} "
        f"floor cells) of {result['points']} points; walls dropped, floor top kept, "
        f"{len(result['classes'])} classes; PointNet trained from scratch for "
        f"{result['epochs']} epochs (Adam, lr {result['lr']}, cosine, batch "
        f"{result['batch_size']} patches); every cell is the mean of {len(result['train_seeds'])} "
        f"runs with PointNet seeds {result['train_seeds']} (in brackets: each run), the same "
        f"for every row; data seed {result['seed']}.",
        "",
        "## Overall per-point accuracy",
        "",
        "| training data | " + " | ".join(cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    lines += [_row(row, "accuracy", cols) for row in result["rows"]]
    lines += ["", "## Mean IoU over classes", "", "| training data | " + " | ".join(cols) + " |"]
    lines.append("|---|" + "---|" * len(cols))
    lines += [_row(row, "miou", cols) for row in result["rows"]]
    t = result["timing"]
    lines += [
        "",
        f"Time: {t['total_s'] / 60:.1f} min wall clock on {t['machine']} "
        f"({result['threads']} torch thread(s); data {t['data_s']:.0f} s, "
        f"training {t['train_s']:.0f} s), shared with other jobs.",
        "",
        "The paper's table (SUNCG 12K / 4K, 16 patches of 4,096 points) ranges from 41% to 82%.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    t0 = time.time()
    n, m, g = args.train, args.test, args.grid
    classes = seg_classes(args.room)
    real_train, real_test = real_scenes(args.room, n, m, args.seed)
    gen_train, gen_test, source = generated_scenes(args, n, m)
    print(f"{args.room}: {len(classes)} classes; generated scenes: {source['kind']}")
    p_real_tr = patches(real_train, 1, args, "real train")
    p_gen_tr = patches(gen_train, 2, args, "generated train")
    p_real_te = patches(real_test, 3, args, "real test")
    p_gen_te = patches(gen_test, 4, args, "generated test")
    data_s = time.time() - t0

    train_sets = {
        f"Real {n}": p_real_tr,
        f"Generated {n}": p_gen_tr,
        f"Real {n // 2} + Generated {n // 2}": first(p_real_tr, n // 2, g)
        + first(p_gen_tr, n // 2, g),
        f"Real {n} + Generated {n}": p_real_tr + p_gen_tr,
    }
    test_sets = {
        f"Real {m}": p_real_te,
        f"Generated {m}": p_gen_te,
        f"Real {m // 2} + Generated {m // 2}": first(p_real_te, m // 2, g)
        + first(p_gen_te, m // 2, g),
    }
    rows = []
    t1 = time.time()
    for name, data in train_sets.items():
        row = {"train": name, "patches": len(data), "losses": [], "train_s": 0.0}
        runs = {"accuracy": {t: [] for t in test_sets}, "miou": {t: [] for t in test_sets}}
        for run_seed in train_seeds(args):
            print(f"training on {name} ({len(data)} patches), seed {run_seed}")
            torch.manual_seed(run_seed)
            model = PointNetSeg(len(classes))
            ts = time.time()
            losses = train_pointnet(
                model, data, args.epochs, seed=run_seed, batch_size=args.batch_size, lr=args.lr
            )
            row["train_s"] = round(row["train_s"] + time.time() - ts, 1)
            row["losses"].append([round(x, 4) for x in losses])
            for tname, test in test_sets.items():
                r = segmentation_metrics(predict(model, test.points), test.labels, len(classes))
                runs["accuracy"][tname].append(round(r["accuracy"], 4))
                runs["miou"][tname].append(round(r["miou"], 4))
        for metric in ("accuracy", "miou"):  # the mean over runs, and every run's value
            row[metric] = {t: round(float(np.mean(v)), 4) for t, v in runs[metric].items()}
            row[metric + "_runs"] = runs[metric]
        print("  " + ", ".join(f"{k}: {100 * v:.1f}%" for k, v in row["accuracy"].items()))
        rows.append(row)
    train_s = time.time() - t1
    try:
        out = Path(args.out).resolve().relative_to(REPO)
    except ValueError:
        out = Path(args.out)
    command = "nice python scripts/seg_experiment.py " + " ".join(
        a for a in (argv if argv is not None else sys.argv[1:])
    )
    result = {
        "room": args.room,
        "command": command.strip(),
        "classes": list(classes),
        "train_scenes": n,
        "test_scenes": m,
        "grid": g,
        "points": args.points,
        "epochs": args.epochs,
        "batch_size": args.batch_size,
        "lr": args.lr,
        "seed": args.seed,
        "train_seeds": train_seeds(args),
        "threads": args.threads,
        "generated": source,
        "real": {
            "train": f"data_samples/{args.room}/train.jsonl",
            "test": f"data_samples/{args.room}/test.jsonl",
            "train_sha256_16": file_digest(DATA / args.room / "train.jsonl"),
            "test_sha256_16": file_digest(DATA / args.room / "test.jsonl"),
        },
        "test_sets": list(test_sets),
        "rows": rows,
        "timing": {
            "total_s": round(time.time() - t0, 1),
            "data_s": round(data_s, 1),
            "train_s": round(train_s, 1),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        },
    }
    base = REPO / out if not out.is_absolute() else out
    base.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, indent=1) + "\n"
    md = markdown(result)
    atomic_write(base.with_suffix(".json"), lambda tmp: Path(tmp).write_text(text))
    atomic_write(base.with_suffix(".md"), lambda tmp: Path(tmp).write_text(md))
    print(md)
    print(f"wrote {base.with_suffix('.md')} and .json ({result['timing']['total_s'] / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
