"""``grains-lite train``: training a model.

The command line of :mod:`grains_lite.model.train`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from grains_lite.model.checkpoint import CheckpointError, read_checkpoint, stored_config
from grains_lite.model.config import GrainsConfig, shipped_config
from grains_lite.model.train import load_training_trees, log_path_for, train_model
from grains_lite.scenes.format import SceneFormatError
from grains_lite.scenes.labels import labels_for
from grains_lite.structure.tree import ROOT_CONVENTION


def run(args: argparse.Namespace) -> int:
    """``grains-lite train --room TYPE --data TRAIN.jsonl --epochs E --out model.pt ...``."""
    n_labels = len(labels_for(args.room))
    paper = getattr(args, "paper_sizes", False)
    cfg = GrainsConfig(n_labels=n_labels) if paper else shipped_config(n_labels)
    try:
        cfg = dataclasses.replace(
            cfg,
            root_decoder=getattr(args, "root_decoder", "paper"),
            wall_gap=getattr(args, "wall_gap", "wall"),
        )
        if args.resume and Path(args.out).exists() and not paper:
            cfg = None  # the checkpoint's own config
        convention = cfg.root_convention if cfg is not None else ROOT_CONVENTION
        if cfg is None:  # resuming: the checkpoint's own convention
            convention = stored_config(args.out, read_checkpoint(args.out)).root_convention
        trees = load_training_trees(args.data, args.room, convention)
        train_model(
            trees,
            args.room,
            args.out,
            args.epochs,
            cfg=cfg,
            batch_size=args.batch_size,
            seed=args.seed,
            device=args.device or "cpu",
            resume=args.resume,
        )
    except (SceneFormatError, CheckpointError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out} and {log_path_for(args.out)}")
    return 0
