"""Setup shared by the notebooks: headless 3-D, the fast mode for tests, seeds.

Every lesson's setup cell calls :func:`setup`. ``GRAINS_FAST=1`` (set by the tests) asks
lessons to shrink data and epochs so that every notebook executes in CI.
"""

from __future__ import annotations

import os
import random
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data_samples"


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
