"""``grains-lite import-grains``: the authors' ``.mat`` hierarchies read into scenes and trees.

The command line of :mod:`grains_lite.structure.grains_format`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from grains_lite.atomic import atomic_write
from grains_lite.scenes.format import save_scenes
from grains_lite.structure.grains_format import GrainsFormatError, import_grains, trees_json


def run(args: argparse.Namespace) -> int:
    """``grains-lite import-grains``: per-room reasons on stderr, a JSON summary last on stdout."""
    try:
        result = import_grains(
            args.boxes, args.ops, args.relpos, args.room, args.scale, progress=True
        )
    except (GrainsFormatError, KeyError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for r, why in result.skipped.items():
        print(f"room {r}: skipped: {why}", file=sys.stderr)
    for r, whys in result.repaired.items():
        for why in whys:
            print(f"room {r}: repaired: {why}", file=sys.stderr)
    s = result.summary()
    print(
        f"{args.boxes}: {s['rooms_read']} rooms read, {s['imported']} imported, "
        f"{s['skipped']} skipped, {s['repaired']} repaired",
        file=sys.stderr,
    )
    if not result.scenes:
        print("error: no room could be imported; nothing written", file=sys.stderr)
        print(json.dumps(s))
        return 1
    trees_text = trees_json(result.trees, result.scenes) if args.trees else None
    save_scenes(args.out, result.scenes)
    if trees_text is not None:

        def write(tmp: str) -> None:
            Path(tmp).write_text(trees_text, encoding="utf-8")

        atomic_write(args.trees, write)
    print(json.dumps(s))
    return 0
