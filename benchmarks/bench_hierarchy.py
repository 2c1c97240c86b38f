"""Speed of hierarchies: built, encoded and rebuilt per second, median of repeats.

On the shipped training sets (``data_samples/<room>/train.jsonl``; the same scenes generated
with the shipped seed when a file is absent), ``--repeats`` times each:

- build: :func:`grains_lite.structure.hierarchy.build_hierarchy` on every scene (hierarchies/s, per
  wall-clock second and per CPU second of this process, the latter steady on a busy machine);
- encode: every 28-D vector of those hierarchies, in one :func:`grains_lite.structure.relpos.encode_many`
  call (vectors/s, and hierarchies/s), and one by one with :func:`grains_lite.structure.relpos.encode`;
- reconstruct: :func:`grains_lite.structure.reconstruct.reconstruct` of every tree (scenes/s), next to
  the authors' 0.1027 s per scene for placement in MATLAB (docs/method.md, section 8);
- messy: the same build on as many messy rooms (``generate_scenes(..., messy=True)``, the
  shipped seed), hierarchies per CPU second;
- crowded (``--scaling``): seconds per room against the number of objects (10 to 200) for the
  layouts of :func:`grains_lite.scenes.synth.crowded_scene`, and the log-log slope (2: quadratic);
  ``--reference`` times :mod:`grains_lite.structure.hierarchy_reference` too, up to 50 objects.

The builder runs on one thread (small numpy arrays, no BLAS). The last line is a summary the
README quotes.

Run: ``python benchmarks/bench_hierarchy.py [--room bedroom] [--n 1000] [--repeats 5]
[--scaling] [--reference]``.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import SHIPPED_SEEDS, cpu_timed, timed, training_set

from grains_lite.scenes.format import box_array
from grains_lite.scenes.labels import ROOM_TYPES
from grains_lite.scenes.synth import CROWDED_LAYOUTS, crowded_scene, generate_scenes
from grains_lite.structure import hierarchy_reference, relpos
from grains_lite.structure.hierarchy import build_hierarchy, relpos_pairs
from grains_lite.structure.reconstruct import reconstruct

AUTHORS_PLACEMENT_S = 0.1027  # s per scene, their MATLAB placement (docs/method.md, section 8)
SIZES = (10, 25, 50, 100, 200)  # objects per crowded room
REFERENCE_MAX = 50  # the reference builder is timed up to this many objects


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
    messy = generate_scenes(room, len(scenes), SHIPPED_SEEDS[room], messy=True)
    cpu_messy = cpu_timed(lambda: [build_hierarchy(s) for s in messy], repeats)
    assert vecs.shape == (len(pairs), relpos.DIM)
    return {
        "room": room,
        "source": source,
        "scenes": len(scenes),
        "vectors": len(pairs),
        "built_per_s": len(scenes) / t_build,
        "built_per_cpu_s": len(scenes) / cpu_build,
        "messy_built_per_cpu_s": len(messy) / cpu_messy,
        "encoded_vectors_per_s": len(pairs) / t_enc,
        "encoded_hierarchies_per_s": len(scenes) / t_enc,
        "encoded_vectors_per_s_one_by_one": len(few) / t_one,
        "reconstructed_per_s": len(scenes) / t_rec,
        "placement_speedup_vs_authors": AUTHORS_PLACEMENT_S / (t_rec / len(scenes)),
    }


def _per_room(build, scene, repeats: int) -> float:
    return cpu_timed(lambda: build(scene), repeats)


def scaling(repeats: int, reference: bool) -> dict:
    """Seconds per room (median CPU time) for each layout and size, and the log-log slopes."""
    out = {}
    for layout in CROWDED_LAYOUTS:
        builders = {"fast": build_hierarchy}
        if reference:
            builders["reference"] = hierarchy_reference.build_hierarchy
        for name, build in builders.items():
            sizes = [n for n in SIZES if name == "fast" or n <= REFERENCE_MAX]
            secs = [_per_room(build, crowded_scene(n, layout), repeats) for n in sizes]
            slope = float(np.polyfit(np.log(sizes), np.log(secs), 1)[0])
            out[(layout, name)] = (sizes, secs, slope)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", choices=ROOM_TYPES, action="append")
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--scaling", action="store_true", help="time crowded rooms of 10-200 objects")
    p.add_argument("--reference", action="store_true", help="time the reference builder too")
    args = p.parse_args()
    summary = {}
    print(
        f"{'room':12s} {'scenes':>6s} {'built/s':>9s} {'(cpu s)':>8s} {'messy':>8s} {'enc vec/s':>11s} {'enc tree/s':>10s} "
        f"{'vec/s 1x1':>9s} {'rebuilt/s':>9s} {'x authors':>9s}"
    )
    for room in args.room or ROOM_TYPES:
        r = bench(room, args.n, args.repeats)
        print(
            f"{room:12s} {r['scenes']:6d} {r['built_per_s']:9.0f} {r['built_per_cpu_s']:8.0f} "
            f"{r['messy_built_per_cpu_s']:8.0f} "
            f"{r['encoded_vectors_per_s']:11.0f} "
            f"{r['encoded_hierarchies_per_s']:10.0f} {r['encoded_vectors_per_s_one_by_one']:9.0f} "
            f"{r['reconstructed_per_s']:9.0f} {r['placement_speedup_vs_authors']:9.0f}"
        )
        print(f"  source: {r['source']}")
        summary[room] = r
    print(
        f"(medians of {args.repeats} repeats, wall clock; '(cpu s)': hierarchies per CPU second of "
        "this process; 'messy': the same on messy rooms, per CPU second; 'x authors': placement "
        "speed / their 0.1027 s per scene)"
    )
    if args.scaling:
        print(f"\n{'layout':8s} {'builder':10s} " + " ".join(f"{n:>9d}" for n in SIZES) + "  slope")
        for (layout, name), (_, secs, slope) in scaling(args.repeats, args.reference).items():
            cells = [f"{t:9.4f}" for t in secs] + [f"{'':>9s}"] * (len(SIZES) - len(secs))
            print(f"{layout:8s} {name:10s} " + " ".join(cells) + f"  {slope:5.2f}")
        print("(CPU seconds per room by number of objects; slope of log time against log objects)")
    if "bedroom" in summary:
        r = summary["bedroom"]
        print(
            f"hierarchies, one thread: {r['built_per_cpu_s']:.0f} shipped bedrooms/s, "
            f"{r['messy_built_per_cpu_s']:.0f} messy bedrooms/s"
            f" ({r['scenes']} rooms each)"
        )


if __name__ == "__main__":
    main()
