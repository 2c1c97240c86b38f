"""Dataset statistics in the manner of the paper's Table 1, and a comparison with real rooms.

Taught in ``notebooks/01_scenes_and_data.ipynb``. Per set of scenes: objects per room,
per-category presence, mean count and median size (:func:`category_table`), floor size
percentiles; :func:`cooccurrence` gives P(c1 | c2) over scenes as the paper defines it. The
counts of support, surround and wall groups need the rooms' hierarchies: they, and the
comparison with :data:`CALIBRATION`, are in :mod:`grains_lite.structure.groups`.

:data:`CALIBRATION` is reference data: the aggregate statistics of the four SUNCG-derived training sets that the
GRAINS authors published as hierarchies (their box sizes in metres, 7 m per unit). Per room
type: number of rooms, objects per room (mean and histogram, floor and walls not counted),
floor front x side median and 10th/90th percentiles, per category (presence % of rooms, mean
count per room, median size front x side x height in metres), and the most frequent support,
surround and co-occurrence nodes with their counts over all rooms.
"""

from __future__ import annotations

import numpy as np

from grains_lite.scenes.format import Scene
from grains_lite.scenes.labels import FLOOR, WALL, labels_for

CALIBRATION: dict[str, dict] = {
    "bedroom": {
        "rooms": 4183,
        "objects_mean": 6.07,
        "objects_hist": {3: 548, 4: 649, 5: 639, 6: 587, 7: 619, 8: 450, 9: 409, 10: 282},
        "floor": {"median": (4.75, 4.27), "p10": (3.08, 2.96), "p90": (5.74, 5.41)},
        "nodes_per_room": {"wall": 2.56, "cooc": 1.91, "support": 0.94, "surround": 0.33},
        "categories": {
            "bed": (98.2, 1.15, (2.09, 1.68, 0.78)),
            "wardrobe_cabinet": (67.6, 0.86, (0.52, 1.45, 2.13)),
            "stand": (47.4, 0.74, (0.45, 0.46, 0.53)),
            "chair": (43.8, 0.53, (0.6, 0.62, 1.0)),
            "rug": (33.3, 0.37, (1.5, 2.5, 0.02)),
            "desk": (30.5, 0.32, (0.66, 1.4, 0.75)),
            "table_lamp": (25.1, 0.36, (0.24, 0.21, 0.38)),
            "dressing_table": (22.3, 0.23, (0.46, 1.41, 1.49)),
            "television": (19.1, 0.19, (0.1, 1.08, 0.72)),
            "tv_stand": (17.6, 0.18, (0.47, 1.5, 0.47)),
            "laptop": (16.4, 0.17, (0.23, 0.32, 0.24)),
            "computer": (15.3, 0.15, (0.36, 0.65, 0.52)),
            "table": (14.9, 0.18, (0.6, 0.8, 0.5)),
            "floor_lamp": (13.4, 0.17, (0.41, 0.38, 1.58)),
            "ottoman": (12.3, 0.15, (0.46, 0.7, 0.44)),
            "shelving": (10.5, 0.13, (0.4, 0.9, 1.92)),
            "sofa": (9.4, 0.11, (0.98, 1.74, 0.87)),
            "mirror": (6.2, 0.07, (0.15, 0.6, 1.8)),
        },
        "support": {
            "stand / table_lamp": 978,
            "tv_stand / television": 485,
            "desk / computer": 371,
            "desk / laptop": 241,
            "bed / laptop": 156,
            "table / television": 148,
            "rug / bed": 137,
            "table / table_lamp": 80,
            "desk / computer+table_lamp": 76,
            "desk / laptop+table_lamp": 76,
        },
        "surround": {
            "bed / stand / stand": 798,
            "bed / rug / rug": 48,
            "wardrobe_cabinet / wardrobe_cabinet / wardrobe_cabinet": 45,
            "bed / table / table": 45,
            "bed / floor_lamp / floor_lamp": 34,
            "table / chair / chair": 32,
            "desk / chair / chair": 29,
            "stand / stand / bed": 22,
            "bed / bed / stand": 21,
            "bed / stand / bed": 20,
        },
        "cooc": {
            "desk / chair": 853,
            "bed / stand": 595,
            "bed / rug": 478,
            "wardrobe_cabinet / wardrobe_cabinet": 354,
            "bed / wardrobe_cabinet": 250,
            "bed / chair": 201,
            "dressing_table / chair": 191,
            "rug / bed": 183,
            "bed / bed": 181,
            "wardrobe_cabinet / bed": 178,
        },
    },
    "living_room": {
        "rooms": 3910,
        "objects_mean": 6.66,
        "objects_hist": {3: 242, 4: 430, 5: 564, 6: 618, 7: 650, 8: 535, 9: 477, 10: 394},
        "floor": {"median": (5.08, 5.08), "p10": (3.38, 3.3), "p90": (6.12, 5.85)},
        "nodes_per_room": {"cooc": 2.63, "wall": 2.42, "support": 1.09, "surround": 0.26},
        "categories": {
            "sofa": (99.6, 1.46, (1.07, 2.1, 0.89)),
            "table": (98.9, 1.2, (0.66, 1.06, 0.45)),
            "television": (44.4, 0.45, (0.1, 1.28, 0.77)),
            "tv_stand": (40.8, 0.42, (0.46, 1.6, 0.51)),
            "rug": (39.8, 0.43, (1.5, 2.5, 0.02)),
            "chair": (37.5, 0.57, (0.76, 0.7, 0.95)),
            "plant": (33.8, 0.51, (0.54, 0.59, 1.43)),
            "floor_lamp": (22.7, 0.29, (0.41, 0.38, 1.58)),
            "vase": (15.9, 0.18, (0.22, 0.22, 0.55)),
            "ottoman": (13.7, 0.17, (0.46, 0.6, 0.44)),
            "shelving": (12.5, 0.16, (0.4, 0.94, 2.0)),
            "fireplace": (11.7, 0.12, (0.38, 1.45, 1.06)),
            "desk": (11.5, 0.12, (0.68, 1.4, 0.75)),
            "wardrobe_cabinet": (9.8, 0.13, (0.52, 1.3, 2.15)),
            "heater": (8.5, 0.1, (0.1, 1.0, 0.59)),
            "laptop": (8.2, 0.08, (0.23, 0.32, 0.24)),
            "books": (6.8, 0.08, (0.22, 0.19, 0.22)),
            "table_and_chair": (5.3, 0.06, (1.31, 1.55, 0.93)),
            "table_lamp": (4.1, 0.05, (0.24, 0.2, 0.38)),
            "dresser": (3.9, 0.04, (0.48, 1.2, 0.91)),
            "stand": (3.4, 0.04, (0.47, 0.55, 0.68)),
            "clock": (0.1, 0.0, (0.03, 0.28, 0.28)),
        },
        "support": {
            "tv_stand / television": 1115,
            "table / television": 436,
            "table / vase": 293,
            "table / sofa": 239,
            "rug / table": 197,
            "rug / sofa": 132,
            "table / laptop": 112,
            "table / plant": 91,
            "rug / sofa+table": 80,
            "table / rug": 79,
        },
        "surround": {
            "sofa / sofa / sofa": 117,
            "sofa / sofa / table": 77,
            "sofa / chair / chair": 68,
            "sofa / table / sofa": 55,
            "sofa / floor_lamp / floor_lamp": 44,
            "chair / chair / table": 42,
            "sofa / plant / plant": 41,
            "sofa / table / table": 41,
            "chair / table / chair": 40,
            "table / chair / chair": 31,
        },
        "cooc": {
            "sofa / table": 2179,
            "sofa / sofa": 486,
            "sofa / rug": 456,
            "sofa / plant": 404,
            "sofa / chair": 347,
            "sofa / floor_lamp": 330,
            "rug / table": 320,
            "rug / sofa": 306,
            "desk / chair": 305,
            "sofa / ottoman": 219,
        },
    },
    "kitchen": {
        "rooms": 5936,
        "objects_mean": 5.96,
        "objects_hist": {3: 722, 4: 950, 5: 1003, 6: 958, 7: 896, 8: 609, 9: 453, 10: 345},
        "floor": {"median": (4.37, 4.0), "p10": (2.64, 2.51), "p90": (5.71, 5.32)},
        "nodes_per_room": {"cooc": 2.78, "wall": 2.34, "surround": 0.39, "support": 0.06},
        "categories": {
            "kitchen_cabinet": (98.0, 4.47, (0.62, 0.8, 0.95)),
            "table_and_chair": (35.7, 0.37, (1.31, 1.55, 0.93)),
            "chair": (23.8, 0.51, (0.5, 0.45, 0.97)),
            "table": (18.4, 0.2, (0.76, 1.2, 0.66)),
            "plant": (12.6, 0.16, (0.54, 0.59, 1.27)),
            "heater": (7.9, 0.08, (0.1, 1.0, 0.59)),
            "wardrobe_cabinet": (3.9, 0.05, (0.45, 0.8, 2.0)),
            "floor_lamp": (2.3, 0.03, (0.27, 0.38, 1.52)),
            "pet": (2.0, 0.02, (0.49, 0.25, 0.4)),
            "kitchen_set": (1.9, 0.02, (0.68, 2.91, 2.46)),
            "trash_can": (1.5, 0.02, (0.91, 1.07, 1.02)),
            "sink": (0.8, 0.01, (0.46, 0.74, 0.95)),
            "grill": (0.2, 0.0, (0.37, 0.31, 0.56)),
        },
        "support": {
            "kitchen_cabinet / kitchen_cabinet": 73,
            "chair / table": 59,
            "kitchen_cabinet / plant": 45,
            "table_and_chair / plant": 24,
            "table / plant": 22,
            "chair / kitchen_cabinet": 17,
            "kitchen_cabinet / sink": 17,
            "kitchen_cabinet / table": 11,
            "chair / plant": 8,
            "chair / heater": 7,
        },
        "surround": {
            "kitchen_cabinet / kitchen_cabinet / kitchen_cabinet": 1517,
            "table / chair / chair": 315,
            "chair / chair / chair": 135,
            "kitchen_cabinet / chair / chair": 121,
            "table_and_chair / chair / chair": 26,
            "kitchen_cabinet / kitchen_cabinet / table_and_chair": 21,
            "chair / chair / table": 19,
            "chair / table / chair": 18,
            "kitchen_cabinet / table_and_chair / kitchen_cabinet": 15,
            "table_and_chair / kitchen_cabinet / kitchen_cabinet": 10,
        },
        "cooc": {
            "kitchen_cabinet / kitchen_cabinet": 12951,
            "kitchen_cabinet / table_and_chair": 436,
            "chair / chair": 418,
            "kitchen_cabinet / chair": 326,
            "table_and_chair / kitchen_cabinet": 218,
            "kitchen_cabinet / table": 208,
            "table / chair": 172,
            "kitchen_cabinet / plant": 172,
            "table_and_chair / plant": 149,
            "table_and_chair / heater": 112,
        },
    },
    "office": {
        "rooms": 3774,
        "objects_mean": 5.73,
        "objects_hist": {3: 591, 4: 617, 5: 698, 6: 587, 7: 484, 8: 361, 9: 280, 10: 156},
        "floor": {"median": (4.55, 4.09), "p10": (2.72, 2.52), "p90": (5.99, 5.7)},
        "nodes_per_room": {"cooc": 2.62, "wall": 1.95, "support": 0.93, "surround": 0.12},
        "categories": {
            "chair": (86.3, 1.47, (0.59, 0.61, 1.04)),
            "desk": (82.7, 0.98, (0.75, 1.5, 0.75)),
            "computer": (63.9, 0.76, (0.36, 0.65, 0.52)),
            "sofa": (37.4, 0.46, (1.01, 2.02, 0.87)),
            "laptop": (27.7, 0.31, (0.23, 0.32, 0.24)),
            "shelving": (26.3, 0.4, (0.4, 0.94, 1.85)),
            "table": (22.5, 0.25, (0.66, 1.02, 0.45)),
            "wardrobe_cabinet": (20.7, 0.3, (0.52, 1.2, 2.11)),
            "books": (17.5, 0.27, (0.22, 0.19, 0.22)),
            "table_lamp": (17.3, 0.2, (0.35, 0.16, 0.45)),
            "workplace": (16.3, 0.18, (1.8, 3.22, 1.64)),
            "stand": (7.8, 0.1, (0.46, 0.5, 0.64)),
            "whiteboard": (4.8, 0.05, (0.5, 0.7, 1.41)),
            "clock": (0.1, 0.0, (0.03, 0.28, 0.28)),
        },
        "support": {
            "desk / computer": 1184,
            "desk / laptop": 328,
            "desk / computer+table_lamp": 204,
            "chair / computer": 127,
            "desk / computer+laptop": 125,
            "desk / books+computer": 99,
            "desk / laptop+table_lamp": 81,
            "shelving / books": 58,
            "desk / table_lamp": 57,
            "workplace / computer+computer": 57,
        },
        "surround": {
            "desk / chair / chair": 61,
            "workplace / chair / chair": 36,
            "chair / chair / chair": 36,
            "chair / desk / chair": 15,
            "shelving / shelving / shelving": 14,
            "chair / chair / table": 13,
            "chair / chair / desk": 11,
            "desk / desk / chair": 10,
            "chair / chair / shelving": 8,
            "desk / chair / desk": 8,
        },
        "cooc": {
            "desk / chair": 3118,
            "sofa / table": 405,
            "computer / books": 372,
            "computer / laptop": 364,
            "chair / chair": 360,
            "computer / table_lamp": 340,
            "workplace / chair": 318,
            "computer / computer": 278,
            "desk / desk": 265,
            "workplace / computer": 209,
        },
    },
}


def objects_per_room(scenes: list[Scene]) -> tuple[dict[int, int], float]:
    """Histogram {count: rooms} of objects besides floor and walls, and its mean."""
    n = np.array([len(s.furniture) for s in scenes])
    hist = {int(k): int(v) for k, v in zip(*np.unique(n, return_counts=True), strict=True)}
    return hist, float(n.mean()) if len(n) else 0.0


def category_table(scenes: list[Scene]) -> dict[str, tuple[float, float, tuple]]:
    """Per category: (% of rooms with it, mean count per room, median size f x s x h)."""
    counts: dict[str, list[int]] = {}
    sizes: dict[str, list] = {}
    for i, s in enumerate(scenes):
        for o in s.furniture:
            counts.setdefault(o.category, [0] * len(scenes))[i] += 1
            sizes.setdefault(o.category, []).append(o.size)
    out = {}
    for c, v in sorted(counts.items(), key=lambda kv: -sum(kv[1])):
        v = np.array(v)
        med = tuple(float(x) for x in np.median(np.array(sizes[c]), axis=0))
        out[c] = (100.0 * float((v > 0).mean()), float(v.mean()), med)
    return out


def floor_percentiles(scenes: list[Scene]) -> dict[str, tuple[float, float]]:
    """Floor front x side (= x and y lengths): median and 10th / 90th percentiles."""
    f = np.array([s.floor.size[:2] for s in scenes])
    q = {k: np.percentile(f, p, axis=0) for k, p in (("median", 50), ("p10", 10), ("p90", 90))}
    return {k: (round(float(v[0]), 2), round(float(v[1]), 2)) for k, v in q.items()}


def cooccurrence(scenes: list[Scene], labels: list[str] | None = None) -> tuple[np.ndarray, list]:
    """P(c1 | c2) = N(c1, c2) / N(c2) over scenes (the paper's definition), and the labels.

    Entry [i, j] is the fraction of the scenes containing label j that also contain label i
    (the diagonal is 1 where the label occurs; columns of absent labels are 0).
    """
    if labels is None:
        labels = [c for c in labels_for(scenes[0].room_type) if c not in (FLOOR, WALL)]
    index = {c: i for i, c in enumerate(labels)}
    has = np.zeros((len(scenes), len(labels)))
    for k, s in enumerate(scenes):
        for o in s.furniture:
            if o.category in index:
                has[k, index[o.category]] = 1
    both = has.T @ has  # N(c1, c2)
    n = has.sum(0)
    return np.divide(both, n[None, :], out=np.zeros_like(both), where=n[None, :] > 0), labels


# moved up a layer: they count the groups of the rooms' hierarchies
_MOVED_TO_GROUPS = ("support_nodes", "surround_nodes", "scene_stats", "compare", "markdown_table")


def __getattr__(name: str):
    """The names that moved say where they went."""
    if name in _MOVED_TO_GROUPS:
        raise ImportError(
            f"grains_lite.scenes.stats.{name} moved to grains_lite.structure.groups.{name}",
            name=name,
        )
    raise AttributeError(f"module 'grains_lite.scenes.stats' has no attribute {name!r}")
