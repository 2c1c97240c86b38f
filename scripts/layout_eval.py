"""2-D layout to 3-D scene on the shipped models: matched IoU and label recovery per room type.

    python scripts/layout_eval.py [--rooms bedroom office] [--n 200] [--samples 4]

For each room type it takes the first ``--n`` scenes of ``data_samples/<room>/test.jsonl``,
hides their labels, encodes the rectangles with ``data_samples/checkpoints/<room>.pt``
(:func:`grains_lite.applications.layout.evaluate_layouts`), decodes from mu and from ``--samples`` codes
around it (``--temperature``), and writes ``data_samples/results/layout.json``: mean matched
IoU and label accuracy from mu, from the samples, with the labels shown (the autoencoder, for
scale) and the majority-label baseline. Taught in ``notebooks/09_layout_to_scene.ipynb``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import torch

from grains_lite.applications.layout import DEFAULT_TEMPERATURE, evaluate_layouts
from grains_lite.atomic import atomic_write
from grains_lite.model.sample import load_model
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.labels import ROOM_TYPES

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data_samples"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--rooms", nargs="+", default=list(ROOM_TYPES), choices=ROOM_TYPES)
    p.add_argument("--n", type=int, default=200, help="test scenes per room type")
    p.add_argument("--samples", type=int, default=4, help="samples around mu per layout")
    p.add_argument("--temperature", type=float, default=DEFAULT_TEMPERATURE)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoints", type=Path, default=DATA / "checkpoints")
    p.add_argument("--out", type=Path, default=DATA / "results" / "layout.json")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    results = {}
    for room in args.rooms:
        ckpt = args.checkpoints / f"{room}.pt"
        if not ckpt.exists():
            print(f"{ckpt}: no checkpoint, {room} skipped", file=sys.stderr)
            continue
        model = load_model(ckpt)
        scenes = load_scenes(DATA / room / "test.jsonl")
        t0 = time.perf_counter()
        r = evaluate_layouts(
            model, scenes, args.n, args.seed, args.samples, args.temperature, progress=True
        )
        r["checkpoint"] = str(ckpt.relative_to(REPO)) if ckpt.is_relative_to(REPO) else str(ckpt)
        r["checkpoint_sha256_16"] = hashlib.sha256(ckpt.read_bytes()).hexdigest()[:16]
        r["seconds"] = round(time.perf_counter() - t0, 1)
        results[room] = r
        print(json.dumps({room: r}))
    if not results:
        print("error: no checkpoint found for any room type", file=sys.stderr)
        return 1
    payload = {
        "command": " ".join(["python scripts/layout_eval.py", *(argv or sys.argv[1:])]),
        "test_scenes_per_room": args.n,
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out, lambda tmp: Path(tmp).write_text(json.dumps(payload, indent=1) + "\n"))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
