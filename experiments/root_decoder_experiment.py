"""Train and score models with four ROOT decoders, side by side, on the same recipe.

    python experiments/root_decoder_experiment.py --out /tmp/rootdec [--room bedroom] [--epochs 200]
    python experiments/root_decoder_experiment.py --out /tmp/rootdec --eval-only
    python experiments/root_decoder_experiment.py --out /tmp/rootdec_office --room office --shipped-paper

The variants (``GrainsConfig`` overrides of the shipped config):

- ``paper``: the paper's ROOT decoder (:class:`grains_lite.model.modules.RootDec`): one MLP
  gives the floor, the four wall codes and their four vectors at once (the shipped models).
- ``coordinated``: ``root_decoder="coordinated"``
  (:class:`grains_lite.model.modules.CoordRootDec`): floor and walls one after another, each
  conditioned on a running GRU state of those already decoded. It has about as many parameters
  as ``paper``, so any difference is not one of width.
- ``wide_paper``: the paper's ROOT with twice the root hidden layer (``root_hidden=1024``,
  encoder and decoder both): does capacity at the root, without coordination, help?
- ``occupancy``: ``root_decoder="occupancy"``
  (:class:`grains_lite.model.modules.OccupancyRootDec`): the coordinated decoder, also told
  where the objects of the groups already decoded stand (a map of the floor,
  :mod:`grains_lite.model.occupancy`), found step by step while sampling.
- ``occupancy_fine``: the same with maps of 24 x 24 cells instead of 12 x 12.
- ``paper_rel_ce`` and ``occupancy_fine_rel_ce``: ``paper`` and ``occupancy_fine`` with
  ``rel_loss="ce"`` (:func:`grains_lite.model.losses.rel_error`): the one-hot blocks of the
  28-D vectors (edge pair, attachment, alignment) learned by cross-entropy, not squared error.
  The rooms decoded along their own trees collide nearly as often as the sampled ones, and a
  wrong edge pair is the commonest discrete error (``overlap_diagnostics.py``).
- ``paper_per_class`` and ``occupancy_fine_per_class``: ``paper`` and ``occupancy_fine`` with
  ``rel_offsets="per_class"`` (:func:`grains_lite.model.network.pick_offsets`): one offset per
  edge-pair class on each axis, the decoded pair's read. Most colliding pairs within a group
  have a vector whose offsets do not match its edge pair (a "before" pair with an overlapping
  gap), what one offset regressed over several pairs gives.
- ``paper_per_class_half_kl``: ``paper_per_class`` with half the KL weight (``w_kl`` 0.05
  against 0.1): its rooms are less diverse than the training rooms, and a code that carries
  more of its room might give them back, at some cost in rooms that collide.
- ``paper_per_class_neighbour`` and ``occupancy_fine_per_class_neighbour``: ``paper_per_class``
  and ``occupancy_fine_per_class`` with ``wall_gap="neighbour"``
  (:mod:`grains_lite.model.neighbour_gap`): the gap of a wall group held in a corner measured
  from the far edge of the earlier wall's group there, not from the wall's end. Most rooms that
  still collide collide only in corners, and most of those corners have room along the wall.
- ``occupancy_fine_per_class_three_quarter_kl_neighbour``: ``occupancy_fine_per_class_neighbour``
  with ``w_kl`` 0.075 instead of 0.1 (the office's best trade of variety against collisions
  with the wall's gap, ``experiments/results.md``).
- ``occupancy_fine_per_class_neighbour_on_floor`` (and
  ``..._three_quarter_kl_neighbour_on_floor``): the checkpoint of
  ``occupancy_fine_per_class_neighbour`` (``..._three_quarter_kl_neighbour``) sampled with
  ``on_floor=True``
  (:func:`grains_lite.model.neighbour_gap.slide_groups`): every wall group moved back onto the
  floor along its wall where its decoded gap put it past an edge. A placement rule, not a
  model: it is not trained (:data:`SAMPLING_FIELDS`), and scores its base's checkpoint in
  ``--out``, which must be there.
- ``paper_apart`` and ``occupancy_fine_per_class_neighbour_on_floor_apart``: the checkpoints of
  ``paper`` and ``occupancy_fine_per_class_neighbour`` sampled with ``apart=True``
  (:mod:`grains_lite.model.apart`; the latter with ``on_floor`` too): every COOC and SURROUND
  vector read with the most probable edge pair that keeps its children's objects apart. Also a
  placement rule, scoring its base's checkpoint. ``..._half_kl_neighbour`` and its
  ``_on_floor_apart`` (and ``..._three_quarter_kl_neighbour_on_floor_apart``): the same with
  ``w_kl`` 0.05 (0.075): with no pair left within a group, does more of the room in the code
  give back the variety that the full KL weight costs? ``..._quarter_kl_neighbour`` and its
  ``_on_floor_apart``: ``w_kl`` 0.025, a step further along the same line.
- ``paper_widths`` and ``occupancy_fine_paper_widths``: ``paper`` and ``occupancy_fine`` at the
  paper's widths (``GrainsConfig`` defaults of the ``SHIPPED_WIDTHS`` fields: codes of 250 and
  350, hidden layers of 750 and 1050, against the shipped 128, 192, 384 and 512): does a wider
  autoencoder reconstruct, and so sample, rooms that collide less? An epoch costs about three
  times the shipped widths' (``--threads 2`` helps).

Each is trained with the shipped recipe (``scripts/train_all.py``: the shipped config, batch
``SHIPPED_BATCH_SIZE``, seed ``SHIPPED_SEED["bedroom"]`` unless ``--seed``, one thread) for
the same number of epochs, then 1,000 rooms of seed ``SHIPPED_EVAL_SEED`` from N(0, I) are scored against
``data_samples/<room>/test.jsonl`` (``evaluate``: overlap, inside, closure before snapping,
category KL, copies against the training split; the overlapping pairs of floor objects, and
those between two wall groups, as ``overlap_diagnostics.py --pairs`` counts them;
``make_report``: the real-vs-generated classifier's accuracy and the kernel's nearest-neighbour
similarities, which give novelty and diversity). Checkpoints, logs and one JSON per variant go under ``--out``; the table is
printed as markdown (experiments/results.md, "The ROOT decoder", holds the measured one).

``--train`` and ``--test`` take other scene files (the messy rooms of ``grains-lite synth
--messy``, say). ``--shipped-paper`` scores the shipped checkpoint ``data_samples/checkpoints/<room>.pt`` as the
``paper`` variant instead of training it again: it was trained with this recipe, seed and
budget (the shipped recipe retrained gives the same figures to within float rounding of the
optimizer: bedroom overlap 0.434 shipped, 0.436 retrained).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from grains_lite import atomic
from grains_lite.evaluation.collision_pairs import colliding_pairs
from grains_lite.evaluation.kernel import diversity
from grains_lite.evaluation.metrics import evaluate
from grains_lite.evaluation.report import make_report
from grains_lite.model.checkpoint import read_checkpoint
from grains_lite.model.config import (
    SHIPPED_BATCH_SIZE,
    SHIPPED_EVAL_SAMPLES,
    SHIPPED_EVAL_SEED,
    SHIPPED_SEED,
    SHIPPED_WIDTHS,
    GrainsConfig,
)
from grains_lite.model.sample import load_model, place_trees, sample_scenes
from grains_lite.model.train import load_training_trees, train_model
from grains_lite.scenes.format import load_scenes

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
import train_all  # noqa: E402  (the shipped recipe's config and data paths, reused as is)

ROOMS = ("bedroom", "living_room", "kitchen", "office")
PAPER_WIDTHS = {
    f.name: f.default for f in dataclasses.fields(GrainsConfig) if f.name in SHIPPED_WIDTHS
}
# the occupancy ROOT (24 x 24 maps) with one gap per pair and the neighbour's gap, and the two
# placement rules on top of it
OCC_NEIGHBOUR = {
    "root_decoder": "occupancy",
    "occupancy_grid": 24,
    "rel_offsets": "per_class",
    "wall_gap": "neighbour",
}
BOTH_RULES = {"on_floor": True, "apart": True}
VARIANTS: dict[str, dict] = {
    "paper": {},
    "coordinated": {"root_decoder": "coordinated"},
    "wide_paper": {"root_hidden": 1024},
    "occupancy": {"root_decoder": "occupancy"},
    "occupancy_fine": {"root_decoder": "occupancy", "occupancy_grid": 24},
    "paper_rel_ce": {"rel_loss": "ce"},
    "occupancy_fine_rel_ce": {"root_decoder": "occupancy", "occupancy_grid": 24, "rel_loss": "ce"},
    "paper_per_class": {"rel_offsets": "per_class"},
    "paper_per_class_half_kl": {"rel_offsets": "per_class", "w_kl": 0.05},
    "occupancy_fine_per_class": {
        "root_decoder": "occupancy",
        "occupancy_grid": 24,
        "rel_offsets": "per_class",
    },
    "occupancy_fine_per_class_half_kl": {
        "root_decoder": "occupancy",
        "occupancy_grid": 24,
        "rel_offsets": "per_class",
        "w_kl": 0.05,
    },
    "occupancy_fine_per_class_three_quarter_kl": {
        "root_decoder": "occupancy",
        "occupancy_grid": 24,
        "rel_offsets": "per_class",
        "w_kl": 0.075,
    },
    "occupancy_fine_per_class_wall_frame": {
        "root_decoder": "occupancy",
        "occupancy_grid": 24,
        "rel_offsets": "per_class",
        "occupancy_frame": "wall",
    },
    "occupancy_fine_per_class_wall_maps": {
        "root_decoder": "occupancy",
        "occupancy_grid": 24,
        "rel_offsets": "per_class",
        "wall_maps": True,
    },
    "paper_per_class_neighbour": {"rel_offsets": "per_class", "wall_gap": "neighbour"},
    "occupancy_fine_per_class_neighbour": OCC_NEIGHBOUR,
    "occupancy_fine_per_class_neighbour_on_floor": {**OCC_NEIGHBOUR, "on_floor": True},
    "occupancy_fine_per_class_three_quarter_kl_neighbour": {**OCC_NEIGHBOUR, "w_kl": 0.075},
    "occupancy_fine_per_class_three_quarter_kl_neighbour_on_floor": {
        **OCC_NEIGHBOUR,
        "w_kl": 0.075,
        "on_floor": True,
    },
    "paper_apart": {"apart": True},
    "occupancy_fine_per_class_neighbour_on_floor_apart": {**OCC_NEIGHBOUR, **BOTH_RULES},
    "occupancy_fine_per_class_half_kl_neighbour": {**OCC_NEIGHBOUR, "w_kl": 0.05},
    "occupancy_fine_per_class_half_kl_neighbour_on_floor_apart": {
        **OCC_NEIGHBOUR,
        "w_kl": 0.05,
        **BOTH_RULES,
    },
    "occupancy_fine_per_class_three_quarter_kl_neighbour_on_floor_apart": {
        **OCC_NEIGHBOUR,
        "w_kl": 0.075,
        **BOTH_RULES,
    },
    "occupancy_fine_per_class_quarter_kl_neighbour": {**OCC_NEIGHBOUR, "w_kl": 0.025},
    "occupancy_fine_per_class_quarter_kl_neighbour_on_floor_apart": {
        **OCC_NEIGHBOUR,
        "w_kl": 0.025,
        **BOTH_RULES,
    },
    "paper_widths": PAPER_WIDTHS,
    "occupancy_fine_paper_widths": {
        "root_decoder": "occupancy",
        "occupancy_grid": 24,
        **PAPER_WIDTHS,
    },
}
# GrainsConfig fields that change how a trained model samples, not what it learns: a variant
# that differs from another only in these scores that one's checkpoint (trained_as)
SAMPLING_FIELDS = ("on_floor", "apart")
SAMPLE_REPEATS = 5  # sampling 1,000 rooms takes a fraction of a second: the best of five
COLUMNS = (  # (heading, where in the variant's JSON)
    ("overlap", ("metrics", "overlap_scenes")),
    ("pairs", ("pairs", "all")),
    ("ROOT pairs", ("pairs", "root")),
    ("inside", ("metrics", "inside")),
    ("closed 5 cm", ("metrics", "closed_within_5cm_before_snap")),
    ("cat. KL", ("metrics", "category_kl")),
    ("copies", ("metrics", "copies")),
    ("real-vs-gen acc.", ("real_vs_fake", "accuracy_mean")),
    ("novelty", ("kernel", "novelty_mean")),
    ("diversity", ("kernel", "diversity_mean")),
    ("objects", ("metrics", "objects_per_scene")),
    ("ROOT dec. params", ("root_decoder_parameters",)),
    ("params", ("parameters",)),
    ("train s", ("train_seconds",)),
    ("sample s", ("sample_seconds",)),
)


def split_file(room: str, split: str, given: str | None) -> Path:
    """The scene file of a split: ``given``, or the shipped ``data_samples/<room>/<split>.jsonl``."""
    return Path(given) if given else train_all.DATA / room / f"{split}.jsonl"


def trained_as(name: str) -> str:
    """The variant whose checkpoint ``name`` samples from: the one with the same overrides but
    the :data:`SAMPLING_FIELDS` (``name`` itself when it has none)."""
    learned = {k: v for k, v in VARIANTS[name].items() if k not in SAMPLING_FIELDS}
    return next(n for n, o in VARIANTS.items() if o == learned)


def train_variant(
    room: str, name: str, epochs: int, out: Path, threads: int, seed: int, train_file: Path
) -> float:
    """Train one variant with the shipped recipe; its wall-clock seconds."""
    torch.set_num_threads(threads)
    cfg = train_all.config_for(room, VARIANTS[name])
    trees = load_training_trees(train_file, room, cfg.root_convention)
    t0 = time.perf_counter()
    train_model(
        trees,
        room,
        out / f"{name}.full.pt",
        epochs,
        cfg=cfg,
        batch_size=SHIPPED_BATCH_SIZE,
        seed=seed,
        release_out=out / f"{name}.pt",
        log_file=out / f"{name}.log.jsonl",
        show_progress=False,
    )
    return time.perf_counter() - t0


def score_variant(
    room: str, name: str, out: Path, threads: int, train_file: Path, test_file: Path
) -> dict:
    """Sample 1,000 rooms from N(0, I) (timed) and score them; the variant's numbers."""
    torch.set_num_threads(threads)
    model = load_model(out / f"{trained_as(name)}.pt")
    sampling = {k: v for k, v in VARIANTS[name].items() if k in SAMPLING_FIELDS}
    model.cfg = dataclasses.replace(model.cfg, **sampling)  # checked again
    test = load_scenes(test_file, room)
    train = load_scenes(train_file, room)
    times = []
    for _ in range(SAMPLE_REPEATS):  # the same rooms each time; the fastest time is kept
        t0 = time.perf_counter()
        scenes, trees, sampled = sample_scenes(
            model, SHIPPED_EVAL_SAMPLES, SHIPPED_EVAL_SEED, with_report=True
        )
        times.append(time.perf_counter() - t0)
    sample_s = min(times)
    metrics = evaluate(scenes, test, train)  # with the closure before snapping, as train_all
    metrics.update({k: v for k, v in sampled.summary().items() if k != "seconds"})
    placed = place_trees(model, trees, [s.id for s in scenes])  # walls as decoded, groups slid
    pairs = [
        p.node for t, s in zip(trees, placed, strict=True) for p in colliding_pairs(t, room, s)
    ]
    report = make_report(scenes, test, train, out / f"{name}_report", figures=False)
    return {
        "room": room,
        "variant": name,
        "overrides": VARIANTS[name],
        "metrics": metrics,
        "real_vs_fake": report["real_vs_fake"],
        # overlapping pairs of floor objects, and those whose nearest common node is the ROOT
        # (two different wall groups): the collisions the coordinated decoder is meant to avoid
        "pairs": {"all": len(pairs), "root": pairs.count("ROOT")},
        "kernel": report["kernel"],
        "parameters": model.n_parameters(),
        "root_decoder_parameters": sum(p.numel() for p in model.dec["root"].parameters()),
        "sample_seconds": round(sample_s, 2),
        "samples": SHIPPED_EVAL_SAMPLES,
        "seed": SHIPPED_EVAL_SEED,
    }


def cell(result: dict, path: tuple[str, ...]) -> str:
    v = result
    for k in path:
        v = v.get(k) if isinstance(v, dict) else None
    if v is None:
        return "-"
    return f"{v:,}" if isinstance(v, int) else f"{v:.3g}"


def table(results: list[dict], with_room: bool = False) -> str:
    first = "| room | variant | " if with_room else "| variant | "
    head = first + " | ".join(h for h, _ in COLUMNS) + " |"
    rule = "|---" * (len(COLUMNS) + 1 + with_room) + "|"
    rows = [
        ("| " + r.get("room", "") + " " if with_room else "")
        + f"| {r['variant']} | "
        + " | ".join(cell(r, p) for _, p in COLUMNS)
        + " |"
        for r in results
    ]
    return "\n".join([head, rule, *rows])


def data_of(row: dict) -> str:
    """ "shipped" for the rows trained and scored on the shipped scene files, else "messy"
    (this script's only other use: ``grains-lite synth --messy`` rooms, experiments/results.md)."""
    default = str(split_file(row["room"], "train", None))
    return "shipped" if row.get("train_file", default) == default else "messy"


# Rooms drawn from N(0, I) whose furniture keeps apart without help: the targets each variant's
# 1,000 rooms are held to in the shipped models' eval files (op, bound, where in the row)
TARGETS = {
    "overlap_scenes": ("<=", 0.10, ("metrics", "overlap_scenes")),
    "inside": (">=", 0.98, ("metrics", "inside")),
    "closed_within_5cm_before_snap": (">=", 0.95, ("metrics", "closed_within_5cm_before_snap")),
    "category_kl": ("<=", 0.03, ("metrics", "category_kl")),
    "real_vs_generated_accuracy": ("<=", 0.60, ("real_vs_fake", "accuracy_mean")),
    "copies": ("<=", 0.05, ("metrics", "copies")),
}


def targets_of(row: dict, diversity: float | None = None) -> dict:
    """Each target with the variant's value and whether it is met; ``diversity``: the shipped
    (paper ROOT) model's kernel diversity, which a variant must not fall below."""
    out = {}
    if diversity is not None:
        v = row["kernel"]["diversity_mean"]
        out["diversity"] = {"target": f">= {diversity:.4f}", "value": v, "pass": v >= diversity}
    for key, (op, bound, path) in TARGETS.items():
        v = row
        for k in path:
            v = v[k]
        out[key] = {
            "target": f"{op} {bound}",
            "value": v,
            "pass": v <= bound if op == "<=" else v >= bound,
        }
    return out


TRAIN_DIVERSITY_SEED = 0  # the training rooms scored as a generated set of SHIPPED_EVAL_SAMPLES


def training_diversity(room: str) -> float:
    """The kernel diversity of ``SHIPPED_EVAL_SAMPLES`` training rooms taken at random (seeded):
    what a model drawing rooms like its data scores with as many samples."""
    train = load_scenes(split_file(room, "train", None), room)
    rng = np.random.default_rng(TRAIN_DIVERSITY_SEED)
    picked = rng.choice(len(train), min(SHIPPED_EVAL_SAMPLES, len(train)), replace=False)
    return diversity([train[i] for i in picked])


def into_eval_files(rows: list[dict], folder: Path) -> None:
    """The comparison of the shipped rooms' rows, under ``root_decoders`` in each room's
    ``<room>.eval.json`` in ``folder`` (atomically; the rest of the file unchanged)."""
    for room in dict.fromkeys(r["room"] for r in rows if r["data"] == "shipped"):
        path = folder / f"{room}.eval.json"
        doc = json.loads(path.read_text())
        mine = [r for r in rows if r["room"] == room and r["data"] == "shipped"]
        today = next((r["kernel"]["diversity_mean"] for r in mine if r["variant"] == "paper"), None)
        doc["root_decoders"] = {
            "command": "python experiments/root_decoder_experiment.py --room "
            f"{room} --shipped-paper --out DIR (then --collect ... --eval-files)",
            # the diversity target is today's model's; the training rooms' own, for scale
            "training_rooms_diversity": {
                "value": training_diversity(room),
                "rooms": SHIPPED_EVAL_SAMPLES,
                "seed": TRAIN_DIVERSITY_SEED,
            },
            "rows": [
                {
                    "variant": r["variant"],
                    "overrides": r["overrides"],
                    "overlapping_pairs": r["pairs"]["all"],
                    "root_pairs": r["pairs"]["root"],
                    "diversity": r["kernel"]["diversity_mean"],
                    "novelty": r["kernel"]["novelty_mean"],
                    "sample_1k_s": r["sample_seconds"],
                    "targets": targets_of(r, today),
                }
                for r in mine
            ],
        }
        atomic.write_text(path, json.dumps(doc, indent=1))


def collect(
    folders: list[Path], results: Path, eval_files: Path | None = None, add: bool = False
) -> int:
    """One JSON file of every variant scored in ``folders`` (in the order given), atomically;
    ``eval_files``: also the comparison into the shipped models' eval files there; ``add``:
    keep the rows already in ``results``, each replaced by a new row of the same room, data
    and variant, the new ones after them."""
    rows = []
    for folder in folders:
        for name in VARIANTS:
            path = folder / f"{name}.json"
            if path.exists():
                row = json.loads(path.read_text())
                row["data"] = data_of(row)
                for key in ("train_file", "test_file"):
                    row.pop(key, None)
                rows.append(row)
    if not rows:
        raise SystemExit(f"no variant results in {', '.join(map(str, folders))}")
    if add and results.exists():
        new = {(r["room"], r["data"], r["variant"]): r for r in rows}
        old = json.loads(results.read_text())["rows"]
        kept = [new.pop((r["room"], r["data"], r["variant"]), r) for r in old]
        rows = kept + list(new.values())
    doc = {
        "about": "experiments/root_decoder_experiment.py: the ROOT decoders side by side, the shipped "
        "recipe, 1,000 rooms of seed 12345 from N(0, I) per model against the test split",
        "rows": rows,
    }
    atomic.write_text(results, json.dumps(doc, indent=1) + "\n")
    if eval_files is not None:
        into_eval_files(rows, eval_files)
    for data in ("shipped", "messy"):
        chosen = [r for r in rows if r["data"] == data]
        if chosen:
            print(f"\n{data} rooms:\n" + table(chosen, with_room=True))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", help="a folder for checkpoints, logs and results")
    p.add_argument("--epochs", type=int, default=200, help="training epochs, the same for all")
    p.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    p.add_argument("--room", choices=ROOMS, default="bedroom")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seed", type=int, help="training seed (default: the room's shipped seed)")
    p.add_argument("--eval-only", action="store_true", help="re-score the checkpoints in --out")
    p.add_argument("--train", help="training scenes (default: data_samples/<room>/train.jsonl)")
    p.add_argument("--test", help="test scenes (default: data_samples/<room>/test.jsonl)")
    p.add_argument(
        "--shipped-paper",
        action="store_true",
        help="score the shipped checkpoint as the paper variant instead of training it",
    )
    p.add_argument(
        "--collect",
        nargs="+",
        metavar="DIR",
        help="gather the variant JSONs of these --out folders into --results, and print the table",
    )
    p.add_argument("--results", help="with --collect: the JSON file to write")
    p.add_argument(
        "--add",
        action="store_true",
        help="with --collect: keep the rows already in --results (same room, data and variant: "
        "replaced)",
    )
    p.add_argument(
        "--eval-files",
        metavar="DIR",
        help="with --collect: also write each room's comparison into DIR/<room>.eval.json",
    )
    args = p.parse_args(argv)
    if args.collect:
        if not args.results:
            p.error("--collect needs --results FILE")
        evals = Path(args.eval_files) if args.eval_files else None
        return collect([Path(d) for d in args.collect], Path(args.results), evals, args.add)
    if not args.out:
        p.error("--out is required (or --collect)")
    room = args.room
    train_file, test_file = (
        split_file(room, "train", args.train),
        split_file(room, "test", args.test),
    )
    if args.shipped_paper and args.train:
        p.error(
            "--shipped-paper scores the shipped model, trained on the shipped rooms: no --train"
        )
    seed = SHIPPED_SEED[room] if args.seed is None else args.seed
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for name in args.variants:
        path = out / f"{name}.json"
        train_s = None
        base = trained_as(name)
        if args.eval_only or base != name:  # a sampling variant scores its base's checkpoint
            done = out / f"{base}.json"
            train_s = json.loads(done.read_text()).get("train_seconds") if done.exists() else None
        elif name == "paper" and args.shipped_paper:
            for suffix in (".pt", ".log.jsonl"):
                shipped = train_all.OUT / f"{room}{suffix}"
                (out / f"{name}{suffix}").write_bytes(shipped.read_bytes())
        else:
            train_s = train_variant(room, name, args.epochs, out, args.threads, seed, train_file)
            train_s = round(train_s, 1)
        r = {
            **score_variant(room, name, out, args.threads, train_file, test_file),
            "train_seconds": train_s,
            "train_file": str(train_file),
            "test_file": str(test_file),
        }
        r["epochs"] = sum(1 for _ in (out / f"{base}.log.jsonl").open())
        r["training_seed"] = read_checkpoint(out / f"{base}.pt")["extra"]["seed"]
        path.write_text(json.dumps(r, indent=1) + "\n")
        print(json.dumps({k: r[k] for k in ("variant", "metrics", "train_seconds")}), flush=True)
        results.append(r)
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
