"""Render speed: meshes per scene, off-screen frames, widget updates, exported page sizes.

    python benchmarks/bench_render.py [--room bedroom] [-n 10]

Prints medians over ``n`` generated scenes (the first call, which starts the EGL context and
fills the mesh cache, is reported on its own).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def timed(fn, *args, **kw) -> tuple[float, object]:
    t = time.perf_counter()
    out = fn(*args, **kw)
    return time.perf_counter() - t, out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", default="bedroom")
    p.add_argument("-n", type=int, default=10)
    args = p.parse_args()

    import pyvista as pv

    from grains_lite.scenes.synth import generate_scenes
    from grains_lite.viz import render as R
    from grains_lite.viz.meshes import scene_mesh

    pv.OFF_SCREEN = True
    scenes = generate_scenes(args.room, args.n + 1, seed=0)
    first, _ = timed(R.render_png, scenes[0], size=(800, 600))
    print(f"first frame (EGL start, mesh cache): {first:.2f} s")

    rows = {
        "scene_mesh (trimesh, all objects)": [timed(scene_mesh, s)[0] for s in scenes[1:]],
        "render_png 800x600": [timed(R.render_png, s, size=(800, 600))[0] for s in scenes[1:]],
        "render_png 400x300": [timed(R.render_png, s, size=(400, 300))[0] for s in scenes[1:]],
    }
    image = R.SceneImage(scenes[0], size=(640, 480))
    rows["SceneImage.update 640x480"] = [timed(image.update, s)[0] for s in scenes[1:]]
    image.close()
    view = R.SceneView(scenes[0])
    sizes = []
    times = []
    for s in scenes[1:]:
        dt, _ = timed(view.update, s)
        times.append(dt)
        sizes.append(len(view.widget.value))
    rows["SceneView.update (html export)"] = times
    for name, values in rows.items():
        print(f"{name:36s} median {statistics.median(values) * 1000:7.1f} ms")
    print(f"SceneView page per update: median {statistics.median(sizes) / 1e6:.2f} MB")
    png = R.png_bytes(R.render_png(scenes[1], size=(640, 480)))
    print(f"SceneImage PNG 640x480: {len(png) / 1e3:.0f} kB")
    ratio = statistics.median(rows["SceneView.update (html export)"]) / statistics.median(
        rows["SceneImage.update 640x480"]
    )
    print(f"ratio SceneView / SceneImage update time: {ratio:.1f}")


if __name__ == "__main__":
    main()
