"""The interactive lessons in a real browser: JupyterLab + headless Chromium (marker ``browser``).

Each test opens a notebook with ``?reset``, runs all cells from the Run menu, waits for an
idle kernel and an execution count on every cell, then checks that no output is an error,
that the console shows no widget errors, and what the lesson promises on screen: a drawn 3-D
view (lesson 00), a relative-position slider that changes the printed vector and the drawing
(lesson 02), and lesson 06's latent-space explorer: its six sliders (labelled with their share
of the variance) and four buttons, a slider move that changes the room's picture, and the 3-D
view, shown by its button, that a drag rotates. The same explorer is tested in the untouched
student copy of lesson 06 (made by ``tools/course.py student``), where no exercise is solved.
Screenshots go to test-artifacts/browser/. The harness tests prove the checks on a scratch
notebook (tests/browser/scratch.py), so they are known to work, and to fail, whatever
lessons exist; they also check ``grains_lite.viz.render``'s views in the page.
"""

from __future__ import annotations

import re
import subprocess
import sys

import nbformat
import pytest

from . import helpers

pytestmark = pytest.mark.browser

NOTEBOOKS = helpers.NOTEBOOKS
# A change of more than this share of the view's pixels is more than noise.
MIN_CHANGE = 0.01
RUN_TIMEOUT = 300.0
# Lessons with their own test below; every other lesson with widgets or 3-D views gets the
# generic one (runs clean, every 3-D view drawn).
SPECIFIC = {
    "00_welcome.ipynb",
    "02_relative_positions.ipynb",
    "06_sampling.ipynb",
    "12_scene_completion.ipynb",
    "13_why_rooms_collide.ipynb",
}
INTERACTIVE = re.compile(r"show_scene\(|SceneView\(|SceneImage\(|ipywidgets|jupyter_backend")


def other_interactive_lessons() -> list[str]:
    names = []
    for path in sorted(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")):
        if path.name in SPECIFIC:
            continue
        cells = nbformat.read(path, as_version=4).cells
        if any(c.cell_type == "code" and INTERACTIVE.search(c.source) for c in cells):
            names.append(path.name)
    return names


def needs(name: str):
    """Skip a lesson's test, with the reason, only while its notebook does not exist."""
    return pytest.mark.skipif(
        not (NOTEBOOKS / name).exists(), reason=f"{NOTEBOOKS / name} does not exist yet"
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


def check_slider_changes(
    nb: helpers.Notebook, cell, description: str | None, tag: str, presses: int = 2
):
    """Moving the slider changes the cell's printed text (when any) and its drawing."""
    canvas = the_drawing(nb, cell)
    before_png = check_drawn(nb, canvas, f"{tag}-before")
    before_text = nb.output_text(cell)
    handle = nb.slider_handle(cell, description)
    if not handle.count():
        nb.fail(f"no slider {description or ''} in the widget's cell")
    nb.nudge(handle, presses=presses)
    # the view's iframe may be replaced by the update: find the drawing again each time
    _, change = nb.wait_changed(
        lambda: the_drawing(nb, cell), before_png, f"{tag}-after", MIN_CHANGE
    )
    after_text = nb.output_text(cell)
    return before_text, after_text, change


def check_drag_rotates(nb: helpers.Notebook, canvas, tag: str) -> float:
    """A mouse drag on the canvas changes the picture (one retry: a loaded page may drop it)."""
    before = check_drawn(nb, canvas, f"{tag}-before-drag")
    change = 0.0
    for attempt in range(2):
        nb.drag(canvas, dy=40 if attempt == 0 else -40)
        _, change = nb.wait_changed(canvas, before, f"{tag}-after-drag", MIN_CHANGE, timeout=25)
        if change > MIN_CHANGE:
            return change
    nb.fail(f"a mouse drag did not rotate the view '{tag}' (changed share {change:.4f})")


# ----- the harness on its own scratch notebook -------------------------------------------


def test_harness_reports_only_the_deliberate_error(harness):
    errors = harness.output_errors()
    if len(errors) != 1 or "ValueError: a broken cell" not in errors[0]:
        harness.fail("expected exactly the deliberate ValueError, got:\n" + "\n---\n".join(errors))
    if harness.unexecuted():
        harness.fail(f"code cells {harness.unexecuted()} have no execution count")
    others = [e for e in harness.widget_console_errors() if "grains-missing-widget" not in e]
    if others:
        harness.fail("unexpected widget errors in the console:\n" + "\n".join(others))


def test_harness_sees_widget_errors_in_the_console(harness):
    errors = harness.widget_console_errors()
    if not any("grains-missing-widget" in e for e in errors):
        harness.fail(f"the missing widget module was not reported; console: {harness.console}")


def test_harness_finds_no_canvas_in_a_static_view(harness):
    cell = harness.page.locator(".jp-CodeCell").filter(has_text='set_jupyter_backend("static")')
    assert cell.count() == 1
    assert harness.views(cell) == [], "a static (PNG) view was taken for a 3-D canvas"
    assert harness.drawing(cell) is not None, "the static view shows no picture at all"


def test_harness_pyvista_view_is_drawn_and_rotates(harness):
    canvas = first_view(harness)
    check_drawn(harness, canvas, "first-view")
    check_drag_rotates(harness, canvas, "first-view")


def test_harness_slider_changes_text_and_drawing(harness):
    cell = harness.code_cell_with(".widget-label", re.compile(r"^\s*dx\s*$"))
    before, after, change = check_slider_changes(harness, cell, "dx", "slider")
    if before == after or "[1. 1. 1. 1. 1. 1.]" not in after:
        harness.fail(f"the printed vector did not follow the slider: {before!r} -> {after!r}")
    if change <= MIN_CHANGE:
        harness.fail(f"the drawing did not change with the slider (changed share {change:.4f})")


def _render_cell(harness, label: str):
    cell = harness.code_cell_with(".widget-label", re.compile(rf"^\s*{label}\s*$"))
    if not cell.count():
        pytest.skip("grains_lite.viz.render has no SceneView yet (no render cells)")
    return cell


def test_render_show_scene_is_drawn(harness):
    _render_cell(harness, "scene")
    show = harness.page.locator(".jp-CodeCell").filter(has_text="render.show_scene(scenes[0])")
    check_drawn(harness, first_view(harness, show), "show-scene")


def test_render_scene_view_follows_its_slider_and_rotates(harness):
    cell = _render_cell(harness, "scene")
    _, _, change = check_slider_changes(harness, cell, "scene", "sceneview", presses=1)
    if change <= MIN_CHANGE:
        harness.fail(f"SceneView.update did not change the view (changed share {change:.4f})")
    check_drag_rotates(harness, first_view(harness, cell), "sceneview")


def test_render_scene_image_follows_its_slider(harness):
    cell = _render_cell(harness, "picture")
    _, _, change = check_slider_changes(harness, cell, "picture", "sceneimage", presses=1)
    if change <= MIN_CHANGE:
        harness.fail(f"SceneImage.update did not change the picture (changed share {change:.4f})")
    harness.shot("page")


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
    # five steps of 0.1 m: the target moves visibly (two steps change only ~1.5% of the plot)
    before, after, change = check_slider_changes(nb, cell, "dx", "relpos", presses=5)
    numbers = re.compile(r"-?\d+\.\d+")
    if len(numbers.findall(before)) < 28:
        nb.fail(f"the widget does not print a 28-D vector: {before[:400]!r}")
    if numbers.findall(before) == numbers.findall(after):
        nb.fail(f"moving 'dx' did not change the printed vector: {after[:400]!r}")
    if change <= MIN_CHANGE:
        nb.fail(f"moving 'dx' did not change the drawing (changed share {change:.4f})")
    nb.shot("page")


# Lesson 06's latent-space explorer: slider "pc1 (9.3%)" ... "pc6 (...)", and its buttons.
LATENT_LABEL = re.compile(r"^\s*pc1 \(\d+(\.\d)?%\)\s*:?\s*$")
LATENT_BUTTONS = ("reset", "random code", "encode a test room", "3-D view")


def check_latent_explorer(nb: helpers.Notebook, tag: str) -> None:
    """The explorer's sliders and buttons are there; a pc1 move changes the room's picture;
    the "3-D view" button shows a drawn view that a drag rotates."""
    cell = nb.code_cell_with(".widget-label", LATENT_LABEL)
    if not cell.count():
        nb.fail("no latent-space slider labelled like 'pc1 (9.3%)'")
    for i in range(2, 7):
        label = re.compile(rf"^\s*pc{i} \(\d+(\.\d)?%\)\s*:?\s*$")
        if not cell.locator(".widget-label", has_text=label).count():
            nb.fail(f"the latent explorer has no slider 'pc{i} (share of variance)'")
    for name in LATENT_BUTTONS:
        if not cell.locator("button", has_text=name).count():
            nb.fail(f"the latent explorer has no button '{name}'")
    if nb.views(cell):
        nb.fail("the 3-D view is shown before its button is pressed")
    # four steps of a quarter standard deviation along pc1
    _, _, change = check_slider_changes(nb, cell, None, f"{tag}-latent", presses=4)
    if change <= MIN_CHANGE:
        nb.fail(f"moving a latent slider did not change the room (changed share {change:.4f})")
    cell.locator("button", has_text="3-D view").click()
    nb.wait_idle()
    views = nb.views(cell)
    if not views:
        nb.fail("the '3-D view' button shows no 3-D view")
    check_drawn(nb, views[0], f"{tag}-view")
    check_drag_rotates(nb, views[0], f"{tag}-room")


@needs("06_sampling.ipynb")
def test_lesson_06_latent_slider_and_rotation(open_notebook):
    nb = open_notebook("06_sampling.ipynb")
    run_clean(nb)
    check_drawn(nb, first_view(nb), "first-room")
    check_latent_explorer(nb, "teacher")
    nb.shot("page")


@needs("06_sampling.ipynb")
def test_lesson_06_student_copy_sliders_work_unsolved(open_notebook, lab_root):
    """The untouched student copy runs to the end, and its latent sliders work."""
    made = subprocess.run(
        [
            sys.executable,
            str(helpers.REPO / "tools" / "course.py"),
            "student",
            "--force",
            "--out",
            str(lab_root / "student"),
            str(NOTEBOOKS / "06_sampling.ipynb"),
        ],
        cwd=helpers.REPO,
        capture_output=True,
        text=True,
    )
    assert made.returncode == 0, made.stderr[-2000:]
    student = nbformat.read(lab_root / "student" / "06_sampling.ipynb", as_version=4)
    stubs = [c for c in student.cells if re.search(r"^\s*\.\.\.\s*$", c.source, re.M)]
    assert stubs, "the student copy has no unsolved stub"
    nb = open_notebook("student/06_sampling.ipynb")
    run_clean(nb)
    check_latent_explorer(nb, "student")
    nb.shot("student-page")


# Lesson 12's completion widget: sliders for a bed and a wardrobe, a plan, a gallery, a 3-D view.
COMPLETION_SLIDERS = ("bed x", "bed y", "bed turn", "wardrobe x", "wardrobe y", "wardrobe turn")
COMPLETION_BUTTONS = ("complete", "new seed")


def gallery_image(cell, k: int):
    """The k-th top-down picture of the completion widget (0: the plan of the partial room,
    1..K: the completions)."""
    return cell.locator(".grains-top-down-image").nth(k)


@needs("12_scene_completion.ipynb")
def test_lesson_12_completion_widget(open_notebook):
    """Placing the bed elsewhere and pressing "complete" changes the plan and the completions;
    the first completion is drawn in 3-D and a drag rotates it."""
    nb = open_notebook("12_scene_completion.ipynb")
    run_clean(nb)
    cell = nb.code_cell_with(".widget-label", re.compile(r"^\s*bed x\s*:?\s*$"))
    if not cell.count():
        nb.fail("no completion widget with a slider labelled 'bed x'")
    for name in COMPLETION_SLIDERS:
        if not nb.slider_handle(cell, name).count():
            nb.fail(f"the completion widget has no '{name}' slider")
    for name in COMPLETION_BUTTONS:
        if not cell.locator("button", has_text=name).count():
            nb.fail(f"the completion widget has no button '{name}'")
    if cell.locator(".grains-top-down-image").count() < 5:
        nb.fail("the completion widget shows no plan and gallery of four rooms")
    plan_before = check_drawn(nb, gallery_image(cell, 0), "plan-before")
    room_before = check_drawn(nb, gallery_image(cell, 1), "gallery-before")
    views = nb.views(cell)
    if not views:
        nb.fail("the completion widget shows no 3-D view")
    view_before = check_drawn(nb, views[0], "completion-view-before")
    # six steps of 5 cm: the bed moves 30 cm along y; the plan follows at once
    nb.nudge(nb.slider_handle(cell, "bed y"), presses=6)
    _, change = nb.wait_changed(
        lambda: gallery_image(cell, 0), plan_before, "plan-after", MIN_CHANGE
    )
    if change <= MIN_CHANGE:
        nb.fail(f"moving the bed did not change the plan (changed share {change:.4f})")
    cell.locator("button", has_text="complete").click()
    nb.wait_idle(120.0)
    _, change = nb.wait_changed(
        lambda: gallery_image(cell, 1), room_before, "gallery-after", MIN_CHANGE
    )
    if change <= MIN_CHANGE:
        nb.fail(f"placing the bed elsewhere did not change the completions ({change:.4f})")
    _, change = nb.wait_changed(
        lambda: first_view(nb, cell), view_before, "completion-view-after", MIN_CHANGE
    )
    if change <= MIN_CHANGE:
        nb.fail(f"the 3-D view did not follow the new completion ({change:.4f})")
    check_drag_rotates(nb, first_view(nb, cell), "completion")
    nb.shot("page")


# Lesson 13's sliders on both models: "pc1".."pc4", three buttons, two plans, two 3-D views.
BOTH_MODELS_BUTTONS = ("reset", "draw a code", "3-D views")


def plan_image(cell, k: int):
    """The k-th plan of lesson 13's widget (0: the paper's ROOT, 1: the occupancy one)."""
    return cell.locator(".grains-top-down-image").nth(k)


@needs("13_why_rooms_collide.ipynb")
def test_lesson_13_sliders_drive_both_models(open_notebook):
    """A pc1 move changes both models' plans; "draw a code" changes them again; "3-D views"
    shows two drawn views, and a drag rotates one."""
    nb = open_notebook("13_why_rooms_collide.ipynb")
    run_clean(nb)
    cell = nb.code_cell_with(".widget-label", re.compile(r"^\s*pc1\s*:?\s*$"))
    if not cell.count():
        nb.fail("no slider labelled 'pc1' in lesson 13")
    for i in range(2, 5):
        if not nb.slider_handle(cell, f"pc{i}").count():
            nb.fail(f"lesson 13's widget has no 'pc{i}' slider")
    for name in BOTH_MODELS_BUTTONS:
        if not cell.locator("button", has_text=name).count():
            nb.fail(f"lesson 13's widget has no button '{name}'")
    if cell.locator(".grains-top-down-image").count() != 2:
        nb.fail("lesson 13's widget does not show one plan per model")
    if nb.views(cell):
        nb.fail("the 3-D views are shown before their button is pressed")
    before = [check_drawn(nb, plan_image(cell, k), f"plan-{k}-before") for k in (0, 1)]
    nb.nudge(nb.slider_handle(cell, "pc1"), presses=4)
    for k in (0, 1):
        _, change = nb.wait_changed(
            lambda k=k: plan_image(cell, k), before[k], f"plan-{k}-after", MIN_CHANGE
        )
        if change <= MIN_CHANGE:
            nb.fail(f"moving pc1 did not change plan {k} (changed share {change:.4f})")
    moved = [check_drawn(nb, plan_image(cell, k), f"plan-{k}-moved") for k in (0, 1)]
    cell.locator("button", has_text="draw a code").click()
    nb.wait_idle()
    for k in (0, 1):
        _, change = nb.wait_changed(
            lambda k=k: plan_image(cell, k), moved[k], f"plan-{k}-drawn", MIN_CHANGE
        )
        if change <= MIN_CHANGE:
            nb.fail(f"'draw a code' did not change plan {k} (changed share {change:.4f})")
    cell.locator("button", has_text="3-D views").click()
    nb.wait_idle()
    views = nb.views(cell)
    if len(views) != 2:
        nb.fail(f"'3-D views' shows {len(views)} 3-D views, not one per model")
    for k, view in enumerate(views):
        check_drawn(nb, view, f"view-{k}")
    check_drag_rotates(nb, nb.views(cell)[1], "occupancy")
    nb.shot("page")


@pytest.mark.parametrize("name", other_interactive_lessons())
def test_other_interactive_lesson_runs_clean_and_draws(open_notebook, name):
    nb = open_notebook(name)
    run_clean(nb)
    for i, canvas in enumerate(nb.views()):
        check_drawn(nb, canvas, f"view-{i}")
    nb.shot("page")
