"""Write the evaluation reports of the shipped models and the model-versus-baseline table.

Run from the repository root (about 3-5 minutes per room type on two cores)::

    python scripts/make_reports.py                       # every room type
    python scripts/make_reports.py --rooms bedroom -n 1000
    python scripts/make_reports.py --baseline-only       # or --models-only: one half

For each room type with a shipped checkpoint ``data_samples/checkpoints/<room>.pt`` it does
what ``grains-lite report --checkpoint data_samples/checkpoints/<room>.pt --reference
data_samples/<room>/test.jsonl --train data_samples/<room>/train.jsonl -n 1000 --seed 0 --out
data_samples/results/<room>`` does, writing ``report.json`` and a few small PNGs there. It then
samples the same number of scenes from the baseline without hierarchy
(:func:`grains_lite.evaluation.baseline.sample_baseline`, fitted on the training split, seed 0) and writes
``data_samples/results/<room>/baseline/report.json`` (numbers only). Finally it writes
``data_samples/results/baseline.md`` and ``baseline.json``: per room type, the main numbers of
the model, the baseline and the held-out real scenes side by side. Room types without a
checkpoint get a baseline report only, and the table says "no model".
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from grains_lite.atomic import atomic_write
from grains_lite.evaluation.baseline import sample_baseline
from grains_lite.evaluation.report import make_report
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.labels import ROOM_TYPES

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data_samples"
RESULTS = DATA / "results"

# (label in the table, path into report.json, "higher" or "lower" is better, or "" = closer to real)
ROWS = (
    ("valid scenes", ("metrics", "valid"), "higher"),
    ("walls closed", ("metrics", "walls_closed"), "higher"),
    ("objects inside the room", ("metrics", "inside"), "higher"),
    ("scenes with an overlap", ("metrics", "overlap_scenes"), "lower"),
    ("raised objects supported", ("metrics", "supported"), "higher"),
    ("category KL (nats)", ("metrics", "category_kl"), "lower"),
    ("copies of training scenes", ("metrics", "copies"), "lower"),
    ("objects per scene", ("metrics", "objects_per_scene"), ""),
    ("co-occurrence similarity", ("cooccurrence", "mean_similarity"), "higher"),
    ("kernel: nearest training scene", ("kernel", "nearest_train_similarity_mean"), ""),
    ("kernel: nearest other scene", ("kernel", "nearest_generated_similarity_mean"), ""),
    ("real-vs-generated accuracy", ("real_vs_fake", "accuracy_mean"), "lower"),
)


def get(report: dict | None, path: tuple) -> float | None:
    x = report
    for k in path:
        if not isinstance(x, dict) or x.get(k) is None:
            return None
        x = x[k]
    return x


def reference_value(report: dict, path: tuple) -> float | None:
    """The held-out real scenes' value of a row (where the report has one)."""
    if path[0] == "metrics":
        return get(report, ("reference", "metrics", path[1]))
    if path[0] in ("cooccurrence", "kernel"):
        return get(report, ("reference", *path))
    if path[0] == "real_vs_fake":
        return 0.5
    return None


def relpos_rows(report: dict) -> list[tuple[str, tuple]]:
    keys = (report or {}).get("relative_positions") or {}
    return [(f"rel. position {k.replace('_', ' ')}: energy dist. (m)",
             ("relative_positions", k, "energy_distance_m")) for k in keys]  # fmt: skip


def fmt(v) -> str:
    return "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))


def table(rooms: dict[str, dict]) -> tuple[str, dict]:
    """Markdown and JSON of model vs baseline vs held-out real, per room type."""
    lines = [
        "# Full model versus the baseline without hierarchy",
        "",
        "Written by `python scripts/make_reports.py`. Each column: 1,000 scenes sampled with",
        "seed 0 (model: the shipped checkpoint; baseline: `grains_lite.evaluation.baseline`), compared",
        'with the room type\'s held-out test split and its training split. "held-out real":',
        "the test split itself against the training split, the level a perfect model reaches.",
        "Real-vs-generated accuracy: 50% = indistinguishable (mean of 3 classifier runs); its",
        "held-out real value 0.5 is that ideal, not a measurement.",
        "",
    ]
    out: dict = {}
    for room, rep in rooms.items():
        model, base = rep.get("model"), rep.get("baseline")
        ref_src = model or base
        lines += [f"## {room}", ""]
        if model is None:
            lines += ["No shipped model for this room type: baseline only.", ""]
        lines += [
            "| quantity | better | model | baseline | held-out real |",
            "|---|---|---|---|---|",
        ]
        rows = []
        for label, path, better in (*ROWS, *[(a, b, "lower") for a, b in relpos_rows(ref_src)]):
            m, b = get(model, path), get(base, path)
            r = reference_value(ref_src, path) if ref_src else None
            if path[0] == "relative_positions":
                r = get(ref_src, ("reference", *path))
            rows.append({"quantity": label, "better": better or "closer to real",
                         "model": m, "baseline": b, "held_out_real": r})  # fmt: skip
            lines.append(
                f"| {label} | {better or 'closer to real'} | {fmt(m)} | {fmt(b)} | {fmt(r)} |"
            )
        out[room] = rows
        lines.append("")
    return "\n".join(lines) + "\n", out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rooms", nargs="+", default=list(ROOM_TYPES), choices=ROOM_TYPES)
    p.add_argument("-n", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--baseline-only", action="store_true", help="skip the models")
    p.add_argument("--models-only", action="store_true", help="skip the baselines")
    p.add_argument("--table-only", action="store_true", help="only rebuild the tables")
    args = p.parse_args()
    if args.table_only:
        args.rooms = []
    for room in args.rooms:
        train = load_scenes(DATA / room / "train.jsonl", room)
        test = load_scenes(DATA / room / "test.jsonl", room)
        ckpt = DATA / "checkpoints" / f"{room}.pt"
        if ckpt.exists() and not args.baseline_only:
            from grains_lite.model.sample import load_model, sample_scenes

            model = load_model(ckpt)
            samples, _, srep = sample_scenes(model, args.n, args.seed, with_report=True)
            sha = hashlib.sha256(ckpt.read_bytes()).hexdigest()[:16]
            extra = {
                "checkpoint": str(ckpt.relative_to(ROOT)),
                "checkpoint_sha256_16": sha,
                "sampler": srep.summary(),
            }
            make_report(
                samples, test, train, RESULTS / room, name="model", seed=args.seed, extra=extra
            )
            print(f"{room}: model report written", flush=True)
        elif not ckpt.exists():
            print(f"{room}: no checkpoint at {ckpt.relative_to(ROOT)}; baseline only", flush=True)
        if not args.models_only:
            base = sample_baseline(train, args.n, args.seed)
            make_report(
                base, test, train, RESULTS / room / "baseline", name="baseline",
                seed=args.seed, figures=False,
            )  # fmt: skip
            print(f"{room}: baseline report written", flush=True)
        write_table()
    write_table()
    print(f"wrote {(RESULTS / 'baseline.md').relative_to(ROOT)}")


def write_table() -> None:
    """The table from every report.json on disk (so separate runs per room add up)."""
    rooms: dict[str, dict] = {}
    for room in ROOM_TYPES:
        entry = {}
        for key, path in (
            ("model", RESULTS / room / "report.json"),
            ("baseline", RESULTS / room / "baseline" / "report.json"),
        ):
            if path.exists():
                entry[key] = json.loads(path.read_text())
        if entry:
            rooms[room] = entry
    md, js = table(rooms)
    atomic_write(RESULTS / "baseline.md", lambda tmp: Path(tmp).write_text(md))
    atomic_write(
        RESULTS / "baseline.json", lambda tmp: Path(tmp).write_text(json.dumps(js, indent=1) + "\n")
    )


if __name__ == "__main__":
    main()
