"""The groups of a room's hierarchy, counted as the real rooms' statistics count them.

Taught in ``notebooks/01_scenes_and_data.ipynb`` (our rooms beside the real ones) and
``notebooks/03_hierarchies.ipynb``. The real rooms' figures (:data:`grains_lite.scenes.stats.CALIBRATION`)
are counts of the nodes of the authors' hierarchies, so ours are counts of the nodes of the
hierarchies :func:`grains_lite.structure.hierarchy.build_hierarchy` builds from our rooms: the
same support relation, surround rule and wall clustering as the trees the model learns from,
not a second detector with thresholds of its own.

Names of groups: a SUPPORT node is ``"supporter / carried+carried"`` (the carried objects'
labels sorted), a SURROUND node ``"centre / flanker / flanker"`` (each child named by the
object its first children lead to); WALL nodes are the walls with objects against them.
"""

from __future__ import annotations

from collections import Counter

from grains_lite.scenes.format import Scene
from grains_lite.scenes.stats import (
    CALIBRATION,
    category_table,
    floor_percentiles,
    objects_per_room,
)
from grains_lite.structure.hierarchy import base_leaf, build_hierarchy
from grains_lite.structure.tree import Node, NodeType


def _name(node: Node) -> str:
    return base_leaf(node).box.category


def groups_of(root: Node) -> dict[str, list[str]]:
    """The named SUPPORT and SURROUND groups and the WALL nodes of one hierarchy, in
    post-order: ``{"support": [...], "surround": [...], "wall": [...]}``."""
    out: dict[str, list[str]] = {"support": [], "surround": [], "wall": []}
    for node in root.postorder():
        if node.type == NodeType.SUPPORT:
            carried = sorted(leaf.box.category for leaf in node.children[1].leaves())
            out["support"].append(f"{_name(node.children[0])} / {'+'.join(carried)}")
        elif node.type == NodeType.SURROUND:
            out["surround"].append(" / ".join(_name(c) for c in node.children))
        elif node.type == NodeType.WALL:
            out["wall"].append(_name(node))
    return out


def support_nodes(scene: Scene) -> list[str]:
    """The support groups of the scene's hierarchy: ``["desk / computer+table_lamp", ...]``."""
    return groups_of(build_hierarchy(scene).root)["support"]


def surround_nodes(scene: Scene) -> list[str]:
    """The surround groups of the scene's hierarchy: ``["bed / stand / stand", ...]``."""
    return groups_of(build_hierarchy(scene).root)["surround"]


def scene_stats(scenes: list[Scene]) -> dict:
    """Everything :func:`compare` needs, for one room type's scenes (each room's hierarchy is
    built once)."""
    hist, mean = objects_per_room(scenes)
    counts: dict[str, Counter] = {"support": Counter(), "surround": Counter()}
    per_room = Counter()
    for s in scenes:
        g = groups_of(build_hierarchy(s).root)
        for kind in ("support", "surround"):
            counts[kind].update(g[kind])
        per_room.update({kind: len(v) for kind, v in g.items()})
    n = max(len(scenes), 1)
    return {
        "rooms": len(scenes),
        "objects_mean": mean,
        "objects_hist": hist,
        "floor": floor_percentiles(scenes),
        "categories": category_table(scenes),
        "support": dict(counts["support"].most_common()),
        "surround": dict(counts["surround"].most_common()),
        "nodes_per_room": {k: per_room[k] / n for k in ("support", "surround", "wall")},
    }


def compare(scenes: list[Scene], room_type: str | None = None, top: int = 8) -> list[tuple]:
    """Rows (quantity, ours, calibration) comparing ``scenes`` with :data:`CALIBRATION`.

    Relation rows give counts per 100 rooms of the calibration's most frequent support and
    surround groups; wall groups are WALL nodes, as in the authors' hierarchies.
    """
    room_type = room_type or scenes[0].room_type
    cal, ours = CALIBRATION[room_type], scene_stats(scenes)
    n, ncal = max(ours["rooms"], 1), cal["rooms"]
    rows: list[tuple] = [
        ("rooms", ours["rooms"], ncal),
        ("objects per room (mean)", round(ours["objects_mean"], 2), cal["objects_mean"]),
    ]
    for k in ("median", "p10", "p90"):
        a, b = ours["floor"][k], cal["floor"][k]
        rows.append((f"floor {k} (m)", f"{a[0]:.2f} x {a[1]:.2f}", f"{b[0]:.2f} x {b[1]:.2f}"))
    for c, (pres, cnt, _) in cal["categories"].items():
        mine = ours["categories"].get(c, (0.0, 0.0, None))
        rows.append(
            (
                f"{c}: % rooms / mean count",
                f"{mine[0]:.1f} / {mine[1]:.2f}",
                f"{pres:.1f} / {cnt:.2f}",
            )
        )
    for kind in ("support", "surround"):
        for key, cnt in list(cal[kind].items())[:top]:
            rows.append(
                (
                    f"{kind} {key} (per 100 rooms)",
                    round(100 * ours[kind].get(key, 0) / n, 1),
                    round(100 * cnt / ncal, 1),
                )
            )
    for kind in ("support", "surround", "wall"):
        rows.append(
            (
                f"{kind} groups per room",
                round(ours["nodes_per_room"][kind], 2),
                cal["nodes_per_room"][kind],
            )
        )
    return rows


def markdown_table(rows: list[tuple], header=("quantity", "ours", "calibration")) -> str:
    """Rows as a markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)
