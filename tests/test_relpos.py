"""The 28-D relative position: exact round trips, attachment, alignment, the 16 classes."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grains_lite.scenes.format import Box, box_array
from grains_lite.structure import relpos

coord = st.floats(-6, 6, allow_nan=False)
length = st.floats(0.01, 4, allow_nan=False)
angle = st.floats(-10, 10, allow_nan=False)


@st.composite
def boxes(draw, yaw=angle):
    return Box(
        "thing",
        (draw(coord), draw(coord), draw(st.floats(0, 2))),
        (draw(length), draw(length), draw(length)),
        draw(yaw),
    )


def yaw_error(a, b):
    return abs(math.remainder(a - b, 2 * math.pi))


def check_round_trip(ref, tgt, vec, pos_tol, yaw_tol):
    x, y, yaw = relpos.decode(ref, tgt.size, vec)
    assert abs(x - tgt.center[0]) <= pos_tol and abs(y - tgt.center[1]) <= pos_tol
    assert yaw_error(yaw, tgt.yaw) <= yaw_tol


def one_hot_blocks_ok(vec):
    for block in (relpos.EDGE_CLASS, relpos.ATTACH, relpos.ALIGN):
        assert sorted(vec[block].tolist())[-2:] == [0.0, 1.0] and vec[block].sum() == 1.0


@settings(max_examples=300, deadline=None)
@given(boxes(), boxes())
def test_round_trip_any_boxes(ref, tgt):
    vec = relpos.encode(ref, tgt)
    assert vec.shape == (28,) and -1 <= vec[0] <= 1
    one_hot_blocks_ok(vec)
    info = relpos.describe(vec)
    attached = info["attachment"] != "none"
    # exact to float precision unless an offset or the angle snapped (within the tolerances)
    pos_tol = relpos.ATTACH_TOL * 1.5 if attached else 1e-9
    pos_tol += 1e-9 if info["alignment"] == "not aligned" else 10 * relpos.ALIGN_TOL
    check_round_trip(ref, tgt, vec, pos_tol, relpos.ALIGN_TOL + 1e-12)


@settings(max_examples=200, deadline=None)
@given(
    boxes(),
    length,
    length,
    st.integers(0, 3),
    st.integers(0, 3),
    st.integers(0, 3),
    st.floats(-1, 1),
    st.floats(-1e-6, 1e-6),
)
def test_attached_and_aligned(ref, f, s, quarter, c1, c2, slide, jitter):
    """A target turned by a multiple of 90 degrees with an edge pair flush on axis 1."""
    rel = quarter * math.pi / 2 + jitter
    hu, hv = relpos.rotated_half_extent(f, s, quarter * math.pi / 2)
    ru, rv = ref.size[0] / 2, ref.size[1] / 2
    u = float(relpos.place_on_axis(-ru, ru, c1, 0.0, hu))
    v = float(relpos.place_on_axis(-rv, rv, c2, 0.0, hv)) + slide  # generally not flush
    x, y = relpos.from_frame(np.array(ref.center[:2]), ref.yaw, u, v)
    tgt = Box("t", (float(x), float(y), 0.0), (f, s, 1.0), ref.yaw + rel)
    vec = relpos.encode(ref, tgt)
    info = relpos.describe(vec)
    assert info["alignment"] == relpos.ALIGN_NAMES[[1, 3, 2, 4][quarter]]
    assert info["attachment"] in ("axis 1", "both")
    assert vec[1] == pytest.approx(0.0, abs=1e-9)
    # axis 2 snaps too when the slide happens to be below the tolerance
    check_round_trip(ref, tgt, vec, 1e-8 if info["attachment"] == "axis 1" else 1e-4, 2e-6)


@settings(max_examples=200, deadline=None)
@given(boxes(), boxes(yaw=st.floats(-1e-5 * 0.9, 1e-5 * 0.9)), st.integers(0, 3))
def test_near_axis_angles_snap(ref, tgt, quarter):
    tgt = Box(tgt.category, tgt.center, tgt.size, ref.yaw + quarter * math.pi / 2 + tgt.yaw)
    vec = relpos.encode(ref, tgt)
    assert np.argmax(vec[relpos.ALIGN]) == [1, 3, 2, 4][quarter]
    assert vec[0] == pytest.approx([-1.0, -0.5, 0.0, 0.5][quarter], abs=1e-12)
    x, y, yaw = relpos.decode(ref, tgt.size, vec)
    assert yaw_error(yaw, ref.yaw + quarter * math.pi / 2) < 1e-12


def test_not_aligned_two_degrees_off_axis():
    ref = Box("r", (0, 0, 0), (2, 1, 1), 0.0)
    tgt = Box("t", (3, 0, 0), (1, 1, 1), math.radians(92))
    vec = relpos.encode(ref, tgt)
    assert np.argmax(vec[relpos.ALIGN]) == 0 and np.argmax(vec[relpos.ATTACH]) == 0
    assert vec[0] == pytest.approx(92 / 180 - 1)
    check_round_trip(ref, tgt, vec, 1e-12, 1e-12)


def test_flush_on_the_grid_is_attached_both_ways():
    ref = Box("desk", (0.0, 0.0, 0.375), (0.7, 1.4, 0.75), 0.0)
    tgt = Box("cab", (0.7, 0.35, 0.4), (0.7, 0.7, 0.8), 0.0)  # left of it, edges on one line
    vec = relpos.encode(ref, tgt)
    assert relpos.describe(vec)["attachment"] == "both"
    assert relpos.describe(vec)["edge_pairs"] == ("rmax - tmin", "rmax - tmax")


def test_the_sixteen_classes():
    """Every (axis 1, axis 2) pair of edge classes is reached and decodes back."""
    ref = Box("r", (0.3, -0.2, 0), (2.0, 1.0, 1), 0.4)
    seen = set()
    for c1 in range(4):
        for c2 in range(4):
            # targets sized and placed so that class (c1, c2) has the smallest gaps
            hu, hv = 0.1, 0.1
            u = float(relpos.place_on_axis(-1.0, 1.0, c1, 0.03 if c1 in (0, 3) else -0.03, hu))
            v = float(relpos.place_on_axis(-0.5, 0.5, c2, 0.02 if c2 in (0, 3) else -0.02, hv))
            x, y = relpos.from_frame(np.array(ref.center[:2]), ref.yaw, u, v)
            tgt = Box("t", (float(x), float(y), 0), (0.2, 0.2, 0.2), ref.yaw + 0.7)
            tgt = Box("t", tgt.center, (0.2 / (math.cos(0.7) + math.sin(0.7)),) * 3, tgt.yaw)
            vec = relpos.encode(ref, tgt)
            cls = int(np.argmax(vec[relpos.EDGE_CLASS]))
            assert cls == relpos.edge_class_index(c1, c2)
            seen.add(cls)
            check_round_trip(ref, tgt, vec, 1e-9, 1e-12)
    assert seen == set(range(16))


def test_edge_gaps_and_closest_pair():
    gaps = relpos.edge_gaps(-1.0, 1.0, 1.5, 2.0)
    assert gaps.tolist() == [-3.0, -2.5, -1.0, -0.5]
    cls, off = relpos.closest_edge_pair(gaps)
    assert (int(cls), float(off)) == (3, -0.5)


def test_angle_code():
    assert relpos.angle_to_code(0.0) == -1.0
    assert relpos.angle_to_code(math.pi / 2) == pytest.approx(-0.5)
    assert relpos.angle_to_code(-math.pi / 2) == pytest.approx(0.5)
    for a in (0.1, 2.0, 4.0, 6.2):
        assert float(relpos.code_to_angle(relpos.angle_to_code(a))) == pytest.approx(a)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(boxes(), boxes()), min_size=1, max_size=12))
def test_vectorised_equals_scalar(pairs):
    refs = box_array([p[0] for p in pairs])
    tgts = box_array([p[1] for p in pairs])
    many = relpos.encode_many(refs, tgts)
    assert many.shape == (len(pairs), 28)
    for i, (r, t) in enumerate(pairs):
        assert np.array_equal(many[i], relpos.encode(r, t))
    poses = relpos.decode_many(refs, tgts[:, 3:6], many)
    for i, (r, t) in enumerate(pairs):
        assert np.allclose(poses[i], relpos.decode(r, t.size, many[i]), atol=0, rtol=0)


@settings(max_examples=100, deadline=None)
@given(boxes(), boxes(), st.integers(0, 2**31 - 1))
def test_decode_reads_noisy_scores_by_argmax(ref, tgt, seed):
    vec = relpos.encode(ref, tgt)
    rng = np.random.default_rng(seed)
    noisy = vec.copy()
    for block in (relpos.EDGE_CLASS, relpos.ATTACH, relpos.ALIGN):
        scores = rng.uniform(-1, 0.9, block.stop - block.start)
        scores[np.argmax(vec[block])] = 1.0
        noisy[block] = scores
    assert np.allclose(relpos.decode(ref, tgt.size, noisy), relpos.decode(ref, tgt.size, vec))


def test_garbage_decodes_to_a_finite_pose():
    ref = Box("r", (0, 0, 0), (1, 1, 1), 0.0)
    vec = np.full(28, np.nan)
    vec[5] = np.inf
    pose = relpos.decode(ref, (0.5, 0.5, 0.5), vec)
    assert all(math.isfinite(p) for p in pose)
    with pytest.raises(ValueError, match="differ in shape"):
        relpos.encode_many(np.zeros((2, 7)), np.zeros((3, 7)))


@settings(max_examples=100, deadline=None)
@given(boxes(), boxes(), st.integers(0, 3), st.floats(1.5e-5, 1e-3), st.sampled_from([-1, 1]))
def test_just_off_axis_is_not_aligned_and_exact(ref, tgt, quarter, off, sign):
    tgt = Box(tgt.category, tgt.center, tgt.size, ref.yaw + quarter * math.pi / 2 + sign * off)
    vec = relpos.encode(ref, tgt)
    assert np.argmax(vec[relpos.ALIGN]) == 0 and np.argmax(vec[relpos.ATTACH]) == 0
    check_round_trip(ref, tgt, vec, 1e-9, 1e-9)
