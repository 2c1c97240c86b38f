"""Speed of hierarchies: built, encoded and rebuilt per second, median of repeats.

On the shipped training sets (``data_samples/<room>/train.jsonl``; the same scenes generated
with the shipped seed when a file is absent), ``--repeats`` times each:

- build: :func:`grains_lite.hierarchy.build_hierarchy` on every scene (hierarchies/s, per
  wall-clock second and per CPU second of this process, the latter steady on a busy machine);
- encode: every 28-D vector of those hierarchies, in one :func:`grains_lite.relpos.encode_many`
  call (vectors/s, and hierarchies/s), and one by one with :func:`grains_lite.relpos.encode`;
- reconstruct: :func:`grains_lite.reconstruct.reconstruct` of every tree (scenes/s), next to
  the authors' 0.1027 s per scene for placement in MATLAB (SPEC section 8).

Run: ``python benchmarks/bench_hierarchy.py [--room bedroom] [--n 1000] [--repeats 5]``.
"""

from __future__ import annotations

import argparse

from common import cpu_timed, timed, training_set

from grains_lite import relpos
from grains_lite.hierarchy import build_hierarchy, relpos_pairs
from grains_lite.labels import ROOM_TYPES
from grains_lite.reconstruct import reconstruct
from grains_lite.scene import box_array

AUTHORS_PLACEMENT_S = 0.1027  # s per scene, their MATLAB placement (SPEC section 8)


def bench(room: str, n: int, repeats: int) -> dict:
    scenes, source = training_set(room, n)
    t_build, hs = timed(lambda: [build_hierarchy(s) for s in scenes], repeats)
    cpu_build = cpu_timed(lambda: [build_hierarchy(s) for s in scenes], repeats)
    pairs = [
        p for h in hs for node in h.root.postorder() if not node.is_leaf for p in relpos_pairs(node)
    ]
    refs, tgts = box_array([r for r, _ in pairs]), box_array([t for _, t in pairs])
    t_enc, vecs = timed(lambda: relpos.encode_many(refs, tgts), repeats)
    few = pairs[: min(len(pairs), 2000)]
    t_one, _ = timed(lambda: [relpos.encode(r, t) for r, t in few], max(1, repeats // 2))
    t_rec, _ = timed(lambda: [reconstruct(h.root, room, h.scene_id) for h in hs], repeats)
    assert vecs.shape == (len(pairs), relpos.DIM)
    return {
        "room": room,
        "source": source,
        "scenes": len(scenes),
        "vectors": len(pairs),
        "built_per_s": len(scenes) / t_build,
        "built_per_cpu_s": len(scenes) / cpu_build,
        "encoded_vectors_per_s": len(pairs) / t_enc,
        "encoded_hierarchies_per_s": len(scenes) / t_enc,
        "encoded_vectors_per_s_one_by_one": len(few) / t_one,
        "reconstructed_per_s": len(scenes) / t_rec,
        "placement_speedup_vs_authors": AUTHORS_PLACEMENT_S / (t_rec / len(scenes)),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", choices=ROOM_TYPES, action="append")
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    print(
        f"{'room':12s} {'scenes':>6s} {'built/s':>9s} {'(cpu s)':>8s} {'enc vec/s':>11s} {'enc tree/s':>10s} "
        f"{'vec/s 1x1':>9s} {'rebuilt/s':>9s} {'x authors':>9s}"
    )
    for room in args.room or ROOM_TYPES:
        r = bench(room, args.n, args.repeats)
        print(
            f"{room:12s} {r['scenes']:6d} {r['built_per_s']:9.0f} {r['built_per_cpu_s']:8.0f} "
            f"{r['encoded_vectors_per_s']:11.0f} "
            f"{r['encoded_hierarchies_per_s']:10.0f} {r['encoded_vectors_per_s_one_by_one']:9.0f} "
            f"{r['reconstructed_per_s']:9.0f} {r['placement_speedup_vs_authors']:9.0f}"
        )
        print(f"  source: {r['source']}")
    print(
        f"(medians of {args.repeats} repeats, wall clock; '(cpu s)': hierarchies per CPU second of "
        "this process; 'x authors': placement speed / their 0.1027 s per scene)"
    )


if __name__ == "__main__":
    main()
