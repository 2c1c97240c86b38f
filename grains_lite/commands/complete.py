"""``grains-lite complete``: rooms finished around the furniture of partial rooms.

The command line of :mod:`grains_lite.applications.completion`: :func:`run` takes the arguments
parsed by :mod:`grains_lite.cli` and returns the exit code. Every partial room and the count
constraints are checked before any room is completed, so a bad one is refused in one line
(file, line, scene, field) and nothing is written.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from grains_lite.applications.completion import (
    STEPS,
    CompletionError,
    as_partials,
    check_counts,
    check_fixed,
    complete,
    parse_counts,
    partial_problems,
    retrieved_codes,
)
from grains_lite.checks import UsageError
from grains_lite.model.sample import load_model
from grains_lite.scenes.format import (
    MAX_SCENES_IN_MEMORY,
    Problem,
    SceneFormatError,
    load_scenes,
    save_scenes,
    scene_lines,
)


def run(args: argparse.Namespace) -> int:
    """``grains-lite complete --checkpoint C --partial P.jsonl -k K --seed S --out O.jsonl
    [--require "desk,chair:2"] [--forbid television] [--steps N] [--train TRAIN.jsonl]``: K rooms
    per partial room, a JSON summary on the last line. ``--train``: the codes of the training
    rooms that fit each partial room best join its pool (``retrieved_codes``)."""
    model = load_model(args.checkpoint, args.device or "cpu")
    room = model.room_type
    partials = load_scenes(args.partial, room)
    if not partials:
        raise UsageError(f"{args.partial}: no partial room")
    if len(partials) * args.k > MAX_SCENES_IN_MEMORY:
        raise UsageError(
            f"{len(partials)} partial rooms x -k {args.k}: at most {MAX_SCENES_IN_MEMORY:,} rooms"
        )
    try:
        counts = parse_counts(args.require, args.forbid)
        check_counts(counts, room)
    except CompletionError as e:
        raise UsageError(str(e)) from None
    steps = STEPS if args.steps is None else args.steps
    train = load_scenes(args.train, room) if getattr(args, "train", None) else None
    if train is not None and not train:
        raise UsageError(f"{args.train}: no training room")
    if train:  # in their floors' frames once, not once per partial room
        train = as_partials(train)
    lines = scene_lines(args.partial)
    problems = []
    for scene, line in zip(partials, lines, strict=True):
        problems += [
            Problem(str(args.partial), line, scene.id, fld, msg)
            for fld, msg in partial_problems(scene, room)
        ]
        if not problems:
            try:
                check_fixed(counts, [o.category for o in scene.furniture])
            except CompletionError as e:
                raise UsageError(f"{args.partial}:{line}: scene {scene.id!r}: {e}") from None
    if problems:
        raise SceneFormatError(problems)
    from tqdm.auto import tqdm

    rooms, per_room = [], []
    # leave=False: the bar is wiped when it closes, so that a failure is the only line left
    with tqdm(total=len(partials), desc="completing rooms", unit="room", leave=False) as bar:
        for scene, line in zip(partials, lines, strict=True):
            try:
                extra = retrieved_codes(model, scene, train) if train else None
                res = complete(model, scene, args.k, args.seed, counts, steps, extra_codes=extra)
            except CompletionError as e:
                raise ValueError(f"{args.partial}:{line}: scene {scene.id!r}: {e}") from None
            rooms += res.rooms
            per_room.append(res.summary())
            bar.update(1)
    save_scenes(args.out, rooms)
    seconds = [r["seconds"] for r in per_room]
    summary = {
        "partial_rooms": len(partials),
        "rooms": len(rooms),
        "k": args.k,
        "seed": args.seed,
        "constraints": counts.describe(),
        "retrieved_codes": bool(train),
        "fixed_objects_per_room": float(np.mean([len(s.furniture) for s in partials])),
        "pool_acceptance": float(np.mean([r["pool_acceptance"] for r in per_room])),
        "finished_acceptance": float(np.mean([r["finished_acceptance"] for r in per_room])),
        "seconds_per_partial_room": float(np.median(seconds)),
        "seconds": round(float(np.sum(seconds)), 3),
    }
    print(
        f"wrote {len(rooms)} rooms to {args.out}: {args.k} for each of {len(partials)} partial "
        f"room(s), every fixed object kept; constraints: {summary['constraints']}"
    )
    print(json.dumps(summary))
    return 0
