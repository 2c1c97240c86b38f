"""Fixtures for the browser tests: one JupyterLab server and one headless Chromium per session.

The lessons are copied into a temporary folder (the committed notebooks are never touched)
with the harness's scratch notebooks beside them; JupyterLab serves that folder on
127.0.0.1 with a random token, ``GRAINS_FAST=1`` and the EGL setting, and is stopped at the
end of the session whatever happens. Without ``/usr/bin/chromium`` (or Playwright) the tests
skip, except when ``CI`` is set: there they fail, so CI never passes by skipping.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from . import helpers, scratch

HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config, items):
    for item in items:
        if Path(str(item.fspath)).resolve().parent == HERE:
            item.add_marker(pytest.mark.browser)


def _unavailable(reason: str):
    if os.environ.get("CI"):
        pytest.fail(f"browser tests cannot run in CI: {reason}", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="session")
def playwright_api():
    if not helpers.CHROMIUM.exists():
        _unavailable(f"{helpers.CHROMIUM} is absent (apt-get install -y chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("playwright is not installed (pip install -e '.[dev]')")
    with sync_playwright() as api:
        yield api


@pytest.fixture(scope="session")
def browser(playwright_api):
    chromium = playwright_api.chromium.launch(
        executable_path=str(helpers.CHROMIUM), args=helpers.CHROMIUM_ARGS, headless=True
    )
    yield chromium
    chromium.close()


def _has_scene_view() -> bool:
    try:
        from grains_lite.viz import render
    except ImportError:
        return False
    return hasattr(render, "SceneView")


@pytest.fixture(scope="session")
def lab_root(tmp_path_factory):
    """The served folder: copies of the lessons and the harness's scratch notebook."""
    root = tmp_path_factory.mktemp("lab_notebooks")
    helpers.copy_notebooks(helpers.NOTEBOOKS, root)
    scratch.write_scratch(root, with_render=_has_scene_view())
    return root


@pytest.fixture(scope="session")
def lab(playwright_api, lab_root, tmp_path_factory):
    helpers.ARTIFACTS.mkdir(parents=True, exist_ok=True)
    (helpers.ARTIFACTS / "timings.txt").write_text("")
    started = time.monotonic()
    server = helpers.start_lab(lab_root, tmp_path_factory.mktemp("lab_home"))
    _log_time(f"JupyterLab answered after {time.monotonic() - started:.1f}s")
    try:
        yield server
    finally:
        server.stop()


def _log_time(line: str) -> None:
    with open(helpers.ARTIFACTS / "timings.txt", "a") as log:
        log.write(line + "\n")


class Opener:
    """Opens notebooks in fresh browser contexts; closes them and their kernels at the end."""

    def __init__(self, browser, lab: helpers.Lab):
        self.browser, self.lab, self.opened = browser, lab, []

    def __call__(self, name: str) -> helpers.Notebook:
        context = self.browser.new_context(viewport={"width": 1400, "height": 1000})
        notebook = helpers.Notebook(context.new_page(), self.lab, name)
        self.opened.append((context, notebook))
        try:
            notebook.open()
        except Exception as exc:
            notebook.fail(str(exc))
        return notebook

    def close(self) -> None:
        for context, notebook in self.opened:
            context.close()
            self.lab.shutdown_kernels(notebook.name)
            _log_time(notebook.timing_line())


@pytest.fixture
def open_notebook(browser, lab):
    """Open a notebook by name in a fresh browser page: returns a ``helpers.Notebook``."""
    opener = Opener(browser, lab)
    yield opener
    opener.close()


@pytest.fixture(scope="module")
def harness(browser, lab):
    """The scratch notebook, opened and run once for all the harness tests of a module."""
    opener = Opener(browser, lab)
    notebook = opener(scratch.NAME)
    notebook.run_all(300.0)
    yield notebook
    opener.close()
