"""Scratch notebooks that prove the browser harness itself, whatever lessons exist.

``harness_check.ipynb`` has what the lessons' checks look for: a pyvista ``html`` 3-D view
and an ipywidgets slider labelled ``dx`` that updates a printed vector and an
``ipywidgets.HTML`` view holding a fresh vtk.js iframe (never ``plotter.show()`` in the
callback). ``render_check.ipynb`` does the same with ``grains_lite.render`` (``show_scene``,
``SceneView`` and ``SceneImage`` driven by sliders). ``harness_broken.ipynb`` has a static (PNG) view and a failing cell: the checks
must find no 3-D canvas there and report the error.
"""

from __future__ import annotations

from pathlib import Path

import nbformat

SETUP = "from grains_lite.lesson import setup\n\nFAST = setup(seed=0)\nimport pyvista as pv"

FIRST_VIEW = """\
plotter = pv.Plotter(window_size=(480, 360))
plotter.add_mesh(pv.Cube(center=(0, 0, 0.5)), color="tan")
plotter.add_mesh(pv.Sphere(radius=0.4, center=(1.4, 0, 0.4)), color="steelblue")
plotter.add_mesh(pv.Plane(i_size=4, j_size=4), color="lightgray")
plotter.show()"""

SLIDER_VIEW = """\
import html

import ipywidgets as widgets
import numpy as np


def view_html(dx: float) -> str:
    p = pv.Plotter(window_size=(420, 320))
    p.add_mesh(pv.Cube(center=(0, 0, 0.5)), color="tan")
    p.add_mesh(pv.Cube(center=(1.5 + dx, 0, 0.5)), color="steelblue")
    p.add_mesh(pv.Plane(i_size=5, j_size=5), color="lightgray")
    page = p.trame.export_html(None).getvalue()
    p.close()
    style = "width:440px;height:340px;border:0"
    return f'<iframe style="{style}" srcdoc="{html.escape(page)}"></iframe>'


dx = widgets.FloatSlider(value=0.0, min=-1.0, max=1.0, step=0.1, description="dx")
view = widgets.HTML(view_html(0.0))
printed = widgets.Output()


def show_vector(value: float) -> None:
    printed.clear_output()
    with printed:
        print(np.round(np.full(6, value), 3))


def on_change(change) -> None:
    view.value = view_html(change["new"])
    show_vector(change["new"])


dx.observe(on_change, names="value")
show_vector(0.0)
widgets.VBox([dx, view, printed])"""

RENDER_SHOW = """\
import ipywidgets as widgets

from grains_lite import render
from grains_lite.synth import generate_scenes

scenes = generate_scenes("bedroom", 4, seed=0)
render.show_scene(scenes[0])"""

RENDER_VIEW = """\
view = render.SceneView(scenes[0], height=380)
pick = widgets.IntSlider(value=0, min=0, max=3, description="scene")
pick.observe(lambda change: view.update(scenes[change["new"]]), names="value")
widgets.VBox([pick, view.widget])"""

RENDER_IMAGE = """\
image = render.SceneImage(scenes[0], size=(480, 360))
pick_image = widgets.IntSlider(value=0, min=0, max=3, description="picture")
pick_image.observe(lambda change: image.update(scenes[change["new"]]), names="value")
widgets.VBox([pick_image, image.widget])"""

BROKEN_VIEW = """\
pv.set_jupyter_backend("static")
plotter = pv.Plotter(window_size=(320, 240))
plotter.add_mesh(pv.Cube(), color="tan")
plotter.show()"""

BROKEN_CELL = "raise ValueError('a broken cell')"


def _notebook(cells: list[str]) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3 (ipykernel)",
        "language": "python",
    }
    nb.cells = [nbformat.v4.new_markdown_cell("# Harness check")]
    nb.cells += [nbformat.v4.new_code_cell(src) for src in cells]
    return nb


def write_scratch(folder: Path) -> dict[str, str]:
    """Write the scratch notebooks into ``folder``; return {role: file name}."""
    names = {
        "good": "harness_check.ipynb",
        "broken": "harness_broken.ipynb",
        "render": "render_check.ipynb",
    }
    nbformat.write(_notebook([SETUP, FIRST_VIEW, SLIDER_VIEW]), folder / names["good"])
    nbformat.write(_notebook([SETUP, BROKEN_VIEW, BROKEN_CELL]), folder / names["broken"])
    render = [SETUP, RENDER_SHOW, RENDER_VIEW, RENDER_IMAGE]
    nbformat.write(_notebook(render), folder / names["render"])
    return names
