"""The ``grains-lite`` command: one subcommand per step of the pipeline.

Each subcommand parses its arguments here and calls the ``run`` of its module in
:mod:`grains_lite.commands` (imported only when needed, so ``validate`` starts fast and needs
no torch), which calls the library.
Run ``grains-lite --help`` for the list.

Every argument is checked before any work starts (:mod:`grains_lite.checks`), every run is one
transaction (:func:`grains_lite.atomic.transaction`: its outputs land only if it succeeds),
and every expected failure ends in one line on stderr (:func:`main`).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from grains_lite import atomic, checks
from grains_lite.atomic import transaction
from grains_lite.scenes.format import MAX_SCENES, MAX_SCENES_IN_MEMORY, check_file
from grains_lite.scenes.labels import ROOM_TYPES

MAX_COMPLETIONS = 100  # -k of complete
INDEX_HELP = "which scene of the file (default 0; negative indices count from the end, -1: last)"


def default_device() -> str:
    """CUDA when present, else CPU."""
    try:
        import torch

        return "cuda" if torch.cuda.is_available() else "cpu"
    except ImportError:
        return "cpu"


def cmd_validate(args: argparse.Namespace) -> int:
    """Report every problem of a scene file on stdout; exit 1 if there is any, or no scene."""
    scenes, problems = check_file(args.file, args.room)
    for p in problems:
        print(p)
    print(f"{args.file}: {len(scenes)} valid scene(s), {len(problems)} problem(s)")
    if not scenes and not problems:
        print(f"grains-lite validate: error: {args.file}: no scene", file=sys.stderr)
        return 1
    return 1 if problems else 0


# subcommand -> the module of grains_lite.commands whose run(args) handles it (an exit code)
HANDLERS: dict[str, str] = {
    "synth": "grains_lite.commands.synth",
    "render": "grains_lite.commands.render",
    "hierarchy": "grains_lite.commands.hierarchy",
    "import-grains": "grains_lite.commands.import_grains",
    "export-grains": "grains_lite.commands.export_grains",
    "train": "grains_lite.commands.train",
    "sample": "grains_lite.commands.sample",
    "evaluate": "grains_lite.commands.evaluate",
    "bench": "grains_lite.commands.bench",
    "export": "grains_lite.commands.export",
    "report": "grains_lite.commands.report",
    "complete": "grains_lite.commands.complete",
}


def add_rule_flags(s: argparse.ArgumentParser) -> None:
    """``--on-floor`` and ``--apart`` (``sample`` and ``report``): the placement rules
    ``GrainsConfig.on_floor`` and ``GrainsConfig.apart``."""
    s.add_argument(
        "--on-floor",
        action="store_true",
        help="a checkpoint trained with --wall-gap neighbour: keep every wall group on the floor "
        "along its wall (grains_lite.model.neighbour_gap.slide_groups); off by default",
    )
    s.add_argument(
        "--apart",
        action="store_true",
        help="read every COOC and SURROUND vector with the most probable edge pair that keeps "
        "its children's objects apart (grains_lite.model.apart); off by default",
    )


def add_guide_flag(s: argparse.ArgumentParser) -> None:
    """``--guide [STEPS]`` (``sample`` and ``report``): guided sampling, 0 steps by default."""
    s.add_argument(
        "--guide",
        type=checks.steps,
        nargs="?",
        const=None,
        default=0,
        metavar="STEPS",
        help="nudge the root codes in latent space until their rooms keep floor objects apart "
        "and inside the floor (grains_lite.model.guide; its GUIDE_STEPS if no number is given)",
    )


class Parser(argparse.ArgumentParser):
    """argparse, with its refusals in one line on stderr (exit status 2)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="grains-lite", description=__doc__.splitlines()[0])
    p.add_argument("--debug", action="store_true", help="show the traceback of any failure")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)

    def command(name: str, **kw) -> argparse.ArgumentParser:
        return sub.add_parser(name, parents=[common], **kw)

    def device_flag(s: argparse.ArgumentParser) -> None:
        s.add_argument(
            "--device", type=checks.device, help="cpu or cuda (default: cuda when present)"
        )

    s = command("validate", help="check a scene file and report every problem")
    s.add_argument("file", type=checks.in_file)
    s.add_argument("--room", choices=ROOM_TYPES)

    s = command("synth", help="generate synthetic scenes")
    s.add_argument("--room", choices=ROOM_TYPES, required=True)
    s.add_argument("-n", type=checks.count(MAX_SCENES), required=True)
    s.add_argument("--seed", type=checks.seed, default=0)
    s.add_argument("--out", type=checks.out_file, required=True)
    s.add_argument(
        "--messy", action="store_true", help="untidy rooms (grains_lite/scenes/messy.py)"
    )

    s = command("render", help="render one scene to a PNG")
    s.add_argument("file", type=checks.in_file)
    s.add_argument("--index", type=int, default=0, help=INDEX_HELP)
    s.add_argument("--out", type=checks.out_file, required=True)
    s.add_argument("--top-down", action="store_true", help="matplotlib top view instead of 3-D")

    s = command("hierarchy", help="build hierarchies of every scene of a file")
    s.add_argument("file", type=checks.in_file)
    s.add_argument("--out", type=checks.out_file)
    s.add_argument("--check", action="store_true", help="also rebuild scenes and report errors")

    s = command("import-grains", help="read the authors' boxes/ops/relpos .mat files")
    s.add_argument("--boxes", type=checks.in_file, required=True)
    s.add_argument("--ops", type=checks.in_file, required=True)
    s.add_argument("--relpos", type=checks.in_file, required=True)
    s.add_argument("--room", choices=ROOM_TYPES, required=True)
    s.add_argument("--scale", type=checks.positive_float, default=7.0)
    s.add_argument("--out", type=checks.out_file, required=True)
    s.add_argument("--trees", type=checks.out_file)

    s = command("export-grains", help="write scenes in the authors' .mat layout")
    s.add_argument("file", type=checks.in_file)
    s.add_argument("--out", type=checks.out_dir, required=True)
    s.add_argument("--scale", type=checks.positive_float, default=7.0)

    s = command("train", help="train the RvNN-VAE")
    s.add_argument("--room", choices=ROOM_TYPES, required=True)
    s.add_argument("--data", type=checks.in_file, required=True)
    s.add_argument("--epochs", type=checks.count(), required=True)
    s.add_argument("--out", type=checks.out_file, required=True)
    s.add_argument("--batch-size", type=checks.count(), help="trees per batch (default 100)")
    s.add_argument("--resume", action="store_true")
    s.add_argument("--seed", type=checks.seed, default=0)
    device_flag(s)
    s.add_argument(
        "--paper-sizes", action="store_true", help="the paper's widths instead of the shipped ones"
    )
    s.add_argument(
        "--root-decoder",
        default="paper",
        metavar="NAME",
        help="'paper': the paper's ROOT decoder, all five children at once (the default); "
        "'coordinated': floor and walls in turn (grains_lite.model.modules.CoordRootDec); "
        "'occupancy': in turn, each told where the earlier groups' objects stand "
        "(grains_lite.model.modules.OccupancyRootDec)",
    )
    s.add_argument(
        "--wall-gap",
        default="wall",
        metavar="FROM",
        help="'wall': a wall group's gap along its wall measured from the wall's end (the "
        "paper's, the default); 'neighbour': from the earlier wall's group in its corner "
        "(grains_lite.model.neighbour_gap)",
    )

    s = command("sample", help="sample new scenes from a checkpoint")
    s.add_argument("--checkpoint", type=checks.in_file, required=True)
    s.add_argument(
        "-n",
        type=checks.count(MAX_SCENES),
        required=True,
        help=f"rooms to sample (at most {MAX_SCENES:,}, streamed to --out; at most "
        f"{MAX_SCENES_IN_MEMORY:,} with --trees, --guide or --resolve)",
    )
    s.add_argument("--seed", type=checks.seed, default=0)
    s.add_argument("--out", type=checks.out_file, required=True)
    s.add_argument("--trees", type=checks.out_file)
    device_flag(s)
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
        "(grains_lite.model.collisions); off by default",
    )
    add_rule_flags(s)

    s = command("complete", help="finish partial rooms around the furniture placed in them")
    s.add_argument("--checkpoint", type=checks.in_file, required=True)
    s.add_argument(
        "--partial",
        type=checks.in_file,
        required=True,
        help="scenes whose furniture is kept exactly (floor, four walls and the fixed objects)",
    )
    s.add_argument(
        "-k", type=checks.count(MAX_COMPLETIONS), default=4, help="completions per partial room"
    )
    s.add_argument("--seed", type=checks.seed, default=0)
    s.add_argument("--out", type=checks.out_file, required=True)
    s.add_argument(
        "--require", metavar="COUNTS", help='at least these objects, e.g. "desk,chair:2"'
    )
    s.add_argument("--forbid", metavar="LABELS", help='none of these, e.g. "television,rug"')
    s.add_argument(
        "--steps",
        type=checks.steps,
        help="Adam steps on each chosen code (default: STEPS of "
        "grains_lite.applications.completion)",
    )
    s.add_argument(
        "--train",
        type=checks.in_file,
        help="training rooms: the codes of those that fit each partial room best join the search",
    )
    device_flag(s)

    s = command("evaluate", help="plausibility metrics of samples against a reference")
    s.add_argument("--samples", type=checks.in_file, required=True)
    s.add_argument("--reference", type=checks.in_file, required=True)
    s.add_argument(
        "--train",
        type=checks.in_file,
        help="training scenes, for the copy rate (default: reference)",
    )

    s = command("bench", help="speed benchmarks")
    s.add_argument("--json", action="store_true")
    s.add_argument("--checkpoint", type=checks.in_file)
    s.add_argument("--threads", type=checks.count(), default=1, help="torch threads (default 1)")

    s = command("export", help="export one scene as a mesh file (.glb, .obj, .ply)")
    s.add_argument("file", type=checks.in_file)
    s.add_argument("--index", type=int, default=0, help=INDEX_HELP)
    s.add_argument("--out", type=checks.out_file, required=True)

    s = command("report", help="sample a checkpoint and write every evaluation figure")
    s.add_argument("--checkpoint", type=checks.in_file, required=True)
    s.add_argument(
        "--reference", type=checks.in_file, required=True, help="held-out real scenes (TEST.jsonl)"
    )
    s.add_argument("-n", type=checks.int_range(4, MAX_SCENES_IN_MEMORY, "a count"), default=1000)
    s.add_argument(
        "--out", type=checks.out_dir, required=True, help="folder for report.json and the PNGs"
    )
    s.add_argument(
        "--train", type=checks.in_file, help="training scenes (novelty, copies; default: reference)"
    )
    s.add_argument("--seed", type=checks.seed, default=0)
    device_flag(s)
    s.add_argument("--realfake-repeats", type=checks.count(), default=3, help="classifier repeats")
    s.add_argument("--realfake-epochs", type=checks.count(), default=12, help="classifier epochs")
    add_guide_flag(s)
    add_rule_flags(s)
    return p


class Terminated(BaseException):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so that every clean-up runs."""


def _on_signal(signum, frame):
    """Remember the signal (a library may turn the exception into its own), then raise."""
    atomic.SIGNALLED.append(signum)
    raise KeyboardInterrupt if signum == signal.SIGINT else Terminated


def _interrupted(prog: str, signum: int) -> int:
    what = "interrupted" if signum == signal.SIGINT else "terminated"
    print(f"{prog}: {what}; existing files left as they were", file=sys.stderr)
    return 128 + signum


EXPECTED = (
    ValueError,  # SceneFormatError, CheckpointError, UsageError, bad numbers in files
    OSError,  # missing, unreadable, unwritable files; full disks
    EOFError,  # truncated files
    LookupError,  # a key or index a file promised and does not have
)


def describe(e: BaseException) -> str:
    """One line saying what went wrong (and, for a file, which file)."""
    if isinstance(e, OSError) and e.filename is not None:
        return f"{e.filename}: {e.strerror or e}"
    text = str(e).strip()
    if isinstance(e, KeyError) and len(e.args) == 1:
        text = str(e.args[0])
    first = text.splitlines()[0] if text else type(e).__name__
    return first


def run(args: argparse.Namespace) -> int:
    """The command itself, inside one transaction: its outputs land only if it succeeds."""

    class Failed(Exception):
        pass

    try:
        with transaction():
            if args.command == "validate":
                code = cmd_validate(args)
            else:
                code = int(importlib.import_module(HANDLERS[args.command]).run(args) or 0)
            if code != 0:
                raise Failed  # a refused run writes nothing
    except Failed:
        pass
    return code


def main(argv: list[str] | None = None) -> int:
    """Parse, run, and end every expected failure in one line on stderr: 2 for bad arguments
    and bad inputs, 130 for Ctrl-C, 143 for SIGTERM, 141 for a closed output pipe, 1 for a bug
    (``--debug`` shows its traceback)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # --help (0) or a refused argument (2, already said)
        return e.code if isinstance(e.code, int) else 2
    prog = f"grains-lite {args.command}"
    atomic.SIGNALLED.clear()
    handled = (signal.SIGINT, signal.SIGTERM) if _main_thread() else ()
    previous = {sig: signal.signal(sig, _on_signal) for sig in handled}
    try:
        if getattr(args, "device", "absent") is None:
            args.device = default_device()
        return run(args)
    except KeyboardInterrupt:  # SIGTERM too when a write found a swallowed one
        return _interrupted(prog, atomic.SIGNALLED[0] if atomic.SIGNALLED else signal.SIGINT)
    except Terminated:
        return _interrupted(prog, signal.SIGTERM)
    except BrokenPipeError:
        _silence_stdout()
        print(f"{prog}: output closed (broken pipe); existing files left as they were",
              file=sys.stderr)  # fmt: skip
        return 141
    except SystemExit as e:
        if isinstance(e.code, int) or e.code is None:
            return e.code or 0
        print(f"{prog}: error: {e.code}", file=sys.stderr)
        return 2
    except Exception as e:
        if args.debug:
            raise
        if atomic.SIGNALLED:  # the interrupt, wrapped by torch or another library
            return _interrupted(prog, atomic.SIGNALLED[0])
        return _failed(prog, e)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        atomic.SIGNALLED.clear()  # a later write in this process is not interrupted


def _failed(prog: str, e: Exception) -> int:
    """One line for an expected failure (exit 2) or for a bug (exit 1)."""
    if isinstance(e, EXPECTED):
        print(f"{prog}: error: {describe(e)}", file=sys.stderr)
        return 2
    print(f"{prog}: internal error: {type(e).__name__}: {describe(e)} "
          "(run with --debug for the traceback)", file=sys.stderr)  # fmt: skip
    return 1


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _silence_stdout() -> None:
    """After a closed pipe, send what is still buffered for stdout nowhere."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
