"""The 28-D relative position of a target box with respect to a reference box (Section 4.2 of
the paper; docs/method.md, section 3).

Taught in ``notebooks/02_relative_positions.ipynb``.

Everything happens in top view, in the reference box's local 2-D frame: axis 1 is its front
axis, axis 2 its side axis. The target is rotated into that frame; its extent there is the
axis-aligned extent of its rotated footprint. Layout of the vector (0-based):

====== =====================================================================================
0      relative orientation of the target's front: degrees mod 360, mapped as deg/180 - 1
1, 2   signed gap of the closest edge pair on axis 1 and on axis 2, in metres
3..18  one-hot edge-pair class: (class on axis 1) + 4 x (class on axis 2)
19..22 attachment one-hot: none / attached on axis 1 / attached on axis 2 / both
23..27 alignment one-hot: not aligned / front = +axis1 / -axis1 / +axis2 / -axis2
====== =====================================================================================

On one axis, with reference extent [rmin, rmax] and target extent [tmin, tmax], the four
edge pairs are (rmin - tmax), (rmin - tmin), (rmax - tmax), (rmax - tmin) (classes 0..3); the
class is the pair with the smallest absolute gap and the offset is that signed gap.

Tolerances (metric, our choice). The authors call a pair attached when |offset| < 0.011 and
aligned when the front is within 0.01 of an axis, in their normalised units where 1 unit is
7 m (so attachment within about 8 cm). Our scene files are exact on a grid (sizes multiples of
2 mm, centres of 1 mm, yaws either exact multiples of pi/2 written with 6 decimals or at least
2 degrees away from every axis), so we can be strict:

- ``align_tol = 1e-5`` rad: the relative angle is within 1e-5 rad of 0, 90, 180 or 270 degrees.
  Encoding then uses the exact axis angle for the target's extent, so a yaw of 1.570796 is
  treated as pi/2 and a flush contact has a gap of exactly zero.
- ``attach_tol = 1e-4`` m: an *aligned* target is attached on an axis when the closest edge
  pair's |gap| is below 1e-4 m (the paper: "an attachment implies that the two boxes are
  axis-aligned"). On our grid, gaps between axis-aligned boxes are 0 or at least 1 mm.

Decoding is the exact inverse of encoding (to float precision) except that an aligned angle
snaps to the axis (change below ``align_tol``) and an attached offset snaps to zero (change
below ``attach_tol``). Decoding takes the argmax of every one-hot block, so it accepts raw
network outputs.
"""

from __future__ import annotations

import math

import numpy as np

from grains_lite.scenes.format import Box, box_array

DIM = 28
ATTACH_TOL = 1e-4  # metres
ALIGN_TOL = 1e-5  # radians
AUTHORS_ATTACH_TOL = 0.011 * 7.0  # their 0.011 normalised units at 7 m per unit
AUTHORS_SCALE = 7.0

# Slices of the vector.
ANGLE = 0
OFFSETS = slice(1, 3)
EDGE_CLASS = slice(3, 19)
ATTACH = slice(19, 23)
ALIGN = slice(23, 28)

EDGE_PAIRS = ("rmin - tmax", "rmin - tmin", "rmax - tmax", "rmax - tmin")
ATTACH_NAMES = ("none", "axis 1", "axis 2", "both")
ALIGN_NAMES = (
    "not aligned",
    "front = +axis1",
    "front = -axis1",
    "front = +axis2",
    "front = -axis2",
)
# Relative angle (radians, in [0, 2 pi)) of each alignment class; class 0 has none.
ALIGN_ANGLES = np.array([np.nan, 0.0, math.pi, math.pi / 2, 3 * math.pi / 2])

TWO_PI = 2 * math.pi


# ---------------------------------------------------------------- small named pieces


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angles in [0, 2 pi)."""
    out = np.mod(a, TWO_PI)
    return np.where(out >= TWO_PI, 0.0, out)


def wrap_pi(a: np.ndarray | float) -> np.ndarray:
    """Angles in [-pi, pi)."""
    return np.mod(np.asarray(a, dtype=float) + math.pi, TWO_PI) - math.pi


def angle_to_code(rel: np.ndarray | float) -> np.ndarray:
    """Index 0: a relative angle (radians) as degrees mod 360 mapped by deg/180 - 1."""
    return np.degrees(wrap_angle(rel)) / 180.0 - 1.0


def code_to_angle(code: np.ndarray | float) -> np.ndarray:
    """The inverse of :func:`angle_to_code`, in [0, 2 pi); accepts any real number."""
    return wrap_angle(np.radians((np.asarray(code, dtype=float) + 1.0) * 180.0))


def alignment_class(rel: np.ndarray | float, tol: float = ALIGN_TOL) -> np.ndarray:
    """0 when the relative angle is more than ``tol`` from every axis, else 1..4 (see module)."""
    rel = np.asarray(rel, dtype=float)
    quarter = np.round(rel / (math.pi / 2))  # nearest multiple of 90 degrees
    near = np.abs(rel - quarter * (math.pi / 2)) < tol
    # quarter turns 0, 1, 2, 3 are the classes +axis1, +axis2, -axis1, -axis2
    return np.where(near, np.array([1, 3, 2, 4])[quarter.astype(int) % 4], 0)


def to_frame(
    origin: np.ndarray, yaw: np.ndarray | float, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates (u along the front axis, v along the side axis) of ``points`` in a frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    d = np.asarray(points, dtype=float) - np.asarray(origin, dtype=float)
    return c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]


def from_frame(
    origin: np.ndarray, yaw: np.ndarray | float, u: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) of frame coordinates (u, v): the inverse of :func:`to_frame`."""
    c, s = np.cos(yaw), np.sin(yaw)
    origin = np.asarray(origin, dtype=float)
    return origin[..., 0] + c * u - s * v, origin[..., 1] + s * u + c * v


def rotated_half_extent(
    front: np.ndarray, side: np.ndarray, rel: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Half extents on axes 1 and 2 of a (front x side) footprint rotated by ``rel``."""
    c, s = np.abs(np.cos(rel)), np.abs(np.sin(rel))
    return (c * front + s * side) / 2, (s * front + c * side) / 2


def edge_gaps(rmin, rmax, tmin, tmax) -> np.ndarray:
    """The four edge-pair gaps on one axis, stacked on the last axis (classes 0..3)."""
    return np.stack(np.broadcast_arrays(rmin - tmax, rmin - tmin, rmax - tmax, rmax - tmin), -1)


def closest_edge_pair(gaps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(class, signed offset) of the pair with the smallest absolute gap."""
    cls = np.argmin(np.abs(gaps), axis=-1)
    return cls, np.take_along_axis(gaps, cls[..., None], -1)[..., 0]


def place_on_axis(rmin, rmax, cls, offset, half) -> np.ndarray:
    """Target centre on one axis such that edge pair ``cls`` has gap ``offset``."""
    cls = np.asarray(cls)
    edge = np.where(cls < 2, rmin, rmax)  # the reference edge of the pair
    sign = np.where(cls % 2 == 0, -1.0, 1.0)  # the target edge: tmax (-half) or tmin (+half)
    return edge - offset + sign * half


def edge_class_index(cls1: np.ndarray | int, cls2: np.ndarray | int) -> np.ndarray:
    """Position of an (axis 1 class, axis 2 class) pair in the 16-way one-hot block."""
    return np.asarray(cls1) + 4 * np.asarray(cls2)


def attachment_class(att1: np.ndarray, att2: np.ndarray) -> np.ndarray:
    """0 none, 1 axis 1, 2 axis 2, 3 both."""
    return np.asarray(att1, dtype=int) + 2 * np.asarray(att2, dtype=int)


def extent_in_frame(ref: np.ndarray, tgt: np.ndarray) -> dict[str, np.ndarray]:
    """Target extent in the reference frame, for (N, 7) box arrays (or single rows).

    Returns ``rel`` (relative angle in [0, 2 pi)), ``u``, ``v`` (target centre), ``hu``, ``hv``
    (target half extents) and ``ru``, ``rv`` (reference half extents).
    """
    ref, tgt = np.asarray(ref, dtype=float), np.asarray(tgt, dtype=float)
    rel = wrap_angle(tgt[..., 6] - ref[..., 6])
    u, v = to_frame(ref[..., :2], ref[..., 6], tgt[..., :2])
    hu, hv = rotated_half_extent(tgt[..., 3], tgt[..., 4], rel)
    return {
        "rel": rel,
        "u": u,
        "v": v,
        "hu": hu,
        "hv": hv,
        "ru": ref[..., 3] / 2,
        "rv": ref[..., 4] / 2,
    }


# ---------------------------------------------------------------- encode / decode


def encode_many(
    ref_arr: np.ndarray,
    tgt_arr: np.ndarray,
    attach_tol: float = ATTACH_TOL,
    align_tol: float = ALIGN_TOL,
) -> np.ndarray:
    """28-D vectors of targets relative to references, both (N, 7) box arrays -> (N, 28)."""
    ref = np.asarray(ref_arr, dtype=float).reshape(-1, 7)
    tgt = np.asarray(tgt_arr, dtype=float).reshape(-1, 7)
    if ref.shape != tgt.shape:
        raise ValueError(f"reference and target arrays differ in shape: {ref.shape} vs {tgt.shape}")
    n = len(ref)
    rel = wrap_angle(tgt[:, 6] - ref[:, 6])
    align = alignment_class(rel, align_tol)
    rel_used = np.where(align > 0, ALIGN_ANGLES[align], rel)  # snapped when aligned
    u, v = to_frame(ref[:, :2], ref[:, 6], tgt[:, :2])
    hu, hv = rotated_half_extent(tgt[:, 3], tgt[:, 4], rel_used)
    ru, rv = ref[:, 3] / 2, ref[:, 4] / 2
    cls1, off1 = closest_edge_pair(edge_gaps(-ru, ru, u - hu, u + hu))
    cls2, off2 = closest_edge_pair(edge_gaps(-rv, rv, v - hv, v + hv))
    att = attachment_class(
        (align > 0) & (np.abs(off1) < attach_tol), (align > 0) & (np.abs(off2) < attach_tol)
    )
    rows = np.arange(n)
    vec = np.zeros((n, DIM))
    vec[:, ANGLE] = angle_to_code(rel_used)
    vec[:, 1], vec[:, 2] = off1, off2
    vec[rows, EDGE_CLASS.start + edge_class_index(cls1, cls2)] = 1.0
    vec[rows, ATTACH.start + att] = 1.0
    vec[rows, ALIGN.start + align] = 1.0
    return vec


def decode_many(ref_arr: np.ndarray, tgt_size_arr: np.ndarray, vecs: np.ndarray) -> np.ndarray:
    """Target poses (N, 3) = (x, y, yaw in [-pi, pi)) from references (N, 7), target sizes
    (N, 2 or 3) and vectors (N, 28). Each one-hot block is read by argmax; non-finite numbers
    count as zero, so any real-valued network output decodes to a pose."""
    ref = np.asarray(ref_arr, dtype=float).reshape(-1, 7)
    size = np.asarray(tgt_size_arr, dtype=float).reshape(len(ref), -1)
    vec = np.nan_to_num(np.asarray(vecs, dtype=float).reshape(len(ref), DIM), posinf=0, neginf=0)
    cls = np.argmax(vec[:, EDGE_CLASS], axis=1)
    att = np.argmax(vec[:, ATTACH], axis=1)
    align = np.argmax(vec[:, ALIGN], axis=1)
    rel = np.where(align > 0, ALIGN_ANGLES[align], code_to_angle(vec[:, ANGLE]))
    off1 = np.where((att == 1) | (att == 3), 0.0, vec[:, 1])
    off2 = np.where((att == 2) | (att == 3), 0.0, vec[:, 2])
    hu, hv = rotated_half_extent(size[:, 0], size[:, 1], rel)
    ru, rv = ref[:, 3] / 2, ref[:, 4] / 2
    u = place_on_axis(-ru, ru, cls % 4, off1, hu)
    v = place_on_axis(-rv, rv, cls // 4, off2, hv)
    x, y = from_frame(ref[:, :2], ref[:, 6], u, v)
    return np.stack([x, y, wrap_pi(ref[:, 6] + rel)], axis=1)


def encode(
    ref: Box, target: Box, attach_tol: float = ATTACH_TOL, align_tol: float = ALIGN_TOL
) -> np.ndarray:
    """The 28-D vector of ``target`` relative to ``ref``."""
    return encode_many(box_array([ref]), box_array([target]), attach_tol, align_tol)[0]


def decode(ref: Box, target_size, vec: np.ndarray) -> tuple[float, float, float]:
    """(x, y, yaw) of a target of size ``target_size`` placed by ``vec`` relative to ``ref``."""
    x, y, yaw = decode_many(box_array([ref]), np.asarray(target_size, float)[:2], vec)[0]
    return float(x), float(y), float(yaw)


def decode_box(ref: Box, target_size, vec: np.ndarray, category: str, z: float) -> Box:
    """:func:`decode` as a :class:`Box` whose centre height ``z`` is given by the caller."""
    x, y, yaw = decode(ref, target_size, vec)
    return Box(category, (x, y, float(z)), tuple(float(s) for s in target_size), yaw)


def describe(vec: np.ndarray) -> dict:
    """A readable summary of one vector (argmax of each block), for lessons and debugging."""
    vec = np.asarray(vec, dtype=float)
    cls = int(np.argmax(vec[EDGE_CLASS]))
    align = int(np.argmax(vec[ALIGN]))
    angle = ALIGN_ANGLES[align] if align else float(code_to_angle(vec[ANGLE]))
    return {
        "angle_deg": round(math.degrees(angle), 6),
        "offsets_m": (round(float(vec[1]), 6), round(float(vec[2]), 6)),
        "edge_pairs": (EDGE_PAIRS[cls % 4], EDGE_PAIRS[cls // 4]),
        "edge_class": cls,
        "attachment": ATTACH_NAMES[int(np.argmax(vec[ATTACH]))],
        "alignment": ALIGN_NAMES[align],
    }


# ---------------------------------------------------------------- pairs for tests and exercises


def random_pairs(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random (reference, target) box pairs as two (n, 7) box arrays, for tests and the
    graded exercises of lesson 02.

    References are anywhere, turned anyhow, 0.2 to 2.5 m on a side. Each target is decoded from
    a random vector, so every edge class appears; half the targets are aligned with their
    reference (a multiple of 90 degrees, a third of them with the yaw rounded to 6 decimals as
    the scene files write it) and half of the aligned ones are flush on one or both axes, so
    every attachment and alignment class appears too. Deterministic for a given ``seed``.
    """
    rng = np.random.default_rng(seed)
    ref = np.zeros((n, 7))
    ref[:, :2] = rng.uniform(-3.0, 3.0, (n, 2))
    ref[:, 3:6] = rng.uniform(0.2, 2.5, (n, 3))
    ref[:, 2] = ref[:, 5] / 2
    ref[:, 6] = rng.uniform(-math.pi, math.pi, n)
    size = rng.uniform(0.2, 2.5, (n, 3))
    align = np.where(rng.random(n) < 0.5, rng.integers(1, 5, n), 0)
    att = np.where((align > 0) & (rng.random(n) < 0.5), rng.integers(1, 4, n), 0)
    vec = np.zeros((n, DIM))
    vec[:, ANGLE] = rng.uniform(-1.0, 1.0, n)
    vec[:, OFFSETS] = rng.uniform(-0.8, 0.8, (n, 2))
    rows = np.arange(n)
    vec[rows, EDGE_CLASS.start + rng.integers(0, 16, n)] = 1.0
    vec[rows, ATTACH.start + att] = 1.0
    vec[rows, ALIGN.start + align] = 1.0
    pose = decode_many(ref, size, vec)
    tgt = np.concatenate([pose[:, :2], size[:, 2:3] / 2, size, pose[:, 2:3]], axis=1)
    rounded = (align > 0) & (rng.random(n) < 1 / 3)
    tgt[rounded, 6] = np.round(tgt[rounded, 6], 6)
    return ref, tgt


def unambiguous(ref_arr: np.ndarray, tgt_arr: np.ndarray, margin: float = 1e-7) -> np.ndarray:
    """True for the pairs whose closest edge pair is clear on both axes: the smallest |gap| is
    smaller than the next one by more than ``margin`` (m). Where two pairs tie (two boxes of the
    same depth, backs and fronts both on a line), float rounding decides the class, so tests
    compare classes only where this is True."""
    ref = np.asarray(ref_arr, dtype=float).reshape(-1, 7)
    tgt = np.asarray(tgt_arr, dtype=float).reshape(-1, 7)
    rel = wrap_angle(tgt[:, 6] - ref[:, 6])
    align = alignment_class(rel)
    rel = np.where(align > 0, ALIGN_ANGLES[align], rel)
    u, v = to_frame(ref[:, :2], ref[:, 6], tgt[:, :2])
    hu, hv = rotated_half_extent(tgt[:, 3], tgt[:, 4], rel)
    ru, rv = ref[:, 3] / 2, ref[:, 4] / 2
    ok = np.ones(len(ref), dtype=bool)
    for gaps in (edge_gaps(-ru, ru, u - hu, u + hu), edge_gaps(-rv, rv, v - hv, v + hv)):
        g = np.sort(np.abs(gaps), axis=-1)
        ok &= g[:, 1] - g[:, 0] > margin
    return ok
