"""Small scenes for the mesh and render tests, built by hand after the geometry contract.

``scenes(room_type, n, seed)`` uses the generator (``grains_lite.scenes.synth``) when it is there and
the hand-built rooms otherwise.
"""

from __future__ import annotations

import math

from grains_lite.scenes.format import Box, Scene


def room(room_type: str, scene_id: str, lx: float, ly: float, furniture: list[Box]) -> Scene:
    """Floor, four walls (thickness 0.1, height 2.8) and ``furniture``, as the contract says."""
    h = 2.8
    walls = [
        Box("wall", (-lx / 2 - 0.05, 0.0, h / 2), (0.1, ly, h), 0.0),
        Box("wall", (lx / 2 + 0.05, 0.0, h / 2), (0.1, ly, h), round(math.pi, 6)),
        Box("wall", (0.0, -ly / 2 - 0.05, h / 2), (0.1, lx, h), round(math.pi / 2, 6)),
        Box("wall", (0.0, ly / 2 + 0.05, h / 2), (0.1, lx, h), round(-math.pi / 2, 6)),
    ]
    floor = Box("floor", (0.0, 0.0, -0.05), (lx, ly, 0.1), 0.0)
    return Scene(room_type, scene_id, [floor, *walls, *furniture])


def bedroom() -> Scene:
    """A 4.0 x 3.6 m bedroom: bed against the -x wall, two stands with a lamp, a wardrobe,
    a desk with a chair and a laptop, a rug."""
    return room(
        "bedroom",
        "bedroom_hand_000000",
        4.0,
        3.6,
        [
            Box("bed", (-0.95, 0.0, 0.4), (2.1, 1.6, 0.8), 0.0),
            Box("stand", (-1.775, 1.05, 0.275), (0.45, 0.46, 0.55), 0.0),
            Box("stand", (-1.775, -1.05, 0.275), (0.45, 0.46, 0.55), 0.0),
            Box("table_lamp", (-1.775, 1.05, 0.74), (0.24, 0.22, 0.38), 0.0),
            Box("wardrobe_cabinet", (1.74, 0.9, 1.06), (0.52, 1.4, 2.12), round(math.pi, 6)),
            Box("desk", (0.5, -1.47, 0.375), (0.66, 1.4, 0.75), round(math.pi / 2, 6)),
            Box("chair", (0.5, -0.8, 0.5), (0.5, 0.46, 1.0), round(-math.pi / 2, 6)),
            Box("laptop", (0.5, -1.5, 0.87), (0.24, 0.32, 0.24), round(math.pi / 2, 6)),
            Box("rug", (0.6, 0.2, 0.01), (1.4, 1.0, 0.02), 0.3),
        ],
    )


def living_room() -> Scene:
    return room(
        "living_room",
        "living_room_hand_000000",
        5.0,
        4.4,
        [
            Box("sofa", (-1.96, 0.0, 0.44), (1.08, 2.1, 0.88), 0.0),
            Box("table", (-0.6, 0.0, 0.225), (0.66, 1.06, 0.45), 0.0),
            Box("tv_stand", (2.27, 0.0, 0.25), (0.46, 1.6, 0.5), round(math.pi, 6)),
            Box("television", (2.3, 0.0, 0.885), (0.1, 1.28, 0.77), round(math.pi, 6)),
            Box("plant", (2.2, 1.9, 0.7), (0.5, 0.5, 1.4), 0.0),
            Box("floor_lamp", (-2.2, 1.9, 0.79), (0.4, 0.38, 1.58), 0.0),
            Box("chair", (0.3, -1.5, 0.475), (0.76, 0.7, 0.95), round(math.pi / 2, 6)),
        ],
    )


def kitchen() -> Scene:
    cabinets = [
        Box("kitchen_cabinet", (-2.19, y, 0.475), (0.62, 0.8, 0.95), 0.0) for y in (-1.2, -0.4, 0.4)
    ]
    return room(
        "kitchen",
        "kitchen_hand_000000",
        5.0,
        4.0,
        [
            *cabinets,
            Box("sink", (-2.27, 1.17, 0.475), (0.46, 0.74, 0.95), 0.0),
            Box("table_and_chair", (0.6, 0.0, 0.465), (1.3, 1.56, 0.93), 0.0),
            Box("trash_can", (2.2, -1.7, 0.35), (0.5, 0.5, 0.7), round(math.pi, 6)),
        ],
    )


def office() -> Scene:
    return room(
        "office",
        "office_hand_000000",
        4.4,
        4.0,
        [
            Box("desk", (-1.825, 0.0, 0.375), (0.75, 1.5, 0.75), 0.0),
            Box("computer", (-1.9, 0.0, 1.01), (0.36, 0.64, 0.52), 0.0),
            Box("chair", (-1.1, 0.0, 0.52), (0.6, 0.6, 1.04), round(math.pi, 6)),
            Box("shelving", (2.0, 1.2, 0.96), (0.4, 0.94, 1.92), round(math.pi, 6)),
            Box("sofa", (0.5, 1.49, 0.435), (1.02, 2.02, 0.87), round(-math.pi / 2, 6)),
            Box("whiteboard", (1.5, -1.75, 0.705), (0.5, 0.7, 1.41), round(math.pi / 2, 6)),
        ],
    )


HAND = {"bedroom": bedroom, "living_room": living_room, "kitchen": kitchen, "office": office}


def scenes(room_type: str, n: int, seed: int = 0) -> list[Scene]:
    """``n`` scenes of ``room_type`` from the generator, or the hand-built room repeated."""
    try:
        from grains_lite.scenes.synth import generate_scenes
    except ImportError:
        return [HAND[room_type]() for _ in range(n)]
    return generate_scenes(room_type, n, seed)
