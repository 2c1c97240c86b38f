"""``grains-lite evaluate``: scoring sampled rooms against reference rooms.

The command line of :mod:`grains_lite.evaluation.metrics`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
import json
import sys

from grains_lite.evaluation.metrics import check_samples, evaluate, read_reference


def run(args: argparse.Namespace) -> int:
    """``grains-lite evaluate --samples S --reference R [--train T]``: JSON on the last line.

    Reference and training scenes must all be valid; samples must be readable, of the
    reference's room type, and at least one valid (the others count as invalid, with a
    warning on stderr)."""
    ref = read_reference(args.reference)
    room = ref[0].room_type
    train = read_reference(args.train, room) if args.train else None
    warning = check_samples(args.samples, room)
    if warning:
        print(f"warning: {warning}", file=sys.stderr)
    res = evaluate(args.samples, ref, train)
    for k, v in res.items():
        print(f"{k:18s} {v:.4f}" if isinstance(v, float) else f"{k:18s} {v}")
    print(json.dumps(res, sort_keys=True))
    return 0
