"""Speed of the authors' file format: import (and export) rooms per second, median of repeats.

Target: importing a few thousand rooms takes seconds. The benchmark exports the
shipped training set (``data_samples/<room>/train.jsonl``; generated with the shipped seed when
the file is absent) to boxes/ops/relpos .mat files once, then times, ``--repeats`` times each:

- read: loading and shape-checking the three files (scipy.io.loadmat);
- parse: the per-room checks (vectorised over all rooms) and the stack machine -> trees;
- import: the whole :func:`grains_lite.structure.grains_format.import_grains` (read, parse, place all
  trees at once with :func:`grains_lite.structure.placement.place_flat`, validate the scenes).

Run: ``python benchmarks/bench_import.py [--room bedroom] [--n 3000] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np
from common import timed, training_set

from grains_lite.scenes.labels import ROOM_TYPES, labels_for
from grains_lite.structure import grains_format as gf

TARGET_SECONDS = 10.0  # "a few thousand rooms take seconds"


def parse_only(raw: gf.RawGrains, room: str) -> int:
    """The checks and the stack machine without placement; returns the trees built."""
    labels = labels_for(room)
    gf.reduce_faults(raw.ops)
    skipped, _, _ = gf.room_faults(raw)
    sizes = np.maximum(gf.sizes_from_grains(raw.boxes[..., :3]), gf.MIN_SIZE)
    boxes = np.concatenate([sizes, raw.boxes[..., 3:]], axis=2)
    vecs = gf.relpos_from_grains(raw.relposes)
    n = 0
    for r in range(raw.rooms):
        if r not in skipped:
            root = gf.parse_room(raw.ops[r], boxes[r], vecs[r], labels)
            n += gf.check_tree(root) is None
    return n


def round_trip_errors(originals, trees, imported, by_index=True) -> tuple[float, float]:
    """Largest centre/size (m) and yaw (rad) differences between the objects each exported
    tree kept and the imported scene (same leaf order); ``by_index=False`` when
    ``originals`` are already in leaf order."""
    pos = ang = 0.0
    for scene, tree, back in zip(originals, trees, imported, strict=True):
        for k, (leaf, got) in enumerate(zip(tree.leaves(), back.objects, strict=True)):
            want = scene.objects[leaf.object_index if by_index else k]
            assert want.category == got.category
            d = np.abs(np.r_[want.center, want.size] - np.r_[got.center, got.size]).max()
            pos = max(pos, float(d))
            ang = max(ang, abs(math.remainder(want.yaw - got.yaw, 2 * math.pi)))
    return pos, ang


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", choices=ROOM_TYPES, default="bedroom")
    p.add_argument("--n", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args()
    scenes, source = training_set(a.room, a.n)
    print(f"{a.room}: {len(scenes)} scenes from {source}")
    with tempfile.TemporaryDirectory() as d:
        t_export, exp = timed(lambda: gf.export_grains(scenes, d, a.room), 1)
        rooms = len(exp.written)
        files = [Path(d) / f for f in ("boxes.mat", "ops.mat", "relpos.mat")]
        mb = sum(f.stat().st_size for f in files) / 1e6
        print(f"exported {rooms} rooms ({mb:.1f} MB) in {t_export:.2f} s (hierarchies included)")
        t_read, raw = timed(lambda: gf.read_files(*files, a.room), a.repeats)
        t_parse, n_trees = timed(lambda: parse_only(raw, a.room), a.repeats)
        t_import, res = timed(lambda: gf.import_grains(*files, a.room), a.repeats)
    assert n_trees == rooms and len(res.scenes) == rooms, (n_trees, len(res.scenes), rooms)
    by_id = {sc.id: sc for sc in scenes}
    pos, ang = round_trip_errors([by_id[i] for i in exp.written], exp.trees, res.scenes)
    print(f"export -> import round trip over {rooms} rooms: max {pos:.2e} m, {ang:.2e} rad")
    direct = gf.place_many(exp.trees, a.room, exp.written)  # the trees placed without the files
    pos, ang = round_trip_errors(direct, exp.trees, res.scenes, by_index=False)
    print(f"imported vs the exported trees placed directly: max {pos:.2e} m, {ang:.2e} rad")
    print(f"{'step':8s} {'median s':>9s} {'rooms/s':>9s}")
    for name, t in (("read", t_read), ("parse", t_parse), ("import", t_import)):
        print(f"{name:8s} {t:9.3f} {rooms / t:9.0f}")
    print(
        f"import of {rooms} rooms: {t_import:.2f} s, target {TARGET_SECONDS:.0f} s "
        f"(x{TARGET_SECONDS / t_import:.1f} margin)"
    )


if __name__ == "__main__":
    main()
