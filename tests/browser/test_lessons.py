"""The interactive lessons in a real browser: JupyterLab + headless Chromium (marker ``browser``).

Each test opens a notebook with ``?reset``, runs all cells from the Run menu, waits for an
idle kernel and an execution count on every cell, then checks that no output is an error,
that the console shows no widget errors, and what the lesson promises on screen: a drawn 3-D
view (lesson 00), a relative-position slider that changes the printed vector and the drawing
(lesson 02), a latent slider that changes the room and a drag that rotates it (lesson 06).
Screenshots go to test-artifacts/browser/. The first two tests prove the harness on scratch
notebooks (tests/browser/scratch.py), so it is known to work before the lessons exist.
"""

from __future__ import annotations

import re

import pytest

from . import helpers

pytestmark = pytest.mark.browser

NOTEBOOKS = helpers.REPO / "notebooks"
# A change of more than this share of the view's pixels is more than noise.
MIN_CHANGE = 0.01
RUN_TIMEOUT = 300.0


def needs(name: str):
    """Skip a lesson's test, with the reason, only while its notebook does not exist."""
    return pytest.mark.skipif(
        not (NOTEBOOKS / name).exists(), reason=f"notebooks/{name} does not exist yet"
    )


def run_clean(nb: helpers.Notebook) -> None:
    """Run all cells; fail on an error output, an unexecuted cell or a widget console error."""
    nb.run_all(RUN_TIMEOUT)
    errors = nb.output_errors()
    if errors:
        nb.fail("cells raised errors:\n" + "\n---\n".join(errors))
    missing = nb.unexecuted()
    if missing:
        nb.fail(f"code cells {missing} have no execution count")
    console = nb.widget_console_errors()
    if console:
        nb.fail("widget errors in the browser console:\n" + "\n".join(console))


def check_drawn(nb: helpers.Notebook, canvas, tag: str) -> bytes:
    """The canvas holds a picture, not a blank background; returns its screenshot."""
    png, stats = nb.wait_drawn(canvas, tag)
    if not helpers.is_drawn(stats):
        nb.fail(f"the 3-D view '{tag}' is blank: {stats}")
    return png


def first_view(nb: helpers.Notebook, scope=None):
    views = nb.views(scope)
    if not views:
        nb.fail("no 3-D view: no vtk.js canvas inside an output iframe")
    return views[0]


def the_drawing(nb: helpers.Notebook, cell):
    drawing = nb.drawing(cell)
    if drawing is None:
        nb.fail("the widget draws nothing: no 3-D canvas and no picture in its cell")
    return drawing


def check_slider_changes(nb: helpers.Notebook, cell, description: str | None, tag: str):
    """Moving the slider changes the cell's printed text (when any) and its drawing."""
    canvas = the_drawing(nb, cell)
    before_png = check_drawn(nb, canvas, f"{tag}-before")
    before_text = nb.output_text(cell)
    handle = nb.slider_handle(cell, description)
    if not handle.count():
        nb.fail(f"no slider {description or ''} in the widget's cell")
    nb.nudge(handle, presses=5)
    canvas = the_drawing(nb, cell)  # the iframe may have been replaced
    after_png, change = nb.wait_changed(canvas, before_png, f"{tag}-after", MIN_CHANGE)
    after_text = nb.output_text(cell)
    return before_text, after_text, change


def check_drag_rotates(nb: helpers.Notebook, canvas, tag: str) -> float:
    before = check_drawn(nb, canvas, f"{tag}-before-drag")
    nb.drag(canvas)
    _, change = nb.wait_changed(canvas, before, f"{tag}-after-drag", MIN_CHANGE)
    if change <= MIN_CHANGE:
        nb.fail(f"a mouse drag did not rotate the view '{tag}' (changed share {change:.4f})")
    return change


# ----- the harness on its own scratch notebooks ---------------------------------------------


def test_harness_on_a_scratch_notebook(open_notebook, lab_root):
    names = lab_root[2]
    nb = open_notebook(names["good"])
    run_clean(nb)
    check_drawn(nb, first_view(nb), "first-view")
    cell = nb.code_cell_with(".widget-label", re.compile(r"^\s*dx\s*$"))
    before, after, change = check_slider_changes(nb, cell, "dx", "slider")
    if before == after or "0.5" not in after:
        nb.fail(f"the printed vector did not follow the slider: {before!r} -> {after!r}")
    if change <= MIN_CHANGE:
        nb.fail(f"the drawing did not change with the slider (changed share {change:.4f})")
    check_drag_rotates(nb, first_view(nb), "first-view")
    nb.shot("page")


def test_harness_sees_a_broken_notebook(open_notebook, lab_root):
    """The detectors fire: an error cell is reported and a static view has no 3-D canvas."""
    nb = open_notebook(lab_root[2]["broken"])
    nb.run_all(RUN_TIMEOUT)
    errors = nb.output_errors()
    assert any("ValueError" in e and "a broken cell" in e for e in errors), errors
    assert nb.views() == [], "a static (PNG) view was taken for a 3-D canvas"


def test_render_views_in_the_browser(open_notebook, lab_root):
    """grains_lite.render in the page: show_scene, SceneView and SceneImage follow sliders."""
    render = pytest.importorskip("grains_lite.render")
    if not hasattr(render, "SceneView"):
        pytest.skip("grains_lite.render has no SceneView yet")
    nb = open_notebook(lab_root[2]["render"])
    run_clean(nb)
    check_drawn(nb, first_view(nb), "show-scene")
    cell = nb.code_cell_with(".widget-label", re.compile(r"^\s*scene\s*$"))
    _, _, change = check_slider_changes(nb, cell, "scene", "sceneview")
    if change <= MIN_CHANGE:
        nb.fail(f"SceneView.update did not change the view (changed share {change:.4f})")
    check_drag_rotates(nb, first_view(nb, cell), "sceneview")
    cell = nb.code_cell_with(".widget-label", re.compile(r"^\s*picture\s*$"))
    _, _, change = check_slider_changes(nb, cell, "picture", "sceneimage")
    if change <= MIN_CHANGE:
        nb.fail(f"SceneImage.update did not change the picture (changed share {change:.4f})")
    nb.shot("page")


# ----- the lessons ----------------------------------------------------------------------------


@needs("00_welcome.ipynb")
def test_lesson_00_draws_the_first_room(open_notebook):
    nb = open_notebook("00_welcome.ipynb")
    run_clean(nb)
    check_drawn(nb, first_view(nb), "first-room")
    nb.shot("page")


@needs("02_relative_positions.ipynb")
def test_lesson_02_relative_position_widget(open_notebook):
    nb = open_notebook("02_relative_positions.ipynb")
    run_clean(nb)
    cell = nb.code_cell_with(".widget-label", re.compile(r"^\s*dx\s*:?\s*$"))
    if not cell.count():
        nb.fail("no widget with a slider labelled 'dx'")
    for control in ("dy", "yaw"):
        if not nb.slider_handle(cell, control).count():
            nb.fail(f"the relative-position widget has no '{control}' slider")
    before, after, change = check_slider_changes(nb, cell, "dx", "relpos")
    numbers = re.compile(r"-?\d+\.\d+")
    if len(numbers.findall(before)) < 28:
        nb.fail(f"the widget does not print a 28-D vector: {before[:400]!r}")
    if numbers.findall(before) == numbers.findall(after):
        nb.fail(f"moving 'dx' did not change the printed vector: {after[:400]!r}")
    if change <= MIN_CHANGE:
        nb.fail(f"moving 'dx' did not change the drawing (changed share {change:.4f})")
    nb.shot("page")


@needs("06_sampling.ipynb")
def test_lesson_06_latent_slider_and_rotation(open_notebook):
    nb = open_notebook("06_sampling.ipynb")
    run_clean(nb)
    room = first_view(nb)
    check_drawn(nb, room, "first-room")
    cell = nb.code_cell_with(".widget-slider")
    if not cell.count():
        nb.fail("no latent-space slider")
    _, _, change = check_slider_changes(nb, cell, None, "latent")
    if change <= MIN_CHANGE:
        nb.fail(f"moving a latent slider did not change the room (changed share {change:.4f})")
    views = nb.views(cell)  # rotate the slider's own 3-D view when it has one
    check_drag_rotates(nb, views[0] if views else room, "room")
    nb.shot("page")
