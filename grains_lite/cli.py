"""The ``grains-lite`` command: one subcommand per step of the pipeline.

Each subcommand parses its arguments here and calls one function of the module that does
the work (imported only when needed, so ``validate`` starts fast and needs no torch).
Run ``grains-lite --help`` for the list.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from grains_lite.labels import ROOM_TYPES


def default_device() -> str:
    """CUDA when present, else CPU."""
    try:
        import torch

        return "cuda" if torch.cuda.is_available() else "cpu"
    except ImportError:
        return "cpu"


def cmd_validate(args: argparse.Namespace) -> int:
    """Report every problem of a scene file; exit 1 if there is any."""
    from grains_lite.scene import check_file

    scenes, problems = check_file(args.file, args.room)
    for p in problems:
        print(p)
    print(f"{args.file}: {len(scenes)} valid scene(s), {len(problems)} problem(s)")
    return 1 if problems else 0


# subcommand -> (module, function); each function takes the parsed arguments, returns an exit code
HANDLERS: dict[str, tuple[str, str]] = {
    "synth": ("grains_lite.synth", "cli_synth"),
    "render": ("grains_lite.render", "cli_render"),
    "hierarchy": ("grains_lite.hierarchy", "cli_hierarchy"),
    "import-grains": ("grains_lite.grains_format", "cli_import"),
    "export-grains": ("grains_lite.grains_format", "cli_export"),
    "train": ("grains_lite.model.train", "cli_train"),
    "sample": ("grains_lite.model.sample", "cli_sample"),
    "evaluate": ("grains_lite.metrics", "cli_evaluate"),
    "bench": ("grains_lite.bench", "cli_bench"),
    "export": ("grains_lite.meshes", "cli_export"),
    "report": ("grains_lite.report", "cli_report"),
}


def add_guide_flag(s: argparse.ArgumentParser) -> None:
    """``--guide [STEPS]`` (``sample`` and ``report``): guided sampling, 0 steps by default."""
    s.add_argument(
        "--guide",
        type=int,
        nargs="?",
        const=None,
        default=0,
        metavar="STEPS",
        help="nudge the root codes in latent space until their rooms keep floor objects apart "
        "and inside the floor (grains_lite.model.guide; its GUIDE_STEPS if no number is given)",
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="grains-lite", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("validate", help="check a scene file and report every problem")
    s.add_argument("file")
    s.add_argument("--room", choices=ROOM_TYPES)

    s = sub.add_parser("synth", help="generate synthetic scenes")
    s.add_argument("--room", choices=ROOM_TYPES, required=True)
    s.add_argument("-n", type=int, required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True)
    s.add_argument("--messy", action="store_true", help="untidy rooms (grains_lite/messy.py)")

    s = sub.add_parser("render", help="render one scene to a PNG")
    s.add_argument("file")
    s.add_argument("--index", type=int, default=0)
    s.add_argument("--out", required=True)
    s.add_argument("--top-down", action="store_true", help="matplotlib top view instead of 3-D")

    s = sub.add_parser("hierarchy", help="build hierarchies of every scene of a file")
    s.add_argument("file")
    s.add_argument("--out")
    s.add_argument("--check", action="store_true", help="also rebuild scenes and report errors")

    s = sub.add_parser("import-grains", help="read the authors' boxes/ops/relpos .mat files")
    s.add_argument("--boxes", required=True)
    s.add_argument("--ops", required=True)
    s.add_argument("--relpos", required=True)
    s.add_argument("--room", choices=ROOM_TYPES, required=True)
    s.add_argument("--scale", type=float, default=7.0)
    s.add_argument("--out", required=True)
    s.add_argument("--trees")

    s = sub.add_parser("export-grains", help="write scenes in the authors' .mat layout")
    s.add_argument("file")
    s.add_argument("--out", required=True)
    s.add_argument("--scale", type=float, default=7.0)

    s = sub.add_parser("train", help="train the RvNN-VAE")
    s.add_argument("--room", choices=ROOM_TYPES, required=True)
    s.add_argument("--data", required=True)
    s.add_argument("--epochs", type=int, required=True)
    s.add_argument("--out", required=True)
    s.add_argument("--batch-size", type=int)
    s.add_argument("--resume", action="store_true")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--device", default=None, help="cpu or cuda (default: cuda when present)")
    s.add_argument(
        "--paper-sizes", action="store_true", help="the paper's widths instead of the shipped ones"
    )

    s = sub.add_parser("sample", help="sample new scenes from a checkpoint")
    s.add_argument("--checkpoint", required=True)
    s.add_argument("-n", type=int, required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True)
    s.add_argument("--trees")
    s.add_argument("--device", default=None, help="cpu or cuda (default: cuda when present)")
    s.add_argument(
        "--prior",
        choices=("standard", "fitted"),
        help="root codes from N(0, I) or from the Gaussian fitted to the training codes "
        "(default: the checkpoint's own)",
    )
    add_guide_flag(s)
    s.add_argument(
        "--resolve",
        action="store_true",
        help="move colliding floor objects apart and into the room, removing what cannot fit "
        "(grains_lite.collisions); off by default",
    )

    s = sub.add_parser("evaluate", help="plausibility metrics of samples against a reference")
    s.add_argument("--samples", required=True)
    s.add_argument("--reference", required=True)
    s.add_argument("--train", help="training scenes, for the copy rate (default: reference)")

    s = sub.add_parser("bench", help="speed benchmarks")
    s.add_argument("--json", action="store_true")
    s.add_argument("--checkpoint")
    s.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")

    s = sub.add_parser("export", help="export one scene as a mesh file (.glb, .obj, .ply)")
    s.add_argument("file")
    s.add_argument("--index", type=int, default=0)
    s.add_argument("--out", required=True)

    s = sub.add_parser("report", help="sample a checkpoint and write every evaluation figure")
    s.add_argument("--checkpoint", required=True)
    s.add_argument("--reference", required=True, help="held-out real scenes (TEST.jsonl)")
    s.add_argument("-n", type=int, default=1000)
    s.add_argument("--out", required=True, help="folder for report.json and the PNGs")
    s.add_argument("--train", help="training scenes (novelty, copies; default: reference)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--device", default=None, help="cpu or cuda (default: cuda when present)")
    s.add_argument("--realfake-repeats", type=int, default=3, help="classifier repeats")
    s.add_argument("--realfake-epochs", type=int, default=12, help="classifier epochs")
    add_guide_flag(s)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "device", "absent") is None:
        args.device = default_device()
    if args.command == "validate":
        return cmd_validate(args)
    module, func = HANDLERS[args.command]
    return int(getattr(importlib.import_module(module), func)(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
