"""``grains-lite hierarchy``: hierarchies built from a scene file.

The command line of :mod:`grains_lite.structure.hierarchy`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
import json
import sys

from grains_lite.scenes.format import load_scenes
from grains_lite.structure.hierarchy import build_hierarchy, node_type_counts, save_trees
from grains_lite.structure.reconstruct import round_trip_errors
from grains_lite.structure.tree import ROOT_CONVENTION


def run(args: argparse.Namespace) -> int:
    """``grains-lite hierarchy FILE.jsonl [--out trees.json] [--check]``."""
    from tqdm import tqdm

    scenes = load_scenes(args.file)  # a bad file ends in the CLI's one-line error (exit 2)
    if not scenes:
        raise ValueError(f"{args.file}: no scene to build a hierarchy of")
    hierarchies, pos_err, ang_err = [], 0.0, 0.0
    for s in tqdm(scenes, desc="hierarchies", unit="scene", file=sys.stderr):
        h = build_hierarchy(s)
        hierarchies.append(h)
        if args.check:
            p, a = round_trip_errors(s, h)
            pos_err, ang_err = max(pos_err, p), max(ang_err, a)
    if args.out:
        save_trees(args.out, hierarchies)
    counts = node_type_counts(hierarchies)
    n = max(len(scenes), 1)
    summary = {
        "file": str(args.file),
        "scenes": len(scenes),
        "objects_kept": sum(len(h.kept) - 5 for h in hierarchies),  # furniture only
        "objects_dropped": sum(len(h.dropped) for h in hierarchies),
        "objects_floating": sum(len(h.floating) for h in hierarchies),  # kept, on the floor
        "node_types": counts,
        "internal_nodes_per_scene": {
            k.lower(): round(v / n, 3) for k, v in counts.items() if k != "BOX"
        },
        "root_convention": ROOT_CONVENTION,
    }
    if args.check:
        summary["max_position_error_m"] = pos_err
        summary["max_angle_error_rad"] = ang_err
    if args.out:
        summary["trees"] = str(args.out)
    print(json.dumps(summary))
    return 0
