"""Label sets of the four room types, in the authors' one-hot order (docs/method.md, section 2).

Taught in ``notebooks/01_scenes_and_data.ipynb``. The order of each list is the order of the
one-hot label vector in the authors' data files, so it must never be sorted or changed.
"""

from __future__ import annotations

ROOM_TYPES: tuple[str, ...] = ("bedroom", "living_room", "kitchen", "office")

LABELS: dict[str, tuple[str, ...]] = {
    "bedroom": (
        "bed", "wardrobe_cabinet", "floor_lamp", "television", "stand", "chair", "rug",
        "desk", "computer", "table_lamp", "shelving", "dressing_table", "laptop", "mirror",
        "table", "tv_stand", "ottoman", "sofa", "floor", "wall",
    ),
    "living_room": (
        "chair", "sofa", "table", "plant", "television", "rug", "shelving", "books",
        "tv_stand", "floor_lamp", "vase", "ottoman", "wardrobe_cabinet", "desk", "fireplace",
        "clock", "heater", "laptop", "table_lamp", "stand", "table_and_chair", "dresser",
        "wall", "floor",
    ),
    "kitchen": (
        "kitchen_cabinet", "chair", "table", "plant", "table_and_chair", "wardrobe_cabinet",
        "heater", "floor_lamp", "pet", "kitchen_set", "trash_can", "sink", "grill", "wall",
        "floor",
    ),
    "office": (
        "chair", "desk", "computer", "books", "shelving", "sofa", "table", "laptop",
        "wardrobe_cabinet", "table_lamp", "workplace", "clock", "stand", "whiteboard",
        "wall", "floor",
    ),
}  # fmt: skip

FLOOR = "floor"
WALL = "wall"
RUG = "rug"  # lies on the floor under other objects: never counted as a collision


def labels_for(room_type: str) -> tuple[str, ...]:
    """The label set of ``room_type``; a clear ``KeyError`` names the known room types."""
    try:
        return LABELS[room_type]
    except KeyError:
        raise KeyError(
            f"unknown room type {room_type!r}; expected one of {', '.join(ROOM_TYPES)}"
        ) from None


def label_index(room_type: str, category: str) -> int:
    """Position of ``category`` in the one-hot label vector of ``room_type``."""
    labels = labels_for(room_type)
    try:
        return labels.index(category)
    except ValueError:
        raise KeyError(f"category {category!r} is not in the {room_type} label set") from None
