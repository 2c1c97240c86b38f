"""Helpers for the browser tests: a JupyterLab server, driving a notebook, reading pixels.

The tests in ``tests/browser/test_lessons.py`` use them to check, in headless Chromium
against a real JupyterLab, that the lessons' 3-D views are drawn and their widgets react.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "test-artifacts" / "browser"
# The lessons under test; point GRAINS_BROWSER_NOTEBOOKS at another folder to test a copy.
NOTEBOOKS = Path(os.environ.get("GRAINS_BROWSER_NOTEBOOKS", REPO / "notebooks")).resolve()
CHROMIUM = Path(os.environ.get("GRAINS_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    # WebGL without a GPU: ANGLE on SwiftShader (software). Recent Chromium refuses the
    # software fallback unless it is asked for explicitly.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
]
# Console messages that mean a widget failed on the page.
WIDGET_ERROR = re.compile(r"widget|ipywidgets|jupyter-widgets|comm|model|anywidget", re.I)
# JupyterLab settings for the test server: every cell in the DOM, nothing fetched from outside.
LAB_SETTINGS = {
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings": '{"windowingMode": "none"}',
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings": (
        '{"fetchNews": "false", "checkForUpdates": false}'
    ),
}


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Lab:
    """A JupyterLab server on 127.0.0.1 serving ``root`` (start with :func:`start_lab`)."""

    root: Path
    port: int
    token: str
    process: subprocess.Popen
    log: Path
    env: dict = field(repr=False, default_factory=dict)

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def url(self, notebook: str) -> str:
        """The address that opens ``notebook`` in a fresh workspace."""
        return f"{self.base}/lab/tree/{notebook}?reset&token={self.token}"

    def log_tail(self, chars: int = 3000) -> str:
        return self.log.read_text(errors="replace")[-chars:] if self.log.exists() else ""

    def api(self, method: str, path: str):
        """Call the server's REST API; return the decoded JSON answer (None when empty)."""
        request = urllib.request.Request(
            f"{self.base}{path}", method=method, headers={"Authorization": f"token {self.token}"}
        )
        with urllib.request.urlopen(request, timeout=10) as answer:
            body = answer.read()
        return json.loads(body) if body else None

    def shutdown_kernels(self, path: str | None = None) -> None:
        """Shut down the sessions (and their kernels) of ``path``, or of every notebook."""
        try:
            for session in self.api("GET", "/api/sessions"):
                if path is None or session["path"] == path:
                    self.api("DELETE", f"/api/sessions/{session['id']}")
        except OSError:
            pass

    def stop(self, grace: float = 10.0) -> None:
        """Stop the server and every process it started (kernels included), always."""
        import psutil

        if self.process.poll() is not None:
            return
        self.shutdown_kernels()
        try:
            children = psutil.Process(self.process.pid).children(recursive=True)
        except psutil.Error:
            children = []
        try:
            os.killpg(self.process.pid, signal.SIGTERM)
            self.process.wait(timeout=grace)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
        if self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(timeout=grace)
        _, alive = psutil.wait_procs(children, timeout=grace)
        for child in alive:
            with contextlib.suppress(psutil.Error):
                child.kill()


def lab_environment(home: Path) -> dict:
    """The environment for the server and its kernels: fast lessons, headless VTK, no leaks."""
    env = dict(os.environ)
    bin_dir = str(Path(sys.executable).parent)
    env.update(
        GRAINS_FAST="1",
        VTK_DEFAULT_OPENGL_WINDOW="vtkEGLRenderWindow",
        PATH=bin_dir + os.pathsep + env.get("PATH", ""),
        JUPYTER_RUNTIME_DIR=str(home / "runtime"),
        JUPYTERLAB_SETTINGS_DIR=str(home / "settings"),
        JUPYTERLAB_WORKSPACES_DIR=str(home / "workspaces"),
        MPLBACKEND="module://matplotlib_inline.backend_inline",
        PYTHONUNBUFFERED="1",
    )
    env.pop("JUPYTER_TOKEN", None)
    return env


def start_lab(root: Path, home: Path, timeout: float = 90.0) -> Lab:
    """Start JupyterLab on a free port with a random token and wait until it answers."""
    for name, text in LAB_SETTINGS.items():
        target = home / "settings" / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text)
    port, token = free_port(), secrets.token_hex(16)
    log = home / "jupyterlab.log"
    cmd = [
        sys.executable,
        "-m",
        "jupyter",
        "lab",
        "--no-browser",
        "--ServerApp.ip=127.0.0.1",
        f"--ServerApp.port={port}",
        "--ServerApp.port_retries=0",
        f"--IdentityProvider.token={token}",
        "--allow-root",
        f"--ServerApp.root_dir={root}",
    ]
    env = lab_environment(home)
    with open(log, "wb") as out:
        process = subprocess.Popen(
            cmd, cwd=root, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    lab = Lab(root=root, port=port, token=token, process=process, log=log, env=env)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"JupyterLab exited with {process.returncode}:\n{lab.log_tail()}")
        try:
            with urllib.request.urlopen(f"{lab.base}/api/status?token={token}", timeout=2):
                return lab
        except OSError:
            time.sleep(0.5)
    lab.stop()
    raise RuntimeError(f"JupyterLab did not answer within {timeout:.0f} s:\n{lab.log_tail()}")


def copy_notebooks(src: Path, dst: Path) -> list[str]:
    """Copy the lesson notebooks ``NN_*.ipynb`` of ``src`` into ``dst``; return their names."""
    dst.mkdir(parents=True, exist_ok=True)
    names = []
    for path in sorted(src.glob("[0-9][0-9]_*.ipynb")):
        shutil.copy2(path, dst / path.name)
        names.append(path.name)
    return names


# ----- pictures ---------------------------------------------------------------------------


def image_array(png: bytes) -> np.ndarray:
    """A PNG as an (H, W, 3) uint8 array."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def picture_stats(png: bytes) -> dict:
    """How much is in a picture: pixel standard deviation, distinct colours, top colour share."""
    img = image_array(png)
    flat = img.reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    return {
        "size": f"{img.shape[1]}x{img.shape[0]}",
        "std": float(img.std()),
        "colours": int(len(colours)),
        "background_share": float(counts.max() / counts.sum()),
    }


def is_drawn(stats: dict, min_std: float = 8.0, min_colours: int = 16) -> bool:
    """True when a picture holds more than a blank background."""
    return (
        stats["std"] > min_std
        and stats["colours"] >= min_colours
        and stats["background_share"] < 0.98
    )


def picture_change(before: bytes, after: bytes, noise: int = 12) -> float:
    """The share of pixels that changed by more than ``noise`` (0..255) between two pictures."""
    a, b = image_array(before).astype(int), image_array(after).astype(int)
    if a.shape != b.shape:
        return 1.0
    return float((np.abs(a - b).max(axis=2) > noise).mean())


def save_artifact(name: str, data: bytes) -> Path:
    """Write a screenshot under test-artifacts/browser/ and return its path."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / name
    path.write_bytes(data)
    return path


# ----- driving a notebook -----------------------------------------------------------------

ERROR_TEXT = re.compile(r"Traceback \(most recent call last\)|^\w*(Error|Exception)\b[^\n]*:", re.M)

JS_CELL_STATE = """() => {
  const cells = Array.from(document.querySelectorAll('.jp-Notebook .jp-CodeCell'));
  return cells.map((cell) => {
    const prompt = cell.querySelector('.jp-InputPrompt');
    const editor = cell.querySelector('.jp-InputArea-editor');
    return {
      prompt: prompt ? prompt.textContent.trim() : '',
      empty: editor ? editor.textContent.trim() === '' : false,
    };
  });
}"""

JS_OUTPUT_ERRORS = """() => {
  const sel = '.jp-OutputArea-output[data-mime-type="application/vnd.jupyter.stderr"],'
    + ' .jp-RenderedText[data-mime-type*="error"]';
  const cells = Array.from(document.querySelectorAll('.jp-Notebook .jp-CodeCell'));
  const found = [];
  cells.forEach((cell, i) => {
    cell.querySelectorAll(sel).forEach((el) => found.push({cell: i + 1, text: el.innerText}));
  });
  return found;
}"""

# The text a cell's outputs show, without slider read-outs (they change with the slider).
JS_OUTPUT_TEXT = """(cell) => {
  const area = cell.querySelector('.jp-Cell-outputArea') || cell;
  const copy = area.cloneNode(true);
  copy.querySelectorAll('.widget-readout, .widget-label, iframe, style, script')
    .forEach((el) => el.remove());
  return copy.textContent;
}"""


class Notebook:
    """One lesson open in JupyterLab in a Playwright page; records console and screenshots."""

    def __init__(self, page, lab: Lab, name: str):
        self.page, self.lab, self.name = page, lab, name
        self.stem = Path(name).stem
        self.console: list[tuple[str, str]] = []
        self.shots: list[Path] = []
        self.started = time.monotonic()
        self.timings: list[tuple[str, float]] = []
        page.on("console", lambda m: self.console.append((m.type, m.text)))
        page.on("pageerror", lambda e: self.console.append(("pageerror", str(e))))

    def mark(self, step: str) -> None:
        """Note how long after opening the notebook ``step`` was done."""
        self.timings.append((step, time.monotonic() - self.started))

    def timing_line(self) -> str:
        return f"{self.name}: " + ", ".join(f"{step} {t:.1f}s" for step, t in self.timings)

    # -- opening and running
    def open(self, timeout: float = 90.0) -> None:
        """Open the notebook in a fresh workspace and wait for an idle kernel."""
        page = self.page
        page.goto(self.lab.url(self.name), wait_until="domcontentloaded")
        page.wait_for_selector(".jp-NotebookPanel .jp-Notebook", timeout=timeout * 1000)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.accept_dialog()
            if self.kernel_idle():
                self.mark("kernel ready")
                return
            time.sleep(0.5)
        raise AssertionError(f"{self.name}: the kernel did not become idle in {timeout:.0f} s")

    def accept_dialog(self) -> None:
        """Accept a dialog JupyterLab may put up (e.g. 'Select Kernel': the default)."""
        dialog = self.page.locator(".jp-Dialog")
        if dialog.count() and dialog.first.is_visible():
            self.page.locator(".jp-Dialog .jp-mod-accept").first.click()

    def kernel_idle(self) -> bool:
        """True when the toolbar says idle and the server says the kernel is idle."""
        status = self.page.get_attribute(".jp-Notebook-ExecutionIndicator", "data-status")
        if status != "idle":
            return False
        url = f"{self.lab.base}/api/sessions?token={self.lab.token}"
        try:
            with urllib.request.urlopen(url, timeout=5) as answer:
                sessions = json.load(answer)
        except OSError:
            return False
        states = [s["kernel"]["execution_state"] for s in sessions if s["path"] == self.name]
        return bool(states) and all(s == "idle" for s in states)

    def run_all(self, timeout: float = 300.0) -> list[dict]:
        """Run > Run All Cells, then wait until the kernel is idle and every cell has run."""
        page = self.page
        page.locator(".lm-MenuBar-itemLabel", has_text=re.compile(r"^Run$")).click()
        page.locator(".lm-Menu-item:visible .lm-Menu-itemLabel").filter(
            has_text=re.compile(r"^Run All Cells$")
        ).click()
        return self.wait_done(timeout)

    def wait_idle(self, timeout: float = 60.0) -> None:
        """Wait until the kernel has been idle for three polls in a row (callbacks done)."""
        deadline, calm = time.monotonic() + timeout, 0
        while time.monotonic() < deadline and calm < 3:
            time.sleep(0.3)
            calm = calm + 1 if self.kernel_idle() else 0

    def wait_done(self, timeout: float) -> list[dict]:
        """Wait until no cell is queued or running, the kernel is idle, twice in a row."""
        deadline, calm = time.monotonic() + timeout, 0
        cells: list[dict] = []
        while time.monotonic() < deadline:
            time.sleep(0.5)
            cells = self.page.evaluate(JS_CELL_STATE)
            busy = any(c["prompt"] == "[*]:" for c in cells)
            unrun = [c for c in cells if not c["empty"] and not re.match(r"\[\d+\]", c["prompt"])]
            if not busy and self.kernel_idle() and (not unrun or self.output_errors()):
                calm += 1
                if calm >= 3:
                    self.mark("all cells run")
                    return cells
            else:
                calm = 0
        prompts = [c["prompt"] for c in cells]
        raise AssertionError(
            f"{self.name}: cells still running after {timeout:.0f} s (prompts {prompts})"
        )

    # -- what went wrong
    def output_errors(self) -> list[str]:
        """Error outputs and tracebacks on stderr shown in the page, as 'cell N: text'."""
        found = self.page.evaluate(JS_OUTPUT_ERRORS)
        return [
            f"cell {f['cell']}: {f['text'][:1500]}" for f in found if ERROR_TEXT.search(f["text"])
        ]

    def unexecuted(self) -> list[int]:
        """Numbers (from 1) of non-empty code cells without an execution count."""
        cells = self.page.evaluate(JS_CELL_STATE)
        return [
            i
            for i, c in enumerate(cells, start=1)
            if not c["empty"] and not re.match(r"\[\d+\]", c["prompt"])
        ]

    def widget_console_errors(self) -> list[str]:
        """Console errors (and uncaught page errors) that mention widgets, comms or models."""
        return [
            f"{kind}: {text[:500]}"
            for kind, text in self.console
            if kind in ("error", "pageerror") and WIDGET_ERROR.search(text)
        ]

    # -- views and pictures
    def shot(self, tag: str, target=None) -> tuple[bytes, Path]:
        """Screenshot ``target`` (a locator; the full page when None) into the artefacts."""
        if target is None:
            png = self.page.screenshot(full_page=True)
        else:
            png = target.screenshot(animations="disabled")
        path = save_artifact(f"{self.stem}-{tag}.png", png)
        self.shots.append(path)
        return png, path

    def code_cell_with(self, selector: str, has_text=None):
        """The first code cell whose outputs hold ``selector`` (optionally with that text)."""
        inner = self.page.locator(selector)
        if has_text is not None:
            inner = inner.filter(has_text=has_text)
        return self.page.locator(".jp-Notebook .jp-CodeCell").filter(has=inner).first

    def views(self, scope=None) -> list:
        """Locators of the vtk.js canvases in the outputs (inside iframes), in page order."""
        scope = scope if scope is not None else self.page.locator(".jp-Notebook")
        frames = scope.locator(".jp-OutputArea-output iframe")
        found = []
        for i in range(frames.count()):
            canvas = frames.nth(i).content_frame.locator("canvas")
            try:
                canvas.first.wait_for(state="visible", timeout=15000)
            except Exception:  # (an iframe without a canvas: not a 3-D view)
                continue
            found.append(canvas.first)
        return found

    def drawing(self, cell):
        """What a cell draws: its first 3-D canvas, else its first picture (e.g. a PNG view)."""
        views = self.views(cell)
        if views:
            return views[0]
        images = cell.locator(".jp-OutputArea-output img")
        for i in range(images.count()):
            box = images.nth(i).bounding_box()
            if box and box["width"] >= 100 and box["height"] >= 100:
                return images.nth(i)
        return None

    def wait_drawn(self, canvas, tag: str, timeout: float = 30.0) -> tuple[bytes, dict]:
        """Screenshot ``canvas`` until it holds a picture; return the last one and its stats."""
        deadline = time.monotonic() + timeout
        while True:
            canvas.scroll_into_view_if_needed()
            png = canvas.screenshot(animations="disabled")
            stats = picture_stats(png)
            if is_drawn(stats) or time.monotonic() > deadline:
                break
            time.sleep(1.0)
        path = save_artifact(f"{self.stem}-{tag}.png", png)
        self.shots.append(path)
        self.mark(f"{tag} drawn")
        return png, stats

    def wait_changed(self, canvas, before: bytes, tag: str, min_change: float, timeout=30.0):
        """Screenshot ``canvas`` until it differs from ``before``; return (png, changed share).

        ``canvas`` may be a function returning the locator, for views whose iframe is
        replaced when they update.
        """
        deadline = time.monotonic() + timeout
        while True:
            time.sleep(1.0)
            target = canvas() if callable(canvas) else canvas
            png = target.screenshot(animations="disabled")
            change = picture_change(before, png)
            if (change > min_change and is_drawn(picture_stats(png))) or (
                time.monotonic() > deadline
            ):
                break
        path = save_artifact(f"{self.stem}-{tag}.png", png)
        self.shots.append(path)
        self.mark(f"{tag} changed")
        return png, change

    def output_text(self, cell) -> str:
        """The text of a cell's outputs, slider read-outs and labels left out."""
        return cell.evaluate(JS_OUTPUT_TEXT)

    def slider_handle(self, cell, description: str | None = None):
        """The handle of the slider labelled ``description`` (the first slider when None)."""
        sliders = cell.locator(".widget-slider")
        if description is not None:
            label = re.compile(rf"^\s*{re.escape(description)}\s*:?\s*$")
            sliders = sliders.filter(has=self.page.locator(".widget-label", has_text=label))
        return sliders.first.locator(".noUi-handle").first

    def nudge(self, handle, presses: int = 5, key: str = "ArrowRight") -> None:
        """Move a slider with the keyboard: focus its handle, press ``key`` a few times."""
        handle.scroll_into_view_if_needed()
        handle.focus()
        for _ in range(presses):
            handle.press(key)
            time.sleep(0.05)
        self.wait_idle()

    def drag(self, canvas, dx: float = 120, dy: float = 40) -> None:
        """Drag with the left mouse button across the middle of ``canvas``.

        ``hover`` first scrolls the canvas into view and waits until it is what the pointer
        hits, so the drag lands on the 3-D view even while the page is still moving.
        """
        canvas.hover()
        box = canvas.bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        mouse = self.page.mouse
        mouse.move(x, y)
        mouse.down()
        mouse.move(x + dx, y + dy, steps=12)
        mouse.up()

    def fail(self, message: str) -> None:
        """Save a full-page screenshot and fail, naming every screenshot kept."""
        try:
            self.shot("FAILED-page")
        except Exception as exc:  # (the page may be gone; still report the rest)
            message += f"\n(no full-page screenshot: {exc})"
        names = "\n  ".join(str(p) for p in self.shots)
        raise AssertionError(
            f"{self.name}: {message}\nscreenshots:\n  {names}\ntimes: {self.timing_line()}"
        )
