"""Write the shipped scenes: data_samples/<room>/train.jsonl and test.jsonl for every room type.

Run from the repository root: ``python scripts/make_data.py`` (or ``make data``). Each file is
exactly what ``grains-lite synth --room ROOM -n N --seed SEED --out FILE`` writes; the seeds
and counts below are the record of how the shipped data was made (data_samples/README.md).
"""

from __future__ import annotations

from pathlib import Path

from grains_lite.labels import ROOM_TYPES
from grains_lite.scene import save_scenes
from grains_lite.synth import generate_scenes

ROOT = Path(__file__).resolve().parent.parent / "data_samples"
SPLITS = {"train": 3000, "test": 500}
SEEDS = {  # (train seed, test seed) per room type; train and test never share a seed
    "bedroom": (101, 201),
    "living_room": (102, 202),
    "kitchen": (103, 203),
    "office": (104, 204),
}


def main() -> None:
    for room in ROOM_TYPES:
        for split, seed in zip(SPLITS, SEEDS[room], strict=True):
            path = ROOT / room / f"{split}.jsonl"
            scenes = generate_scenes(room, SPLITS[split], seed, progress=True)
            save_scenes(path, scenes)
            print(
                f"{path.relative_to(ROOT.parent)}: {len(scenes)} scenes, seed {seed}, "
                f"{path.stat().st_size / 1e6:.2f} MB"
            )


if __name__ == "__main__":
    main()
