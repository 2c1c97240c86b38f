"""Pictures: top-down plots, off-screen 3-D renders, the widgets and ``grains-lite render``."""

from __future__ import annotations

import html
import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from render_scenes import HAND, bedroom, room, scenes  # noqa: E402

from grains_lite.cli import main  # noqa: E402
from grains_lite.scenes.format import save_scenes  # noqa: E402
from grains_lite.viz import render as R  # noqa: E402
from grains_lite.viz.meshes import node_name  # noqa: E402

SIZE = (320, 240)


def distinct_colours(img: np.ndarray) -> int:
    return len(np.unique(img.reshape(-1, img.shape[-1])[:, :3], axis=0))


def assert_not_blank(img: np.ndarray, min_std: float = 15.0, min_colours: int = 20) -> None:
    assert img.ndim == 3 and img.shape[2] in (3, 4)
    assert img.std() > min_std, f"image looks blank (std {img.std():.1f})"
    assert distinct_colours(img) >= min_colours


def png_array(path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"))


# --- top-down ----------------------------------------------------------------------------------


@pytest.mark.parametrize("room_type", list(HAND))
def test_top_down_has_one_patch_per_object(room_type):
    scene = scenes(room_type, 1, seed=2)[0]
    ax = R.plot_top_down(scene, highlight=[5])
    gids = [p.get_gid() for p in ax.patches]
    assert sorted(gids) == sorted(node_name(i, b) for i, b in enumerate(scene.objects))
    marked = [p for p in ax.patches if p.get_gid() == node_name(5, scene.objects[5])]
    assert marked[0].get_linewidth() > 2
    legend = ax.get_legend()
    assert len(legend.get_texts()) == len({b.category for b in scene.furniture})
    assert ax.get_aspect() == 1.0
    plt.close(ax.figure)


def test_top_down_picture_is_not_blank():
    ax = R.plot_top_down(bedroom())
    fig = ax.figure
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())
    assert_not_blank(img)
    plt.close(fig)


def test_gallery_draws_every_scene():
    rooms = [HAND[r]() for r in HAND]
    fig = R.plot_gallery(rooms, ncols=3)
    drawn = [ax for ax in fig.axes if ax.patches]
    assert len(drawn) == len(rooms)
    assert [len(ax.patches) for ax in drawn] == [len(s.objects) for s in rooms]
    plt.close(fig)


# --- 3-D ---------------------------------------------------------------------------------------


def test_render_png_is_not_blank_and_shows_the_furniture(tmp_path):
    scene = bedroom()
    img = R.render_png(scene, tmp_path / "room.png", size=SIZE)
    assert img.shape[:2] == (SIZE[1], SIZE[0])
    assert_not_blank(img)
    assert np.array_equal(png_array(tmp_path / "room.png"), img[..., :3])
    empty = R.render_png(room("bedroom", "empty", 4.0, 3.6, []), size=SIZE)
    changed = np.abs(img.astype(int) - empty.astype(int)).sum(axis=-1) > 30
    assert changed.mean() > 0.02, "the furniture does not show"
    assert distinct_colours(img) > distinct_colours(empty)


def test_repeated_renders_do_not_leak_into_each_other():
    a, b = HAND["kitchen"](), HAND["office"]()
    first = R.render_png(a, size=SIZE)
    other = R.render_png(b, size=SIZE, title="office")
    again = R.render_png(a, size=SIZE)
    assert np.abs(first.astype(int) - other.astype(int)).mean() > 2
    assert np.abs(first.astype(int) - again.astype(int)).max() <= 1


def test_cutaway_walls_differ_from_full_walls():
    scene = HAND["living_room"]()
    cut = R.render_png(scene, size=SIZE)
    full = R.render_png(scene, size=SIZE, walls="full")
    assert np.abs(cut.astype(int) - full.astype(int)).mean() > 5
    turned = R.render_png(scene, size=SIZE, azimuth=180)
    assert_not_blank(turned)
    assert np.abs(cut.astype(int) - turned.astype(int)).mean() > 5
    with pytest.raises(ValueError, match="walls"):
        R.render_png(scene, size=SIZE, walls="glass")


def test_auto_azimuth_looks_past_tall_furniture():
    from grains_lite.scenes.format import Box

    wardrobe = Box("wardrobe_cabinet", (-1.74, 0.0, 1.06), (0.52, 1.4, 2.12), 0.0)
    scene = room("bedroom", "one_wardrobe", 4.0, 3.6, [wardrobe])
    best = R.best_azimuth(scene)
    assert best in (90.0, 180.0)  # the cameras on the +x side look at its doors
    auto = R.render_png(scene, size=SIZE, azimuth="auto")
    assert np.array_equal(auto, R.render_png(scene, size=SIZE, azimuth=best))
    assert R.best_azimuth(room("bedroom", "empty", 4.0, 3.6, [])) == 0.0


def test_gallery_3d_draws_each_subplot():
    rooms = [HAND[r]() for r in ("bedroom", "office")]
    plotter = R.gallery_3d(rooms, ncols=2, size=(200, 160), titles=False)
    img = plotter.screenshot(return_img=True)
    plotter.close()
    assert img.shape[:2] == (160, 400)
    for half in (img[:, :200], img[:, 200:]):
        assert_not_blank(half)


# --- widgets -----------------------------------------------------------------------------------


def test_scene_view_updates_without_show(monkeypatch):
    import pyvista as pv

    def no_show(*args, **kwargs):
        raise AssertionError("SceneView must never call plotter.show()")

    monkeypatch.setattr(pv.Plotter, "show", no_show)
    a, b = HAND["bedroom"](), HAND["office"]()
    view = R.SceneView(a, height=300)
    first = view.widget.value
    assert first.startswith("<iframe") and 'class="grains-scene-view"' in first
    assert f'data-scene-id="{a.id}"' in first and "height:300px" in first
    page = html.unescape(re.search(r'srcdoc="([^"]*)"', first).group(1))
    assert "<html" in page.lower() and "vtk" in page.lower()
    view.update(b)
    assert view.widget.value != first and f'data-scene-id="{b.id}"' in view.widget.value
    assert len(view.widget.value) < 4_000_000  # the page per update stays modest
    assert "grains-scene-view" in view.widget._dom_classes


def test_scene_image_updates_with_a_png():
    view = R.SceneImage(HAND["kitchen"](), size=SIZE)
    first = bytes(view.widget.value)
    assert first.startswith(b"\x89PNG")
    view.update(HAND["living_room"]())
    assert bytes(view.widget.value) != first
    img = view.render(HAND["living_room"]())
    assert img.shape[:2] == (SIZE[1], SIZE[0])
    assert_not_blank(img)
    view.close()


# --- command line ------------------------------------------------------------------------------


def test_cli_render(tmp_path, capsys):
    data = tmp_path / "rooms.jsonl"
    save_scenes(data, [HAND["bedroom"](), HAND["kitchen"]()])
    out3d, out2d = tmp_path / "a" / "room.png", tmp_path / "top.png"
    assert main(["render", str(data), "--index", "1", "--out", str(out3d)]) == 0
    assert_not_blank(png_array(out3d))
    assert main(["render", str(data), "--out", str(out2d), "--top-down"]) == 0
    assert_not_blank(png_array(out2d))
    capsys.readouterr()

    assert main(["render", str(data), "--index", "2", "--out", str(tmp_path / "x.png")]) == 2
    assert "counting from the end" in capsys.readouterr().err
    assert main(["render", str(data), "--out", str(tmp_path / "x.jpg")]) == 2
    assert "unknown extension" in capsys.readouterr().err
    bad = tmp_path / "bad.jsonl"
    bad.write_text("{not json}\n")
    assert main(["render", str(bad), "--out", str(tmp_path / "x.png")]) == 2
    assert "malformed JSON" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
