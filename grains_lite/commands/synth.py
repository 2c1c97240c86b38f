"""``grains-lite synth``: synthetic scene sets.

The command line of :mod:`grains_lite.scenes.synth`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse

from grains_lite.scenes.format import save_scenes
from grains_lite.scenes.synth import iter_scenes


def run(args: argparse.Namespace) -> int:
    """``grains-lite synth --room TYPE -n N --seed S --out FILE [--messy]`` (streamed)."""
    messy = getattr(args, "messy", False)
    scenes = iter_scenes(args.room, args.n, args.seed, progress=args.n >= 500, messy=messy)
    save_scenes(args.out, scenes)
    print(f"wrote {args.n} {'messy ' if messy else ''}{args.room} scene(s) to {args.out}")
    return 0
