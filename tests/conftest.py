"""Test setup: headless VTK through EGL, off-screen pyvista, small data (GRAINS_FAST=1)."""

import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("GRAINS_FAST", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402


@pytest.fixture(autouse=True, scope="session")
def _pyvista_off_screen():
    try:
        import pyvista
    except ImportError:
        yield
        return
    pyvista.OFF_SCREEN = True
    yield
