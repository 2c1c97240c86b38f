"""The collision clean-up after sampling (grains_lite.model.collisions)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from render_scenes import room

from grains_lite.evaluation.metrics import overlapping
from grains_lite.model.collisions import MAX_SHIFT, collides, resolve_scene, resolve_scenes, summary
from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.geometry import inside_room, supports


def _by_category(scene: Scene, category: str) -> list[Box]:
    return [o for o in scene.objects if o.category == category]


def test_a_room_without_collisions_is_returned_as_it_is():
    clear = room("bedroom", "clear", 4.0, 3.6, [Box("bed", (-1.0, 0.0, 0.25), (2.0, 1.6, 0.5))])
    out, rep = resolve_scene(clear)
    assert out is clear and rep.moved == 0 and rep.removed == []


def test_the_smaller_object_moves_clear_and_carries_its_lamp():
    bed = Box("bed", (-1.0, 0.0, 0.25), (2.0, 1.6, 0.5))  # against the -x wall
    stand = Box("stand", (0.1, 0.2, 0.25), (0.5, 0.4, 0.5))  # 15 cm into the bed
    lamp = Box("table_lamp", (0.1, 0.2, 0.7), (0.2, 0.2, 0.4))
    scene = room("bedroom", "s", 4.0, 3.6, [bed, stand, lamp])
    assert overlapping(scene)
    out, rep = resolve_scene(scene)
    assert rep.moved == 1 and rep.removed == [] and math.isclose(rep.largest_shift, 0.15)
    assert _by_category(out, "bed") == [bed]  # the larger one stays
    (new_stand,) = _by_category(out, "stand")
    (new_lamp,) = _by_category(out, "table_lamp")
    assert math.isclose(new_stand.center[0], 0.25)  # flush against the bed's +x side
    assert math.isclose(new_lamp.center[0] - new_stand.center[0], 0.0, abs_tol=1e-12)
    assert supports(new_stand, new_lamp) and not overlapping(out)
    assert out.objects[:5] == scene.objects[:5]  # floor and walls untouched
    assert resolve_scene(out)[0] is out  # nothing left to do


def test_an_object_without_room_is_removed_with_what_it_carries():
    wardrobe = Box("wardrobe_cabinet", (0.0, 0.0, 1.0), (2.0, 1.8, 2.0))
    desk = Box("desk", (0.0, 0.0, 0.375), (1.9, 1.7, 0.75))  # fits nowhere beside it
    laptop = Box("laptop", (0.0, 0.0, 0.76), (0.3, 0.2, 0.02))
    scene = room("office", "full", 2.0, 2.0, [wardrobe, desk, laptop])
    out, rep = resolve_scene(scene)
    assert sorted(rep.removed) == ["desk", "laptop"]
    assert [o.category for o in out.furniture] == ["wardrobe_cabinet"]


def test_objects_sticking_out_come_in_and_rugs_may_lie_under_beds():
    bed = Box("bed", (-1.0, 0.0, 0.25), (2.0, 1.6, 0.5))
    rug = Box("rug", (-0.5, 0.0, 0.005), (1.5, 1.2, 0.01))  # under the bed: allowed
    chair = Box("chair", (2.0, -1.6, 0.45), (0.5, 0.5, 0.9))  # 0.25 m past x = 2, y = -1.8
    scene = room("bedroom", "out", 4.0, 3.6, [bed, rug, chair])
    out, rep = resolve_scene(scene)
    assert _by_category(out, "rug") == [rug] and _by_category(out, "bed") == [bed]
    assert inside_room(out).all() and rep.moved == 1


def test_a_rotated_floor_is_worked_in_its_own_frame():
    yaw = 0.7
    c, s = math.cos(yaw), math.sin(yaw)

    def turned(b: Box) -> Box:
        x, y, z = b.center
        return Box(b.category, (c * x - s * y, s * x + c * y, z), b.size, b.yaw + yaw)

    bed = Box("bed", (-1.0, 0.0, 0.25), (2.0, 1.6, 0.5))
    stand = Box("stand", (0.1, 0.2, 0.25), (0.5, 0.4, 0.5))
    straight = room("bedroom", "r", 4.0, 3.6, [bed, stand])
    scene = Scene("bedroom", "r", [turned(o) for o in straight.objects])
    out, _ = resolve_scene(scene)
    want, _ = resolve_scene(straight)
    got = np.array([o.center for o in out.objects])
    expect = np.array([turned(o).center for o in want.objects])
    assert np.allclose(got, expect, atol=1e-9)


furniture = st.lists(
    st.tuples(
        st.sampled_from(["bed", "wardrobe_cabinet", "stand", "chair", "desk", "rug"]),
        st.floats(-2.5, 2.5),
        st.floats(-2.5, 2.5),
        st.floats(0.3, 2.2),
        st.floats(0.3, 2.0),
        st.sampled_from([0.0, math.pi / 2, 0.4]),
    ),
    min_size=1,
    max_size=9,
)


@settings(max_examples=150, deadline=None)
@given(furniture, st.floats(2.4, 5.0), st.floats(2.4, 5.0))
def test_resolved_rooms_are_clear_inside_and_stable(items, lx, ly):
    objs = [
        Box(c, (x, y, 0.005 if c == "rug" else 0.4), (f, s, 0.01 if c == "rug" else 0.8), yaw)
        for c, x, y, f, s, yaw in items
    ]
    scene = room("bedroom", "h", lx, ly, objs)
    out, rep = resolve_scene(scene)
    assert not overlapping(out)
    assert rep.largest_shift <= MAX_SHIFT
    assert len(out.furniture) + len(rep.removed) == len(objs)
    extent = {id(o): np.ptp(o.corners2d(), axis=0) for o in out.furniture}  # its box's sides
    fits = [o for o in out.furniture if np.all(extent[id(o)] <= (lx, ly))]
    assert inside_room(out, fits, tol=1e-6).all()
    solid = [o for o in out.furniture if o.category != "rug"]
    if len(solid) > 1:  # no two kept objects' footprint boxes overlap (rotated ones: boxes)
        b = np.array([[*o.corners2d().min(0), *o.corners2d().max(0)] for o in solid])
        hit = collides(b, b)
        np.fill_diagonal(hit, False)
        assert not hit.any()
    again, rep2 = resolve_scene(out)
    assert rep2.moved == 0 and rep2.removed == []  # resolving twice changes nothing
    assert resolve_scene(scene)[0].objects == out.objects  # deterministic


def test_sampled_rooms_resolved():
    from grains_lite.lesson import DATA
    from grains_lite.model.sample import load_model, sample_scenes

    model = load_model(DATA / "checkpoints" / "bedroom.pt")
    raw = sample_scenes(model, 40, seed=3)
    scenes, _, report = sample_scenes(model, 40, seed=3, with_report=True, resolve=True)
    summ = report.summary()["resolved"]
    assert summ["overlap_scenes_before"] == np.mean([overlapping(s) for s in raw]) > 0
    assert not any(overlapping(s) for s in scenes)
    again, changes = resolve_scenes(raw)
    assert [s.objects for s in again] == [s.objects for s in scenes]
    assert summary(changes) == {k: v for k, v in summ.items() if k != "overlap_scenes_before"}
