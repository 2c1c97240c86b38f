"""A scratch notebook that proves the browser harness itself, whatever lessons exist.

``harness_check.ipynb`` has what the lessons' checks look for: a pyvista ``html`` 3-D view
and an ipywidgets slider labelled ``dx`` that updates a printed vector and an
``ipywidgets.HTML`` view holding a fresh vtk.js iframe (never ``plotter.show()`` in the
callback); then the same with ``grains_lite.viz.render`` (``show_scene``, ``SceneView`` and
``SceneImage`` driven by sliders); and last a widget whose JavaScript is missing, a static (PNG) view and a
failing cell, where the checks must report a widget error in the console, find no 3-D
canvas and report the cell's error.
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


dx = widgets.FloatSlider(value=0.0, min=-1.5, max=1.5, step=0.5, description="dx")
dx_view = widgets.HTML(view_html(0.0))
printed = widgets.Output()


def show_vector(value: float) -> None:
    printed.clear_output()
    with printed:
        print(np.round(np.full(6, value), 3))


def on_change(change) -> None:
    dx_view.value = view_html(change["new"])
    show_vector(change["new"])


dx.observe(on_change, names="value")
show_vector(0.0)
widgets.VBox([dx, dx_view, printed])"""

RENDER_SHOW = """\
import ipywidgets as widgets

from grains_lite.viz import render
from grains_lite.scenes.synth import generate_scenes

scenes = generate_scenes("bedroom", 4, seed=0)
render.show_scene(scenes[0])"""

RENDER_VIEW = """\
scene_view = render.SceneView(scenes[0], height=380)
pick = widgets.IntSlider(value=0, min=0, max=3, description="scene")
pick.observe(lambda change: scene_view.update(scenes[change["new"]]), names="value")
widgets.VBox([pick, scene_view.widget])"""

RENDER_IMAGE = """\
scene_image = render.SceneImage(scenes[0], size=(480, 360))
pick_image = widgets.IntSlider(value=0, min=0, max=3, description="picture")
pick_image.observe(lambda change: scene_image.update(scenes[change["new"]]), names="value")
widgets.VBox([pick_image, scene_image.widget])"""

# A widget whose JavaScript module does not exist: the page must log a widget error.
MISSING_WIDGET = """\
import traitlets


class MissingWidget(widgets.DOMWidget):
    _model_name = traitlets.Unicode("MissingModel").tag(sync=True)
    _model_module = traitlets.Unicode("grains-missing-widget").tag(sync=True)
    _model_module_version = traitlets.Unicode("0.0.1").tag(sync=True)
    _view_name = traitlets.Unicode("MissingView").tag(sync=True)
    _view_module = traitlets.Unicode("grains-missing-widget").tag(sync=True)
    _view_module_version = traitlets.Unicode("0.0.1").tag(sync=True)


MissingWidget()"""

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


NAME = "harness_check.ipynb"


def write_scratch(folder: Path, with_render: bool) -> str:
    """Write the scratch notebook into ``folder``; return its file name.

    ``with_render`` adds the ``grains_lite.viz.render`` cells. The static view and the failing
    cell come last, so that Run All reaches every other cell first.
    """
    cells = [SETUP, FIRST_VIEW, SLIDER_VIEW]
    if with_render:
        cells += [RENDER_SHOW, RENDER_VIEW, RENDER_IMAGE]
    cells += [MISSING_WIDGET, BROKEN_VIEW, BROKEN_CELL]
    nbformat.write(_notebook(cells), folder / NAME)
    return NAME
