"""Fixtures for the browser tests: one JupyterLab server and one headless Chromium per session.

The lessons are copied into a temporary folder (the committed notebooks are never touched)
with the harness's scratch notebooks beside them; JupyterLab serves that folder on
127.0.0.1 with a random token, ``GRAINS_FAST=1`` and the EGL setting, and is stopped at the
end of the session whatever happens. Without ``/usr/bin/chromium`` (or Playwright) the tests
skip, except when ``CI`` is set: there they fail, so CI never passes by skipping.
"""

from __future__ import annotations

import os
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


@pytest.fixture(scope="session")
def lab_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab_notebooks")
    lessons = helpers.copy_notebooks(helpers.REPO / "notebooks", root)
    return root, lessons, scratch.write_scratch(root)


@pytest.fixture(scope="session")
def lab(playwright_api, lab_root, tmp_path_factory):
    root, _, _ = lab_root
    server = helpers.start_lab(root, tmp_path_factory.mktemp("lab_home"))
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
def open_notebook(browser, lab):
    """Open a notebook by name in a fresh browser page: returns a ``helpers.Notebook``."""
    opened = []

    def _open(name: str) -> helpers.Notebook:
        context = browser.new_context(viewport={"width": 1400, "height": 1000})
        opened.append((context, name))
        notebook = helpers.Notebook(context.new_page(), lab, name)
        try:
            notebook.open()
        except Exception as exc:
            notebook.fail(str(exc))
        return notebook

    yield _open
    for context, name in opened:
        context.close()
        lab.shutdown_kernels(name)
