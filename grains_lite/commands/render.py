"""``grains-lite render``: one scene as a picture.

The command line of :mod:`grains_lite.viz.render`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from grains_lite.checks import UsageError
from grains_lite.viz.meshes import pick_scene
from grains_lite.viz.render import render_png, render_top_down_png


def run(args: argparse.Namespace) -> int:
    """``grains-lite render FILE.jsonl --index I --out scene.png [--top-down]``."""
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise UsageError(f"{out}: unknown extension {out.suffix!r}; expected .png")
    scene = pick_scene(args.file, args.index)
    if getattr(args, "top_down", False):
        render_top_down_png(scene, out)
    else:
        render_png(scene, out)
    print(f"{out}: scene {scene.id!r} ({'top-down' if args.top_down else '3-D'})")
    return 0
