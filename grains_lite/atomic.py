"""Writing outputs so that a failed run loses nothing: write beside the target, then rename.

Every file the package writes (scenes, trees, checkpoints, logs, pictures, exports, reports)
goes through :func:`atomic_write`: the bytes go to a hidden temporary file in the target's
folder (``.NAME.XXXX.tmp``), which is renamed over the target only once it is complete, so
a reader never sees half a file and an error leaves the old file as it was.

Inside :func:`transaction` (the ``grains-lite`` command wraps every run in one) the renames
wait for the end of the block: a run that fails or is interrupted part way, after writing
some of its outputs, removes every temporary file and leaves every existing file untouched;
a file written twice (a checkpoint after every epoch) keeps only its latest version.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

TMP_SUFFIX = ".tmp"
# the signals the command line (grains_lite.cli) has received during its run: a library may
# swallow the exception its handler raises (one raised inside torch.save's writer can be lost),
# so every write checks it and ends the run
SIGNALLED: list[int] = []


def _temp_beside(path: Path) -> str:
    """A new empty hidden file in ``path``'s folder (created, with the parents, if needed)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TMP_SUFFIX)
    except OSError as e:  # name the target, not the temporary file
        raise type(e)(e.errno, f"cannot write here ({e.strerror})", str(path)) from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600 files; give the usual mode
    return tmp


def _remove(tmp: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)


class Staged:
    """Finished temporary files waiting for their rename: target path -> temporary path."""

    def __init__(self) -> None:
        self.pending: dict[Path, str] = {}

    def add(self, path: Path, tmp: str) -> None:
        old = self.pending.pop(path, None)
        if old is not None:
            _remove(old)
        self.pending[path] = tmp

    def commit(self) -> None:
        while self.pending:
            path, tmp = next(iter(self.pending.items()))
            os.replace(tmp, path)
            del self.pending[path]

    def discard(self) -> None:
        for tmp in self.pending.values():
            _remove(tmp)
        self.pending.clear()


_STAGE: contextvars.ContextVar[Staged | None] = contextvars.ContextVar("stage", default=None)


def atomic_write(path: str | os.PathLike, write: Callable[[str], object]) -> None:
    """Call ``write(tmp_path)``, then move the file to ``path`` (at once, or at the end of the
    enclosing :func:`transaction`); on any failure the temporary file is removed."""
    path = Path(path).absolute()
    tmp = _temp_beside(path)
    try:
        write(tmp)
        if SIGNALLED:  # interrupted while writing, the interrupt lost on the way
            raise KeyboardInterrupt
        stage = _STAGE.get()
        if stage is None:
            os.replace(tmp, path)
        else:
            stage.add(path, tmp)
    except BaseException:
        _remove(tmp)
        raise


@contextlib.contextmanager
def transaction() -> Iterator[Staged]:
    """Hold back every :func:`atomic_write` of the block; rename them all if it succeeds,
    remove them all if it raises (interrupts included). Nested, it joins the outer one."""
    outer = _STAGE.get()
    if outer is not None:
        yield outer
        return
    stage = Staged()
    token = _STAGE.set(stage)
    try:
        yield stage
        stage.commit()
    finally:
        _STAGE.reset(token)
        stage.discard()


def write_text(path: str | os.PathLike, text: str) -> None:
    """A text file (UTF-8), atomically."""
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


__all__ = ["atomic_write", "transaction", "write_text", "TMP_SUFFIX"]
