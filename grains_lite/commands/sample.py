"""``grains-lite sample``: sampling new rooms from a checkpoint.

The command line of :mod:`grains_lite.model.sample`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from grains_lite.atomic import atomic_write
from grains_lite.checks import UsageError
from grains_lite.model.guide import GUIDE_STEPS
from grains_lite.model.network import GrainsVAE
from grains_lite.model.sample import (
    SampleReport,
    load_model,
    sample_scenes,
    stream_scenes,
    tree_to_dict,
)
from grains_lite.scenes.format import MAX_SCENES_IN_MEMORY, save_scenes


def guide_steps(args: argparse.Namespace) -> int:
    """The steps of ``--guide [STEPS]``: 0 without the flag, ``GUIDE_STEPS`` with no number."""
    steps = getattr(args, "guide", 0)
    return GUIDE_STEPS if steps is None else steps


def with_rules(model: GrainsVAE, args: argparse.Namespace) -> GrainsVAE:
    """``model``, set to sample with the placement rules its flags name: ``--on-floor``
    (``on_floor=True``) and ``--apart`` (``apart=True``); a one-line usage error for a model
    a rule does not fit."""
    cfg = model.cfg
    fits = {  # rule: (whether the model fits it, what it needs)
        "on_floor": (
            cfg.wall_gap == "neighbour",
            f"a model trained with --wall-gap neighbour (its wall_gap is {cfg.wall_gap!r})",
        ),
        "apart": (
            cfg.position == "relative",
            f"a model of relative positions (its position is {cfg.position!r})",
        ),
    }
    for rule, (fit, need) in fits.items():
        if getattr(args, rule, False):
            if not fit:
                raise UsageError(f"{args.checkpoint}: --{rule.replace('_', '-')} needs {need}")
            model.cfg = dataclasses.replace(model.cfg, **{rule: True})
    return model


def run(args: argparse.Namespace) -> int:
    """``grains-lite sample --checkpoint model.pt -n N --seed S --out samples.jsonl ...``."""
    prior = getattr(args, "prior", None)
    resolve = getattr(args, "resolve", False)
    guide = guide_steps(args)
    if resolve and args.trees:
        raise UsageError(
            "--trees writes the decoded hierarchies, which --resolve changes; use one or the other"
        )
    in_memory = bool(args.trees or resolve or guide)
    if in_memory and args.n > MAX_SCENES_IN_MEMORY:
        raise UsageError(
            f"-n {args.n}: with --trees, --guide or --resolve at most {MAX_SCENES_IN_MEMORY:,} "
            "rooms (they are kept in memory); without them up to the -n limit, streamed"
        )
    model = with_rules(load_model(args.checkpoint, args.device or "cpu"), args)
    try:
        if in_memory:
            scenes, trees, report = sample_scenes(
                model,
                args.n,
                args.seed,
                with_report=True,
                prior=prior,
                resolve=resolve,
                guide=guide,
                progress=guide > 0,
            )
            save_scenes(args.out, scenes)
        else:
            report = SampleReport(n=0, hit_depth=0, hit_nodes=0)
            save_scenes(args.out, stream_scenes(model, args.n, args.seed, report, prior))
    except ValueError as e:  # e.g. --prior fitted for a model without one
        raise ValueError(f"{args.checkpoint}: {e}") from None
    if args.trees:
        payload = [
            {"id": s.id, "tree": tree_to_dict(t)} for s, t in zip(scenes, trees, strict=True)
        ]
        atomic_write(args.trees, lambda tmp: Path(tmp).write_text(json.dumps(payload)))
    summary = report.summary()
    summary["prior"] = prior or model.cfg.prior
    print(
        f"wrote {report.n} scenes to {args.out}; {summary['hit_depth_cap']} hit the depth cap, "
        f"{summary['hit_node_cap']} the node cap; walls snapped to a rectangle "
        f"(closed within 5 cm before snapping: {summary['closed_within_5cm_before_snap']:.1%})"
    )
    if guide:
        g = summary["guided"]
        print(
            f"codes guided for {g['steps']} steps: rooms with no overlap or object outside "
            f"{g['clean_before']:.1%} -> {g['clean_after']:.1%}; {g['codes_moved']:.1%} of the "
            f"codes moved (median {g['median_shift']:.2f}) in {g['seconds']:.1f} s"
        )
    if resolve:
        r = summary["resolved"]
        print(
            f"collisions resolved: {r['overlap_scenes_before']:.1%} of the rooms overlapped; "
            f"{r['objects_moved']} objects moved, {r['objects_removed']} removed"
        )
    print(json.dumps(summary))
    return 0
