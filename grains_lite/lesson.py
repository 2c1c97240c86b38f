"""Setup shared by the notebooks: headless 3-D, the fast mode for tests, seeds, exercise checks.

Every lesson's setup cell calls :func:`setup`. ``GRAINS_FAST=1`` (set by the tests and by
grading) asks lessons to shrink data and epochs so that every notebook executes in CI.
:func:`solved` tells an exercise still in its student form from an answer (``docs/course.md``).
"""

from __future__ import annotations

import os
import random
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data_samples"


def _stub(*args, **kwargs): ...


def _documented_stub(*args, **kwargs):
    """A stub with a docstring compiles to other bytes."""
    ...


_STUBS = {_stub.__code__.co_code, _documented_stub.__code__.co_code}


def solved(answer) -> bool:
    """False for an exercise the student has not written yet: ``...``, ``None`` or a function
    whose body is still the stub ``...`` of the student copy. Every exercise's first check."""
    if answer is None or answer is Ellipsis:
        return False
    code = getattr(answer, "__code__", None)
    return code is None or code.co_code not in _STUBS


def fast() -> bool:
    """True when the lessons should run in their small, quick configuration."""
    return os.environ.get("GRAINS_FAST", "0") == "1"


def setup(seed: int = 0, backend: str | None = None) -> bool:
    """Seed everything, prepare headless VTK and pick a pyvista jupyter backend.

    Returns :func:`fast`. ``backend`` defaults to ``"html"`` (a self-contained vtk.js view
    that can be rotated in the page without a server).
    """
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    # trame-vtklocal (comes with pyvista[jupyter]; the html and static backends do not use it)
    # tries to download VTK's WebAssembly build whenever a view is exported, and offline
    # that prints a traceback into the cell. An empty override folder stops the download.
    no_wasm = Path(tempfile.gettempdir()) / "grains_lite_no_vtk_wasm"
    no_wasm.mkdir(exist_ok=True)
    os.environ.setdefault("VTK_WASM_DIR_OVERRIDE", str(no_wasm))
    random.seed(seed)
    np.random.seed(seed)
    try:
        import torch

        torch.manual_seed(seed)
    except ImportError:
        pass
    import pyvista as pv

    pv.set_jupyter_backend(backend or os.environ.get("GRAINS_PV_BACKEND", "html"))
    return fast()
