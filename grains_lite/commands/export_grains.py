"""``grains-lite export-grains``: scenes written as the authors' ``.mat`` hierarchies.

The command line of :mod:`grains_lite.structure.grains_format`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
import json
import sys

from grains_lite.scenes.format import SceneFormatError, load_scenes
from grains_lite.structure.grains_format import export_grains


def run(args: argparse.Namespace) -> int:
    """``grains-lite export-grains FILE --out DIR``: a JSON summary last on stdout."""
    try:
        scenes = load_scenes(args.file)
    except SceneFormatError as e:
        print(f"error: {args.file}: {e}", file=sys.stderr)
        return 2
    rooms = sorted({s.room_type for s in scenes})
    if len(rooms) != 1:
        print(f"error: {args.file}: expected one room type, found {rooms}", file=sys.stderr)
        return 2
    try:
        result = export_grains(scenes, args.out, rooms[0], args.scale, progress=True)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for sid, why in result.skipped.items():
        print(f"scene {sid}: skipped: {why}", file=sys.stderr)
    for sid, n in result.dropped.items():
        print(f"scene {sid}: {n} object(s) dropped by the hierarchy builder", file=sys.stderr)
    print(json.dumps({"room_type": rooms[0], "out": str(args.out), **result.summary()}))
    return 0
