"""Messy rooms: seeded, and untidy in every way :class:`grains_lite.scenes.messy.MessyRates` says."""

import numpy as np
import pytest

from grains_lite.cli import main
from grains_lite.scenes.format import load_scenes
from grains_lite.scenes.geometry import GRID_CENTER, penetration, supports
from grains_lite.scenes.labels import ROOM_TYPES
from grains_lite.scenes.messy import MESSY, messy_scene
from grains_lite.scenes.synth import generate_scenes

N = 40  # rooms per type


@pytest.fixture(scope="module")
def rooms():
    return {r: (generate_scenes(r, N, 5), generate_scenes(r, N, 5, messy=True)) for r in ROOM_TYPES}


def test_seeded(rooms):
    again = generate_scenes("bedroom", N, 5, messy=True)
    assert again == rooms["bedroom"][1]
    other = generate_scenes("bedroom", N, 6, messy=True)
    assert other != again
    clean = rooms["bedroom"][0][0]
    a = messy_scene(clean, np.random.default_rng(3))
    assert a == messy_scene(clean, np.random.default_rng(3))
    assert a != messy_scene(clean, np.random.default_rng(4))


def test_same_objects_as_the_clean_rooms(rooms):
    for clean, messy in rooms.values():
        for c, m in zip(clean, messy, strict=True):
            assert c.id == m.id and c.floor == m.floor
            assert [o.category for o in c.objects] == [o.category for o in m.objects]


def test_untidy_in_every_way(rooms):
    off_grid = cut = overlapping = on_rug = thin = tiny = tucked = 0
    for clean, messy in rooms.values():
        for c, m in zip(clean, messy, strict=True):
            centres = np.array([o.center[:2] for o in m.furniture])
            k = centres / GRID_CENTER
            off_grid += bool(np.any(np.abs(k - np.round(k)) > 0.01))
            cut += sum(
                mw.size[1] < cw.size[1] - 1e-6 for cw, mw in zip(c.walls, m.walls, strict=True)
            )
            solid = [o for o in m.furniture if abs(o.bottom) < 0.01 and o.category != "rug"]
            if len(solid) > 1:
                depth = penetration(solid)
                overlapping += bool(np.any(np.triu(depth > 0.004, 1)))
            rugs = [o for o in m.furniture if o.category == "rug"]
            on_rug += sum(supports(r, o) for r in rugs for o in m.furniture if o is not r)
            thin += sum(o.size[0] <= MESSY.thin for o in m.furniture)
            tiny += sum(max(o.size) <= 0.02 for o in m.furniture)
            chairs = [o for o in m.furniture if o.category == "chair"]
            desks = [o for o in m.furniture if o.category in ("desk", "table")]
            if chairs and desks:
                tucked += bool(
                    np.any(penetration(chairs + desks)[: len(chairs), len(chairs) :] > 0.08)
                )
    rooms_n = N * len(ROOM_TYPES)
    assert off_grid == rooms_n
    assert 0.3 * 4 * rooms_n < cut < 0.7 * 4 * rooms_n
    assert overlapping > 0.1 * rooms_n
    assert on_rug > 0 and thin > 0 and tiny > 0 and tucked > 0


def test_supported_objects_stay_on_their_supporters(rooms):
    """Sizes and positions jitter, but whatever rested on something mostly still does."""
    kept = total = 0
    for clean, messy in rooms.values():
        for c, m in zip(clean, messy, strict=True):
            for i, o in enumerate(c.furniture):
                if abs(o.bottom) < 1e-6:
                    continue
                total += 1
                kept += any(supports(s, m.furniture[i]) for s in m.furniture)
    assert kept > 0.9 * total


def test_cli(tmp_path, capsys):
    out = tmp_path / "messy.jsonl"
    assert (
        main(["synth", "--room", "office", "-n", "3", "--seed", "2", "--out", str(out), "--messy"])
        == 0
    )
    assert "messy" in capsys.readouterr().out
    loaded, made = load_scenes(out), generate_scenes("office", 3, 2, messy=True)
    assert [s.id for s in loaded] == [s.id for s in made]
    for a, b in zip(loaded, made, strict=True):
        assert np.allclose([o.center for o in a.objects], [o.center for o in b.objects], atol=1e-4)


def _on_floating(node, floating, inside=False):
    """(object index, whether it is floating or rests on a floating object) for every leaf."""
    if node.is_leaf:
        return [(node.object_index, inside or node.object_index in floating)]
    out = []
    for k, c in enumerate(node.children):
        lifted = inside or (
            node.type.name == "SUPPORT" and k == 1 and node.children[0].object_index in floating
        )
        out += _on_floating(c, floating, lifted)
    return out


def test_hierarchies_keep_every_object_and_round_trip(rooms):
    """Every object of a messy room is in its tree; rebuilt, centres are within 2 mm across
    (measured: 1 mm, degenerate boxes' sizes clipped) and 1 cm in height (measured 4 mm, the
    contact noise), except the floating objects and what they carry, which lose their height."""
    from grains_lite.structure.hierarchy import build_hierarchy
    from grains_lite.structure.reconstruct import reconstruct

    floating = 0
    for _, messy in rooms.values():
        for s in messy:
            h = build_hierarchy(s)
            assert not h.dropped and sorted(h.kept) == list(range(len(s.objects)))
            floating += len(h.floating)
            rebuilt = reconstruct(h.root, s.room_type, s.id)
            lifted = dict(_on_floating(h.root, set(h.floating)))
            for leaf, b in zip(h.root.leaves(), rebuilt.objects, strict=True):
                o = s.objects[leaf.object_index]
                assert np.hypot(o.center[0] - b.center[0], o.center[1] - b.center[1]) < 2e-3
                if not lifted[leaf.object_index]:
                    assert abs(o.center[2] - b.center[2]) < 1e-2, (s.id, o.category)
    assert floating > 0  # the test has floating objects to keep
