"""Scenes as labelled oriented boxes, their ``.jsonl`` files, and validation (docs/method.md, section 1).

Taught in ``notebooks/01_scenes_and_data.ipynb``.

Conventions: metres, right-handed, z up, floor top at z = 0, room centred on the origin.
A box has a ``category``, a ``center`` (x, y, z; z is the middle of its height), a ``size``
(front extent, side extent, height) and a ``yaw`` (radians, counter-clockwise about +z).
Its front axis is its local +x, so it faces (cos yaw, sin yaw). Floor and walls are boxes
too; a wall's front faces into the room. One scene per line:

    {"room_type": "bedroom", "id": "...", "objects": [{"category": "floor", ...}, ...]}

Every problem found while reading is a :class:`Problem` naming the file, the line, the scene
id and the field; loading raises one :class:`SceneFormatError` that lists all of them.

Limits (so that every command's work on a valid file is bounded): at most
:data:`MAX_OBJECTS` boxes per scene, floor and walls included; every size between
:data:`MIN_LENGTH` and :data:`MAX_LENGTH` metres, every centre coordinate within
:data:`MAX_COORD` metres of the origin, every yaw within :data:`MAX_YAW` radians of 0, and
every line at most :data:`MAX_LINE_CHARS` characters. A command writes at most
:data:`MAX_SCENES` scenes in one run (streamed to disk), :data:`MAX_SCENES_IN_MEMORY` where
it keeps them all (``sample --trees/--guide/--resolve``, ``report``).
"""

from __future__ import annotations

import gzip
import json
import math
import os
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from grains_lite.atomic import atomic_write  # noqa: F401  (also imported from here)
from grains_lite.scenes.labels import FLOOR, LABELS, WALL

# Numbers are written rounded: 0.1 mm for lengths, 1e-6 rad for angles.
LENGTH_DIGITS = 4
ANGLE_DIGITS = 6

# The limits of a valid scene (docs/geometry_contract.md, "Limits").
MAX_OBJECTS = 200  # boxes per scene, floor and walls included
MIN_LENGTH = 10.0**-LENGTH_DIGITS  # m: the smallest size a file can hold (0.1 mm)
MAX_LENGTH = 100.0  # m: the largest size of any box, floor included
MAX_COORD = 100.0  # m: the farthest a centre coordinate may be from the origin
MAX_YAW = 4 * math.pi  # rad: two full turns either way
MAX_LINE_CHARS = 1_000_000  # one scene line (200 boxes take about 25,000)
MAX_SCENES = 1_000_000  # scenes one command writes, streamed
MAX_SCENES_IN_MEMORY = 100_000  # scenes one command holds at once


@dataclass(frozen=True)
class Box:
    """One labelled oriented box."""

    category: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]  # (front, side, height)
    yaw: float = 0.0

    @property
    def front(self) -> np.ndarray:
        """Unit vector (x, y) the box faces."""
        return np.array([math.cos(self.yaw), math.sin(self.yaw)])

    @property
    def bottom(self) -> float:
        return self.center[2] - self.size[2] / 2

    @property
    def top(self) -> float:
        return self.center[2] + self.size[2] / 2

    def corners2d(self) -> np.ndarray:
        """The four footprint corners, shape (4, 2), anticlockwise."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hf, hs = self.size[0] / 2, self.size[1] / 2
        local = np.array([[hf, hs], [-hf, hs], [-hf, -hs], [hf, -hs]])
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + np.array(self.center[:2])

    def to_dict(self) -> dict:
        return {
            "category": self.category,
            "center": [round(float(v), LENGTH_DIGITS) for v in self.center],
            "size": [round(float(v), LENGTH_DIGITS) for v in self.size],
            "yaw": round(float(self.yaw), ANGLE_DIGITS),
        }


@dataclass
class Scene:
    """A room: its type, an id and its boxes (exactly one floor and four walls)."""

    room_type: str
    id: str
    objects: list[Box] = field(default_factory=list)

    @property
    def floor(self) -> Box:
        return next(o for o in self.objects if o.category == FLOOR)

    @property
    def walls(self) -> list[Box]:
        return [o for o in self.objects if o.category == WALL]

    @property
    def furniture(self) -> list[Box]:
        """Every object that is neither floor nor wall."""
        return [o for o in self.objects if o.category not in (FLOOR, WALL)]

    def to_dict(self) -> dict:
        return {
            "room_type": self.room_type,
            "id": self.id,
            "objects": [o.to_dict() for o in self.objects],
        }

    def to_json(self) -> str:
        """One compact line, with rounded numbers (the file format)."""
        return json.dumps(self.to_dict(), separators=(",", ":"))


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a scene file: where it is and what it is."""

    path: str
    line: int
    scene_id: str | None
    field: str
    message: str

    def __str__(self) -> str:
        scene = f"scene {self.scene_id!r}" if self.scene_id is not None else "scene ?"
        return f"{self.path}:{self.line}: {scene}: {self.field}: {self.message}"


class SceneFormatError(ValueError):
    """Raised when a scene file or scene is invalid; ``.problems`` lists every fault."""

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        more = len(self.problems) - 1
        tail = f" (and {more} more problem(s); grains-lite validate lists them)" if more else ""
        super().__init__(f"{self.problems[0]}{tail}" if self.problems else "no problem")

    def details(self) -> str:
        """Every problem, one a line."""
        return "\n".join(str(p) for p in self.problems)


def _number_problems(value, name: str, length: int | None, positive: bool) -> list[str]:
    """Messages for a number or a list of numbers that is not what it should be (sizes when
    ``positive``, else centre coordinates or, with no ``length``, a yaw)."""
    values = value if length is not None else [value]
    if length is not None and (not isinstance(value, list) or len(value) != length):
        return [f"{name}: expected a list of {length} numbers, got {value!r}"]
    out = []
    for i, v in enumerate(values):
        where = f"{name}[{i}]" if length is not None else name
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            out.append(f"{where}: expected a number, got {v!r}")
        elif not math.isfinite(v):
            out.append(f"{where}: non-finite number {v!r}")
        elif positive and v <= 0:
            out.append(f"{where}: non-positive size {v!r}")
        elif positive and not MIN_LENGTH <= v <= MAX_LENGTH:
            out.append(f"{where}: size {v!r} m outside [{MIN_LENGTH}, {MAX_LENGTH}]")
        elif not positive and length is not None and abs(v) > MAX_COORD:
            out.append(f"{where}: coordinate {v!r} m farther than {MAX_COORD} from the origin")
        elif length is None and abs(v) > MAX_YAW:
            out.append(f"{where}: yaw {v!r} rad beyond {MAX_YAW:.4f} (two turns)")
    return out


def check_scene_dict(d: object, room: str | None = None) -> list[tuple[str, str]]:
    """Every fault of one decoded scene line, as (field, message) pairs."""
    if not isinstance(d, dict):
        return [("scene", f"expected a JSON object, got {type(d).__name__}")]
    faults: list[tuple[str, str]] = []
    for key in sorted(set(d) - {"room_type", "id", "objects"}):
        faults.append((key, "unexpected field"))
    room_type = d.get("room_type")
    if room_type not in LABELS:
        faults.append(("room_type", f"unknown room type {room_type!r}"))
        labels = None
    else:
        labels = LABELS[room_type]
        if room is not None and room_type != room:
            faults.append(("room_type", f"expected {room!r}, got {room_type!r}"))
    if not isinstance(d.get("id"), str):
        faults.append(("id", f"expected a string, got {d.get('id')!r}"))
    objects = d.get("objects")
    if not isinstance(objects, list):
        return faults + [("objects", f"expected a list, got {objects!r}")]
    if len(objects) > MAX_OBJECTS:
        return faults + [("objects", f"{len(objects)} objects, more than {MAX_OBJECTS}")]
    floors = walls = 0
    for i, o in enumerate(objects):
        where = f"objects[{i}]"
        if not isinstance(o, dict):
            faults.append((where, f"expected an object, got {o!r}"))
            continue
        for key in sorted(set(o) - {"category", "center", "size", "yaw"}):
            faults.append((f"{where}.{key}", "unexpected field"))
        cat = o.get("category")
        if not isinstance(cat, str):
            faults.append((f"{where}.category", f"expected a string, got {cat!r}"))
        elif labels is not None and cat not in labels:
            faults.append((f"{where}.category", f"{cat!r} is not in the {room_type} label set"))
        floors += cat == FLOOR
        walls += cat == WALL
        for key, length, positive in (
            ("center", 3, False),
            ("size", 3, True),
            ("yaw", None, False),
        ):
            if key not in o:
                faults.append((f"{where}.{key}", "missing"))
                continue
            for msg in _number_problems(o[key], key, length, positive):
                name, _, text = msg.partition(": ")
                faults.append((f"{where}.{name}", text))
    if floors != 1:
        faults.append(("objects", f"expected exactly one floor, found {floors}"))
    if walls != 4:
        faults.append(("objects", f"expected exactly four walls, found {walls}"))
    return faults


def scene_from_dict(d: dict) -> Scene:
    """Build a :class:`Scene` from an already checked dict."""
    objects = [
        Box(
            o["category"],
            tuple(float(v) for v in o["center"]),
            tuple(float(v) for v in o["size"]),
            float(o["yaw"]),
        )
        for o in d["objects"]
    ]
    return Scene(d["room_type"], d["id"], objects)


def _open_text(path: Path, mode: str):
    if path.suffix == ".gz":
        return gzip.open(path, mode + "t", encoding="utf-8")
    return open(path, mode, encoding="utf-8")


def _lines(path: Path) -> Iterator[tuple[int, str | None]]:
    """(line number, text) of a scene file; text None for a line longer than MAX_LINE_CHARS."""
    with _open_text(path, "r") as f:
        lineno = 0
        while text := f.readline(MAX_LINE_CHARS + 1):
            lineno += 1
            if len(text) > MAX_LINE_CHARS and not text.endswith("\n"):
                while (rest := f.readline(MAX_LINE_CHARS)) and not rest.endswith("\n"):
                    pass
                yield lineno, None
            else:
                yield lineno, text


def check_file(
    path: str | os.PathLike, room: str | None = None
) -> tuple[list[Scene], list[Problem]]:
    """Read a ``.jsonl`` (or ``.jsonl.gz``) file; return the good scenes and every problem.

    A file that is not UTF-8 text (or not gzip, for ``.gz``) is one problem, on the line
    where reading stopped; a missing or unreadable file raises OSError."""
    path = Path(path)
    scenes, problems = [], []
    seen_ids: dict[str, int] = {}
    lineno = 0
    try:
        for lineno, text in _lines(path):
            if text is None:
                problems.append(
                    Problem(str(path), lineno, None, "line", f"longer than {MAX_LINE_CHARS} chars")
                )
                continue
            if not text.strip():
                continue
            try:
                d = json.loads(text)
            except json.JSONDecodeError as e:
                problems.append(
                    Problem(str(path), lineno, None, "json", f"malformed JSON: {e.msg}")
                )
                continue
            except (ValueError, RecursionError) as e:  # 5,000-digit numbers, deep nesting
                msg = str(e).splitlines()[0] if str(e) else "nested too deeply"
                problems.append(Problem(str(path), lineno, None, "json", f"unreadable: {msg}"))
                continue
            scene_id = d.get("id") if isinstance(d, dict) else None
            scene_id = scene_id if isinstance(scene_id, str) else None
            faults = check_scene_dict(d, room)
            if scene_id is not None and scene_id in seen_ids:
                faults.append(("id", f"duplicate id, first on line {seen_ids[scene_id]}"))
            elif scene_id is not None:
                seen_ids[scene_id] = lineno
            problems += [Problem(str(path), lineno, scene_id, fld, msg) for fld, msg in faults]
            if not faults:
                scenes.append(scene_from_dict(d))
    except UnicodeDecodeError:
        problems.append(Problem(str(path), lineno + 1, None, "file", "not UTF-8 text"))
    except (gzip.BadGzipFile, EOFError, zlib.error) as e:
        problems.append(Problem(str(path), lineno + 1, None, "file", f"bad gzip data ({e})"))
    return scenes, problems


def scene_lines(path: str | os.PathLike) -> list[int]:
    """The line number of every non-blank line of a scene file: of each scene, in order, for a
    file that :func:`load_scenes` reads without a problem (to name the line of a scene that a
    later check refuses)."""
    return [n for n, text in _lines(Path(path)) if text is None or text.strip()]


def load_scenes(path: str | os.PathLike, room: str | None = None) -> list[Scene]:
    """All scenes of a file; raises :class:`SceneFormatError` listing every problem."""
    scenes, problems = check_file(path, room)
    if problems:
        raise SceneFormatError(problems)
    return scenes


def iter_lines(scenes: Iterable[Scene]) -> Iterator[str]:
    for s in scenes:
        yield s.to_json() + "\n"


def save_scenes(path: str | os.PathLike, scenes: Iterable[Scene]) -> None:
    """Write scenes one per line, atomically; ``.gz`` paths are gzip-compressed."""
    path = Path(path)

    def write(tmp: str) -> None:
        if path.suffix == ".gz":
            # mtime=0 keeps the compressed bytes identical for identical scenes.
            with (
                open(tmp, "wb") as raw,
                gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0) as gz,
            ):
                for line in iter_lines(scenes):
                    gz.write(line.encode("utf-8"))
        else:
            with open(tmp, "w", encoding="utf-8") as f:
                f.writelines(iter_lines(scenes))

    atomic_write(path, write)


def box_array(boxes: Iterable[Box]) -> np.ndarray:
    """Boxes as an (N, 7) float array: cx, cy, cz, front, side, height, yaw."""
    rows = [(*b.center, *b.size, b.yaw) for b in boxes]
    return np.array(rows, dtype=float).reshape(-1, 7)


def boxes_from_array(categories: Iterable[str], arr: np.ndarray) -> list[Box]:
    """The inverse of :func:`box_array`."""
    return [
        Box(
            c,
            (float(r[0]), float(r[1]), float(r[2])),
            (float(r[3]), float(r[4]), float(r[5])),
            float(r[6]),
        )
        for c, r in zip(categories, np.asarray(arr, dtype=float), strict=True)
    ]
