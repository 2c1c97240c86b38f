"""The authors' data files: reading and writing boxes.mat, ops.mat and relpos.mat (docs/method.md, section 7).

No lesson of its own: the trees it reads and writes are those of
``notebooks/03_hierarchies.ipynb``; the commands are ``grains-lite import-grains`` and
``grains-lite export-grains``. The original GRAINS code stores a training set as three MATLAB
files, one column per item, rooms concatenated:

- ``boxes.mat``, variable ``boxes``, shape (3 + K, 25 N): per room 25 leaf slots, each
  [3 sizes, K-way one-hot label]; unused slots all zero. Sizes are (front, up, side).
- ``ops.mat``, variable ``ops``, shape (50, N), int16: the room's nodes in post-order with
  the authors' codes (0 BOX, 1 SUPPORT, 2 CO-OCCURRENCE, 3 SURROUND, 4 ROOT, 5 WALL; note
  that their 4 is our ROOT and their 5 our WALL), padded with -1.
- ``relpos.mat``, variable ``relposes``, shape (28, 50 N): per room 50 slots of 28-D vectors,
  in the order a stack machine consumes them (see :func:`parse_room`).

All lengths (sizes, and the offsets at indices 1 and 2 of the 28-D vectors) are divided by
one global scale, 7 m for the authors' bedrooms.

Frame mapping. The authors work in a right-handed frame with y up; their top view is the x-z
plane. A box's side axis in their encoder is ``cross(front, up)``. Ours (right-handed, z up)
is the front turned anticlockwise seen from above, which is ``cross(up, front)``: the
opposite direction. We map their frame to ours by the proper rotation
(x, y, z)_ours = (x, -z, y)_theirs, which keeps every room as it physically is (no mirror
image), and so every 28-D vector changes as axis 2 reverses (:func:`flip_side_axis`):

- index 0 (their angle, measured from the front towards their side axis): negated; 0 degrees
  stays -1;
- index 2 (offset on axis 2): negated;
- edge-pair class on axis 2: c -> 3 - c (the four gaps swap ends: rmin - tmax <-> rmax - tmin,
  rmin - tmin <-> rmax - tmax);
- alignment: "front = +axis 2" <-> "front = -axis 2"; attachment and axis 1 unchanged.

The check that this is right: the authors' ``sortWalls_v2.m`` puts wall 1 behind the floor's
front, wall 2 on its ``cross(front, up)`` side, then wall 3 and wall 4 opposite; with the
mapping above that order is anticlockwise seen from above and matches our geometry contract
(wall at x = -Lx/2 first, then y = -Ly/2, x = +Lx/2, y = +Ly/2). The mapping is an
involution, so export applies the same function: export then import gives back the same
vectors exactly. Sizes (front, up, side) become our (front, side, height). One consequence on
the trees: the authors order a SURROUND's two flankers by their angle around the centre
measured towards their side axis, i.e. clockwise in our frame; import swaps the two flankers
(and their vectors) into our anticlockwise order and export swaps them back. The authors'
``genOffsetRep.m`` measures every vector against group boxes (a WALL node's box bounds the
wall and its group) and the ROOT's as a chain, exactly as :mod:`grains_lite.structure.reconstruct`
reads them with ``convention="chain"``. Our own ROOT vectors relate other boxes
(``convention``, by default :data:`grains_lite.structure.tree.ROOT_CONVENTION`): import rewrites the ROOT's chain in ours and
export writes it back as a chain, both measured on the room the vectors place
(:func:`root_relpos_of_room`, :func:`root_relpos_as_chain`); ties between equally close edge
pairs may then break the other way, which places the same room.

Reading is strict about the files and lenient about rooms. A malformed file (missing or
misnamed variable, wrong shapes, a label count that is not the room type's, rooms whose ops do
not reduce to one node) raises :class:`GrainsFormatError` naming the file and the variable,
and nothing is written. A bad room among good ones is skipped with its reason (non-finite
numbers, a label that is not one-hot, ops that need more boxes than the room holds, a tree
that is not floor + four walls under a ROOT); a degenerate box size is clipped to
:data:`grains_lite.scenes.geometry.GRID_SIZE` (the size grid) and the room counted as repaired.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from grains_lite.atomic import atomic_write, transaction
from grains_lite.scenes.format import (
    Box,
    Scene,
    box_array,
    check_scene_dict,
)
from grains_lite.scenes.geometry import GRID_SIZE
from grains_lite.scenes.labels import FLOOR, WALL, labels_for
from grains_lite.structure import placement
from grains_lite.structure import relpos as rp
from grains_lite.structure.hierarchy import (
    Hierarchy,
    build_hierarchy,
    hierarchy_to_dict,
    refresh,
    relpos_pairs,
)
from grains_lite.structure.reconstruct import placed_copy, reconstruct
from grains_lite.structure.relpos import encode_many
from grains_lite.structure.tree import ARITY, ROOT_CONVENTION, Node, NodeType, copy_tree

LEAF_SLOTS = 25  # box slots per room
OP_SLOTS = 50  # op slots and relpos slots per room
PAD = -1  # padding op code
# the 116 bytes of text of every .mat header (scipy's carry the time of writing)
MAT_HEADER = b"MATLAB 5.0 MAT-file, written by grains_lite".ljust(116)
DEFAULT_SCALE = 7.0  # m per unit of the authors' files

VARIABLES = {"boxes": "boxes", "ops": "ops", "relpos": "relposes"}

# The authors' op codes and ours (their 4 is ROOT and 5 is WALL; ours the other way round).
FROM_GRAINS: dict[int, NodeType] = {
    0: NodeType.BOX,
    1: NodeType.SUPPORT,
    2: NodeType.COOC,
    3: NodeType.SURROUND,
    4: NodeType.ROOT,
    5: NodeType.WALL,
}
TO_GRAINS: dict[NodeType, int] = {t: c for c, t in FROM_GRAINS.items()}

# Per authors' code: stack pops (children) and stack pushes; arity - 1 relpos vectors.
_ARITY_BY_CODE = np.array([ARITY[FROM_GRAINS[c]] for c in range(6)])

# Index ranges inside one 28-D vector (docs/method.md, section 3).
_ANGLE, _OFF1, _OFF2 = 0, 1, 2
_CLASS = slice(3, 19)
_ALIGN_PLUS2, _ALIGN_MINUS2 = 26, 27


class GrainsFormatError(ValueError):
    """A whole file is unusable; the message names the file and the variable."""


# --- conversions -----------------------------------------------------------------------------


def flip_side_axis(vecs: np.ndarray) -> np.ndarray:
    """Reverse axis 2 of 28-D vectors (shape (..., 28)); the frame change both ways.

    Negates the angle (exactly: 0 degrees, written -1, stays -1, and +1 becomes -1) and the
    axis-2 offset, maps the axis-2 edge-pair class c to 3 - c and swaps the alignment classes
    "+axis 2" and "-axis 2". Works on any real values (network outputs too). An involution
    on angles in [-1, 1).
    """
    v = np.asarray(vecs, dtype=float)
    out = v.copy()
    angle = v[..., _ANGLE]
    out[..., _ANGLE] = np.where(np.abs(angle) == 1.0, -1.0, -angle)
    out[..., _OFF2] = -v[..., _OFF2]
    classes = v[..., _CLASS].reshape(*v.shape[:-1], 4, 4)  # [axis-2 class, axis-1 class]
    out[..., _CLASS] = classes[..., ::-1, :].reshape(*v.shape[:-1], 16)
    out[..., _ALIGN_PLUS2] = v[..., _ALIGN_MINUS2]
    out[..., _ALIGN_MINUS2] = v[..., _ALIGN_PLUS2]
    return out


def relpos_from_grains(vecs: np.ndarray, scale: float = DEFAULT_SCALE) -> np.ndarray:
    """Their normalised 28-D vectors (..., 28) -> ours (offsets in metres, our frame)."""
    out = flip_side_axis(vecs)
    out[..., [_OFF1, _OFF2]] *= scale
    return out


def relpos_to_grains(vecs: np.ndarray, scale: float = DEFAULT_SCALE) -> np.ndarray:
    """Our 28-D vectors (..., 28) -> theirs; the exact inverse of :func:`relpos_from_grains`."""
    out = flip_side_axis(vecs)
    out[..., [_OFF1, _OFF2]] /= scale
    return out


def sizes_from_grains(sizes: np.ndarray, scale: float = DEFAULT_SCALE) -> np.ndarray:
    """Their (front, up, side) in units (..., 3) -> our (front, side, height) in metres."""
    s = np.asarray(sizes, dtype=float)
    return s[..., [0, 2, 1]] * scale


def sizes_to_grains(sizes: np.ndarray, scale: float = DEFAULT_SCALE) -> np.ndarray:
    """Our (front, side, height) in metres (..., 3) -> their (front, up, side) in units."""
    s = np.asarray(sizes, dtype=float)
    return s[..., [0, 2, 1]] / scale


# --- reading the files -----------------------------------------------------------------------


def read_mat(path: str | os.PathLike, variable: str) -> np.ndarray:
    """One variable of a MATLAB file as a 2-D array; clear errors naming file and variable."""
    import scipy.io

    path = Path(path)
    if not path.is_file():
        raise GrainsFormatError(f"{path}: no such file (expected variable {variable!r})")
    try:
        data = scipy.io.loadmat(path)
    except NotImplementedError:
        raise GrainsFormatError(
            f"{path}: a MATLAB v7.3 (HDF5) file, which this reader does not support; "
            f"re-save it in MATLAB with save('{path.name}', '{variable}', '-v7')"
        ) from None
    except Exception as e:  # scipy raises several types for non-MAT files
        raise GrainsFormatError(f"{path}: not a readable MATLAB file ({e})") from None
    names = sorted(k for k in data if not k.startswith("__"))
    if variable not in data:
        found = ", ".join(repr(n) for n in names) or "none"
        raise GrainsFormatError(f"{path}: no variable {variable!r} (variables found: {found})")
    arr = np.asarray(data[variable])
    if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.number):
        raise GrainsFormatError(
            f"{path}: variable {variable!r} must be a 2-D numeric matrix, "
            f"got shape {arr.shape} of {arr.dtype}"
        )
    return arr


@dataclass
class RawGrains:
    """The three variables of one data set, checked for shape and reshaped per room."""

    boxes: np.ndarray  # (N, 25, 3 + K)
    ops: np.ndarray  # (N, 50) int
    relposes: np.ndarray  # (N, 50, 28)
    paths: dict[str, str]

    @property
    def rooms(self) -> int:
        return len(self.ops)


def check_shapes(
    boxes: np.ndarray,
    ops: np.ndarray,
    relposes: np.ndarray,
    room_type: str,
    paths: dict[str, str] | None = None,
) -> RawGrains:
    """Check the three matrices against each other and the room type; reshape per room."""
    paths = paths or {k: f"{k}.mat" for k in VARIABLES}
    labels = labels_for(room_type)
    where = {k: f"{paths[k]}: variable {VARIABLES[k]!r}" for k in VARIABLES}
    if ops.ndim != 2 or ops.shape[0] != OP_SLOTS:
        raise GrainsFormatError(f"{where['ops']}: expected shape (50, N), got {ops.shape}")
    n = ops.shape[1]
    if n == 0:
        raise GrainsFormatError(f"{where['ops']}: holds no rooms (shape {ops.shape})")
    if not np.all(np.isfinite(ops)) or not np.all(ops == np.round(ops)):
        raise GrainsFormatError(f"{where['ops']}: op codes must be integers")
    k = len(labels)
    if boxes.ndim != 2 or boxes.shape[1] != LEAF_SLOTS * n:
        raise GrainsFormatError(
            f"{where['boxes']}: expected shape (3 + K, 25 x {n} rooms = {LEAF_SLOTS * n}), "
            f"got {boxes.shape}"
        )
    if boxes.shape[0] != 3 + k:
        raise GrainsFormatError(
            f"{where['boxes']}: {boxes.shape[0]} rows = 3 sizes + {boxes.shape[0] - 3} labels, "
            f"but {room_type} has {k} labels (expected {3 + k} rows)"
        )
    if relposes.ndim != 2 or relposes.shape != (rp.DIM, OP_SLOTS * n):
        raise GrainsFormatError(
            f"{where['relpos']}: expected shape (28, 50 x {n} rooms = {OP_SLOTS * n}), "
            f"got {relposes.shape}"
        )
    return RawGrains(
        boxes=np.asarray(boxes, dtype=float).T.reshape(n, LEAF_SLOTS, 3 + k),
        ops=np.asarray(ops).astype(np.int64).T.copy(),
        relposes=np.asarray(relposes, dtype=float).T.reshape(n, OP_SLOTS, rp.DIM),
        paths=dict(paths),
    )


def read_files(
    boxes_path: str | os.PathLike,
    ops_path: str | os.PathLike,
    relpos_path: str | os.PathLike,
    room_type: str,
) -> RawGrains:
    """Load and shape-check the three files."""
    paths = {"boxes": str(boxes_path), "ops": str(ops_path), "relpos": str(relpos_path)}
    arrays = {k: read_mat(paths[k], VARIABLES[k]) for k in VARIABLES}
    return check_shapes(arrays["boxes"], arrays["ops"], arrays["relpos"], room_type, paths)


def _op_faults(ops: np.ndarray) -> dict[int, str]:
    """Rooms with op codes that are not codes, or padding followed by codes (vectorised)."""
    faults: dict[int, str] = {}
    bad = (ops < PAD) | (ops > 5)
    padded = np.maximum.accumulate(ops == PAD, axis=1)
    bad |= padded & (ops != PAD)
    for r, j in np.argwhere(bad):
        if r not in faults:
            v = int(ops[r, j])
            why = "an op after the -1 padding" if PAD <= v <= 5 else "not an op code"
            faults[int(r)] = f"ops[{j}] = {v}: {why}"
    return faults


def reduce_faults(ops: np.ndarray) -> dict[int, str]:
    """Rooms whose ops do not reduce to exactly one node (vectorised stack-depth check).

    Rooms with invalid codes or codes after the padding are left out (:func:`_op_faults`
    reports them, and the room is skipped).
    """
    padded = np.maximum.accumulate(ops == PAD, axis=1)
    valid = (ops >= PAD) & (ops <= 5) & ~(padded & (ops != PAD))
    live = valid & (ops != PAD)
    codes = np.where(live, ops, 0)
    pops = np.where(live, _ARITY_BY_CODE[codes], 0)
    delta = np.where(live, 1 - pops, 0)
    depth_after = np.cumsum(delta, axis=1)
    depth_before = depth_after - delta
    underflow = live & (depth_before < pops)
    faults: dict[int, str] = {}
    for r in range(len(ops)):
        if not valid[r].all():
            continue
        hits = np.nonzero(underflow[r])[0]
        if hits.size:
            j = int(hits[0])
            faults[r] = (
                f"ops[{j}] = {int(ops[r, j])} needs {int(pops[r, j])} nodes on the stack, "
                f"finds {int(depth_before[r, j])}"
            )
        elif depth_after[r, -1] != 1:
            faults[r] = f"leaves {int(depth_after[r, -1])} nodes on the stack, expected 1"
    return faults


class RoomError(ValueError):
    """One room cannot be used; the message says why."""


def parse_room(
    ops: Sequence[int],
    boxes: np.ndarray,
    relposes: np.ndarray,
    labels: Sequence[str],
) -> Node:
    """Run the authors' stack machine on one room; return its tree in our conventions.

    ``ops`` in their codes (padding -1 allowed), ``boxes`` (25, 3 + K) with their sizes
    already converted to ours in metres and labels one-hot, ``relposes`` (50, 28) already
    converted to ours. BOX pushes the next box. SUPPORT, CO-OCCURRENCE and WALL pop the second
    child, then the first, and take the next vector. SURROUND pops the third child and takes
    a vector, pops the second and takes a vector, then pops the first. ROOT pops the fifth
    child and takes a vector, the fourth and a vector, the third and a vector, then the second
    and the first and takes the last vector. So each internal node consumes its vectors last
    child first, and ``Node.relpos`` is that run reversed (for ROOT: the chain floor->wall1,
    ..., wall3->wall4). A SURROUND's two flankers are ordered by angle around the centre in
    both conventions, but their angle (towards their side axis) runs clockwise in our frame:
    the flankers (and their two vectors) are swapped so that the tree follows ours
    (anticlockwise from the centre's front, as :mod:`grains_lite.structure.hierarchy` builds it); export
    swaps them back. Leaf ``object_index`` is the box slot. Leaf boxes get size and category; their position is left at the
    origin for :func:`grains_lite.structure.reconstruct.reconstruct` to fill in.
    """
    codes = [int(c) for c in ops]
    n_box = sum(1 for c in codes if c == 0)
    cats = [labels[i] for i in np.argmax(boxes[:n_box, 3:], axis=1)] if n_box else []
    sizes = np.asarray(boxes[:n_box, :3], dtype=float).tolist()
    if n_box > len(boxes):
        raise RoomError(f"ops use {n_box} boxes, more than the {len(boxes)} slots")
    stack: list[Node] = []
    next_box = next_vec = 0
    for j, code in enumerate(codes):
        if code == PAD:
            break
        t = FROM_GRAINS.get(code)
        if t is None:
            raise RoomError(f"ops[{j}] = {code}: not an op code")
        if t == NodeType.BOX:
            box = Box(cats[next_box], (0.0, 0.0, 0.0), tuple(sizes[next_box]), 0.0)
            stack.append(Node(NodeType.BOX, box=box, object_index=next_box))
            next_box += 1
            continue
        k = ARITY[t]
        if len(stack) < k:
            raise RoomError(f"ops[{j}] = {code} needs {k} nodes, the stack holds {len(stack)}")
        if next_vec + k - 1 > len(relposes):
            raise RoomError(f"ops use more than {len(relposes)} relative positions")
        children = stack[-k:]
        del stack[-k:]
        vecs = relposes[next_vec : next_vec + k - 1][::-1].copy()
        next_vec += k - 1
        if t == NodeType.SURROUND:  # their angle order is clockwise in our frame: reverse it
            children, vecs = [children[0], children[2], children[1]], vecs[::-1].copy()
        stack.append(Node(t, children=children, relpos=vecs))
    if len(stack) != 1:
        raise RoomError(f"ops leave {len(stack)} nodes on the stack, expected 1")
    return stack[0]


def check_tree(root: Node) -> str | None:
    """Why a tree is not floor + four walls under a ROOT (None when it is)."""
    if root.type != NodeType.ROOT:
        return f"the last op is {root.type.name}, not ROOT"
    first = root.children[0]
    if not (first.is_leaf and first.box.category == FLOOR):
        return "the ROOT's first child is not the floor box"
    for i, c in enumerate(root.children[1:], start=1):
        wall = c if c.is_leaf else (c.children[0] if c.type == NodeType.WALL else None)
        if wall is None or not wall.is_leaf or wall.box.category != WALL:
            return f"the ROOT's child {i + 1} is neither a wall box nor a WALL node"
    special = 0
    todo = [(c, True) for c in root.children]  # (node, is a child of the root)
    while todo:
        n, top = todo.pop()
        if n.is_leaf:
            special += n.box.category in (FLOOR, WALL)
        elif n.type == NodeType.ROOT or (n.type == NodeType.WALL and not top):
            return f"a {n.type.name} node below the top level"
        else:
            todo.extend((c, False) for c in n.children)
    if special != 5:
        return f"{special} floor/wall boxes in the tree, expected 5"
    return None


@dataclass
class ImportResult:
    """What an import produced and what it skipped or repaired, room by room."""

    scenes: list[Scene] = field(default_factory=list)
    trees: list[Node] = field(default_factory=list)
    rooms: list[int] = field(default_factory=list)  # file room index of each scene
    skipped: dict[int, str] = field(default_factory=dict)
    repaired: dict[int, list[str]] = field(default_factory=dict)
    read: int = 0

    def summary(self) -> dict:
        return {
            "rooms_read": self.read,
            "imported": len(self.scenes),
            "skipped": len(self.skipped),
            "repaired": len(self.repaired),
        }


def room_faults(raw: RawGrains) -> tuple[dict, dict, np.ndarray]:
    """Per-room faults found on the whole arrays at once.

    Returns (skipped: room -> reason, repaired: room -> notes, filled: (N, 25) slots in use).
    """
    skipped: dict[int, str] = {}
    repaired: dict[int, list[str]] = {}
    ops = raw.ops
    n_box = (ops == 0).sum(axis=1)
    live = (ops >= 1) & (ops <= 5)
    n_vec = np.where(live, _ARITY_BY_CODE[np.clip(ops, 0, 5)] - 1, 0).sum(axis=1)

    def skip(r: int, why: str) -> None:
        skipped.setdefault(int(r), why)

    for r, why in _op_faults(ops).items():
        skip(r, why)
    filled = np.any(raw.boxes != 0, axis=2)  # (N, 25)
    n_filled = filled.sum(axis=1)
    first_empty = np.where(~filled.all(axis=1), np.argmin(filled, axis=1), LEAF_SLOTS)
    for r in np.nonzero(n_box > LEAF_SLOTS)[0]:
        skip(r, f"ops use {n_box[r]} boxes, more than the {LEAF_SLOTS} slots")
    for r in np.nonzero((n_box != n_filled) | (first_empty < n_filled))[0]:
        skip(r, f"ops use {n_box[r]} boxes, box slots hold {n_filled[r]} (used slots first)")
    for r, j in np.argwhere(~np.isfinite(raw.boxes).all(axis=2)):
        skip(r, f"box slot {j}: non-finite value")
    for r, j in np.argwhere(~np.isfinite(raw.relposes).all(axis=2)):
        if j < n_vec[r]:
            skip(r, f"relpos slot {j}: non-finite value")
    used_vec = np.arange(OP_SLOTS)[None, :] < n_vec[:, None]
    empty_vec = used_vec & ~np.any(raw.relposes != 0, axis=2)
    for r, j in np.argwhere(empty_vec):
        skip(r, f"relpos slot {j} is all zero but the ops use it")
    onehot = raw.boxes[..., 3:]
    hot = onehot > 0.5
    not_onehot = filled & ((hot.sum(axis=2) != 1) | np.any((onehot < -0.5), axis=2))
    for r, j in np.argwhere(not_onehot):
        skip(r, f"box slot {j}: label vector is not one-hot")
    inexact = filled & ~not_onehot & np.any((onehot != 0) & (onehot != 1), axis=2)
    for r, j in np.argwhere(inexact):
        repaired.setdefault(int(r), []).append(f"box slot {j}: label not exactly 0/1, took argmax")
    return skipped, repaired, filled


def import_grains(
    boxes: str | os.PathLike,
    ops: str | os.PathLike,
    relpos: str | os.PathLike,
    room_type: str,
    scale: float = DEFAULT_SCALE,
    id_prefix: str | None = None,
    progress: bool = False,
    batched: bool = True,
    convention: str = ROOT_CONVENTION,
) -> ImportResult:
    """Read the three files into trees and reconstructed scenes (nothing is written here).

    Raises :class:`GrainsFormatError` for a malformed file; bad rooms are skipped and listed
    in ``result.skipped`` (room index -> reason), repaired ones in ``result.repaired``.
    Scene ids are ``<id_prefix>_<room index>`` (default prefix ``<room_type>_grains``).
    """
    raw = read_files(boxes, ops, relpos, room_type)
    return import_arrays(raw, room_type, scale, id_prefix, progress, batched, convention)


def import_arrays(
    raw: RawGrains,
    room_type: str,
    scale: float = DEFAULT_SCALE,
    id_prefix: str | None = None,
    progress: bool = False,
    batched: bool = True,
    convention: str = ROOT_CONVENTION,
) -> ImportResult:
    """:func:`import_grains` on arrays already read and shape-checked; the trees' ROOT vectors
    are rewritten in ``convention``.

    ``batched`` places all trees at once with :func:`place_many`; ``False`` calls
    :func:`grains_lite.structure.reconstruct.reconstruct` room by room (the reference, much slower).
    """
    if not scale > 0:
        raise ValueError(f"scale must be positive, got {scale}")
    labels = labels_for(room_type)
    prefix = id_prefix or f"{room_type}_grains"
    faults = reduce_faults(raw.ops)
    if faults:
        shown = "; ".join(f"room {r}: {why}" for r, why in list(faults.items())[:10])
        more = f" (and {len(faults) - 10} more)" if len(faults) > 10 else ""
        raise GrainsFormatError(
            f"{raw.paths['ops']}: variable 'ops': {len(faults)} of {raw.rooms} room(s) do not "
            f"reduce to one node: {shown}{more}"
        )
    skipped, repaired, filled = room_faults(raw)

    # Whole-array conversions: sizes to ours in metres (degenerate ones clipped), vectors too.
    sizes = sizes_from_grains(raw.boxes[..., :3], scale)
    with np.errstate(invalid="ignore"):
        tiny = filled[..., None] & (sizes < GRID_SIZE)
    for r, j, a in np.argwhere(tiny):
        if int(r) not in skipped:
            repaired.setdefault(int(r), []).append(
                f"box slot {j}: {('front', 'side', 'height')[a]} size {sizes[r, j, a]:.6g} m "
                f"clipped to {GRID_SIZE} m"
            )
    sizes = np.where(tiny, GRID_SIZE, sizes)
    boxes = np.concatenate([sizes, raw.boxes[..., 3:]], axis=2)
    vecs = relpos_from_grains(raw.relposes, scale)

    result = ImportResult(read=raw.rooms)
    rooms: Iterable[int] = range(raw.rooms)
    if progress:
        from tqdm import tqdm

        rooms = tqdm(rooms, desc="import", unit="room")
    parsed: list[tuple[int, Node]] = []
    for r in rooms:
        if r in skipped:
            continue
        try:
            root = parse_room(raw.ops[r], boxes[r], vecs[r], labels)
        except RoomError as e:
            skipped[r] = str(e)
            continue
        why = check_tree(root)
        if why is not None:
            skipped[r] = why
            continue
        parsed.append((r, root))
    ids = [f"{prefix}_{r:06d}" for r, _ in parsed]
    if batched:
        scenes = place_many([t for _, t in parsed], room_type, ids)
    else:
        scenes = [_place_one(t, room_type, i) for (_, t), i in zip(parsed, ids, strict=True)]
    for (r, root), scene in zip(parsed, scenes, strict=True):
        if isinstance(scene, str):
            skipped[r] = scene
            continue
        if convention != "chain":
            root.relpos = root_relpos_of_room(root, scene, convention)
        result.scenes.append(scene)
        result.trees.append(root)
        result.rooms.append(r)
    result.skipped = dict(sorted(skipped.items()))
    result.repaired = {r: v for r, v in sorted(repaired.items()) if r not in skipped}
    return result


def root_relpos_of_room(root: Node, scene: Scene, convention: str = ROOT_CONVENTION) -> np.ndarray:
    """An imported tree's ROOT vectors in ``convention``, measured on ``scene``, the room its
    chain placed (leaves in order)."""
    twin = copy_tree(root)
    for leaf, box in zip(twin.leaves(), scene.objects, strict=True):
        leaf.box = box
    return refresh(twin, convention).relpos


def root_relpos_as_chain(root: Node) -> np.ndarray:
    """Our ROOT's vectors as the authors' chain, measured on the room they place (a tree built
    from a scene has every box already; another one is placed first)."""
    if any(n.box is None for n in root.postorder()):
        root = placed_copy(root)
    pairs = relpos_pairs(root, "chain")
    return encode_many(box_array([r for r, _ in pairs]), box_array([t for _, t in pairs]))


def _place_one(root: Node, room_type: str, scene_id: str) -> Scene | str:
    """:func:`grains_lite.structure.reconstruct.reconstruct` on one tree, or why it failed."""
    try:  # the authors' ROOT vectors are a chain, whatever ours are
        scene = reconstruct(root, room_type, scene_id, convention="chain")
    except Exception as e:  # the placement of a malformed tree can fail in many ways
        return f"cannot place the tree: {type(e).__name__}: {e}"
    problems = check_scene_dict(scene.to_dict(), room_type)
    if problems:
        fld, msg = problems[0]
        return f"reconstructed scene is invalid: {fld}: {msg}"
    return scene


def place_many(roots: Sequence[Node], room_type: str, ids: Sequence[str]) -> list[Scene | str]:
    """:func:`grains_lite.structure.reconstruct.reconstruct` for many trees at once, floors at the
    origin, the ROOT's vectors read as the authors' chain.

    The trees are flattened in pre-order and placed together by
    :func:`grains_lite.structure.placement.place_flat` (float64, every one-hot block by
    argmax): about 50 times faster than one tree at a time on thousands of rooms. Tests check
    that it agrees with ``reconstruct``. Returns a scene per tree, or a string saying why a
    tree could not be placed.
    """
    if not roots:
        return []
    flat, nodes = placement.flatten(roots)
    placed = placement.place_flat(flat, "chain")
    boxes = placed.leaf_boxes().numpy()
    starts = np.searchsorted(flat.tree[placed.order], np.arange(len(roots) + 1))
    out: list[Scene | str] = []
    for t, sid in enumerate(ids):
        rows = range(starts[t], starts[t + 1])
        if not np.all(np.isfinite(boxes[starts[t] : starts[t + 1]])):
            out.append("cannot place the tree: non-finite position")
            continue
        objects = [
            Box(
                nodes[placed.order[i]].box.category,
                (float(boxes[i, 0]), float(boxes[i, 1]), float(boxes[i, 2])),
                (float(boxes[i, 3]), float(boxes[i, 4]), float(boxes[i, 5])),
                float(boxes[i, 6]),
            )
            for i in rows
        ]
        out.append(Scene(room_type, sid, objects))
    return out


# --- writing the files -----------------------------------------------------------------------


class RoomTooLarge(ValueError):
    """A tree with more leaves or ops than the authors' fixed slots hold."""


def grains_postorder(node: Node) -> Iterable[Node]:
    """Post-order in the authors' child order: SURROUND flankers swapped (see :func:`parse_room`)."""
    children = node.children
    if node.type == NodeType.SURROUND:
        children = [children[0], children[2], children[1]]
    for c in children:
        yield from grains_postorder(c)
    yield node


def tree_to_columns(
    root: Node, room_type: str, scale: float = DEFAULT_SCALE, convention: str = ROOT_CONVENTION
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One tree as its room's columns: boxes (25, 3 + K), ops (50,), relposes (50, 28); the
    tree's ROOT vectors are read in ``convention``.

    The inverse of :func:`parse_room`: post-order ops (:func:`grains_postorder`) in the
    authors' codes, leaf sizes and one-hot labels in slot order, each internal node's vectors
    last child first.
    """
    labels = labels_for(room_type)
    index = {c: i for i, c in enumerate(labels)}
    nodes = list(grains_postorder(root))
    leaves = [n for n in nodes if n.is_leaf]
    if len(leaves) > LEAF_SLOTS or len(nodes) > OP_SLOTS:
        raise RoomTooLarge(
            f"{len(leaves)} leaves and {len(nodes)} ops; the format holds at most "
            f"{LEAF_SLOTS} leaves and {OP_SLOTS} ops"
        )
    boxes = np.zeros((LEAF_SLOTS, 3 + len(labels)))
    ops = np.full(OP_SLOTS, PAD, dtype=np.int16)
    vecs = []
    for j, n in enumerate(nodes):
        ops[j] = TO_GRAINS[n.type]
        if not n.is_leaf:
            if n.type == NodeType.ROOT and convention != "chain":
                rel = root_relpos_as_chain(n)
            else:
                rel = np.asarray(n.relpos, dtype=float).reshape(-1, rp.DIM)
            if len(rel) != len(n.children) - 1:
                raise ValueError(f"{n.type.name} node with {len(rel)} relpos vectors")
            vecs.extend(rel if n.type == NodeType.SURROUND else rel[::-1])
    for j, leaf in enumerate(leaves):
        if leaf.box.category not in index:
            raise KeyError(f"category {leaf.box.category!r} is not in the {room_type} label set")
        boxes[j, :3] = sizes_to_grains(np.array(leaf.box.size), scale)
        boxes[j, 3 + index[leaf.box.category]] = 1.0
    rel = np.zeros((OP_SLOTS, rp.DIM))
    if vecs:
        rel[: len(vecs)] = relpos_to_grains(np.array(vecs), scale)
    return boxes, ops, rel


def _save_all(out_dir: Path, arrays: dict[str, tuple[str, np.ndarray]]) -> None:
    """Write every file to a temporary name first, then move them all into place."""
    import scipy.io

    def writer(var: str, arr: np.ndarray):
        def write(tmp: str) -> None:
            with open(tmp, "wb") as f:
                scipy.io.savemat(f, {var: arr}, format="5", do_compression=False)
                f.seek(0)  # the header's text carries the time of writing: same input, same bytes
                f.write(MAT_HEADER)

        return write

    with transaction():
        for name, (var, arr) in arrays.items():
            atomic_write(out_dir / name, writer(var, arr))


@dataclass
class ExportResult:
    """Which scenes were written (in file order) and which were skipped, and why."""

    written: list[str] = field(default_factory=list)  # scene ids, one per room column
    trees: list[Node] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)  # objects the builder could not place

    def summary(self) -> dict:
        return {
            "scenes": len(self.written) + len(self.skipped),
            "exported": len(self.written),
            "skipped": len(self.skipped),
            "objects_dropped": sum(self.dropped.values()),
        }


def export_trees(
    trees: Sequence[tuple[str, Node]],
    out_dir: str | os.PathLike,
    room_type: str,
    scale: float = DEFAULT_SCALE,
    convention: str = ROOT_CONVENTION,
) -> ExportResult:
    """Write (id, tree) pairs as boxes.mat / ops.mat / relpos.mat in ``out_dir``, atomically
    (the trees' ROOT vectors in ``convention``)."""
    if not scale > 0:
        raise ValueError(f"scale must be positive, got {scale}")
    result = ExportResult()
    cols = []
    for sid, root in trees:
        try:
            cols.append(tree_to_columns(root, room_type, scale, convention))
        except RoomTooLarge as e:
            result.skipped[sid] = str(e)
            continue
        result.written.append(sid)
        result.trees.append(root)
    if not cols:
        raise ValueError(f"no room can be written to {out_dir}")
    boxes = np.concatenate([b for b, _, _ in cols], axis=0).T
    ops = np.stack([o for _, o, _ in cols], axis=1).astype(np.int16)
    rel = np.concatenate([r for _, _, r in cols], axis=0).T
    _save_all(
        Path(out_dir),
        {"boxes.mat": ("boxes", boxes), "ops.mat": ("ops", ops), "relpos.mat": ("relposes", rel)},
    )
    return result


def export_grains(
    scenes: Iterable[Scene],
    out_dir: str | os.PathLike,
    room_type: str,
    scale: float = DEFAULT_SCALE,
    progress: bool = False,
    convention: str = ROOT_CONVENTION,
) -> ExportResult:
    """Build each scene's hierarchy and write the three files to ``out_dir``, atomically.

    Scenes of another room type raise ``ValueError``; rooms with more than 25 leaves or 50 ops
    are skipped (``result.skipped``), objects the hierarchy builder drops are counted in
    ``result.dropped``.
    """
    pairs = []
    dropped: dict[str, int] = {}
    if progress:
        from tqdm import tqdm

        scenes = tqdm(scenes, desc="hierarchies", unit="scene")
    for s in scenes:
        if s.room_type != room_type:
            raise ValueError(f"scene {s.id!r} is a {s.room_type}, not a {room_type}")
        h = build_hierarchy(s, convention=convention)
        if h.dropped:
            dropped[s.id] = len(h.dropped)
        pairs.append((s.id, h.root))
    result = export_trees(pairs, out_dir, room_type, scale, convention)
    result.dropped = dropped
    return result


# --- command line ----------------------------------------------------------------------------


def trees_json(trees: Sequence[Node], scenes: Sequence[Scene]) -> str:
    """The trees in the format of :func:`grains_lite.structure.hierarchy.save_trees`."""
    dicts = [
        hierarchy_to_dict(Hierarchy(t, [], s.id, s.room_type))
        for t, s in zip(trees, scenes, strict=True)
    ]
    return json.dumps(dicts, separators=(",", ":"))
