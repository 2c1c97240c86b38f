"""Write the shipped scenes: data_samples/<room>/train.jsonl and test.jsonl for every room type,
and data_samples/README.md recording how each file was made.

Run from the repository root: ``python scripts/make_data.py`` (or ``make data``). Each file is
exactly what ``grains-lite synth --room ROOM -n N --seed SEED --out FILE`` writes (the same
seed gives a byte-identical file); the seeds and counts below are the record.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from grains_lite.atomic import atomic_write
from grains_lite.scenes.format import save_scenes
from grains_lite.scenes.labels import ROOM_TYPES
from grains_lite.scenes.synth import SHIPPED_SEEDS, SHIPPED_SPLITS, generate_scenes

REPO = Path(__file__).resolve().parent.parent
ROOT = REPO / "data_samples"
SPLITS = SHIPPED_SPLITS
SEEDS = SHIPPED_SEEDS

README = """# Shipped scenes

Synthetic rooms made by `grains_lite/scenes/synth.py` (taught in `notebooks/01_scenes_and_data.ipynb`),
calibrated to the statistics of real rooms in `grains_lite.scenes.stats.CALIBRATION`. Every scene satisfies the
scene geometry contract (inside the room, no interpenetration, exact support, 3-10 objects,
millimetre grid) and passes `grains-lite validate`.

All files were written by one command, from the repository root:

    python scripts/make_data.py

which, for each file below, does exactly what this does:

    grains-lite synth --room ROOM -n COUNT --seed SEED --out data_samples/ROOM/SPLIT.jsonl

Scene `i` of a file uses the random generator `numpy.random.default_rng([SEED, i])` and has the
id `ROOM_SEED_iiiiii`, so any scene can be regenerated alone. Train and test use different
seeds. If the generator changes, run the command again and commit the new files.

| file | room type | split | scenes | seed | size (bytes) | sha256 (first 16 hex digits) |
|---|---|---|---|---|---|---|
{rows}

Total: {total:.2f} MB.
"""


def main() -> None:
    rows, total = [], 0
    for room in ROOM_TYPES:
        for split, seed in zip(SPLITS, SEEDS[room], strict=True):
            path = ROOT / room / f"{split}.jsonl"
            scenes = generate_scenes(room, SPLITS[split], seed, progress=True)
            save_scenes(path, scenes)
            size = path.stat().st_size
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            total += size
            rel = path.relative_to(REPO)
            rows.append(
                f"| `{rel}` | {room} | {split} | {len(scenes)} | {seed} | {size} | `{digest[:16]}` |"
            )
            print(f"{rel}: {len(scenes)} scenes, seed {seed}, {size / 1e6:.2f} MB")
    text = README.format(rows="\n".join(rows), total=total / 1e6)

    def write(tmp: str) -> None:
        Path(tmp).write_text(text, encoding="utf-8")

    atomic_write(ROOT / "README.md", write)
    print(f"wrote {(ROOT / 'README.md').relative_to(REPO)}; total {total / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
