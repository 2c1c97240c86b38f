"""Checking command-line arguments before any work starts, with the same rules everywhere.

Each function here is an ``argparse`` ``type=``: it returns the parsed value or raises
:class:`argparse.ArgumentTypeError` with a message that says what is wrong, so that every
command refuses a bad count, seed, device or path in one line and with exit status 2
before it reads or writes anything. :class:`UsageError` is the same refusal raised later,
once a value can be checked only against the data (an index against the scenes of a file).
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path

MAX_SEED = 2**32 - 1  # numpy's and torch's generators both take every seed in [0, MAX_SEED]


class UsageError(ValueError):
    """A bad argument found after parsing; the command ends with exit status 2."""


def int_range(low: int, high: int | None = None, what: str = "a number") -> Callable[[str], int]:
    """An integer in ``[low, high]`` (no upper end when ``high`` is None)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < low or (high is not None and value > high):
            span = f"at least {low}" if high is None else f"between {low} and {high:,}"
            raise argparse.ArgumentTypeError(f"{what} must be {span}, got {value}")
        return value

    parse.__name__ = what  # argparse names the type in its own messages
    return parse


def count(limit: int | None = None) -> Callable[[str], int]:
    """A number of things to make or run: 1 or more (at most ``limit``)."""
    return int_range(1, limit, "a count")


seed = int_range(0, MAX_SEED, "a seed")
steps = int_range(0, None, "a number of steps")


def positive_float(text: str) -> float:
    """A finite number above 0 (a scale)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number above 0, got {text!r}")
    return value


def index(n: int, value: int, file: str | os.PathLike) -> int:
    """``value`` as an index into ``n`` scenes; negative indices count from the end (-1: last)."""
    if not -n <= value < n:
        raise UsageError(
            f"--index {value}: {file} has {n} scene(s): 0 to {n - 1}, or -{n} to -1 counting "
            "from the end"
            if n
            else f"--index {value}: {file} has no scene"
        )
    return value


def device(text: str) -> str:
    """``cpu``, ``cuda`` or ``cuda:N``; a CUDA device must be present."""
    import torch

    try:
        dev = torch.device(text)
    except (RuntimeError, ValueError):
        raise argparse.ArgumentTypeError(f"unknown device {text!r}; expected cpu or cuda") from None
    if dev.type == "cpu":
        return text
    if dev.type != "cuda":
        raise argparse.ArgumentTypeError(f"unsupported device {text!r}; expected cpu or cuda")
    if not torch.cuda.is_available():
        raise argparse.ArgumentTypeError(
            f"{text}: CUDA is not available on this machine (use --device cpu)"
        )
    if dev.index is not None and dev.index >= torch.cuda.device_count():
        raise argparse.ArgumentTypeError(
            f"{text}: this machine has {torch.cuda.device_count()} CUDA device(s)"
        )
    return text


def in_file(text: str) -> str:
    """An existing, readable file (not a folder)."""
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder, expected a file")
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"{text}: not readable (permission denied)")
    return text


def _writable_place(path: Path) -> None:
    """The nearest existing folder above ``path`` must be a folder we may write in."""
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{path}: cannot write in {parent} (permission denied)")


def out_file(text: str) -> str:
    """A file to write: not a folder, in a place we may write."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder, expected a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text}: not writable (permission denied)")
    _writable_place(path)
    return text


def out_dir(text: str) -> str:
    """A folder to write files into: not a file, in a place we may write."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a file, expected a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"{text}: cannot write in it (permission denied)")
    else:
        _writable_place(path)
    return text


__all__ = [
    "UsageError",
    "MAX_SEED",
    "int_range",
    "count",
    "seed",
    "steps",
    "positive_float",
    "index",
    "device",
    "in_file",
    "out_file",
    "out_dir",
]
