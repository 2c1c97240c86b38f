"""Scene completion: a room finished around the furniture a user placed, in the latent space.

Taught in ``notebooks/12_scene_completion.ipynb``; ``grains-lite complete``. This repository's
own extension: the paper generates whole rooms from random codes and lists this among the
limitations of GRAINS (Section 7); later autoregressive generators (ATISS) complete rooms
object by object. Here the encoder-free half of the VAE does it: the decoder and its latent
space, searched for a code whose room already agrees with what the user placed.

The input is a *partial room*: a scene with its floor, its four walls and some fixed objects.
The output is K rooms that contain every fixed object exactly (label, size, position, yaw: the
same boxes, byte for byte) and the decoder's furniture around them. All work happens in the
floor's frame (floor centre at the origin, yaw 0), where the decoder places its rooms.

1. **A pool of codes.** :data:`POOL` codes z ~ N(0, I) (seeded) are decoded at once and each
   decoded room is scored by the energy below. Codes whose rooms break a count constraint
   (:class:`Counts`: "at least one desk and two chairs", "no television") are rejected; the
   fraction kept is the acceptance rate. The K lowest energies go on.
2. **The energy** of a code, per room (m^2, differentiable in z through the torch placement of
   :func:`grains_lite.model.overlap.place_grown`, as guided sampling uses it):

   - *matching*: each fixed object is paired with one decoded object (Hungarian assignment on
     the cost, per room) and costs its squared centre distance, ``W_YAW * (1 - cos dyaw)``,
     ``W_SIZE *`` the squared log size ratio and ``W_LABEL *`` the cross-entropy of the decoded
     label scores against the fixed label; a fixed object left without a partner costs
     :data:`UNMATCHED`;
   - *floor*: ``W_FLOOR *`` the squared difference of the decoded floor size and the given one;
   - *layout*: the overlap and outside penalties of guided sampling
     (:func:`grains_lite.model.overlap.room_penalties`), and the same overlap cost between the
     decoded floor objects and the fixed ones where the user put them (:func:`clearance`; a
     fixed object's own partner aside), so that the decoded room leaves their places free;
   - *prior*: ``W_PRIOR *`` the mean square of z, the negative log-density of N(0, I) up to a
     constant and a scale: a code far from the prior decodes to a room the decoder never learned.
3. **Optimisation.** :data:`STEPS` steps of Adam on the K codes; each keeps the code of lowest
   energy it reached (as :mod:`grains_lite.model.guide` does).
4. **Paste.** Each code is decoded (the batched sampler), its walls fitted to the given floor
   (objects move with their walls, as in snapping), and each fixed object takes the place of
   the decoded object of its label it is matched with (what stands on that object moves with
   it); a fixed object with no decoded partner is added.
5. **Resolve.** :func:`grains_lite.model.collisions.resolve_scene` with the fixed objects pinned:
   decoded furniture that collides with them, or with each other, moves aside or goes.
6. **Check.** The counts are checked on the finished room (a room that fails is replaced by the
   next candidate of the pool); the room goes back to the given floor's frame, with the given
   floor, walls and fixed objects themselves.

Same model, same partial room and same seed give the same rooms. :func:`complete` is the API,
:func:`nearest_room_baseline` the simple baseline the evaluation compares with (the training
room that best fits the fixed objects, with them pasted in the same way), and
:func:`partial_problems` the checks of a partial room.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment

from grains_lite.model import collisions
from grains_lite.model.batched import grow_trees
from grains_lite.model.closure import sampled_floor_sizes
from grains_lite.model.guide import GUIDE_LR, GUIDE_MARGIN, GUIDE_SOFT
from grains_lite.model.network import GrainsVAE
from grains_lite.model.overlap import check_layout_config, place_grown, room_penalties
from grains_lite.model.overlap import cost as overlap_cost
from grains_lite.model.place import build_scenes, place_samples
from grains_lite.model.prior import draw
from grains_lite.model.roles import OBJECT
from grains_lite.model.sample import encode_scenes
from grains_lite.model.stepwise import maps_for, sample_trees
from grains_lite.scenes.format import Box, Scene
from grains_lite.scenes.geometry import (
    RAISED,
    inside_room,
    overlapping_pairs,
    support_matrix,
)
from grains_lite.scenes.labels import FLOOR, RUG, WALL, labels_for
from grains_lite.structure import placement

POOL = 512  # codes drawn and scored per round
MAX_ROUNDS = 4  # rounds of POOL codes before giving up on the count constraints
STEPS = 60  # Adam steps on the chosen codes
LR = GUIDE_LR  # Adam's step size, in units of the N(0, I) code
W_YAW = 0.5  # m^2 per unit of (1 - cos dyaw): a fixed object turned round costs 1 m^2
W_SIZE = 0.25  # m^2 per squared log size ratio (summed over the two footprint sides)
W_LABEL = 0.2  # m^2 per nat of the label cross-entropy
W_FLOOR = 1.0  # per m^2 of floor size mismatch
W_PRIOR = 0.1  # m^2 per unit of the codes' mean square (1 for a typical draw from N(0, I))
UNMATCHED = 4.0  # m^2: a fixed object the decoded room has no object for
INSIDE_TOL = 0.01  # m: a fixed object may stick out of the floor by this much
BATCHES = 4  # batches of K candidates tried before the rooms that pass the counts run out
RETRIEVED = 16  # training rooms whose codes join the pool when training rooms are given


class CompletionError(ValueError):
    """A partial room or a count constraint that cannot be completed (the message says why)."""


@dataclass(frozen=True)
class Counts:
    """Count constraints: at least ``require[label]`` objects of each label, none of ``forbid``."""

    require: dict[str, int] = field(default_factory=dict)
    forbid: frozenset[str] = frozenset()

    def satisfied(self, labels: list[str]) -> bool:
        """Whether a room with these furniture labels satisfies the constraints."""
        have = {c: labels.count(c) for c in set(labels)}
        return all(have.get(c, 0) >= k for c, k in self.require.items()) and not any(
            c in have for c in self.forbid
        )

    def describe(self) -> str:
        req = [f"{c}:{k}" for c, k in sorted(self.require.items())]
        out = (["require " + ",".join(req)] if req else []) + (
            ["forbid " + ",".join(sorted(self.forbid))] if self.forbid else []
        )
        return "; ".join(out) or "none"


def parse_counts(require: str | None = None, forbid: str | None = None) -> Counts:
    """``"desk,chair:2"`` and ``"television"`` -> :class:`Counts` (a label without a count means
    at least one). Malformed text raises :class:`CompletionError` naming the flag."""
    req: dict[str, int] = {}
    for part in (require or "").split(","):
        part = part.strip()
        if not part:
            continue
        label, _, num = part.partition(":")
        label = label.strip()
        try:
            k = int(num) if num.strip() else 1
        except ValueError:
            raise CompletionError(
                f"--require {part!r}: the count after ':' is not a whole number"
            ) from None
        if k < 1 or not label:
            raise CompletionError(f"--require {part!r}: expected LABEL or LABEL:COUNT, COUNT >= 1")
        req[label] = max(req.get(label, 0), k)
    banned = frozenset(p.strip() for p in (forbid or "").split(",") if p.strip())
    return Counts(req, banned)


def check_counts(counts: Counts, room_type: str) -> None:
    """:class:`CompletionError` for constraints that name labels the room type does not have,
    or contradict each other."""
    known = [c for c in labels_for(room_type) if c not in (FLOOR, WALL)]
    for flag, labels in (("--require", counts.require), ("--forbid", counts.forbid)):
        for c in labels:
            if c not in known:
                raise CompletionError(
                    f"{flag} {c}: not a {room_type} label (one of {', '.join(known)})"
                )
    both = sorted(set(counts.require) & counts.forbid)
    if both:
        raise CompletionError(f"--require and --forbid both name {both[0]}: no room can do both")


def check_fixed(counts: Counts, fixed_labels: list[str]) -> None:
    """:class:`CompletionError` for constraints that forbid one of the fixed objects."""
    fixed = sorted(set(fixed_labels) & counts.forbid)
    if fixed:
        raise CompletionError(f"--forbid {fixed[0]}: the partial room itself has one (fixed)")


def partial_problems(scene: Scene, room_type: str) -> list[tuple[str, str]]:
    """(field, message) for everything that keeps ``scene`` from being completed by a model of
    ``room_type``: another room type, labels of another room type, fixed objects outside the
    floor or overlapping each other (as ``evaluate`` counts overlaps)."""
    if scene.room_type != room_type:
        return [("room_type", f"{scene.room_type!r}, but the model completes {room_type} rooms")]
    out = []
    known = labels_for(room_type)
    for i, o in enumerate(scene.objects):
        if o.category not in known:
            out.append((f"objects[{i}].category", f"{o.category!r} is not a {room_type} label"))
    if out:
        return out
    furn = [i for i, o in enumerate(scene.objects) if o.category not in (FLOOR, WALL)]
    inside = inside_room(scene, tol=INSIDE_TOL)
    for i, ok in zip(furn, inside, strict=True):
        if not ok:
            out.append(
                (f"objects[{i}].center", f"the {scene.objects[i].category} sticks out of the floor")
            )
    for a, b in overlapping_pairs(scene):
        i, j = furn[a], furn[b]
        out.append(
            (
                f"objects[{j}].center",
                f"the {scene.objects[j].category} overlaps the {scene.objects[i].category} "
                f"(objects[{i}]) by more than 10% of the smaller footprint",
            )
        )
    return out


# --- frames ----------------------------------------------------------------------------------


def _rotate(xy: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return xy @ np.array([[c, s], [-s, c]])


def _moved(box: Box, origin: np.ndarray, yaw: float, to_world: bool) -> Box:
    """``box`` taken into (``to_world=False``) or out of the frame at ``origin`` turned ``yaw``."""
    xy = np.array(box.center[:2], float)
    if to_world:
        xy, dyaw = _rotate(xy[None], yaw)[0] + origin, yaw
    else:
        xy, dyaw = _rotate((xy - origin)[None], -yaw)[0], -yaw
    return Box(box.category, (float(xy[0]), float(xy[1]), box.center[2]), box.size, box.yaw + dyaw)


@dataclass
class Partial:
    """A partial room in its floor's frame: the floor size, the fixed objects (canonical copies)
    and what takes them back (the original scene, its floor's pose)."""

    scene: Scene
    floor_size: np.ndarray  # (2,) front, side
    fixed: list[Box]  # in the floor's frame
    originals: list[Box]  # the same objects, as given
    origin: np.ndarray
    yaw: float

    @classmethod
    def of(cls, scene: Scene) -> Partial:
        f = scene.floor
        origin, yaw = np.array(f.center[:2], float), float(f.yaw)
        originals = scene.furniture
        fixed = [_moved(o, origin, yaw, to_world=False) for o in originals]
        return cls(scene, np.array(f.size[:2], float), fixed, originals, origin, yaw)

    def labels(self) -> list[str]:
        return [o.category for o in self.fixed]


# --- the energy ------------------------------------------------------------------------------


@dataclass
class Targets:
    """The fixed objects as tensors for the energy."""

    xy: torch.Tensor  # (F, 2)
    yaw: torch.Tensor  # (F,)
    log_size: torch.Tensor  # (F, 2)
    label: np.ndarray  # (F,) index into the model's labels
    floor: torch.Tensor  # (2,)
    lo: torch.Tensor  # (F, 2) corner of each fixed object's axis-aligned footprint box
    hi: torch.Tensor  # (F, 2) the opposite corner
    solid: np.ndarray  # (F,) bool: floor-standing and not a rug (others may be stood over)

    @classmethod
    def of(cls, model: GrainsVAE, partial: Partial) -> Targets:
        p = next(model.parameters())
        arr = np.array([[*o.center[:2], o.yaw, *o.size[:2]] for o in partial.fixed]).reshape(-1, 5)

        def t(a) -> torch.Tensor:
            return torch.as_tensor(np.asarray(a), dtype=p.dtype, device=p.device)

        label = np.array([model.labels.index(c) for c in partial.labels()], dtype=np.int64)
        hx, hy = placement.half_extent(t(arr[:, 3:5]), t(arr[:, 2]))
        half = torch.stack([hx, hy], 1)
        solid = np.array([o.bottom <= RAISED and o.category != RUG for o in partial.fixed], bool)
        solid = solid.reshape(-1)  # (0,) for a room without fixed objects
        xy = t(arr[:, :2])
        return cls(
            xy,
            t(arr[:, 2]),
            t(np.log(arr[:, 3:5])),
            label,
            t(partial.floor_size),
            xy - half,
            xy + half,
            solid,
        )


def pair_cost(a: Box, b: Box) -> float:
    """The matching cost (m^2) of a fixed object ``a`` and an object ``b`` of its label, both in
    the floor's frame: the energy's terms without the label term, in numpy."""
    d2 = (a.center[0] - b.center[0]) ** 2 + (a.center[1] - b.center[1]) ** 2
    turn = 1.0 - math.cos(a.yaw - b.yaw)
    size = sum(math.log(max(b.size[i], 1e-3) / a.size[i]) ** 2 for i in (0, 1))
    return d2 + W_YAW * turn + W_SIZE * size


def assignment_cost(fixed: list[Box], objects: list[Box]) -> float:
    """The cheapest way to give every fixed object its own partner among ``objects`` of its
    label (Hungarian method on :func:`pair_cost`, label by label); a fixed object left without
    one costs :data:`UNMATCHED`."""
    total = 0.0
    for label in sorted({o.category for o in fixed}):
        mine = [o for o in fixed if o.category == label]
        theirs = [o for o in objects if o.category == label]
        if theirs:
            cost = np.array([[pair_cost(a, b) for b in theirs] for a in mine])
            rows, cols = linear_sum_assignment(cost)
            total += float(cost[rows, cols].sum())
        total += UNMATCHED * (len(mine) - min(len(mine), len(theirs)))
    return total


def match_costs(
    model: GrainsVAE, g, placed: dict, targets: Targets, n: int
) -> tuple[torch.Tensor, list[list[tuple[int, int]]]]:
    """(n,) matching energy per room and, per room, the pairs (fixed index, placed row)."""
    boxes = placed["boxes"]
    out = boxes.new_zeros(n)
    pairs: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    n_fixed = len(targets.label)
    if not n_fixed:
        return out, pairs
    rows = np.flatnonzero(placed["role"] == OBJECT)
    tree = placed["tree"][rows]
    choices = np.asarray(model.object_labels())
    where = {int(c): k for k, c in enumerate(choices)}
    logits = g.leaf[placed["node"][rows]][:, 3 + choices]
    nll = -torch.log_softmax(logits, 1)[:, [where[int(c)] for c in targets.label]].T  # (F, R)
    b = boxes[rows]
    pos = ((b[None, :, :2] - targets.xy[:, None]) ** 2).sum(-1)
    yaw = 1 - torch.cos(b[None, :, 6] - targets.yaw[:, None])
    size = ((b[:, 3:5].detach().clamp_min(1e-3).log()[None] - targets.log_size[:, None]) ** 2).sum(
        -1
    )
    cost = pos + W_YAW * yaw + W_SIZE * size + W_LABEL * nll  # (F, R)
    c_np = cost.detach().cpu().numpy()
    starts = np.searchsorted(tree, np.arange(n + 1))
    fi, ri, ti = [], [], []
    for t in range(n):
        lo, hi = starts[t], starts[t + 1]
        if hi > lo:
            f, r = linear_sum_assignment(c_np[:, lo:hi])
            fi += f.tolist()
            ri += (r + lo).tolist()
            ti += [t] * len(f)
            pairs[t] = [(int(a), int(rows[lo + c])) for a, c in zip(f, r, strict=True)]
    unmatched = n_fixed - np.minimum(n_fixed, np.diff(starts))
    out = out + torch.as_tensor(UNMATCHED * unmatched).to(out)
    if fi:
        picked = cost[torch.as_tensor(fi), torch.as_tensor(ri)]
        out = out.index_add(0, torch.as_tensor(ti, device=out.device), picked)
    return out, pairs


def clearance(
    model: GrainsVAE, placed: dict, targets: Targets, pairs: list[list[tuple[int, int]]], n: int
) -> torch.Tensor:
    """(n,) per room: the overlap cost (as guided sampling's, beyond :data:`GUIDE_MARGIN`) of
    every decoded floor-standing object with every fixed one, where the user put it; a fixed
    object's own partner is left out (it will make way for it). Rooms that leave the fixed
    objects' places free lose less to the clean-up."""
    boxes = placed["boxes"]
    out = boxes.new_zeros(n)
    solid_fixed = np.flatnonzero(targets.solid)
    if not len(solid_fixed):
        return out
    rug = model.rug_label
    rows = np.flatnonzero(
        (placed["role"] == OBJECT) & placed["floor_standing"] & (placed["label"] != rug)
    )
    partner = [r for room in pairs for _, r in room]
    rows = rows[~np.isin(rows, partner)]
    if not len(rows):
        return out
    b = boxes[rows]
    hx, hy = placement.half_extent(b[:, 3:5].detach(), b[:, 6])
    lo = torch.stack([b[:, 0] - hx, b[:, 1] - hy], 1)
    hi = torch.stack([b[:, 0] + hx, b[:, 1] + hy], 1)
    flo, fhi = targets.lo[solid_fixed], targets.hi[solid_fixed]
    ov = torch.minimum(hi[:, None], fhi[None]) - torch.maximum(lo[:, None], flo[None])  # (R, F, 2)
    depth = torch.relu(ov.min(-1).values - GUIDE_MARGIN)
    per_row = overlap_cost(depth).sum(1)
    tree = torch.as_tensor(placed["tree"][rows], device=out.device)
    return out.index_add(0, tree, per_row)


def energy(model: GrainsVAE, z: torch.Tensor, targets: Targets, soft: float = GUIDE_SOFT):
    """(n,) energy of codes z (n, root_code) for the partial room of ``targets`` (module
    docstring, step 2), and the decoded labels of each room's objects."""
    g = grow_trees(model, z, maps_for(model, z.detach()))
    placed = place_grown(model, g, soft, straight=True)
    n = z.shape[0]
    e = room_penalties(model, placed, n, GUIDE_MARGIN)
    match, pairs = match_costs(model, g, placed, targets, n)
    e = e + clearance(model, placed, targets, pairs, n)
    floor = sampled_floor_sizes(model, z)[:, :2]
    e = e + match + W_FLOOR * ((floor - targets.floor) ** 2).sum(1) + W_PRIOR * (z**2).mean(1)
    obj = placed["role"] == OBJECT
    names = model.labels
    labels = [[] for _ in range(n)]
    for t, lab in zip(placed["tree"][obj], placed["label"][obj], strict=True):
        labels[t].append(names[lab])
    return e, labels


def optimise(
    model: GrainsVAE,
    z0: torch.Tensor,
    targets: Targets,
    steps: int = STEPS,
    lr: float = LR,
    allowed=None,
) -> tuple[torch.Tensor, np.ndarray]:
    """The codes of lowest energy each of ``z0`` reached in ``steps`` Adam steps, and that energy.
    ``allowed``: a function of a room's decoded furniture labels; a step whose room it refuses
    (a count constraint broken on the way) is never kept."""
    z = z0.detach().clone().requires_grad_(True)
    opt = torch.optim.Adam([z], lr=lr)
    best_z, best = z0.detach().clone(), None
    for step in range(steps + 1):
        with torch.set_grad_enabled(step < steps):
            e, labels = energy(model, z, targets)
        d = e.detach()
        if best is None:
            best = d
        else:
            better = d < best
            if allowed is not None:
                ok = [allowed(lab) for lab in labels]
                better &= torch.as_tensor(ok, device=better.device)
            best = torch.where(better, d, best)
            best_z[better] = z.detach()[better]
        if step < steps:
            (z.grad,) = torch.autograd.grad(e.sum(), z)
            opt.step()
    return best_z, best.cpu().numpy().astype(np.float64)


# --- pasting and finishing -------------------------------------------------------------------


def decode_in_floor(model: GrainsVAE, z: torch.Tensor, floor_size: np.ndarray) -> list[Scene]:
    """The rooms of codes z decoded by the batched sampler, with the given floor size: the walls
    snap to its sides and what stands against a wall moves with it."""
    st = sample_trees(model, z)
    placed = place_samples(model, st)
    floor_rows = placed.label == model.floor_label
    placed.boxes[floor_rows, 3:5] = floor_size
    ids = [f"candidate_{i}" for i in range(z.shape[0])]
    return build_scenes(model, placed, ids, snap=True)[0]


def paste(scene: Scene, fixed: list[Box]) -> tuple[Scene, list[int], list[float]]:
    """``scene`` (floor frame) with every fixed object in it: each takes the place of the object
    of its label it is matched with (Hungarian on centre distance; what stands on that object
    moves with it), or is added. Returns the scene, the fixed objects' indices in it and, per
    fixed object, how far its decoded partner stood (m; inf for one added without a partner)."""
    objs = list(scene.objects)
    furn = [i for i, o in enumerate(objs) if o.category not in (FLOOR, WALL)]
    replaced: dict[int, int] = {}  # index in objs -> fixed index
    for label in sorted({o.category for o in fixed}):
        fi = [k for k, o in enumerate(fixed) if o.category == label]
        di = [i for i in furn if objs[i].category == label]
        if not di:
            continue
        d = np.array([[math.dist(fixed[k].center[:2], objs[i].center[:2]) for i in di] for k in fi])
        for a, b in zip(*linear_sum_assignment(d), strict=True):
            replaced[di[b]] = fi[a]
    arr = np.array([[*o.center, *o.size, o.yaw] for o in objs]).reshape(-1, 7)
    sub = arr[furn]
    bottom = sub[:, 2] - sub[:, 5] / 2
    is_rug = np.array([objs[i].category == RUG for i in furn])
    carry = collisions.carried(
        collisions.one_supporter(support_matrix(sub), sub, bottom > RAISED, is_rug)
    )
    for i, k in replaced.items():
        old, new = objs[i], fixed[k]
        turn = new.yaw - old.yaw
        lift = new.top - old.top
        for r in carry[furn.index(i)]:
            j = furn[r]
            if j in replaced:
                continue
            o = objs[j]
            rel = _rotate(np.array(o.center[:2]) - old.center[:2], -turn)
            xy = rel + new.center[:2]
            objs[j] = Box(
                o.category, (float(xy[0]), float(xy[1]), o.center[2] + lift), o.size, o.yaw + turn
            )
    kept = [o for i, o in enumerate(objs) if i not in replaced]
    fixed_at = list(range(len(kept), len(kept) + len(fixed)))
    dist = [math.inf] * len(fixed)
    for i, k in replaced.items():
        dist[k] = math.dist(fixed[k].center[:2], scene.objects[i].center[:2])
    return Scene(scene.room_type, scene.id, kept + list(fixed)), fixed_at, dist


@dataclass
class Finished:
    """One completed room and what finishing it took."""

    room: Scene
    partner_distance: list[float]  # per fixed object (m; inf: it had no decoded partner)
    resolution: collisions.Resolution


def finish(scene: Scene, partial: Partial, scene_id: str) -> Finished:
    """A decoded room (floor frame, walls fitted) made into a completion of ``partial``: fixed
    objects pasted, collisions resolved around them, and back in the partial room's frame with
    its own floor, walls and fixed boxes."""
    pasted, fixed_at, dist = paste(scene, partial.fixed)
    resolved, report = collisions.resolve_scene(pasted, fixed=fixed_at)
    # resolve keeps the order of what it keeps, and never drops a fixed object, so the fixed
    # objects are the last len(fixed) boxes
    n_fixed = len(partial.fixed)
    generated = [o for o in resolved.objects if o.category not in (FLOOR, WALL)]
    generated = generated[: len(generated) - n_fixed]
    back = [_moved(o, partial.origin, partial.yaw, to_world=True) for o in generated]
    room = [o for o in partial.scene.objects if o.category in (FLOOR, WALL)]
    out = Scene(partial.scene.room_type, scene_id, room + back + list(partial.originals))
    return Finished(out, dist, report)


def with_fixed(decoded: list[str], fixed: list[str]) -> list[str]:
    """The furniture labels of a decoded room once the fixed objects are pasted in: each fixed
    object replaces one decoded object of its label where there is one (:func:`paste`), so a
    label counts as often as the larger of its two counts."""
    out = []
    for c in sorted(set(decoded) | set(fixed)):
        out += [c] * max(decoded.count(c), fixed.count(c))
    return out


# --- the API ---------------------------------------------------------------------------------


@dataclass
class Completion:
    """What :func:`complete` returns for one partial room."""

    rooms: list[Scene]
    drawn: int  # codes drawn from the prior
    accepted_pool: int  # of those, codes whose decoded rooms pass the counts
    tried: int  # candidates optimised and finished
    accepted: int  # of those, finished rooms that pass the counts
    energy: list[float]  # of each returned room's code
    seconds: float
    finished: list[Finished] = field(default_factory=list)  # of each returned room

    def summary(self) -> dict:
        dist = np.array([d for f in self.finished for d in f.partner_distance])
        found = np.isfinite(dist)
        return {
            "rooms": len(self.rooms),
            "codes_drawn": self.drawn,
            "pool_acceptance": self.accepted_pool / self.drawn if self.drawn else 0.0,
            "finished_acceptance": self.accepted / self.tried if self.tried else 0.0,
            "median_energy": float(np.median(self.energy)) if self.energy else 0.0,
            "fixed_with_partner": float(found.mean()) if len(dist) else 1.0,
            "partner_distance_median_m": float(np.median(dist[found])) if found.any() else None,
            "objects_moved": sum(f.resolution.moved for f in self.finished),
            "objects_removed": sum(len(f.resolution.removed) for f in self.finished),
            "seconds": round(self.seconds, 3),
        }


def complete(
    model: GrainsVAE,
    partial_scene: Scene,
    k: int = 4,
    seed: int = 0,
    counts: Counts | None = None,
    steps: int = STEPS,
    pool: int = POOL,
    extra_codes: torch.Tensor | None = None,
) -> Completion:
    """K completions of ``partial_scene`` (module docstring). Raises :class:`CompletionError`
    for a partial room or constraints that cannot be completed, and when fewer than K rooms
    pass the count constraints within :data:`MAX_ROUNDS` pools. ``extra_codes`` (m, root_code)
    join the first pool (for example the codes of training rooms that fit the partial room:
    :func:`retrieved_codes`)."""
    t0 = time.perf_counter()
    check_layout_config(model)
    counts = counts or Counts()
    problems = partial_problems(partial_scene, model.room_type)
    if problems:
        raise CompletionError(f"{problems[0][0]}: {problems[0][1]}")
    partial = Partial.of(partial_scene)
    check_counts(counts, model.room_type)
    check_fixed(counts, partial.labels())
    targets = Targets.of(model, partial)
    was_training = model.training
    model.eval()
    try:
        return _complete(model, partial, targets, k, seed, counts, steps, pool, t0, extra_codes)
    finally:
        model.train(was_training)


def _complete(model, partial, targets, k, seed, counts, steps, pool, t0, extra) -> Completion:
    rooms: list[Scene] = []
    energies: list[float] = []
    finished: list[Finished] = []
    drawn = accepted_pool = tried = accepted = 0
    fixed_labels = partial.labels()

    def allowed(decoded: list[str]) -> bool:
        return counts.satisfied(with_fixed(decoded, fixed_labels))

    for rnd in range(MAX_ROUNDS):
        z = draw(model, pool, seed * MAX_ROUNDS + rnd, "standard")
        if rnd == 0 and extra is not None and len(extra):
            z = torch.cat([extra.to(z), z])
        with torch.no_grad():
            e, labels = energy(model, z, targets)
        ok = np.array([allowed(lab) for lab in labels])
        drawn += len(z)
        accepted_pool += int(ok.sum())
        order = [i for i in np.argsort(e.cpu().numpy(), kind="stable") if ok[i]]
        for b in range(BATCHES):
            chosen = order[b * k : (b + 1) * k]
            if not chosen or len(rooms) >= k:
                break
            best_z, best_e = optimise(model, z[chosen], targets, steps, allowed=allowed)
            decoded = decode_in_floor(model, best_z, partial.floor_size)
            for scene, en in zip(decoded, best_e, strict=True):
                tried += 1
                done = finish(scene, partial, f"{partial.scene.id}_completion_{len(rooms)}")
                if counts.satisfied([o.category for o in done.room.furniture]) and len(rooms) < k:
                    accepted += 1
                    rooms.append(done.room)
                    finished.append(done)
                    energies.append(float(en))
        if len(rooms) >= k:
            break
    if len(rooms) < k:
        raise CompletionError(
            f"only {len(rooms)} of {k} rooms satisfy the counts ({counts.describe()}) after "
            f"{drawn:,} codes ({accepted_pool:,} decoded rooms passed before finishing)"
        )
    seconds = time.perf_counter() - t0
    return Completion(rooms, drawn, accepted_pool, tried, accepted, energies, seconds, finished)


# --- the baseline ----------------------------------------------------------------------------


def as_partials(rooms: list[Scene] | list[Partial]) -> list[Partial]:
    """Training rooms in their floors' frames (their furniture as :attr:`Partial.fixed`), for
    :func:`nearest_rooms`; rooms already converted are kept, so a caller converts once."""
    return [r if isinstance(r, Partial) else Partial.of(r) for r in rooms]


def nearest_rooms(partial_scene: Scene, train: list[Scene] | list[Partial], k: int) -> list[int]:
    """Indices of the ``k`` training rooms that fit the partial room best: the matching cost of
    the fixed objects (:func:`assignment_cost`) plus the floor size mismatch, both in the
    floor's frame (m^2). Pass ``train`` through :func:`as_partials` once to reuse it."""
    partial = Partial.of(partial_scene)
    rooms = as_partials(train)
    scores = [
        W_FLOOR * float(((canon.floor_size - partial.floor_size) ** 2).sum())
        + assignment_cost(partial.fixed, canon.fixed)
        for canon in rooms
    ]
    return [int(i) for i in np.argsort(scores, kind="stable")[:k]]


def retrieved_codes(
    model: GrainsVAE, partial_scene: Scene, train: list[Scene] | list[Partial], k: int = RETRIEVED
) -> torch.Tensor:
    """The latent means of the ``k`` training rooms that fit the partial room best
    (:func:`nearest_rooms`), as codes for :func:`complete`'s ``extra_codes``."""
    rooms = as_partials(train)
    picked = [rooms[i].scene for i in nearest_rooms(partial_scene, rooms, k)]
    p = next(model.parameters())
    return torch.as_tensor(encode_scenes(model, picked), dtype=p.dtype, device=p.device)


def nearest_room_baseline(
    partial_scene: Scene, train: list[Scene] | list[Partial], k: int = 1
) -> list[Scene]:
    """The ``k`` training rooms that best fit the partial room (:func:`nearest_rooms`), its
    fixed objects pasted in and collisions resolved around them as in :func:`complete`."""
    partial = Partial.of(partial_scene)
    rooms = as_partials(train)
    out = []
    for rank, i in enumerate(nearest_rooms(partial_scene, rooms, k)):
        room = fit_floor(rooms[i], partial.floor_size)
        out.append(finish(room, partial, f"{partial_scene.id}_baseline_{rank}").room)
    return out


def fit_floor(room: Partial, floor_size: np.ndarray) -> Scene:
    """A room's furniture (in its floor's frame) on a floor of another size, as a scene in that
    frame: each object keeps its distance to the nearer side of the floor along each axis, so
    what stood against a wall still does."""
    half = (floor_size - room.floor_size) / 2
    objs = []
    for o in room.fixed:
        xy = np.array(o.center[:2], float)
        new = xy + np.sign(xy) * half
        objs.append(Box(o.category, (float(new[0]), float(new[1]), o.center[2]), o.size, o.yaw))
    f = room.scene.floor
    floor = Box(FLOOR, (0.0, 0.0, f.center[2]), (*map(float, floor_size), f.size[2]), 0.0)
    return Scene(room.scene.room_type, room.scene.id, [floor, *objs])
