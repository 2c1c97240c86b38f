"""``grains-lite report``: a model's report: scores, figures and timings.

The command line of :mod:`grains_lite.evaluation.report`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from grains_lite.commands.sample import guide_steps, with_rules
from grains_lite.evaluation.metrics import read_reference
from grains_lite.evaluation.report import TIMINGS, make_report
from grains_lite.model.sample import load_model, sample_scenes


def run(args: argparse.Namespace) -> int:
    """``grains-lite report --checkpoint model.pt --reference TEST.jsonl -n N --out DIR``."""
    guide = guide_steps(args)
    model = with_rules(load_model(args.checkpoint, getattr(args, "device", None) or "cpu"), args)
    reference = read_reference(args.reference)
    train = read_reference(args.train) if args.train else reference
    for path, scenes in ((args.reference, reference), (args.train or args.reference, train)):
        if scenes[0].room_type != model.room_type:
            raise ValueError(
                f"{args.checkpoint} is a {model.room_type} model but {path} holds "
                f"{scenes[0].room_type} scenes"
            )
    try:
        samples, _, sample_report = sample_scenes(
            model, args.n, args.seed, with_report=True, guide=guide, progress=guide > 0
        )
    except ValueError as e:  # e.g. --guide for a model whose structure it cannot place
        print(f"error: {args.checkpoint}: {e}", file=sys.stderr)
        return 2
    rep = make_report(
        samples,
        reference,
        train,
        args.out,
        name=Path(args.checkpoint).stem,
        seed=args.seed,
        realfake={
            "repeats": getattr(args, "realfake_repeats", 3),
            "epochs": getattr(args, "realfake_epochs", 12),
        },
        extra={
            "checkpoint": str(args.checkpoint),
            "train_source": str(args.train) if args.train else "reference (no --train given)",
            "sampler": sample_report.summary(),
        },
    )
    m = rep["metrics"]
    print(
        f"wrote {Path(args.out) / 'report.json'}: valid {m['valid']:.3f}, "
        f"overlap {m.get('overlap_scenes', float('nan')):.3f}, "
        f"category KL {m.get('category_kl', float('nan')):.4f} "
        f"({sum(rep[TIMINGS].values()):.1f} s)"
    )
    return 0
