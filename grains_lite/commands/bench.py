"""``grains-lite bench``: the speed benchmark.

The command line of :mod:`grains_lite.bench`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
import json

from grains_lite.bench import run_bench


def run(args: argparse.Namespace) -> int:
    """``grains-lite bench --json [--checkpoint model.pt] [--threads T]``."""
    res = run_bench(args.checkpoint, threads=args.threads)
    if not args.json:
        for k, v in res.items():
            print(f"{k}: {v}")
    print(json.dumps(res))
    return 0
