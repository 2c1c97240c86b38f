"""Procedural furniture meshes, mesh retrieval, and export of scenes as .glb/.obj/.ply.

Taught in ``notebooks/00_welcome.ipynb`` (a first 3-D room) and used by every 3-D view of
:mod:`grains_lite.viz.render`, by the segmentation lesson (points sampled from scene meshes) and
by ``grains-lite export``.

Every category of the four label sets has one or more *variants*: a recognisable mesh made of
trimesh primitives inside the unit box ``[-0.5, 0.5]^3``, with its front along local +x (a bed's
headboard is at -x, a chair's back at -x, a television's screen faces +x), and the *nominal*
size (front, side, height) in metres that its proportions were drawn for.

Mesh retrieval (docs/method.md, section 6, "object retrieval"): a labelled box gets the variant of its
category whose proportions fit the box best, scaled into the box, rotated by its yaw and moved
to its centre. The measure compares shapes, not scales::

    d(size, nominal) = || r - mean(r) ||^2,   r = log(size / nominal)   (3 components)

so a box twice as large as a variant in every direction has distance 0 to it, and a box that is
twice as long but equally wide and high is penalised. Ties go to the first variant.

Colours: one fixed colour per category (:data:`CATEGORY_COLORS`), shared with the top-down
plots; the parts of a mesh are lighter or darker tones of it (a bed's mattress is lighter
than its frame) so that the shape reads well without losing the category colour.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from grains_lite.atomic import atomic_write
from grains_lite.checks import index as check_index
from grains_lite.scenes.format import Box, Scene, load_scenes
from grains_lite.scenes.labels import FLOOR, LABELS, WALL

# ---------------------------------------------------------------------------------------------
# Colours
# ---------------------------------------------------------------------------------------------

CATEGORY_COLORS: dict[str, str] = {
    "floor": "#d8c8ae",
    "wall": "#cfd0d6",
    "bed": "#1f77b4",
    "sofa": "#9467bd",
    "chair": "#d62728",
    "table": "#ff7f0e",
    "desk": "#1b9e77",
    "wardrobe_cabinet": "#8c564b",
    "stand": "#c49c94",
    "shelving": "#bcbd22",
    "television": "#3a3a44",
    "tv_stand": "#7f7f7f",
    "floor_lamp": "#e6ab02",
    "table_lamp": "#ffd92f",
    "rug": "#c5b0d5",
    "computer": "#17becf",
    "laptop": "#9edae5",
    "dressing_table": "#e377c2",
    "mirror": "#aec7e8",
    "ottoman": "#ff9896",
    "plant": "#4caf50",
    "books": "#a65628",
    "vase": "#e7298a",
    "fireplace": "#8b1a1a",
    "clock": "#1a237e",
    "heater": "#f4a582",
    "table_and_chair": "#fdb462",
    "dresser": "#80b1d3",
    "kitchen_cabinet": "#b15928",
    "pet": "#8c6d31",
    "kitchen_set": "#6a3d9a",
    "trash_can": "#5f6b6d",
    "sink": "#8dd3c7",
    "grill": "#252525",
    "workplace": "#00429d",
    "whiteboard": "#d9d9d9",
}

DEFAULT_COLOR = "#999999"


def category_color(category: str) -> tuple[float, float, float]:
    """The category's colour as RGB floats in [0, 1] (grey for an unknown category)."""
    h = CATEGORY_COLORS.get(category, DEFAULT_COLOR).lstrip("#")
    return tuple(int(h[i : i + 2], 16) / 255 for i in (0, 2, 4))


def _tone(rgb: tuple[float, float, float], tone: float) -> np.ndarray:
    """``tone`` < 1 darkens (multiplies), > 1 lightens (mixes towards white by tone - 1)."""
    c = np.asarray(rgb, dtype=float)
    if tone <= 1:
        c = c * tone
    else:
        c = c + (1 - c) * min(tone - 1, 1)
    return np.clip(np.round(c * 255), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------------------------
# Primitives in the unit frame: x back (0) -> front (1), y 0 -> 1, z bottom (0) -> top (1)
# ---------------------------------------------------------------------------------------------

Part = tuple[trimesh.Trimesh, float]  # a primitive and its tone

SECTIONS = 16  # facets of round parts: enough to look round, small enough for vtk.js pages


def B(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, tone: float = 1.0) -> Part:
    """An axis-aligned box from corner ranges."""
    m = trimesh.creation.box(
        extents=(x1 - x0, y1 - y0, z1 - z0),
        transform=trimesh.transformations.translation_matrix(
            ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2)
        ),
    )
    return m, tone


def C(
    cx: float,
    cy: float,
    rx: float,
    z0: float,
    z1: float,
    tone: float = 1.0,
    ry: float | None = None,
    top: float = 1.0,
) -> Part:
    """A vertical (elliptic) cylinder; ``top`` scales the top rim (a frustum: lamp shades)."""
    m = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=SECTIONS)
    v = m.vertices.copy()
    upper = v[:, 2] > 0
    v[upper, :2] *= top
    v[:, 0] *= rx
    v[:, 1] *= rx if ry is None else ry
    v[:, 2] = (v[:, 2] + 0.5) * (z1 - z0) + z0
    v[:, 0] += cx
    v[:, 1] += cy
    return trimesh.Trimesh(v, m.faces, process=False), tone


def CX(cy: float, cz: float, r: float, x0: float, x1: float, tone: float = 1.0) -> Part:
    """A cylinder along x (a clock face, a grill handle)."""
    m = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=SECTIONS)
    v = m.vertices[:, [2, 0, 1]].copy()  # axis z -> x
    v[:, 0] = (v[:, 0] + 0.5) * (x1 - x0) + x0
    v[:, 1] = v[:, 1] * r + cy
    v[:, 2] = v[:, 2] * r + cz
    return trimesh.Trimesh(v, m.faces, process=False), tone  # a cyclic permutation keeps faces


def S(cx: float, cy: float, cz: float, rx: float, ry: float, rz: float, tone: float = 1.0) -> Part:
    """An ellipsoid."""
    m = trimesh.creation.icosphere(subdivisions=2)
    v = m.vertices * np.array([rx, ry, rz]) + np.array([cx, cy, cz])
    return trimesh.Trimesh(v, m.faces, process=False), tone


def legs(x0, x1, y0, y1, z1, t=0.06, tone=0.6, z0=0.0) -> list[Part]:
    """Four square legs at the corners of a rectangle, ``t`` thick (unit fractions)."""
    return [
        B(x, x + t, y, y + t, z0, z1, tone)
        for x in (x0, x1 - t)
        for y in (y0, y1 - t)
    ]  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Builders: each returns the parts of one variant in the unit frame
# ---------------------------------------------------------------------------------------------


def bed_double() -> list[Part]:
    return [
        B(0.0, 1.0, 0.0, 1.0, 0.08, 0.32, 0.7),  # frame
        *legs(0.02, 0.98, 0.02, 0.98, 0.08, t=0.04, tone=0.5),
        B(0.05, 0.98, 0.03, 0.97, 0.32, 0.56, 1.7),  # mattress
        B(0.40, 0.99, 0.02, 0.98, 0.50, 0.60, 1.0),  # blanket
        B(0.07, 0.22, 0.08, 0.46, 0.56, 0.68, 1.9),  # pillows
        B(0.07, 0.22, 0.54, 0.92, 0.56, 0.68, 1.9),
        B(0.0, 0.05, 0.0, 1.0, 0.0, 1.0, 0.55),  # headboard at the back (-x)
    ]


def bed_single() -> list[Part]:
    return [
        B(0.0, 1.0, 0.0, 1.0, 0.08, 0.32, 0.7),
        *legs(0.02, 0.98, 0.02, 0.98, 0.08, t=0.05, tone=0.5),
        B(0.05, 0.96, 0.04, 0.96, 0.32, 0.56, 1.7),
        B(0.42, 0.96, 0.02, 0.98, 0.50, 0.60, 1.0),
        B(0.07, 0.22, 0.15, 0.85, 0.56, 0.68, 1.9),
        B(0.0, 0.05, 0.0, 1.0, 0.0, 1.0, 0.55),  # headboard
        B(0.96, 1.0, 0.0, 1.0, 0.0, 0.62, 0.55),  # footboard
    ]


def chair_dining() -> list[Part]:
    return [
        *legs(0.04, 0.96, 0.04, 0.96, 0.45, t=0.08),
        B(0.0, 1.0, 0.0, 1.0, 0.45, 0.52, 1.0),  # seat
        B(0.02, 0.12, 0.04, 0.14, 0.52, 1.0, 0.6),  # back posts
        B(0.02, 0.12, 0.86, 0.96, 0.52, 1.0, 0.6),
        B(0.03, 0.11, 0.04, 0.96, 0.70, 1.0, 1.0),  # back rest
    ]


def chair_office() -> list[Part]:
    parts = [
        C(0.5, 0.5, 0.04, 0.06, 0.45, 0.4),  # column
        B(0.08, 0.92, 0.05, 0.95, 0.45, 0.53, 1.0),  # seat
        B(0.02, 0.12, 0.10, 0.90, 0.55, 1.0, 1.0),  # back
        B(0.12, 0.20, 0.45, 0.55, 0.50, 0.60, 0.4),  # back support
    ]
    for k in range(5):  # star base with casters
        a = 2 * math.pi * k / 5
        x, y = 0.5 + 0.4 * math.cos(a), 0.5 + 0.4 * math.sin(a)
        parts.append(B(min(0.5, x) - 0.03, max(0.5, x) + 0.03, min(0.5, y) - 0.03,
                       max(0.5, y) + 0.03, 0.04, 0.08, 0.3))  # fmt: skip
        parts.append(C(x, y, 0.04, 0.0, 0.04, 0.2))
    for y in (0.02, 0.88):  # arm rests
        parts += [
            B(0.40, 0.48, y + 0.03, y + 0.07, 0.53, 0.70, 0.4),
            B(0.25, 0.80, y, y + 0.1, 0.70, 0.74, 0.4),
        ]
    return parts


def chair_armchair() -> list[Part]:
    return [
        *legs(0.04, 0.96, 0.04, 0.96, 0.10, t=0.06, tone=0.4),
        B(0.0, 1.0, 0.0, 1.0, 0.10, 0.42, 0.8),  # base
        B(0.22, 0.98, 0.15, 0.85, 0.42, 0.52, 1.4),  # cushion
        B(0.0, 0.22, 0.0, 1.0, 0.42, 1.0, 0.85),  # back
        B(0.0, 1.0, 0.0, 0.15, 0.42, 0.66, 0.75),  # arms
        B(0.0, 1.0, 0.85, 1.0, 0.42, 0.66, 0.75),
    ]


def table_rect() -> list[Part]:
    return [B(0.0, 1.0, 0.0, 1.0, 0.93, 1.0, 1.0), B(0.05, 0.95, 0.05, 0.95, 0.85, 0.93, 0.75),
            *legs(0.04, 0.96, 0.04, 0.96, 0.93, t=0.07)]  # fmt: skip


def table_coffee() -> list[Part]:
    return [
        B(0.0, 1.0, 0.0, 1.0, 0.86, 1.0, 1.0),
        B(0.06, 0.94, 0.06, 0.94, 0.18, 0.26, 1.3),  # lower shelf
        *legs(0.04, 0.96, 0.04, 0.96, 0.86, t=0.08),
    ]


def table_round() -> list[Part]:
    return [
        C(0.5, 0.5, 0.5, 0.95, 1.0, 1.0),
        C(0.5, 0.5, 0.06, 0.05, 0.95, 0.6),  # pedestal
        C(0.5, 0.5, 0.28, 0.0, 0.05, 0.5),  # foot
    ]


def desk_pedestal() -> list[Part]:
    return [
        B(0.0, 1.0, 0.0, 1.0, 0.95, 1.0, 1.0),  # top
        B(0.02, 0.98, 0.0, 0.32, 0.0, 0.95, 0.8),  # drawer pedestal
        *[B(0.98, 1.0, 0.02, 0.30, z, z + 0.27, 1.3) for z in (0.04, 0.35, 0.66)],  # drawers
        *[B(0.99, 1.0, 0.12, 0.20, z + 0.2, z + 0.23, 0.3) for z in (0.04, 0.35, 0.66)],
        B(0.02, 0.98, 0.95, 1.0, 0.0, 0.95, 0.7),  # side panel
        B(0.02, 0.06, 0.32, 0.95, 0.35, 0.95, 0.7),  # modesty panel at the back
    ]


def desk_compact() -> list[Part]:
    return [
        B(0.0, 1.0, 0.0, 1.0, 0.95, 1.0, 1.0),
        B(0.10, 0.96, 0.30, 0.70, 0.83, 0.95, 1.3),  # drawer
        B(0.96, 0.98, 0.45, 0.55, 0.87, 0.90, 0.3),
        *legs(0.03, 0.97, 0.03, 0.97, 0.95, t=0.05, tone=0.5),
    ]


def floor_lamp_shade() -> list[Part]:
    return [
        C(0.5, 0.5, 0.35, 0.0, 0.025, 0.4),  # base
        C(0.5, 0.5, 0.035, 0.025, 0.76, 0.4),  # stem
        C(0.5, 0.5, 0.5, 0.74, 1.0, 1.4, top=0.65),  # shade
    ]


def floor_lamp_torchiere() -> list[Part]:
    return [
        C(0.5, 0.5, 0.4, 0.0, 0.03, 0.4),
        C(0.5, 0.5, 0.05, 0.03, 0.9, 0.4),
        C(0.5, 0.5, 0.25, 0.9, 1.0, 1.3, top=2.0),  # bowl opening upwards
    ]


def table_lamp_shade() -> list[Part]:
    return [
        S(0.5, 0.5, 0.18, 0.28, 0.28, 0.18, 0.7),  # round base
        C(0.5, 0.5, 0.04, 0.3, 0.55, 0.4),
        C(0.5, 0.5, 0.5, 0.5, 1.0, 1.4, top=0.7),  # shade
    ]


def table_lamp_desk() -> list[Part]:
    return [
        B(0.0, 0.4, 0.1, 0.9, 0.0, 0.08, 0.5),  # base at the back
        B(0.15, 0.25, 0.42, 0.58, 0.08, 0.92, 0.7),  # post
        B(0.15, 0.80, 0.42, 0.58, 0.86, 0.94, 0.7),  # arm towards the front
        C(0.82, 0.5, 0.18, 0.62, 1.0, 1.3, ry=0.45, top=0.4),  # head
    ]


def television() -> list[Part]:
    return [
        B(0.0, 1.0, 0.30, 0.70, 0.0, 0.04, 0.5),  # foot
        B(0.35, 0.65, 0.45, 0.55, 0.04, 0.18, 0.5),  # neck
        B(0.30, 0.70, 0.0, 1.0, 0.18, 1.0, 0.8),  # panel
        B(0.70, 0.76, 0.02, 0.98, 0.21, 0.97, 0.35),  # screen (front)
    ]


def tv_stand() -> list[Part]:
    return [
        *legs(0.03, 0.97, 0.02, 0.98, 0.08, t=0.05, tone=0.4),
        B(0.0, 1.0, 0.0, 1.0, 0.08, 1.0, 1.0),
        B(0.90, 0.98, 0.36, 0.64, 0.2, 0.86, 0.3),  # open middle shelf
        B(0.98, 1.0, 0.03, 0.34, 0.14, 0.94, 1.3),  # doors
        B(0.98, 1.0, 0.66, 0.97, 0.14, 0.94, 1.3),
    ]


def shelving_bookcase() -> list[Part]:
    parts = [
        B(0.0, 1.0, 0.0, 0.05, 0.0, 1.0, 0.7),  # sides
        B(0.0, 1.0, 0.95, 1.0, 0.0, 1.0, 0.7),
        B(0.0, 0.05, 0.0, 1.0, 0.0, 1.0, 0.55),  # back
    ]
    levels = [0.0, 0.2, 0.4, 0.6, 0.8, 0.97]
    rng = np.random.default_rng(3)
    for k, z in enumerate(levels):
        parts.append(B(0.0, 1.0, 0.0, 1.0, z, z + 0.03, 0.85))
        if k < len(levels) - 1:  # books on each shelf
            y = 0.08
            while y < 0.85:
                w = rng.uniform(0.04, 0.09)
                h = rng.uniform(0.10, 0.15)
                parts.append(
                    B(0.1, 0.85, y, y + w, z + 0.03, z + 0.03 + h, rng.choice([0.4, 1.5, 0.6]))
                )
                y += w + rng.uniform(0.0, 0.05)
    return parts


def shelving_low() -> list[Part]:
    parts = [B(0.0, 1.0, 0.0, 0.04, 0.0, 1.0, 0.7), B(0.0, 1.0, 0.96, 1.0, 0.0, 1.0, 0.7),
             B(0.0, 1.0, 0.48, 0.52, 0.0, 1.0, 0.7), B(0.0, 0.05, 0.0, 1.0, 0.0, 1.0, 0.55)]  # fmt: skip
    for z in (0.0, 0.48, 0.94):
        parts.append(B(0.0, 1.0, 0.0, 1.0, z, z + 0.06, 0.85))
    parts += [B(0.1, 0.8, 0.08, 0.30, 0.06, 0.34, 1.5), B(0.1, 0.8, 0.60, 0.75, 0.54, 0.80, 0.4)]
    return parts


def wardrobe_two_door() -> list[Part]:
    return [
        B(0.0, 0.96, 0.0, 1.0, 0.03, 1.0, 0.8),  # body
        B(0.03, 0.93, 0.02, 0.98, 0.0, 0.03, 0.4),  # plinth
        B(0.96, 1.0, 0.01, 0.495, 0.05, 0.98, 1.25),  # doors
        B(0.96, 1.0, 0.505, 0.99, 0.05, 0.98, 1.25),
        B(0.96, 1.0, 0.44, 0.46, 0.45, 0.6, 0.3),  # handles
        B(0.96, 1.0, 0.54, 0.56, 0.45, 0.6, 0.3),
    ]


def wardrobe_narrow() -> list[Part]:
    return [
        B(0.0, 0.95, 0.0, 1.0, 0.03, 1.0, 0.8),
        B(0.03, 0.93, 0.03, 0.97, 0.0, 0.03, 0.4),
        B(0.95, 1.0, 0.03, 0.97, 0.36, 0.98, 1.25),  # door
        B(0.95, 1.0, 0.03, 0.97, 0.05, 0.34, 1.25),  # drawer
        B(0.95, 1.0, 0.82, 0.88, 0.55, 0.7, 0.3),
        B(0.95, 1.0, 0.40, 0.60, 0.22, 0.25, 0.3),
    ]


def _sofa(n_seats: int) -> list[Part]:
    parts = [
        *legs(0.05, 0.95, 0.03, 0.97, 0.10, t=0.04, tone=0.3),
        B(0.0, 1.0, 0.0, 1.0, 0.10, 0.45, 0.8),  # base
        B(0.0, 0.28, 0.0, 1.0, 0.45, 1.0, 0.85),  # back (-x)
        B(0.0, 1.0, 0.0, 0.09, 0.45, 0.72, 0.7),  # arms
        B(0.0, 1.0, 0.91, 1.0, 0.45, 0.72, 0.7),
    ]
    w = 0.82 / n_seats
    for k in range(n_seats):
        y0 = 0.09 + k * w
        parts.append(B(0.28, 0.98, y0 + 0.005, y0 + w - 0.005, 0.45, 0.57, 1.35))  # cushions
        parts.append(B(0.18, 0.30, y0 + 0.01, y0 + w - 0.01, 0.55, 0.92, 1.2))  # back cushions
    return parts


def sofa_three() -> list[Part]:
    return _sofa(3)


def sofa_two() -> list[Part]:
    return _sofa(2)


def rug() -> list[Part]:
    return [B(0.0, 1.0, 0.0, 1.0, 0.0, 0.8, 1.0), B(0.08, 0.92, 0.08, 0.92, 0.0, 1.0, 1.35),
            B(0.25, 0.75, 0.25, 0.75, 0.0, 1.0, 0.8)]  # fmt: skip


def plant_tall() -> list[Part]:
    return [
        C(0.5, 0.5, 0.26, 0.0, 0.22, 0.0, top=1.25),  # pot (tone 0 -> dark)
        C(0.5, 0.5, 0.04, 0.2, 0.5, 0.35),  # trunk
        S(0.5, 0.5, 0.52, 0.46, 0.46, 0.16, 0.8),  # foliage in layers
        S(0.5, 0.5, 0.68, 0.40, 0.40, 0.14, 1.0),
        S(0.5, 0.5, 0.82, 0.30, 0.30, 0.12, 1.2),
        S(0.5, 0.5, 0.93, 0.16, 0.16, 0.07, 1.35),
    ]


def plant_bush() -> list[Part]:
    return [
        C(0.5, 0.5, 0.32, 0.0, 0.38, 0.0, top=1.2),
        S(0.5, 0.5, 0.68, 0.5, 0.5, 0.32, 1.0),
        S(0.35, 0.62, 0.82, 0.2, 0.2, 0.18, 1.3),
        S(0.64, 0.38, 0.80, 0.2, 0.2, 0.18, 0.8),
    ]


def vase() -> list[Part]:
    return [
        S(0.5, 0.5, 0.32, 0.5, 0.5, 0.32, 1.0),
        C(0.5, 0.5, 0.18, 0.55, 0.92, 1.2),
        C(0.5, 0.5, 0.26, 0.92, 1.0, 0.8),
    ]


def books() -> list[Part]:
    spans = [(0.0, 0.22, 0.95, 0.5), (0.24, 0.40, 0.80, 1.4), (0.42, 0.66, 1.0, 0.8),
             (0.68, 0.82, 0.70, 1.6), (0.84, 1.0, 0.88, 0.6)]  # fmt: skip
    return [B(0.05, 0.95, y0, y1, 0.0, h, t) for y0, y1, h, t in spans]


def computer() -> list[Part]:
    return [
        B(0.0, 0.40, 0.32, 0.68, 0.0, 0.03, 0.4),  # foot
        B(0.12, 0.2, 0.46, 0.54, 0.03, 0.35, 0.4),  # neck
        B(0.16, 0.26, 0.0, 1.0, 0.25, 1.0, 0.5),  # monitor
        B(0.26, 0.30, 0.03, 0.97, 0.29, 0.97, 0.2),  # screen, facing +x
        B(0.55, 0.95, 0.12, 0.88, 0.0, 0.05, 1.4),  # keyboard
    ]


def laptop() -> list[Part]:
    return [
        B(0.0, 1.0, 0.0, 1.0, 0.0, 0.08, 0.6),  # base
        B(0.25, 0.85, 0.08, 0.92, 0.08, 0.1, 1.4),  # keyboard
        B(0.0, 0.07, 0.0, 1.0, 0.08, 1.0, 0.6),  # open lid at the back
        B(0.07, 0.09, 0.05, 0.95, 0.15, 0.95, 0.2),  # screen, facing +x
    ]


def kitchen_base() -> list[Part]:
    return [
        B(0.0, 0.92, 0.0, 1.0, 0.1, 0.94, 0.85),  # carcass
        B(0.05, 0.88, 0.02, 0.98, 0.0, 0.1, 0.35),  # plinth
        B(0.92, 0.96, 0.01, 0.495, 0.12, 0.92, 1.25),  # doors
        B(0.92, 0.96, 0.505, 0.99, 0.12, 0.92, 1.25),
        B(0.96, 1.0, 0.40, 0.46, 0.74, 0.80, 0.3),  # handles
        B(0.96, 1.0, 0.54, 0.60, 0.74, 0.80, 0.3),
        B(0.0, 1.0, 0.0, 1.0, 0.94, 1.0, 1.7),  # counter
    ]


def kitchen_tall() -> list[Part]:
    return [
        B(0.0, 0.95, 0.0, 1.0, 0.05, 1.0, 0.85),
        B(0.05, 0.9, 0.02, 0.98, 0.0, 0.05, 0.35),
        B(0.95, 1.0, 0.02, 0.98, 0.07, 0.49, 1.25),  # lower door
        B(0.95, 1.0, 0.02, 0.98, 0.51, 0.98, 1.25),  # upper door
        B(0.95, 1.0, 0.85, 0.9, 0.38, 0.46, 0.3),
        B(0.95, 1.0, 0.85, 0.9, 0.54, 0.62, 0.3),
    ]


def sink() -> list[Part]:
    return [
        *kitchen_base()[:4],  # carcass, plinth and doors of a base cabinet
        B(0.0, 1.0, 0.0, 0.15, 0.94, 1.0, 1.7),  # counter around a basin
        B(0.0, 1.0, 0.85, 1.0, 0.94, 1.0, 1.7),
        B(0.0, 0.25, 0.15, 0.85, 0.94, 1.0, 1.7),
        B(0.85, 1.0, 0.15, 0.85, 0.94, 1.0, 1.7),
        B(0.25, 0.85, 0.15, 0.85, 0.86, 0.95, 0.25),  # basin
        B(0.05, 0.12, 0.46, 0.54, 0.94, 1.0, 0.3),  # tap
    ]


def fireplace() -> list[Part]:
    return [
        B(0.0, 0.85, 0.0, 1.0, 0.0, 0.9, 1.0),  # breast
        B(0.55, 0.86, 0.25, 0.75, 0.06, 0.55, 0.15),  # opening (dark, slightly proud)
        B(0.45, 0.86, 0.22, 0.78, 0.55, 0.6, 0.7),  # lintel
        B(0.0, 1.0, 0.0, 1.0, 0.9, 1.0, 1.4),  # mantel
        B(0.55, 1.0, 0.1, 0.9, 0.0, 0.05, 1.3),  # hearth
    ]


def clock() -> list[Part]:
    return [
        CX(0.5, 0.5, 0.5, 0.0, 0.7, 1.0),  # rim
        CX(0.5, 0.5, 0.43, 0.7, 0.8, 1.8),  # face
        B(0.8, 1.0, 0.48, 0.52, 0.5, 0.85, 0.2),  # hands
        B(0.8, 1.0, 0.5, 0.75, 0.48, 0.52, 0.2),
    ]


def heater() -> list[Part]:
    parts = [B(0.2, 0.8, 0.0, 1.0, 0.92, 1.0, 1.0), B(0.2, 0.8, 0.0, 1.0, 0.1, 0.17, 1.0)]
    for k in range(12):
        y = 0.01 + k * 0.083
        parts.append(B(0.0, 1.0, y, y + 0.06, 0.12, 0.97, 1.3))
    parts += [B(0.4, 0.6, 0.03, 0.07, 0.0, 0.12, 0.5), B(0.4, 0.6, 0.93, 0.97, 0.0, 0.12, 0.5)]
    return parts


def whiteboard() -> list[Part]:
    return [
        B(0.44, 0.56, 0.02, 0.98, 0.38, 1.0, 0.35),  # frame
        B(0.56, 0.58, 0.04, 0.96, 0.41, 0.97, 1.25),  # board (front)
        B(0.47, 0.53, 0.0, 0.04, 0.04, 0.98, 0.3),  # posts
        B(0.47, 0.53, 0.96, 1.0, 0.04, 0.98, 0.3),
        B(0.0, 1.0, 0.0, 0.05, 0.0, 0.04, 0.3),  # feet
        B(0.0, 1.0, 0.95, 1.0, 0.0, 0.04, 0.3),
        B(0.56, 0.75, 0.1, 0.9, 0.37, 0.40, 0.5),  # tray
    ]


def mirror() -> list[Part]:
    return [
        B(0.3, 0.7, 0.0, 1.0, 0.03, 1.0, 0.55),  # frame
        B(0.7, 0.8, 0.06, 0.94, 0.07, 0.96, 1.5),  # glass
        B(0.0, 1.0, 0.05, 0.2, 0.0, 0.03, 0.4),  # feet
        B(0.0, 1.0, 0.8, 0.95, 0.0, 0.03, 0.4),
    ]


def ottoman() -> list[Part]:
    return [
        *legs(0.06, 0.94, 0.06, 0.94, 0.12, t=0.08, tone=0.35),
        B(0.0, 1.0, 0.0, 1.0, 0.12, 0.82, 0.85),
        B(0.02, 0.98, 0.02, 0.98, 0.82, 1.0, 1.35),
    ]


def stand() -> list[Part]:
    return [
        *legs(0.02, 0.98, 0.02, 0.98, 0.1, t=0.08, tone=0.5),
        B(0.0, 0.96, 0.0, 1.0, 0.1, 0.95, 0.85),
        B(0.0, 1.0, 0.0, 1.0, 0.95, 1.0, 0.7),  # top
        B(0.96, 0.99, 0.05, 0.95, 0.14, 0.5, 1.3),  # drawers
        B(0.96, 0.99, 0.05, 0.95, 0.55, 0.91, 1.3),
        B(0.99, 1.0, 0.42, 0.58, 0.3, 0.34, 0.3),  # knobs
        B(0.99, 1.0, 0.42, 0.58, 0.71, 0.75, 0.3),
    ]


def dressing_table() -> list[Part]:
    return [
        *legs(0.02, 0.98, 0.02, 0.98, 0.47, t=0.05, tone=0.5),
        B(0.0, 1.0, 0.0, 1.0, 0.47, 0.51, 1.0),  # top
        B(0.1, 0.98, 0.02, 0.3, 0.38, 0.47, 1.3),  # drawers
        B(0.1, 0.98, 0.7, 0.98, 0.38, 0.47, 1.3),
        B(0.05, 0.2, 0.2, 0.8, 0.51, 1.0, 0.6),  # mirror frame at the back
        B(0.2, 0.25, 0.25, 0.75, 0.55, 0.96, 1.6),  # glass
    ]


def dresser() -> list[Part]:
    parts = [
        B(0.0, 0.96, 0.0, 1.0, 0.08, 0.96, 0.85),
        B(0.0, 1.0, 0.0, 1.0, 0.96, 1.0, 0.7),
        *legs(0.02, 0.96, 0.02, 0.98, 0.08, t=0.06, tone=0.4),
    ]
    for z in (0.11, 0.4, 0.68):
        for y0, y1 in ((0.03, 0.49), (0.51, 0.97)):
            parts.append(B(0.96, 0.99, y0, y1, z, z + 0.26, 1.3))
            parts.append(
                B(0.99, 1.0, (y0 + y1) / 2 - 0.05, (y0 + y1) / 2 + 0.05, z + 0.12, z + 0.15, 0.3)
            )
    return parts


def _desk_unit(x0: float, x1: float, facing_front: bool) -> list[Part]:
    """One half of a workplace: a desk surface, its legs and a monitor."""
    top = 0.46
    parts = [B(x0, x1, 0.0, 1.0, top - 0.02, top, 1.0)]
    parts += legs(x0, x1, 0.0, 1.0, top - 0.02, t=0.02, tone=0.5)
    for yc in (0.25, 0.75):
        if facing_front:
            parts.append(B(x0 + 0.04, x0 + 0.06, yc - 0.1, yc + 0.1, top, top + 0.2, 0.3))
        else:
            parts.append(B(x1 - 0.06, x1 - 0.04, yc - 0.1, yc + 0.1, top, top + 0.2, 0.3))
    return parts


def workplace() -> list[Part]:
    return [
        *_desk_unit(0.0, 0.48, facing_front=False),
        *_desk_unit(0.52, 1.0, facing_front=True),
        B(0.48, 0.52, 0.0, 1.0, 0.0, 1.0, 1.4),  # central screen
        B(0.0, 1.0, 0.495, 0.505, 0.3, 0.6, 1.4),  # divider between seats
        *chair_positions_for_workplace(),
    ]


def chair_positions_for_workplace() -> list[Part]:
    """Small chairs tucked under a workplace (two per side)."""
    parts = []
    for x0 in (0.05, 0.8):
        for y0 in (0.15, 0.65):
            parts += [B(x0, x0 + 0.15, y0, y0 + 0.2, 0.25, 0.28, 0.6),
                      C(x0 + 0.075, y0 + 0.1, 0.02, 0.0, 0.25, 0.3)]  # fmt: skip
    return parts


def _place(parts: list[Part], x0, x1, y0, y1, z0, z1, flip: bool = False, swap: bool = False):
    """Map parts drawn in the unit frame into a sub-box (optionally facing -x or +-y)."""
    out = []
    for m, tone in parts:
        v = m.vertices.copy() - 0.5
        if flip:
            v[:, :2] *= -1
        if swap:
            v[:, [0, 1]] = v[:, [1, 0]] * np.array([1, -1])
        v += 0.5
        v = v * np.array([x1 - x0, y1 - y0, z1 - z0]) + np.array([x0, y0, z0])
        out.append((trimesh.Trimesh(v, m.faces, process=False), tone))  # rotations keep faces
    return out


def table_and_chair() -> list[Part]:
    parts = _place(table_rect(), 0.22, 0.78, 0.25, 0.75, 0.0, 0.8)
    parts += _place(chair_dining(), 0.0, 0.2, 0.3, 0.7, 0.0, 1.0)  # facing +x (towards the table)
    parts += _place(chair_dining(), 0.8, 1.0, 0.3, 0.7, 0.0, 1.0, flip=True)
    parts += _place(chair_dining(), 0.35, 0.65, 0.0, 0.22, 0.0, 1.0, swap=True, flip=True)
    parts += _place(chair_dining(), 0.35, 0.65, 0.78, 1.0, 0.0, 1.0, swap=True)
    return parts


def pet() -> list[Part]:
    return [
        S(0.45, 0.5, 0.6, 0.3, 0.45, 0.18, 1.0),  # body
        S(0.85, 0.5, 0.8, 0.15, 0.3, 0.15, 1.1),  # head at the front
        B(0.92, 1.0, 0.4, 0.6, 0.72, 0.8, 0.5),  # snout
        B(0.78, 0.86, 0.2, 0.35, 0.9, 1.0, 0.6),  # ears
        B(0.78, 0.86, 0.65, 0.8, 0.9, 1.0, 0.6),
        *legs(0.22, 0.68, 0.25, 0.75, 0.5, t=0.07, tone=0.8),
        B(0.0, 0.17, 0.45, 0.55, 0.6, 0.68, 0.8),  # tail
    ]


def trash_can() -> list[Part]:
    return [
        C(0.5, 0.5, 0.45, 0.0, 0.9, 1.0, top=1.1),
        C(0.5, 0.5, 0.5, 0.9, 0.96, 0.6),  # lid
        B(0.42, 0.58, 0.46, 0.54, 0.96, 1.0, 0.3),  # handle
    ]


def grill() -> list[Part]:
    parts = [
        S(0.5, 0.5, 0.72, 0.5, 0.5, 0.2, 1.0),  # kettle
        C(0.5, 0.5, 0.06, 0.9, 1.0, 0.5),  # lid handle
        S(0.5, 0.5, 0.2, 0.2, 0.2, 0.02, 0.6),  # ash catcher
    ]
    for k in range(3):
        a = 2 * math.pi * k / 3
        parts.append(C(0.5 + 0.38 * math.cos(a), 0.5 + 0.38 * math.sin(a), 0.04, 0.0, 0.62, 0.4))
    return parts


def kitchen_set() -> list[Part]:
    parts = []
    n = 4
    for k in range(n):  # base units with counter
        y0 = 0.25 + k * (0.75 / n)
        parts += _place(kitchen_base(), 0.0, 1.0, y0, y0 + 0.75 / n, 0.0, 0.37)
        parts += [B(0.0, 0.55, y0 + 0.005, y0 + 0.75 / n - 0.005, 0.62, 1.0, 0.85),  # wall units
                  B(0.55, 0.58, y0 + 0.01, y0 + 0.75 / n - 0.01, 0.64, 0.98, 1.25)]  # fmt: skip
    parts += [B(0.2, 0.8, 0.55, 0.75, 0.37, 0.38, 0.2)]  # hob on the counter
    parts += [B(0.0, 0.95, 0.0, 0.24, 0.0, 0.8, 1.5), B(0.95, 1.0, 0.02, 0.23, 0.0, 0.4, 1.7),
              B(0.95, 1.0, 0.02, 0.23, 0.41, 0.79, 1.7)]  # fridge  # fmt: skip
    return parts


def plain_box() -> list[Part]:
    return [B(0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0)]


# ---------------------------------------------------------------------------------------------
# Variants and retrieval
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variant:
    """One procedural model of a category, drawn for ``nominal`` = (front, side, height) m."""

    category: str
    name: str
    nominal: tuple[float, float, float]
    build: Callable[[], list[Part]]


def _v(category: str, *items: tuple[str, tuple[float, float, float], Callable]) -> tuple:
    return tuple(Variant(category, name, nominal, build) for name, nominal, build in items)


VARIANTS: dict[str, tuple[Variant, ...]] = {
    "bed": _v("bed", ("double", (2.1, 1.7, 0.85), bed_double), ("single", (2.0, 1.0, 0.8), bed_single)),
    "chair": _v("chair", ("dining", (0.5, 0.45, 0.95), chair_dining),
                ("office", (0.62, 0.62, 1.05), chair_office),
                ("armchair", (0.85, 0.8, 0.85), chair_armchair)),
    "table": _v("table", ("dining", (0.8, 1.3, 0.74), table_rect),
                ("coffee", (0.6, 1.1, 0.42), table_coffee),
                ("round", (0.9, 0.9, 0.74), table_round)),
    "desk": _v("desk", ("pedestal", (0.75, 1.5, 0.75), desk_pedestal),
               ("compact", (0.55, 0.95, 0.76), desk_compact)),
    "sofa": _v("sofa", ("three_seater", (1.0, 2.2, 0.87), sofa_three),
               ("two_seater", (0.95, 1.45, 0.85), sofa_two)),
    "floor_lamp": _v("floor_lamp", ("shade", (0.45, 0.45, 1.6), floor_lamp_shade),
                     ("torchiere", (0.3, 0.3, 1.8), floor_lamp_torchiere)),
    "table_lamp": _v("table_lamp", ("shade", (0.25, 0.25, 0.4), table_lamp_shade),
                     ("desk_lamp", (0.35, 0.16, 0.45), table_lamp_desk)),
    "wardrobe_cabinet": _v("wardrobe_cabinet", ("two_door", (0.55, 1.3, 2.1), wardrobe_two_door),
                           ("narrow", (0.5, 0.6, 2.0), wardrobe_narrow)),
    "shelving": _v("shelving", ("bookcase", (0.4, 0.9, 1.9), shelving_bookcase),
                   ("low", (0.35, 1.2, 0.8), shelving_low)),
    "kitchen_cabinet": _v("kitchen_cabinet", ("base", (0.62, 0.8, 0.95), kitchen_base),
                          ("tall", (0.6, 0.6, 2.1), kitchen_tall)),
    "plant": _v("plant", ("tall", (0.5, 0.5, 1.4), plant_tall), ("bush", (0.55, 0.55, 0.6), plant_bush)),
    "television": _v("television", ("flat", (0.1, 1.1, 0.72), television)),
    "tv_stand": _v("tv_stand", ("low", (0.47, 1.5, 0.47), tv_stand)),
    "stand": _v("stand", ("nightstand", (0.45, 0.46, 0.55), stand)),
    "rug": _v("rug", ("slab", (1.5, 2.5, 0.02), rug)),
    "computer": _v("computer", ("monitor", (0.36, 0.65, 0.52), computer)),
    "laptop": _v("laptop", ("open", (0.23, 0.32, 0.24), laptop)),
    "dressing_table": _v("dressing_table", ("mirror", (0.46, 1.4, 1.5), dressing_table)),
    "mirror": _v("mirror", ("standing", (0.15, 0.6, 1.8), mirror)),
    "ottoman": _v("ottoman", ("padded", (0.46, 0.65, 0.44), ottoman)),
    "books": _v("books", ("row", (0.22, 0.19, 0.22), books)),
    "vase": _v("vase", ("round", (0.22, 0.22, 0.55), vase)),
    "fireplace": _v("fireplace", ("mantel", (0.38, 1.45, 1.06), fireplace)),
    "clock": _v("clock", ("wall", (0.03, 0.28, 0.28), clock)),
    "heater": _v("heater", ("radiator", (0.1, 1.0, 0.59), heater)),
    "table_and_chair": _v("table_and_chair", ("four_chairs", (1.31, 1.55, 0.93), table_and_chair)),
    "dresser": _v("dresser", ("drawers", (0.48, 1.2, 0.91), dresser)),
    "pet": _v("pet", ("dog", (0.49, 0.25, 0.4), pet)),
    "kitchen_set": _v("kitchen_set", ("run", (0.68, 2.91, 2.46), kitchen_set)),
    "trash_can": _v("trash_can", ("bin", (0.5, 0.5, 0.7), trash_can)),
    "sink": _v("sink", ("cabinet", (0.46, 0.74, 0.95), sink)),
    "grill": _v("grill", ("kettle", (0.37, 0.31, 0.56), grill)),
    "workplace": _v("workplace", ("cluster", (1.8, 3.22, 1.64), workplace)),
    "whiteboard": _v("whiteboard", ("mobile", (0.5, 0.7, 1.41), whiteboard)),
    FLOOR: _v(FLOOR, ("slab", (5.0, 5.0, 0.1), plain_box)),
    WALL: _v(WALL, ("slab", (0.1, 5.0, 2.8), plain_box)),
}  # fmt: skip

ALL_CATEGORIES: tuple[str, ...] = tuple(sorted({c for labels in LABELS.values() for c in labels}))


def variants(category: str) -> tuple[Variant, ...]:
    """The variants of ``category``; a clear ``KeyError`` for an unknown one."""
    try:
        return VARIANTS[category]
    except KeyError:
        raise KeyError(f"no mesh for category {category!r}") from None


def shape_distance(size, nominal) -> float:
    """Scale-free distance between two (front, side, height) triples (see the module doc)."""
    r = np.log(np.asarray(size, dtype=float) / np.asarray(nominal, dtype=float))
    return float(np.sum((r - r.mean()) ** 2))


def choose_variant(category: str, size) -> Variant:
    """Mesh retrieval: the variant of ``category`` whose proportions fit ``size`` best."""
    options = variants(category)
    dists = [shape_distance(size, v.nominal) for v in options]
    return options[int(np.argmin(dists))]


@lru_cache(maxsize=512)
def _unit_mesh_cached(category: str, name: str) -> trimesh.Trimesh:
    variant = next((v for v in variants(category) if v.name == name), None)
    if variant is None:
        raise KeyError(f"category {category!r} has no variant {name!r}")
    rgb = category_color(category)
    pieces = []
    for m, tone in variant.build():
        m = m.copy()
        col = np.append(_tone(rgb, tone), 255).astype(np.uint8)
        m.visual.face_colors = np.tile(col, (len(m.faces), 1))
        pieces.append(m)
    mesh = trimesh.util.concatenate(pieces)
    mesh.apply_translation((-0.5, -0.5, -0.5))
    return mesh


def unit_mesh(category: str, variant: str | None = None) -> trimesh.Trimesh:
    """The mesh of a variant (first by default) in the unit box ``[-0.5, 0.5]^3`` (a copy)."""
    name = variant or variants(category)[0].name
    return _unit_mesh_cached(category, name).copy()


def box_transform(box: Box) -> np.ndarray:
    """4x4 matrix taking the unit box to ``box`` (scale by size, rotate by yaw, move)."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    m = np.eye(4)
    m[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag(box.size)
    m[:3, 3] = box.center
    return m


@lru_cache(maxsize=512)
def _unit_arrays(category: str, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mesh = _unit_mesh_cached(category, name)
    colors = np.asarray(mesh.visual.face_colors)[:, :3].copy()
    return np.asarray(mesh.vertices).copy(), np.asarray(mesh.faces).copy(), colors


def placed_arrays(box: Box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, face RGB) of the retrieved mesh of ``box``, placed in the scene.

    The same geometry as :func:`box_mesh` without building a trimesh object (fast path for
    renderers)."""
    v, f, c = _unit_arrays(box.category, choose_variant(box.category, box.size).name)
    m = box_transform(box)
    return v @ m[:3, :3].T + m[:3, 3], f, c


def box_mesh(box: Box, variant: str | None = None) -> trimesh.Trimesh:
    """The retrieved mesh of ``box`` placed in the scene (coloured by category)."""
    name = variant or choose_variant(box.category, box.size).name
    mesh = _unit_mesh_cached(box.category, name).copy()
    mesh.apply_transform(box_transform(box))
    return mesh


def node_name(index: int, box: Box) -> str:
    """The name of an object's node in exported files, e.g. ``003_chair``."""
    return f"{index:03d}_{box.category}"


def scene_mesh(scene: Scene) -> trimesh.Scene:
    """A trimesh scene with one named node (and geometry) per object, floor and walls included."""
    out = trimesh.Scene()
    for i, box in enumerate(scene.objects):
        name = node_name(i, box)
        out.add_geometry(box_mesh(box), node_name=name, geom_name=name)
    out.metadata["scene_id"] = scene.id
    out.metadata["room_type"] = scene.room_type
    return out


def scene_as_single_mesh(scene: Scene) -> trimesh.Trimesh:
    """All objects in one mesh; the face attribute ``object`` is each face's object index."""
    meshes = [box_mesh(b) for b in scene.objects]
    mesh = trimesh.util.concatenate(meshes)
    mesh.face_attributes["object"] = np.concatenate(
        [np.full(len(m.faces), i, dtype=np.int32) for i, m in enumerate(meshes)]
    )
    return mesh


EXPORT_FORMATS = (".glb", ".obj", ".ply")


def export_scene(scene: Scene, path: str | os.PathLike) -> Path:
    """Write ``scene`` as .glb (one node per object), .obj (one ``o`` per object, vertex
    colours) or .ply (one mesh, face colours, a per-face ``object`` index), atomically.

    Load back with ``trimesh.load_scene(path)`` (.glb), ``trimesh.load_scene(path,
    split_objects=True, group_material=False)`` (.obj) or ``trimesh.load(path)`` (.ply).
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in EXPORT_FORMATS:
        raise ValueError(
            f"{path}: unknown extension {path.suffix!r}; expected one of {', '.join(EXPORT_FORMATS)}"
        )
    if ext == ".ply":
        data = scene_as_single_mesh(scene).export(file_type="ply")
    else:
        data = scene_mesh(scene).export(file_type=ext[1:])

    def write(tmp: str) -> None:
        mode = "wb" if isinstance(data, bytes) else "w"
        with open(tmp, mode) as f:
            f.write(data)

    atomic_write(path, write)
    return path


def pick_scene(file: str | os.PathLike, index: int) -> Scene:
    """Scene ``index`` of a file (negative: from the end), with a clear error naming the file
    when it is out of range (:func:`grains_lite.checks.index`)."""
    scenes = load_scenes(file)
    return scenes[check_index(len(scenes), index, file)]
