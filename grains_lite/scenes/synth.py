"""A synthetic generator of furnished rectangular rooms, calibrated to real rooms.

Taught in ``notebooks/01_scenes_and_data.ipynb``. SUNCG is no longer distributed, so the
lessons train on rooms made here. They follow the category frequencies, sizes, room
dimensions and relations of the real rooms in :data:`grains_lite.scenes.stats.CALIBRATION`.

How a room is made:

1. Floor lengths are drawn from a piecewise-linear quantile function through the real rooms'
   10th, 50th and 90th percentiles; wall height 2.6-3.0 m.
2. The room type's *furniture groups* are drawn, each with its calibrated probability (scaled
   by one per-room "richness" factor so that sparse and crowded rooms both occur), and placed
   in order of importance. A group is a few objects in a frame attached to a wall: e.g. a bed
   with its headboard on the wall, a stand on either side, a table lamp on each stand, a rug
   under its foot half; a desk against a wall with a chair facing it and a computer on it; a
   sofa with a table in front and a tv_stand on the opposite wall facing it; a run of kitchen
   cabinets. Groups try several walls and offsets along them; a placement is accepted when
   every object lies inside the room and no floor-standing footprint (rugs excepted) overlaps
   another or the clearance kept in front of wardrobes, desks and cabinets. Optional members
   that do not fit are left out.
3. Supported objects are put on top of their supporter (bottom = supporter's top, footprint
   inside the supporter's top), side by side when there are several.
4. Every length is an integer number of millimetres (sizes even, room lengths multiples of
   20 mm), so contacts are exact; free-standing chairs, ottomans, plants and lamps are often
   rotated by 3-20 degrees.
5. The finished scene is checked with :func:`grains_lite.scenes.geometry.contract_problems` (inside,
   no interpenetration, support, 3-10 objects, grid); a failing room is drawn again, at most
   :data:`MAX_TRIES` times.

Each scene has its own random generator seeded from ``(seed, index)``, so files are
byte-identical for the same seed and any scene can be regenerated alone. ``messy=True``
(``grains-lite synth --messy``) perturbs every room as real rooms are untidy
(:mod:`grains_lite.scenes.messy`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.geometry import contract_problems
from grains_lite.scenes.labels import ROOM_TYPES
from grains_lite.scenes.messy import messy_scene
from grains_lite.scenes.stats import CALIBRATION

MESSY_STREAM = 1  # third seed word of the messy perturbation's generator
MAX_TRIES = 50  # rooms drawn again at most this often before giving up
# The shipped data sets (scripts/make_data.py writes them to data_samples/<room>/<split>.jsonl)
SHIPPED_SPLITS = {"train": 3000, "test": 500}  # split -> rooms
SHIPPED_SEEDS = {  # (train seed, test seed) per room type; train and test never share a seed
    "bedroom": (101, 201),
    "living_room": (102, 202),
    "kitchen": (103, 203),
    "office": (104, 204),
}
MIN_OBJECTS, MAX_OBJECTS = 3, 10
RICH_SLOPE, RICH_NOISE = 0.45, 0.3  # log-richness per object above the mean count, and noise
QYAW = (0.0, math.pi / 2, math.pi, -math.pi / 2)  # yaw of quadrant q
DIRS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # front axis of quadrant q (integer)


class _Obj:
    """An object in a group's frame (millimetres): centre (r, t), r = distance from the wall
    along the group's front axis, t along the wall; q = quadrant in the frame."""

    __slots__ = ("cat", "r", "t", "f", "s", "h", "q", "dyaw", "optional", "on", "keep", "rug")

    def __init__(self, cat, r, t, f, s, h, q=0, dyaw=0.0, optional=False, keep=0, rug=False):
        self.cat, self.r, self.t, self.f, self.s, self.h = cat, r, t, f, s, h
        self.q, self.dyaw, self.optional, self.keep, self.rug = q, dyaw, optional, keep, rug
        self.on: list[tuple] = []  # supported objects: (cat, u, v, f, s, h, q) in own frame

    def half(self) -> tuple[int, int]:
        """Half extents of the footprint's bounding box in the group frame (mm, rounded up)."""
        if self.dyaw == 0.0:
            return (self.f // 2, self.s // 2) if self.q % 2 == 0 else (self.s // 2, self.f // 2)
        a = QYAW[self.q] + self.dyaw
        c, s = abs(math.cos(a)), abs(math.sin(a))
        return (
            math.ceil(c * self.f / 2 + s * self.s / 2) + 1,
            math.ceil(s * self.f / 2 + c * self.s / 2) + 1,
        )


def _hits(a: tuple, boxes: list) -> bool:
    """Whether rectangle a = (x0, x1, y0, y1) overlaps any of ``boxes`` (touching is fine)."""
    x0, x1, y0, y1 = a
    for b in boxes:
        if x0 < b[1] and b[0] < x1 and y0 < b[3] and b[2] < y1:
            return True
    return False


class _Room:
    """One room being furnished: its size, what is placed, and the random generator."""

    def __init__(self, room_type: str, rng: np.random.Generator):
        self.room_type, self.rng = room_type, rng
        cal = CALIBRATION[room_type]
        self.sizes = {c: v[2] for c, v in cal["categories"].items()}
        fl = cal["floor"]
        self.lx = self._room_length(fl["p10"][0], fl["median"][0], fl["p90"][0])
        self.ly = self._room_length(fl["p10"][1], fl["median"][1], fl["p90"][1])
        self.hx, self.hy = self.lx // 2, self.ly // 2
        self.wall_h = 2600 + 20 * int(rng.integers(0, 21))
        # How furnished the room is: a target count drawn from the real rooms' histogram caps
        # the number of objects, and raises or lowers every optional group's probability.
        hist = cal["objects_hist"]
        counts, freq = list(hist), np.array(list(hist.values()), dtype=float)
        self.target = counts[int(rng.choice(len(counts), p=freq / freq.sum()))]
        spread = (
            RICH_SLOPE * (self.target - cal["objects_mean"]) + RICH_NOISE * rng.standard_normal()
        )
        self.rich = float(np.exp(spread))
        self.solid: list[tuple] = []  # bounding boxes of floor-standing objects
        self.keepout: list[tuple] = []  # clearances in front of objects
        self.rugs: list[tuple] = []
        self.placed: list[tuple] = []  # (cat, x, y, bottom, f, s, h, yaw) in mm
        self.budget = self.target

    # ---- random draws -------------------------------------------------------------------
    def _room_length(self, p10: float, med: float, p90: float) -> int:
        """A floor length (mm, multiple of 20) from a quantile function through the real
        rooms' percentiles, extended linearly below p10 and above p90."""
        lo, hi = max(2.4, p10 - 0.5 * (med - p10)), p90 + 0.5 * (p90 - med)
        m = float(np.interp(self.rng.random(), [0, 0.1, 0.5, 0.9, 1], [lo, p10, med, p90, hi]))
        return 20 * round(m * 50)

    def p(self, prob: float) -> bool:
        """A yes/no draw with probability ``prob`` raised or lowered by the room's richness."""
        return self.rng.random() < 1 - (1 - prob) ** self.rich

    def coin(self, prob: float) -> bool:
        """A plain yes/no draw."""
        return self.rng.random() < prob

    def uni(self, lo: float, hi: float) -> int:
        """A uniform length in mm between ``lo`` and ``hi`` metres (integer)."""
        return int(round(1000 * (lo + (hi - lo) * self.rng.random())))

    def size(self, cat: str, sigma=(0.12, 0.12, 0.08), med=None) -> tuple[int, int, int]:
        """A size (even mm) lognormal around the category's median, within 0.7-1.4x."""
        med = med or self.sizes[cat]
        z = self.rng.standard_normal(3).tolist()
        return tuple(
            2 * max(15, round(500 * m * math.exp(min(0.34, max(-0.36, zi * si)))))
            for zi, si, m in zip(z, sigma, med, strict=True)
        )

    def tilt(self, prob: float = 0.5, lo: float = 3.0, hi: float = 20.0) -> float:
        """A small rotation (radians, |angle| in [lo, hi] degrees) with probability ``prob``."""
        if self.rng.random() >= prob:
            return 0.0
        a = math.radians(lo + (hi - lo) * self.rng.random())
        return a if self.rng.random() < 0.5 else -a

    # ---- placement ----------------------------------------------------------------------
    def wall_length(self, k: int) -> int:
        return self.ly if k % 2 == 0 else self.lx

    def _to_world(self, k: int, t0: int, r: int, t: int) -> tuple[int, int]:
        """Group frame of wall k (origin on the wall's inner face, offset t0 along it)."""
        fx, fy = DIRS[k]
        sx, sy = DIRS[(k + 1) % 4]
        ox = -self.hx if k == 0 else (self.hx if k == 2 else 0)
        oy = -self.hy if k == 1 else (self.hy if k == 3 else 0)
        return ox + r * fx + (t0 + t) * sx, oy + r * fy + (t0 + t) * sy

    def _world_box(self, k: int, t0: int, o: _Obj) -> tuple[tuple, int, int, int]:
        x, y = self._to_world(k, t0, o.r, o.t)
        q = (k + o.q) % 4
        a, b = o.half()
        hx, hy = (a, b) if k % 2 == 0 else (b, a)
        return (x - hx, x + hx, y - hy, y + hy), x, y, q

    def _keep_box(self, k: int, t0: int, o: _Obj) -> tuple | None:
        if not o.keep:
            return None
        r0, r1 = o.r + o.f // 2, o.r + o.f // 2 + o.keep
        x0, y0 = self._to_world(k, t0, r0, o.t - o.s // 2)
        x1, y1 = self._to_world(k, t0, r1, o.t + o.s // 2)
        return (min(x0, x1), max(x0, x1), min(y0, y1), max(y0, y1))

    def try_place(self, objs: list[_Obj], k: int, t0: int, ignore_keep: bool = False) -> bool:
        """Place a group in wall k's frame at offset t0 if its mandatory objects fit
        (``ignore_keep``: may stand in the clearances kept in front of earlier objects)."""
        new_solid, new_keep, new_rugs, out = [], [], [], []
        budget = self.budget
        for o in objs:
            need = 1 + len(o.on)
            if need > budget:
                if o.optional and budget >= 1 and o.on:  # keep the object, drop what it holds
                    o.on, need = [], 1
                elif o.optional:
                    continue
                else:
                    return False
            box, x, y, q = self._world_box(k, t0, o)
            ok = -self.hx <= box[0] and box[1] <= self.hx and -self.hy <= box[2]
            ok = ok and box[3] <= self.hy
            if ok and o.rug:
                ok = not _hits(box, self.rugs) and not _hits(box, new_rugs)
            elif ok:
                kb = self._keep_box(k, t0, o)
                ok = not (
                    _hits(box, self.solid)
                    or (not ignore_keep and _hits(box, self.keepout))
                    or _hits(box, new_solid)
                    or (kb is not None and _hits(kb, self.solid))
                )
            if not ok:
                if o.optional:
                    continue
                return False
            if o.rug:
                new_rugs.append(box)
            else:
                new_solid.append(box)
                kb = self._keep_box(k, t0, o)
                if kb is not None:
                    new_keep.append(kb)
            budget -= need
            out.append((o, x, y, q))
        self.solid += new_solid
        self.keepout += new_keep
        self.rugs += new_rugs
        self.budget = budget
        for o, x, y, q in out:
            self.placed.append((o.cat, x, y, 0, o.f, o.s, o.h, QYAW[q] + o.dyaw))
            fx, fy = DIRS[q]
            sx, sy = DIRS[(q + 1) % 4]
            for cat, u, v, f, s, h, qc in o.on:
                yaw = QYAW[(q + qc) % 4]
                self.placed.append(
                    (cat, x + u * fx + v * sx, y + u * fy + v * sy, o.h, f, s, h, yaw)
                )
        return True

    def place(self, objs: list[_Obj], walls=(0, 1, 2, 3), tries: int = 8, center=None) -> int:
        """Try walls (in random order) and offsets along them; return the wall used or -1.

        ``center`` in [0, 1] biases the offset towards the middle of the wall.
        """
        if not objs or self.budget < 1:
            return -1
        walls = list(walls)
        need = [o for o in objs if not o.optional and not o.rug] or objs
        t_lo = min(o.t - o.half()[1] for o in need)
        t_hi = max(o.t + o.half()[1] for o in need)
        for i in range(tries):
            k = walls[int(self.rng.integers(len(walls)))] if i or len(walls) == 1 else walls[0]
            half = self.wall_length(k) // 2
            lo, hi = -half - t_lo, half - t_hi
            if lo > hi:
                continue
            u = self.rng.random()
            if center is not None:
                u = 0.5 + (u - 0.5) * center
            t0 = int(round(lo + (hi - lo) * u))
            if self.try_place(objs, k, t0):
                return k
        return -1

    # ---- helpers for groups ---------------------------------------------------------------
    def against(self, cat: str, t: int = 0, size=None, keep: int = 0, optional=False) -> _Obj:
        """An object backed against the wall of its group, facing into the room."""
        f, s, h = size or self.size(cat)
        return _Obj(cat, f // 2, t, f, s, h, 0, 0.0, optional, keep)

    def put_on(self, parent: _Obj, cats: list[str], back: bool = True, sizes=None) -> None:
        """Put objects side by side on ``parent``'s top, facing its front; drop what won't fit."""
        margin = 20
        items = []
        for i, cat in enumerate(cats):
            f, s, h = sizes[i] if sizes else self.size(cat)
            f = max(60, min(f, parent.f - 2 * margin) // 2 * 2)
            s = max(60, min(s, parent.s - 2 * margin) // 2 * 2)
            if f > parent.f - 2 * margin or s > parent.s - 2 * margin:
                continue
            items.append([cat, f, s, h])
        while items and sum(it[2] for it in items) + margin * (len(items) + 1) > parent.s:
            items.pop()
        if not items:
            return
        free = parent.s - sum(it[2] for it in items) - margin * (len(items) + 1)
        order = list(self.rng.permutation(len(items))) if len(items) > 1 else [0]
        v = -parent.s // 2 + margin + int(self.rng.integers(0, free // (len(items) + 1) + 1))
        for j in order:
            cat, f, s, h = items[j]
            room_u = parent.f - 2 * margin - f
            u0 = -parent.f // 2 + margin + f // 2
            u = u0 + (int(self.rng.integers(0, room_u // 3 + 1)) if back else room_u // 2)
            parent.on.append((cat, u, v + s // 2, f, s, h, 0))
            v += s + margin + int(self.rng.integers(0, free // (len(items) + 1) + 1))

    def chair_facing(self, front_r: int, t: int, cat: str = "chair", gap=(0.05, 0.3)) -> _Obj:
        """A chair in front of something whose front face is at ``front_r``, facing it."""
        f, s, h = self.size(cat)
        dyaw = self.tilt(0.6)
        o = _Obj(cat, 0, t, f, s, h, 2, dyaw, True)
        o.r = front_r + self.uni(*gap) + o.half()[0]
        return o

    def free_item(self, cat: str, walls=(0, 1, 2, 3), tilt: float = 0.5, gap=(0.02, 0.3)) -> int:
        """A free-standing object near a wall, often slightly rotated."""
        f, s, h = self.size(cat)
        o = _Obj(cat, 0, 0, f, s, h, 0, self.tilt(tilt))
        o.r = self.uni(*gap) + o.half()[0]
        return self.place([o], walls)

    def run(
        self, cat: str, n: int, size=None, keep: int = 0, vary_width=None, max_len=None
    ) -> list[_Obj]:
        """Up to ``n`` objects of one kind side by side against a wall, touching (a cabinet
        run), at most ``max_len`` mm long; centred on t = 0."""
        f, s, h = size or self.size(cat)
        objs, t = [], 0
        for i in range(n):
            w = s if vary_width is None else vary_width[int(self.rng.integers(len(vary_width)))]
            if max_len is not None and t + w > max_len:
                break
            o = self.against(cat, t + w // 2, (f, w, h), keep, optional=i >= 1)
            objs.append(o)
            t += w
        for o in objs:
            o.t -= t // 2
        return objs

    # ---- the finished scene -------------------------------------------------------------
    def scene(self, scene_id: str) -> Scene:
        lx, ly, h = self.lx / 1000, self.ly / 1000, self.wall_h / 1000
        objs = [Box("floor", (0.0, 0.0, -0.05), (lx, ly, 0.1), 0.0)]
        for yaw, c, side in (
            (0.0, (-lx / 2 - 0.05, 0.0), ly),
            (math.pi / 2, (0.0, -ly / 2 - 0.05), lx),
            (math.pi, (lx / 2 + 0.05, 0.0), ly),
            (-math.pi / 2, (0.0, ly / 2 + 0.05), lx),
        ):
            objs.append(Box("wall", (round(c[0], 3), round(c[1], 3), h / 2), (0.1, side, h), yaw))
        for cat, x, y, z0, f, s, hh, yaw in self.placed:
            yaw = math.atan2(math.sin(yaw), math.cos(yaw)) if yaw not in QYAW else yaw
            if abs(yaw + math.pi) < 1e-12:
                yaw = math.pi
            objs.append(
                Box(
                    cat,
                    (x / 1000, y / 1000, (z0 + hh // 2) / 1000),
                    (f / 1000, s / 1000, hh / 1000),
                    yaw,
                )
            )
        return Scene(self.room_type, scene_id, objs)


# ---- furniture groups per room type ----------------------------------------------------------
def _bed_group(rm: _Room) -> int:
    """Bed(s) against a wall, stands on either side with table lamps, rug, ottoman, laptop."""
    twin = rm.coin(0.13)
    if twin:
        width = rm.uni(0.9, 1.05) // 2 * 2
        f, _, h = rm.size("bed", (0.04, 0, 0.12))
        beds = [(f, width, h), (f, width, h)]
    else:
        kind = rm.rng.choice(5, p=[0.1, 0.15, 0.3, 0.3, 0.15])
        width = (900, 1200, 1400, 1600, 1800)[kind] + rm.uni(0.04, 0.22)
        f = rm.uni(1.98, 2.3)
        beds = [(f // 2 * 2, width // 2 * 2, rm.size("bed", (0, 0, 0.14))[2])]
    objs: list[_Obj] = []
    gap = rm.uni(0.0, 0.06)
    if twin:
        sf, ss, sh = rm.size("stand")
        mid = rm.against("stand", 0, (sf, ss, sh), optional=False)
        objs += [rm.against("bed", -(ss // 2 + gap + width // 2), beds[0])]
        objs += [rm.against("bed", ss // 2 + gap + width // 2, beds[1]), mid]
        if rm.p(0.3):
            rm.put_on(mid, ["table_lamp"])
        span = ss // 2 + gap + width
    else:
        bf, bs, bh = beds[0]
        objs.append(rm.against("bed", 0, beds[0]))
        span = bs // 2
        if rm.p(0.43):
            sf, ss, sh = rm.size("stand")
            sides = [-1, 1] if rm.coin(0.62) else [int(rm.rng.choice([-1, 1]))]
            for sgn in sides:
                st = rm.against(
                    "stand", sgn * (bs // 2 + gap + ss // 2), (sf, ss, sh), optional=True
                )
                if rm.coin(0.35):
                    rm.put_on(st, ["table_lamp"])
                objs.append(st)
        elif rm.coin(0.08):  # small tables instead of stands
            tf, ts, th = rm.size("table", (0.1, 0.1, 0.1), med=(0.45, 0.5, 0.55))
            for sgn in (-1, 1):
                tb = rm.against(
                    "table", sgn * (bs // 2 + gap + ts // 2), (tf, ts, th), optional=True
                )
                if rm.coin(0.4):
                    rm.put_on(tb, ["table_lamp"])
                objs.append(tb)
        elif rm.coin(0.06):  # floor lamps on either side
            for sgn in (-1, 1):
                lf, ls, lh = rm.size("floor_lamp")
                objs.append(
                    rm.against(
                        "floor_lamp",
                        sgn * (bs // 2 + gap + ls // 2 + 20),
                        (lf, ls, lh),
                        optional=True,
                    )
                )
        if rm.coin(0.04):
            objs[0].on.append(
                ("laptop", rm.uni(0.1, 0.5), rm.uni(-0.3, 0.3), *rm.size("laptop"), 2)
            )
    bf = beds[0][0]
    if rm.p(0.45):
        rf, rs, rh = rm.size("rug", (0.15, 0.12, 0))
        rh = rm.uni(0.016, 0.03) // 2 * 2
        rug = _Obj(
            "rug", 0, rm.uni(-0.15, 0.15), rf, max(rs, 2 * span - 200), rh, 0, 0.0, True, rug=True
        )
        rug.r = int(bf * rm.rng.uniform(0.55, 0.85))
        objs.append(rug)
    if rm.p(0.07):
        of, os_, oh = rm.size("ottoman")
        ott = _Obj("ottoman", 0, 0, os_, of, oh, 0, rm.tilt(0.4), True)
        ott.r = bf + rm.uni(0.05, 0.25) + ott.half()[0]
        objs.append(ott)
    return rm.place(objs, tries=12, center=0.7)


def _sofa_group(rm: _Room, table: float) -> None:
    """A sofa against a wall, with a low table in front of it with probability ``table``."""
    so = rm.against("sofa")
    objs = [so]
    if rm.coin(table):
        tf, ts, th = rm.size("table")
        objs.append(_Obj("table", so.f + rm.uni(0.3, 0.45) + tf // 2, 0, tf, ts, th, 0, 0.0, True))
    rm.place(objs)


def _desk_group(rm: _Room, chair=0.88, computer=0.5, laptop=0.3, lamp=0.15, books=0.0) -> int:
    """A desk against a wall, a chair facing it, a computer or (mostly instead) a laptop, a lamp
    and books on it; ``laptop`` is the laptop's overall probability."""
    desk = rm.against("desk", keep=600)
    tops = []
    with_pc = 0.3 * laptop  # a laptop beside a computer is rarer
    if rm.coin(computer):
        tops.append("computer")
        laptop = with_pc
    elif computer < 1:
        laptop = min(1.0, (laptop - computer * with_pc) / (1 - computer))
    if rm.coin(laptop):
        tops.append("laptop")
    if rm.coin(lamp):
        tops.append("table_lamp")
    if books and rm.coin(books):
        tops.append("books")
    rm.put_on(desk, tops)
    objs = [desk]
    if rm.coin(chair):
        objs.append(rm.chair_facing(desk.f, rm.uni(-0.2, 0.2)))
    return rm.place(objs)


def _tv_group(rm: _Room, facing: int, stand_p: float, tv_on_stand: float) -> int:
    """A tv_stand (or a table) with a television, preferably on the wall opposite ``facing``."""
    if rm.coin(stand_p):
        base = rm.against("tv_stand", keep=400)
        if rm.coin(tv_on_stand):
            rm.put_on(base, ["television"], back=False)
    else:
        base = rm.against("table", size=rm.size("table", med=(0.5, 1.2, 0.55)), keep=400)
        rm.put_on(base, ["television"], back=False)
    walls = [(facing + 2) % 4] if facing >= 0 and rm.coin(0.8) else [0, 1, 2, 3]
    k = rm.place([base], walls, tries=6, center=0.6)
    if k < 0 and len(walls) == 1:
        k = rm.place([base])
    return k


def _bedroom(rm: _Room) -> None:
    bed_wall = _bed_group(rm) if rm.coin(0.982) else -1
    if rm.p(0.66):
        n = 1 + rm.coin(0.35) + rm.coin(0.1)
        rm.place(rm.run("wardrobe_cabinet", n, keep=500))
    if rm.p(0.18):
        _tv_group(rm, bed_wall, 0.85, 0.8)
    if rm.p(0.3):
        _desk_group(rm)
    if rm.p(0.22):
        dt = rm.against("dressing_table", keep=400)
        objs = [dt]
        if rm.coin(0.35):
            objs.append(rm.chair_facing(dt.f, 0, gap=(0.05, 0.2)))
        rm.place(objs)
    if rm.p(0.08):
        rm.place([rm.against("shelving", keep=300)])
    if rm.p(0.14):
        _sofa_group(rm, table=0.3)
    if rm.p(0.05):
        tb = rm.against("table")
        if rm.coin(0.3):
            rm.put_on(tb, ["table_lamp"])
        rm.place([tb])
    if rm.p(0.06):
        rm.free_item("floor_lamp")
    if rm.p(0.04):
        rm.free_item("ottoman", gap=(0.2, 0.8))
    for pr in (0.12, 0.04):
        if rm.p(pr):
            rm.free_item("chair", gap=(0.1, 0.6))
    if rm.p(0.06):
        rm.place([rm.against("mirror")])


def _living_room(rm: _Room) -> None:
    sofa = rm.against("sofa")
    objs = [sofa]
    table = None
    span = sofa.s // 2
    tf = 0
    if rm.coin(0.97):
        tf, ts, th = rm.size("table")
        ts = max(ts, tf)
        table = _Obj(
            "table",
            sofa.f + rm.uni(0.3, 0.5) + tf // 2,
            rm.uni(-0.1, 0.1),
            tf,
            ts,
            th,
            0,
            0.0,
            True,
        )
        tops = [
            c
            for c, pr in (("vase", 0.16), ("laptop", 0.03), ("plant", 0.02), ("books", 0.04))
            if rm.coin(pr)
        ]
        if tops:
            pf, ps, ph = rm.size("plant")
            sizes = [
                rm.size(c) if c != "plant" else (min(pf, 400), min(ps, 400), min(ph, 600))
                for c in tops
            ]
            rm.put_on(table, tops, back=False, sizes=sizes)
        objs.append(table)
        if rm.p(0.45):  # a second sofa across one end of the table
            sf, ss, sh = rm.size("sofa", med=(0.95, 1.6, 0.87))
            for sgn in [1, -1] if rm.coin(0.25) else [int(rm.rng.choice([-1, 1]))]:
                s2 = _Obj(
                    "sofa",
                    table.r,
                    sgn * (ts // 2 + rm.uni(0.3, 0.5) + sf // 2),
                    sf,
                    ss,
                    sh,
                    2 + sgn,
                    0.0,
                    True,
                )
                objs.append(s2)
        if rm.p(0.2):  # armchairs across the table
            cf, cs, ch = rm.size("chair")
            for sgn in (-1, 1) if rm.coin(0.6) else (int(rm.rng.choice([-1, 1])),):
                c = _Obj("chair", 0, sgn * rm.uni(0.3, 0.5), cf, cs, ch, 2, rm.tilt(0.6), True)
                c.r = table.r + tf // 2 + rm.uni(0.3, 0.5) + c.half()[0]
                objs.append(c)
    if rm.p(0.12):  # side tables, or floor lamps, or plants flanking the sofa
        kind = rm.rng.choice(3, p=[0.4, 0.35, 0.25])
        cat = ("table", "floor_lamp", "plant")[kind]
        med = (0.5, 0.5, 0.55) if cat == "table" else None
        f, s, h = rm.size(cat, med=med)
        for sgn in (-1, 1):
            o = rm.against(cat, sgn * (span + rm.uni(0.03, 0.1) + s // 2), (f, s, h), optional=True)
            if cat == "table" and rm.coin(0.3):
                rm.put_on(o, ["table_lamp"])
            objs.append(o)
    elif rm.p(0.1):
        cat = "floor_lamp" if rm.coin(0.85) else "stand"
        sgn = int(rm.rng.choice([-1, 1]))
        o = rm.against(cat, 0, optional=True)
        o.t = sgn * (span + rm.uni(0.03, 0.15) + o.s // 2)
        if cat == "stand" and rm.coin(0.5):
            rm.put_on(o, ["table_lamp"])
        objs.append(o)
    if table is not None and rm.p(0.45):
        rf, rs, rh = rm.size("rug", (0.15, 0.12, 0))
        rug = _Obj(
            "rug",
            table.r,
            rm.uni(-0.1, 0.1),
            rf,
            rs,
            rm.uni(0.016, 0.03) // 2 * 2,
            0,
            0.0,
            True,
            rug=True,
        )
        objs.append(rug)
    if table is not None and rm.p(0.08):
        of, os_, oh = rm.size("ottoman")
        o = _Obj("ottoman", 0, rm.uni(-0.3, 0.3), of, os_, oh, 0, rm.tilt(0.5), True)
        o.r = table.r + tf // 2 + rm.uni(0.25, 0.5) + o.half()[0]
        objs.append(o)
    sofa_wall = rm.place(objs, tries=12, center=0.6)
    if rm.p(0.5):
        _tv_group(rm, sofa_wall, 0.8, 0.86)
    if rm.p(0.12):
        rm.place(
            [rm.against("fireplace")],
            [(sofa_wall + 2) % 4, 0, 1, 2, 3] if sofa_wall >= 0 else (0, 1, 2, 3),
        )
    for pr in (0.15, 0.1):
        if rm.p(pr):
            rm.free_item("plant")
    if rm.p(0.1):
        rm.free_item("floor_lamp")
    if rm.p(0.2):
        rm.place([rm.against("sofa", size=rm.size("sofa", med=(0.9, 1.5, 0.85)))])
    for pr in (0.16, 0.08):
        if rm.p(pr):
            rm.free_item("chair", gap=(0.1, 0.6))
    if rm.p(0.07):
        rm.free_item("ottoman", gap=(0.2, 0.8))
    if rm.p(0.12):
        sh = rm.against("shelving", keep=300)
        if rm.coin(0.15):
            rm.put_on(sh, ["books"])
        rm.place([sh])
    if rm.p(0.11):
        _desk_group(rm, chair=0.8, computer=0.0, laptop=0.3, lamp=0.1, books=0.15)
    for cat, pr in (("wardrobe_cabinet", 0.09), ("heater", 0.08), ("dresser", 0.04)):
        if rm.p(pr):
            rm.place([rm.against(cat, keep=300)])
    if rm.p(0.07):
        rm.free_item("table_and_chair", gap=(0.3, 1.0), tilt=0.0)
    if rm.p(0.03):
        st = rm.against("stand")
        rm.put_on(st, ["table_lamp"] if rm.coin(0.5) else [])
        rm.place([st])


def _dining_table(rm: _Room, chairs: float = 0.95) -> int:
    """A table away from the walls with two to four chairs around it, facing it."""
    f, s, h = rm.size("table")
    t = _Obj("table", 0, 0, f, s, h, 0)
    t.r = rm.uni(0.5, 1.2) + f // 2
    objs = [t]
    if rm.coin(chairs):
        cf, cs, ch = rm.size("chair")
        n = int(rm.rng.choice([2, 3, 4], p=[0.3, 0.2, 0.5]))
        for sgn in (-1, 1):
            c = _Obj("chair", t.r, 0, cf, cs, ch, 2 + sgn, rm.tilt(0.5), True)
            c.t = sgn * (s // 2 + rm.uni(0.02, 0.12) + c.half()[1])
            objs.append(c)
        if n >= 3:
            c = _Obj("chair", 0, rm.uni(-0.1, 0.1), cf, cs, ch, 2, rm.tilt(0.5), True)
            c.r = t.r + f // 2 + rm.uni(0.05, 0.15) + c.half()[0]
            objs.append(c)
        if n >= 4:
            c = _Obj("chair", 0, rm.uni(-0.1, 0.1), cf, cs, ch, 0, rm.tilt(0.5), True)
            c.r = t.r - f // 2 - rm.uni(0.05, 0.15) - c.half()[0]
            objs.append(c)
    return rm.place(objs)


KITCHEN_WIDTHS = (400, 450, 600, 600, 800, 800, 800, 900, 1000)


def _kitchen(rm: _Room) -> None:
    if rm.coin(0.98):
        f = rm.uni(0.56, 0.66) // 2 * 2
        h = rm.uni(0.86, 1.0) // 2 * 2
        # cabinets: most of the room's objects, in one run or an L of two runs
        total = min(9, max(3, round(rm.target * rm.rng.uniform(0.65, 1.0))))
        n1 = total if total <= 4 or rm.coin(0.3) else int(rm.rng.integers(3, total))
        k = int(rm.rng.integers(4))
        length = rm.wall_length(k)
        run = rm.run("kitchen_cabinet", n1, (f, 800, h), 700, KITCHEN_WIDTHS, length)
        if rm.coin(0.01):
            run[int(rm.rng.integers(len(run)))].cat = "sink"
        if rm.coin(0.05):
            top = run[int(rm.rng.integers(len(run)))]
            pf, ps, ph = rm.size("plant", med=(0.3, 0.3, 0.5))
            rm.put_on(top, ["plant"], back=False, sizes=[(pf, ps, ph)])
        width = sum(o.s for o in run)
        if total > len(run):  # an L: the first run starts in a corner, the second continues it
            sgn = 1 if rm.coin(0.5) else -1  # +1: corner at this wall's -t end, with wall k+1
            placed = rm.try_place(run, k, sgn * (width - length) // 2)
            k2 = (k + sgn) % 4
            full2 = rm.wall_length(k2)
            run2 = rm.run(
                "kitchen_cabinet", total - len(run), (f, 800, h), 700, KITCHEN_WIDTHS, full2 - f
            )
            width2 = sum(o.s for o in run2)
            if placed and run2:
                rm.try_place(run2, k2, sgn * (full2 // 2 - f - width2 // 2), True)
        else:
            rm.place(run, [k], tries=4)
    if rm.p(0.42):
        rm.free_item("table_and_chair", gap=(0.4, 1.2), tilt=0.0)
    elif rm.p(0.33):
        _dining_table(rm)
    if rm.p(0.06):
        for _ in range(2):
            rm.free_item("chair", gap=(0.7, 0.9))
    if rm.p(0.08):
        rm.free_item("plant")
    for cat, pr in (("heater", 0.06), ("wardrobe_cabinet", 0.03), ("kitchen_set", 0.03)):
        if rm.p(pr):
            rm.place([rm.against(cat, keep=300)])
    for cat, pr in (("floor_lamp", 0.023), ("pet", 0.02), ("trash_can", 0.015), ("grill", 0.002)):
        if rm.p(pr):
            rm.free_item(cat, gap=(0.05, 0.8))


def _office(rm: _Room) -> None:
    if rm.coin(0.77):
        _desk_group(rm, chair=0.93, computer=0.72, laptop=0.27, lamp=0.18, books=0.14)
        if rm.p(0.2):
            _desk_group(rm, chair=0.9, computer=0.6, laptop=0.25, lamp=0.15, books=0.08)
    if rm.p(0.2):
        wp = rm.against("workplace", keep=0)
        if rm.coin(0.3):
            rm.put_on(wp, ["computer", "computer"])
        objs = [wp]
        for _ in range(int(rm.rng.choice([0, 1, 2], p=[0.4, 0.35, 0.25]))):
            objs.append(rm.chair_facing(wp.f, rm.uni(-1.0, 1.0)))
        rm.place(objs)
    if rm.p(0.38):
        _sofa_group(rm, table=0.65)
    if rm.p(0.25):
        n = 1 + rm.coin(0.5) + rm.coin(0.25)
        run = rm.run("shelving", n, keep=300)
        if rm.coin(0.15):
            rm.put_on(run[0], ["books"])
        rm.place(run)
    if rm.p(0.2):
        rm.place(rm.run("wardrobe_cabinet", 1 + rm.coin(0.4), keep=400))
    if rm.p(0.14):
        _dining_table(rm, chairs=0.5)
    if rm.p(0.18):
        rm.free_item("chair", gap=(0.1, 0.8))
    if rm.p(0.07):
        st = rm.against("stand")
        if rm.coin(0.3):
            rm.put_on(st, ["table_lamp"])
        rm.place([st])
    if rm.p(0.05):
        rm.place([rm.against("whiteboard")])


def _wall_item(cat: str, keep: int = 300):
    return lambda rm: rm.place([rm.against(cat, keep=keep)])


def _free(cat: str, gap=(0.05, 0.6), tilt: float = 0.5):
    return lambda rm: rm.free_item(cat, gap=gap, tilt=tilt)


# Fillers: what a fuller room gets more of, with weights (see _fill).
FILLERS = {
    "bedroom": [
        (1.0, _free("chair", (0.1, 0.6))),
        (2.0, lambda rm: _desk_group(rm)),
        (1.2, lambda rm: rm.place(rm.run("wardrobe_cabinet", 1, keep=500))),
        (0.6, lambda rm: _tv_group(rm, -1, 0.85, 0.8)),
        (0.3, _free("floor_lamp")),
        (0.3, _wall_item("shelving")),
        (0.3, _free("ottoman", (0.2, 0.8))),
        (0.4, _wall_item("dressing_table")),
        (0.1, _wall_item("mirror", 0)),
    ],
    "living_room": [
        (1.0, _free("chair", (0.1, 0.6))),
        (0.8, _free("plant")),
        (1.0, lambda rm: _tv_group(rm, -1, 0.8, 0.86)),
        (1.0, _wall_item("table", 0)),
        (
            1.5,
            lambda rm: rm.place([rm.against("sofa", size=rm.size("sofa", med=(0.9, 1.5, 0.85)))]),
        ),
        (
            1.0,
            lambda rm: _desk_group(rm, chair=0.8, computer=0.0, laptop=0.3, lamp=0.1, books=0.15),
        ),
        (0.5, _free("floor_lamp")),
        (0.6, _wall_item("shelving")),
        (0.5, _wall_item("wardrobe_cabinet")),
        (0.4, _free("ottoman", (0.2, 0.8))),
        (0.4, _free("table_and_chair", (0.3, 1.0), 0.0)),
        (0.3, _wall_item("heater", 0)),
    ],
    "kitchen": [
        (0.4, _free("chair", (0.3, 1.0))),
        (1.0, _free("table_and_chair", (0.4, 1.2), 0.0)),
        (0.6, lambda rm: _dining_table(rm)),
        (2.0, _wall_item("kitchen_cabinet", 700)),
        (0.2, _free("plant")),
        (0.05, _wall_item("heater", 0)),
        (0.2, _wall_item("wardrobe_cabinet")),
    ],
    "office": [
        (2.0, _free("chair", (0.1, 0.8))),
        (0.5, _wall_item("shelving")),
        (0.4, _wall_item("wardrobe_cabinet", 400)),
        (1.0, lambda rm: _desk_group(rm, chair=0.9, computer=0.7, laptop=0.3, lamp=0.15)),
        (0.6, lambda rm: rm.place([rm.against("sofa")])),
        (0.5, lambda rm: _dining_table(rm, chairs=0.5)),
        (0.1, _wall_item("stand", 0)),
    ],
}
FILL_TRIES = 8


def _fill(rm: _Room) -> None:
    """Add a few more objects, drawn by weight from the room type's fillers, while the room
    has fewer objects than its target count (a full room has more of the common things)."""
    weights = np.array([w for w, _ in FILLERS[rm.room_type]])
    for _ in range(FILL_TRIES):
        if len(rm.placed) >= rm.target:
            return
        FILLERS[rm.room_type][int(rm.rng.choice(len(weights), p=weights / weights.sum()))][1](rm)


BUILDERS = {
    "bedroom": _bedroom,
    "living_room": _living_room,
    "kitchen": _kitchen,
    "office": _office,
}


def generate_scene(room_type: str, rng: np.random.Generator, scene_id: str) -> Scene:
    """One room of ``room_type`` that satisfies the geometry contract (redrawn until it does)."""
    if room_type not in BUILDERS:
        raise KeyError(f"unknown room type {room_type!r}; expected one of {', '.join(ROOM_TYPES)}")
    for _ in range(MAX_TRIES):
        rm = _Room(room_type, rng)
        BUILDERS[room_type](rm)
        _fill(rm)
        if len(rm.placed) < MIN_OBJECTS:
            continue
        scene = rm.scene(scene_id)
        if not contract_problems(scene):
            return scene
    raise RuntimeError(f"{scene_id}: no valid {room_type} after {MAX_TRIES} tries")


def iter_scenes(
    room_type: str, n: int, seed: int, progress: bool = False, messy: bool = False
) -> Iterator[Scene]:
    """``n`` rooms, one at a time; scene i uses ``np.random.default_rng([seed, i])`` and id
    ``<room_type>_<seed>_<i:06d>``. ``messy``: each room made untidy by
    :func:`grains_lite.scenes.messy.messy_scene` with ``np.random.default_rng([seed, i, MESSY_STREAM])``
    (the clean room first, so a messy room is its clean namesake perturbed)."""
    it = range(n)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=f"synth {room_type}", unit="scene")
    for i in it:
        scene = generate_scene(
            room_type, np.random.default_rng([seed, i]), f"{room_type}_{seed}_{i:06d}"
        )
        if messy:
            scene = messy_scene(scene, np.random.default_rng([seed, i, MESSY_STREAM]))
        yield scene


def generate_scenes(
    room_type: str, n: int, seed: int, progress: bool = False, messy: bool = False
) -> list[Scene]:
    """The scenes of :func:`iter_scenes`, as a list."""
    return list(iter_scenes(room_type, n, seed, progress, messy))


CROWDED_LAYOUTS = ("grid", "random")


def crowded_scene(n: int, layout: str, seed: int = 0) -> Scene:
    """A square room with ``n`` objects, for timing the hierarchy builder on crowded rooms:
    ``grid``, identical beds in rows 0.3 m apart (surrounds and exact distance ties
    everywhere); ``random``, boxes of random sizes and yaws one per grid cell, never
    overlapping, 30 % of them carrying a lamp (the lamps not counted in ``n``)."""
    if layout not in CROWDED_LAYOUTS:
        raise KeyError(f"unknown layout {layout!r}; expected one of {', '.join(CROWDED_LAYOUTS)}")
    rng = np.random.default_rng([seed, n])
    k = math.ceil(math.sqrt(n))
    side = k * 2.3 + 1.0
    objs = [Box("floor", (0.0, 0.0, -0.05), (side, side, 0.1), 0.0)]
    for yaw, x, y in (
        (0.0, -side / 2 - 0.05, 0.0),
        (math.pi / 2, 0.0, -side / 2 - 0.05),
        (math.pi, side / 2 + 0.05, 0.0),
        (-math.pi / 2, 0.0, side / 2 + 0.05),
    ):
        objs.append(Box("wall", (x, y, 1.3), (0.1, side, 2.6), yaw))
    if layout == "grid":
        for i in range(n):
            r, c = divmod(i, k)
            x, y = -side / 2 + 0.5 + 2.3 * (c + 0.5), -side / 2 + 0.5 + 1.9 * (r + 0.5)
            objs.append(Box("bed", (x, y, 0.25), (2.0, 1.6, 0.5), 0.0))
        return Scene("bedroom", f"grid_{n}", objs)
    for cell in rng.permutation(k * k)[:n].tolist():
        r, c = divmod(cell, k)
        f, s, h = rng.uniform(0.3, 1.6), rng.uniform(0.3, 1.6), rng.uniform(0.3, 1.0)
        x = -side / 2 + 0.5 + 2.3 * (c + 0.5) + rng.uniform(-0.2, 0.2)
        y = -side / 2 + 0.5 + 2.3 * (r + 0.5) + rng.uniform(-0.2, 0.2)
        yaw = float(rng.choice([0.0, math.pi / 2, rng.uniform(-0.3, 0.3)]))
        objs.append(
            Box(str(rng.choice(["stand", "table", "chair"])), (x, y, h / 2), (f, s, h), yaw)
        )
        if rng.random() < 0.3:
            objs.append(Box("table_lamp", (x, y, h + 0.15), (0.2, 0.2, 0.3), 0.0))
    return Scene("bedroom", f"random_{n}", objs)
