"""Train the shipped models: one command, fixed seeds, all four room types.

    python scripts/train_all.py [--rooms bedroom office] [--epochs N]

For each room type it trains on ``data_samples/<room>/train.jsonl`` and writes, in
``data_samples/checkpoints/``: ``<room>.pt`` (float16 weights, config, labels and
normalisation: enough to sample), ``<room>.log.jsonl`` (every loss term per epoch) and
``<room>.eval.json`` (the ``evaluate`` summary of 1,000 samples against
``data_samples/<room>/test.jsonl``, with ``train.jsonl`` for the copy rate, next to the bar
of the shipped models, plus the wall closure before snapping and the caps hit; under
``guided``, the rooms of the same codes after latent guidance (:mod:`grains_lite.model.guide`,
``GUIDE_STEPS`` steps), with what guidance did; under ``resolved``, the unguided rooms scored
again after the collision clean-up of :mod:`grains_lite.model.collisions`, with what it changed). The resumable
full-precision checkpoints go to ``--work`` (not shipped). Run it under ``nice`` on a shared
machine; two rooms can train side by side with ``--rooms``.

Experiments: ``--set FIELD=VALUE`` overrides the shipped config (write them elsewhere with
``--out``), e.g. the loss-weight comparison quoted in ``grains_lite/model/config.py``::

    python scripts/train_all.py --rooms bedroom --epochs 60 --set w_room=10 --out /tmp/w10
    python experiments/model_diagnostics.py --room bedroom --checkpoint /tmp/w10/bedroom.pt

``--eval-only`` re-scores the checkpoints in ``--out`` without training.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import torch

from grains_lite.atomic import atomic_write
from grains_lite.evaluation.metrics import evaluate
from grains_lite.model.config import SHIPPED_BAR as BAR
from grains_lite.model.config import SHIPPED_BATCH_SIZE as BATCH_SIZE
from grains_lite.model.config import SHIPPED_EPOCHS as EPOCHS
from grains_lite.model.config import SHIPPED_EVAL_SAMPLES as EVAL_SAMPLES
from grains_lite.model.config import SHIPPED_EVAL_SEED as EVAL_SEED
from grains_lite.model.config import SHIPPED_SEED as SEED
from grains_lite.model.config import GrainsConfig, shipped_config
from grains_lite.model.guide import GUIDE_STEPS
from grains_lite.model.sample import load_model, resolve_with_report, sample_scenes
from grains_lite.model.train import load_training_trees, train_model
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.labels import ROOM_TYPES, labels_for

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data_samples"
OUT = DATA / "checkpoints"

# no wall-clock budget by default, so the same command gives the same model; ``--minutes M``
# stops a room after the epoch that passes M minutes (the eval file records the epochs run)
MINUTES: dict[str, float | None] = dict.fromkeys(ROOM_TYPES)


def config_for(room: str, overrides: dict | None = None) -> GrainsConfig:
    """The shipped config of a room type, with ``--set`` overrides (for experiments)."""
    cfg = shipped_config(len(labels_for(room)))
    return dataclasses.replace(cfg, **(overrides or {}))


def parse_overrides(pairs: list[str]) -> dict:
    """``["w_room=10", "label_loss=mse"]`` -> typed GrainsConfig overrides, checked."""
    types = {f.name: f.type for f in dataclasses.fields(GrainsConfig)}
    out = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        if key not in types or not value:
            raise SystemExit(f"--set {pair!r}: expected FIELD=VALUE with a GrainsConfig field")
        kind = types[key] if isinstance(types[key], str) else types[key].__name__
        out[key] = {"int": int, "float": float, "bool": lambda v: v == "True"}.get(kind, str)(value)
    return out


def against_bar(summary: dict) -> dict:
    out = {}
    for key, (op, value) in BAR.items():
        got = summary.get(key)
        ok = got is not None and (got >= value if op == ">=" else got <= value)
        out[key] = {"bar": f"{op} {value}", "value": got, "pass": bool(ok)}
    return out


def train_room(
    room: str,
    epochs: int,
    work: Path,
    threads: int,
    out: Path = OUT,
    minutes: float | None = None,
    resume: bool = False,
    overrides: dict | None = None,
) -> dict:
    torch.set_num_threads(threads)
    cfg = config_for(room, overrides)
    trees = load_training_trees(DATA / room / "train.jsonl", room, cfg.root_convention)
    t0 = time.perf_counter()
    model, log = train_model(
        trees,
        room,
        work / f"{room}.full.pt",
        epochs,
        cfg=cfg,
        batch_size=BATCH_SIZE,
        seed=SEED[room],
        release_out=out / f"{room}.pt",
        log_file=out / f"{room}.log.jsonl",
        max_seconds=None if minutes is None else 60 * minutes,
        resume=resume,
    )
    train_s = time.perf_counter() - t0
    return evaluate_room(room, model, log, epochs, threads, out, train_s)


def evaluate_room(
    room: str, model, log: list[dict], epochs: int, threads: int, out: Path, train_s: float
) -> dict:
    """Sample 1,000 scenes, score them against the test split and write ``<room>.eval.json``."""
    torch.set_num_threads(threads)
    test = load_scenes(DATA / room / "test.jsonl", room)
    train = load_scenes(DATA / room / "train.jsonl", room)
    scenes, _, report = sample_scenes(model, EVAL_SAMPLES, EVAL_SEED, with_report=True)
    summary = evaluate(scenes, test, train)
    summary.update({k: v for k, v in report.summary().items() if k != "seconds"})
    summary["walls_snapped"] = True
    summary["prior"] = model.cfg.prior
    result = {
        "room_type": room,
        "summary": summary,
        "bar": against_bar(summary),
        "training": {
            "epochs": len(log),
            "epochs_planned": epochs,
            "cpu_seconds": round(sum(e["cpu_seconds"] for e in log), 1),
            "seconds": round(sum(e["seconds"] for e in log), 1),
            "seconds_this_run": round(train_s, 1),
            "threads": threads,
            "batch_size": BATCH_SIZE,
            "seed": SEED[room],
            "config": model.cfg.to_dict(),
            "parameters": model.n_parameters(),
            "checkpoint_bytes": (out / f"{room}.pt").stat().st_size,
            "final_losses": {k: log[-1][k] for k in ("total", "leaf", "relpos", "class", "kl")},
        },
        "eval": {"samples": EVAL_SAMPLES, "seed": EVAL_SEED},
    }
    steered, _, rep = sample_scenes(  # the same codes, guided in latent space first
        model, EVAL_SAMPLES, EVAL_SEED, with_report=True, guide=GUIDE_STEPS
    )
    guided = evaluate(steered, test, train)
    guided.update({k: v for k, v in rep.summary().items() if k not in ("seconds", "guided")})
    result["guided"] = {"summary": guided, "guidance": rep.guided, "bar": against_bar(guided)}
    resolved, changes = resolve_with_report(scenes)  # the same rooms after the clean-up
    after = evaluate(resolved, test, train)
    result["resolved"] = {"summary": after, "changes": changes, "bar": against_bar(after)}
    result["resolved"]["bar"].pop("closed_within_5cm_before_snap")  # the rooms' walls: above
    if model.cfg.prior == "fitted":  # the same noise through N(0, I), for comparison
        plain, _, rep = sample_scenes(model, EVAL_SAMPLES, EVAL_SEED, True, prior="standard")
        other = evaluate(plain, test, train)
        other.update({k: v for k, v in rep.summary().items() if k != "seconds"})
        result["standard_prior"] = {"summary": other, "bar": against_bar(other)}
    atomic_write(
        out / f"{room}.eval.json", lambda tmp: open(tmp, "w").write(json.dumps(result, indent=1))
    )
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rooms", nargs="+", choices=ROOM_TYPES, default=list(ROOM_TYPES))
    p.add_argument("--epochs", type=int, help="override the per-room epochs")
    p.add_argument("--work", default="/tmp/grains_lite_train", help="resumable checkpoints")
    p.add_argument("--threads", type=int, default=1, help="torch threads per training")
    p.add_argument("--out", default=str(OUT), help="where checkpoints, logs and evals go")
    p.add_argument("--minutes", type=float, help="a per-room wall-clock budget (default: none)")
    p.add_argument("--resume", action="store_true", help="continue from the --work checkpoints")
    p.add_argument(
        "--set",
        nargs="+",
        action="extend",
        default=[],
        metavar="FIELD=VALUE",
        help="experiments: override GrainsConfig fields, e.g. --set w_room=10 (use with --out)",
    )
    p.add_argument(
        "--eval-only", action="store_true", help="re-evaluate the checkpoints in --out, no training"
    )
    args = p.parse_args(argv)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    for room in args.rooms:
        if args.eval_only:
            ckpt = Path(args.out) / f"{room}.pt"
            model = load_model(ckpt)
            log = [json.loads(x) for x in (Path(args.out) / f"{room}.log.jsonl").open()]
            old = json.loads((Path(args.out) / f"{room}.eval.json").read_text())["training"]
            r = evaluate_room(
                room,
                model,
                log,
                old["epochs_planned"],
                args.threads,
                Path(args.out),
                old["seconds_this_run"],
            )
        else:
            r = train_room(
                room,
                args.epochs or EPOCHS[room],
                work,
                args.threads,
                Path(args.out),
                args.minutes or MINUTES[room],
                args.resume,
                parse_overrides(args.set),
            )
        failed = [k for k, v in r["bar"].items() if not v["pass"]]
        guided = [k for k, v in r["guided"]["bar"].items() if not v["pass"]]
        print(
            f"{room}: {r['training']['seconds']:.0f}s, bar failed: {failed or 'none'}; "
            f"guided: {guided or 'none'}"
        )
        print(json.dumps(r["summary"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
