"""``grains-lite export``: one scene as a 3-D mesh file.

The command line of :mod:`grains_lite.viz.meshes`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from grains_lite.checks import UsageError
from grains_lite.viz.meshes import EXPORT_FORMATS, export_scene, pick_scene


def run(args: argparse.Namespace) -> int:
    """``grains-lite export FILE.jsonl --index I --out scene.glb`` (.glb, .obj or .ply)."""
    out = Path(args.out)
    if out.suffix.lower() not in EXPORT_FORMATS:
        raise UsageError(
            f"{out}: unknown extension {out.suffix!r}; expected one of {', '.join(EXPORT_FORMATS)}"
        )
    scene = pick_scene(args.file, args.index)
    export_scene(scene, out)
    print(f"{out}: scene {scene.id!r} ({len(scene.objects)} objects)")
    return 0
