"""Pictures of scenes: top-down matplotlib plots, pyvista 3-D views, and widgets for notebooks.

Taught in ``notebooks/00_welcome.ipynb`` (a first 3-D room) and used by every later lesson.

Which view to use where:

- :func:`plot_top_down` / :func:`plot_gallery` (matplotlib): the quickest and clearest picture
  of a layout (positions, fronts, labels). Use it for data statistics and debugging.
- :func:`show_scene`: the 3-D room with the current pyvista jupyter backend. Lessons use the
  ``html`` backend (a self-contained vtk.js page, rotatable with the mouse, needs no server,
  works in JupyterLab, in exported notebooks and in CI); ``static`` gives a PNG (what
  GitHub shows); ``trame``/``client`` need a running trame server and are not used here.
- :class:`SceneView` (ipywidgets): an interactive vtk.js view for *widget callbacks*. Its
  :meth:`SceneView.update` swaps the page inside an ``<iframe srcdoc=...>`` and never calls
  ``plotter.show()`` (showing a pyvista plot again from a callback with the html backend falls
  back to a desktop window, and the view vanishes from the page). Each update ships about
  1 MB (the vtk.js runtime plus the meshes), so use it when the user changes the scene now
  and then (a button, a chosen sample).
- :class:`SceneImage` (ipywidgets): a PNG from :func:`render_png` in an ``ipywidgets.Image``;
  an update takes a few tenths of a second and ships ~50 kB. Use it for sliders and
  anything that updates continuously.
- :class:`TopDownImage` (ipywidgets): the :func:`plot_top_down` plan as a PNG in an
  ``ipywidgets.Image``, drawn on its own Agg figure (no pyplot state, nothing shown by the
  inline backend); an update takes about a tenth of a second. Pair it with a
  :class:`SceneImage` for sliders.
- :func:`render_png`: off-screen screenshots (files, tests, ``grains-lite render``).

The 3-D view shows the floor and the walls as a cutaway ("dollhouse"): the two walls between
the camera and the room are cut down to a low kerb, the two far walls stand at full height.
The default camera looks from the -x, -y corner, about 40 degrees from above.
"""

from __future__ import annotations

import html as _html
import io
import math
import os
from collections.abc import Iterable, Sequence

import numpy as np

from grains_lite.atomic import atomic_write
from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.labels import FLOOR, WALL
from grains_lite.viz.meshes import (
    CATEGORY_COLORS,
    DEFAULT_COLOR,
    category_color,
    node_name,
    placed_arrays,
)

# Direction from the room centre towards the camera (x, y, z), before normalising.
VIEW_DIRECTION = (-0.75, -1.0, 1.1)
KERB_HEIGHT = 0.12  # height of the cut-down walls nearest the camera (m)
BACKGROUND = "white"


def _pv():
    """Import pyvista with headless rendering (EGL) when no display is there."""
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    return pv


def _hex(category: str) -> str:
    return CATEGORY_COLORS.get(category, DEFAULT_COLOR)


# ---------------------------------------------------------------------------------------------
# Top-down plots (matplotlib)
# ---------------------------------------------------------------------------------------------


def plot_top_down(
    scene: Scene,
    ax=None,
    highlight: Iterable[int] | None = None,
    labels: bool = True,
    legend: bool = True,
):
    """Top view: one polygon patch per object (``gid`` = its node name), front arrows, labels.

    ``highlight`` lists object indices (into ``scene.objects``) drawn with a thick outline.
    Objects are drawn lowest top first, so a lamp on a stand shows above the stand.
    Returns the axes.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Polygon

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    marked = set(highlight or ())
    order = sorted(
        range(len(scene.objects)),
        key=lambda i: (
            scene.objects[i].category != FLOOR,
            scene.objects[i].category != WALL,
            scene.objects[i].top,
        ),
    )
    for i in order:
        box = scene.objects[i]
        color = _hex(box.category)
        is_room = box.category in (FLOOR, WALL)
        poly = Polygon(
            box.corners2d(),
            closed=True,
            facecolor=color,
            edgecolor="red" if i in marked else ("#555555" if box.category == WALL else "black"),
            linewidth=3.0 if i in marked else (0.5 if is_room else 0.8),
            alpha=1.0 if is_room else 0.85,
            zorder=0 if box.category == FLOOR else 1 + box.top,
            gid=node_name(i, box),
        )
        ax.add_patch(poly)
        if is_room:
            continue
        cx, cy = box.center[:2]
        f = box.front * box.size[0] / 2
        ax.annotate(
            "",
            xy=(cx + f[0], cy + f[1]),
            xytext=(cx, cy),
            arrowprops=dict(arrowstyle="->", color="black", lw=1.0),
            zorder=20,
        )
        if labels:
            ax.text(
                cx, cy, box.category.replace("_", " "), fontsize=7, ha="center", va="center",
                zorder=21, bbox=dict(boxstyle="round,pad=0.15", fc="white", alpha=0.6, lw=0),
            )  # fmt: skip
    if legend:
        cats = list(dict.fromkeys(b.category for b in scene.furniture))
        handles = [Patch(facecolor=_hex(c), edgecolor="black", label=c) for c in cats]
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    corners = np.concatenate([b.corners2d() for b in scene.objects])
    lo, hi = corners.min(axis=0) - 0.1, corners.max(axis=0) + 0.1
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_title(scene.id, fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return ax


def plot_gallery(scenes: Sequence[Scene], ncols: int = 4, size: float = 3.5):
    """Top views of several scenes in a grid (labels and legends off). Returns the figure."""
    import matplotlib.pyplot as plt

    n = len(scenes)
    nrows = max(1, math.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(size * ncols, size * nrows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    for ax, scene in zip(axes.flat, scenes, strict=False):
        plot_top_down(scene, ax=ax, labels=False, legend=False)
        ax.set_xlabel("")
        ax.set_ylabel("")
    cats = list(dict.fromkeys(b.category for s in scenes for b in s.furniture))
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=_hex(c), edgecolor="black", label=c) for c in cats]
    fig.legend(handles=handles, loc="lower center", ncol=min(6, max(1, len(cats))), fontsize=8)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


# ---------------------------------------------------------------------------------------------
# 3-D views (pyvista)
# ---------------------------------------------------------------------------------------------


def _polydata_arrays(vertices: np.ndarray, faces: np.ndarray):
    """Triangles as pyvista PolyData."""
    pv = _pv()
    cells = np.hstack([np.full((len(faces), 1), 3), faces]).ravel()
    return pv.PolyData(np.asarray(vertices, dtype=float), cells)


def _box_polydata(box: Box):
    """The placed mesh of one box as PolyData."""
    v, f, _ = placed_arrays(box)
    return _polydata_arrays(v, f)


def _camera_direction(azimuth: float = 0.0) -> np.ndarray:
    """Unit vector from the room towards the camera, turned by ``azimuth`` degrees about z."""
    a = math.radians(azimuth)
    x, y, z = VIEW_DIRECTION
    d = np.array([x * math.cos(a) - y * math.sin(a), x * math.sin(a) + y * math.cos(a), z])
    return d / np.linalg.norm(d)


AZIMUTHS = (0.0, 90.0, 180.0, 270.0)


def best_azimuth(scene: Scene) -> float:
    """The camera corner (one of :data:`AZIMUTHS`) where the least tall furniture stands
    between the camera and the room: objects on the camera's side of the room count with
    their height squared times their width."""
    furniture = scene.furniture
    if not furniture:
        return 0.0
    centre = np.array(scene.floor.center[:2])
    half = np.array(scene.floor.size[:2]) / 2
    scores = []
    for az in AZIMUTHS:
        d = _camera_direction(az)[:2]
        score = 0.0
        for b in furniture:
            near = float(np.dot((np.array(b.center[:2]) - centre) / half, d / np.abs(d).sum()))
            if near > 0.3:
                score += b.size[2] ** 2 * max(b.size[0], b.size[1])
        scores.append(score)
    return AZIMUTHS[int(np.argmin(scores))]


def _near_camera(wall: Box, direction: np.ndarray) -> bool:
    """A wall stands between the camera and the room when its front faces away from it."""
    return float(np.dot(wall.front, direction[:2])) < 0


def _cut_wall(wall: Box, height: float) -> Box:
    return Box(wall.category, (*wall.center[:2], height / 2), (*wall.size[:2], height), wall.yaw)


def _furniture_by_color(boxes: Iterable[Box]):
    """The placed meshes of ``boxes`` as one PolyData per face colour (few actors, fast)."""
    verts, faces, colors, offset = [], [], [], 0
    for box in boxes:
        v, f, c = placed_arrays(box)
        verts.append(v)
        faces.append(f + offset)
        colors.append(c)
        offset += len(v)
    if not verts:
        return []
    verts, faces, colors = np.concatenate(verts), np.concatenate(faces), np.concatenate(colors)
    key = (
        (colors[:, 0].astype(np.int64) << 16) | (colors[:, 1].astype(np.int64) << 8) | colors[:, 2]
    )
    out = []
    for k in np.unique(key):
        sub = faces[key == k]
        used, local = np.unique(sub, return_inverse=True)
        rgb = (int(k) >> 16 & 255, int(k) >> 8 & 255, int(k) & 255)
        out.append((_polydata_arrays(verts[used], local.reshape(-1, 3)), rgb))
    return out


def scene_plotter(
    scene: Scene,
    plotter=None,
    walls: str = "cutaway",
    window_size: tuple[int, int] = (800, 600),
    highlight: Iterable[int] | None = None,
    title: str | None = None,
    zoom: float = 1.0,
    azimuth: float | str = 0.0,
):
    """A pyvista plotter showing ``scene`` with the procedural meshes of :mod:`grains_lite.viz.meshes`.

    ``walls``: ``"cutaway"`` (walls nearest the camera cut to a low kerb, the default),
    ``"transparent"`` (those walls at 25% opacity), ``"full"`` or ``"none"``.
    ``highlight`` lists object indices outlined in red. With ``plotter`` given, the scene is
    added to its current subplot. The camera looks at the room from above its -x, -y corner;
    ``zoom`` > 1 moves it closer than the fit of the whole room; ``azimuth`` (degrees) turns
    the camera about the vertical axis (90 looks from the +x, -y corner), and the cutaway
    follows it; ``"auto"`` picks the corner with the clearest view (:func:`best_azimuth`;
    keep a fixed azimuth when views of several scenes are compared).
    """
    pv = _pv()
    if walls not in ("cutaway", "transparent", "full", "none"):
        raise ValueError(f"walls must be cutaway, transparent, full or none, got {walls!r}")
    if plotter is None:
        off = bool(pv.OFF_SCREEN) or not os.environ.get("DISPLAY")
        plotter = pv.Plotter(off_screen=off, window_size=list(window_size))
    plotter.set_background(BACKGROUND)
    if azimuth == "auto":
        azimuth = best_azimuth(scene)
    direction = _camera_direction(float(azimuth))
    # render=False: a plotter that has drawn before would otherwise redraw after every actor
    look = dict(ambient=0.3, diffuse=0.75, specular=0.05, smooth_shading=False, render=False)

    floor = [b for b in scene.objects if b.category == FLOOR]
    for b in floor:
        plotter.add_mesh(_box_polydata(b), color=_hex(FLOOR), **look)
    for b in scene.objects:
        if b.category != WALL or walls == "none":
            continue
        near = _near_camera(b, direction)
        if near and walls == "cutaway":
            b = _cut_wall(b, KERB_HEIGHT)
        opacity = 0.25 if near and walls == "transparent" else 1.0
        wall_look = {**look, "ambient": 0.55, "diffuse": 0.55}  # walls are seen at an angle
        plotter.add_mesh(_box_polydata(b), color=_hex(WALL), opacity=opacity, **wall_look)
    for poly, rgb in _furniture_by_color(scene.furniture):
        plotter.add_mesh(poly, color=[c / 255 for c in rgb], **look)
    for i in highlight or ():
        box = scene.objects[i]
        outline = _box_polydata(Box(FLOOR, box.center, box.size, box.yaw))
        plotter.add_mesh(outline.extract_feature_edges(), color="red", line_width=3, render=False)
    if title:
        plotter.add_text(title, font_size=9, color="black", render=False)

    lo = np.min([c for b in scene.objects for c in b.corners2d()], axis=0)
    hi = np.max([c for b in scene.objects for c in b.corners2d()], axis=0)
    focal = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.5])
    dist = 1.6 * float(np.linalg.norm(hi - lo)) + 1.0
    plotter.camera_position = [tuple(focal + dist * direction), tuple(focal), (0, 0, 1)]
    plotter.reset_camera(render=False)  # keeps the direction, fits everything in view
    plotter.camera.zoom(zoom)
    plotter.reset_camera_clipping_range()
    return plotter


def show_scene(scene: Scene, backend: str | None = None, **kwargs):
    """Show ``scene`` in 3-D with pyvista's jupyter backend (``backend`` overrides the current
    one: ``"html"`` interactive vtk.js, ``"static"`` a PNG). Returns what ``show`` returns."""
    plotter = scene_plotter(scene, **kwargs)
    return plotter.show(jupyter_backend=backend)


_SHARED: dict[tuple[int, int], object] = {}


def _shared_plotter(size: tuple[int, int]):
    """One kept off-screen plotter per picture size: starting an EGL context costs more than
    drawing a room, so :func:`render_png` reuses it (after clearing its actors)."""
    pv = _pv()
    if size not in _SHARED:
        _SHARED[size] = pv.Plotter(off_screen=True, window_size=list(size))
    return _SHARED[size]


def render_png(
    scene: Scene, path: str | os.PathLike | None = None, size: tuple[int, int] = (800, 600), **kw
) -> np.ndarray:
    """An off-screen screenshot of the 3-D view, (H, W, 3) uint8; written atomically to
    ``path`` (PNG) when given."""
    plotter = _shared_plotter(tuple(size))
    plotter.clear_actors()
    scene_plotter(scene, plotter=plotter, **kw)
    img = plotter.screenshot(return_img=True)
    if path is not None:
        save_png(img, path)
    return img


def save_png(img: np.ndarray, path: str | os.PathLike) -> None:
    """Write an image array as a PNG, atomically."""
    from PIL import Image

    atomic_write(path, lambda tmp: Image.fromarray(img).save(tmp, format="PNG"))


def png_bytes(img: np.ndarray) -> bytes:
    """An image array as PNG bytes."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return buf.getvalue()


def gallery_3d(
    scenes: Sequence[Scene],
    ncols: int = 3,
    size: tuple[int, int] = (320, 260),
    titles: bool = True,
    **kw,
):
    """A plotter with one subplot per scene (``size`` is each subplot's size in pixels).

    Show it with ``.show()`` (any backend) or take ``.screenshot()``.
    """
    pv = _pv()
    n = len(scenes)
    nrows = max(1, math.ceil(n / ncols))
    cols = min(ncols, max(n, 1))
    off = bool(pv.OFF_SCREEN) or not os.environ.get("DISPLAY")
    plotter = pv.Plotter(
        shape=(nrows, cols), window_size=[size[0] * cols, size[1] * nrows], off_screen=off
    )
    for k, scene in enumerate(scenes):
        plotter.subplot(k // cols, k % cols)
        scene_plotter(scene, plotter=plotter, title=scene.id if titles else None, **kw)
    return plotter


# ---------------------------------------------------------------------------------------------
# Widgets
# ---------------------------------------------------------------------------------------------


def scene_html(scene: Scene, **kw) -> str:
    """A self-contained interactive vtk.js page (HTML text) of the 3-D view."""
    pv = _pv()
    plotter = pv.Plotter(off_screen=True)
    scene_plotter(scene, plotter=plotter, **kw)
    component = getattr(plotter, "trame", None)
    buf = component.export_html(None) if component is not None else plotter.export_html(None)
    plotter.close()
    return buf.getvalue()


VIEW_CLASS = "grains-scene-view"  # CSS class of SceneView widgets and their iframes


def iframe_html(page: str, height: int = 450, scene_id: str = "") -> str:
    """``page`` inside an ``<iframe srcdoc=...>`` (escaped), full width, ``height`` pixels."""
    return (
        f'<iframe class="{VIEW_CLASS}" data-scene-id="{_html.escape(scene_id, quote=True)}" '
        f'srcdoc="{_html.escape(page, quote=True)}" '
        f'style="width:100%;height:{int(height)}px;border:0;display:block"></iframe>'
    )


def _widgets():
    import ipywidgets

    return ipywidgets


class SceneView:
    """An interactive 3-D view for notebooks and widget callbacks (vtk.js in an iframe).

    ``view = SceneView(scene)``; display ``view`` (in a container such as ``VBox`` put
    ``view.widget``); later ``view.update(other_scene)`` replaces the picture in place. Nothing is ever shown with
    ``plotter.show()``: the plotter is built off-screen, exported to HTML and closed.
    The widget is an ``ipywidgets.HTML`` with the CSS class ``grains-scene-view``; inside it
    an iframe of the same class holds the vtk.js ``<canvas>``.
    """

    def __init__(self, scene: Scene | None = None, height: int = 450, **plot_kw):
        w = _widgets()
        self.height = height
        self.plot_kw = plot_kw
        self.scene: Scene | None = None
        self.widget = w.HTML(layout=w.Layout(width="100%", min_height=f"{height}px"))
        self.widget.add_class(VIEW_CLASS)
        if scene is not None:
            self.update(scene)

    def update(self, scene: Scene) -> None:
        """Replace the view with ``scene`` (safe inside ipywidgets callbacks)."""
        self.scene = scene
        page = scene_html(scene, **self.plot_kw)
        self.widget.value = iframe_html(page, self.height, scene.id)

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)


class _PngView:
    """A picture of one scene in an ``ipywidgets.Image`` (a PNG), swapped by :meth:`update`."""

    css_class = ""

    def __init__(self, scene: Scene | None, size: tuple[int, int], plot_kw: dict):
        w = _widgets()
        self.size = size
        self.plot_kw = plot_kw
        self.scene: Scene | None = None
        self.widget = w.Image(format="png", width=size[0], height=size[1])
        self.widget.add_class(self.css_class)
        if scene is not None:
            self.update(scene)

    def png(self, scene: Scene) -> bytes:
        raise NotImplementedError

    def update(self, scene: Scene) -> None:
        """Replace the picture with ``scene``'s."""
        self.scene = scene
        self.widget.value = self.png(scene)

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)


class SceneImage(_PngView):
    """A static 3-D picture for fast updates (an ``ipywidgets.Image`` holding a PNG).

    Reuses one off-screen plotter, so an update costs one render (a few tenths of a second).
    Display ``image`` (in a container put ``image.widget``); ``image.update(scene)``.
    """

    css_class = "grains-scene-image"

    def __init__(self, scene: Scene | None = None, size: tuple[int, int] = (640, 480), **plot_kw):
        self._plotter = None
        super().__init__(scene, size, plot_kw)

    def render(self, scene: Scene) -> np.ndarray:
        """Render ``scene`` with the kept plotter and return the image."""
        pv = _pv()
        if self._plotter is None:
            self._plotter = pv.Plotter(off_screen=True, window_size=list(self.size))
        self._plotter.clear_actors()  # (the kept plotter keeps its EGL context: fast)
        scene_plotter(scene, plotter=self._plotter, **self.plot_kw)
        return self._plotter.screenshot(return_img=True)

    def png(self, scene: Scene) -> bytes:
        return png_bytes(self.render(scene))

    def close(self) -> None:
        if self._plotter is not None:
            self._plotter.close()
            self._plotter = None


def top_down_png(scene: Scene, size: tuple[int, int] = (420, 380), dpi: int = 100, **plot_kw):
    """The :func:`plot_top_down` plan of ``scene`` as PNG bytes, ``size`` pixels, drawn on its own
    Agg figure (safe in widget callbacks: pyplot and the inline backend never see it)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    plot_top_down(scene, ax=ax, **plot_kw)
    ax.set_title(scene.id, fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


class TopDownImage(_PngView):
    """The top-down plan of a scene in an ``ipywidgets.Image``, for fast updates.

    ``plan = TopDownImage(scene)``; display ``plan`` (in a container ``plan.widget``);
    ``plan.update(other)`` swaps the PNG (:func:`top_down_png`; keyword arguments go to
    :func:`plot_top_down`, e.g. ``legend=False``).
    """

    css_class = "grains-top-down-image"

    def __init__(self, scene: Scene | None = None, size: tuple[int, int] = (420, 380), **plot_kw):
        super().__init__(scene, size, plot_kw)

    def png(self, scene: Scene) -> bytes:
        return top_down_png(scene, self.size, **self.plot_kw)


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------


def render_top_down_png(scene: Scene, path: str | os.PathLike, dpi: int = 120) -> None:
    """The top-down plot of ``scene`` written atomically as a PNG."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 6))
    plot_top_down(scene, ax=ax)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))
    plt.close(fig)


__all__ = [
    "plot_top_down",
    "plot_gallery",
    "scene_plotter",
    "show_scene",
    "render_png",
    "gallery_3d",
    "scene_html",
    "iframe_html",
    "SceneView",
    "SceneImage",
    "category_color",
]
