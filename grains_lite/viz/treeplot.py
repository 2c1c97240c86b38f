"""Drawing a hierarchy: the tree beside the room seen from above (and in 3-D), with one
subtree highlighted in every view.

Taught in ``notebooks/03_hierarchies.ipynb``. Nodes are coloured by type, leaves labelled by
category; the top-down view is :func:`grains_lite.viz.render.plot_top_down`, with the chosen
node's group box drawn dashed and its objects outlined.
"""

from __future__ import annotations

from grains_lite.scenes.format import Box, Scene
from grains_lite.structure.tree import Node, NodeType
from grains_lite.viz.render import plot_top_down, render_png

NODE_COLORS = {
    NodeType.BOX: "#9e9e9e",
    NodeType.SUPPORT: "#e6550d",
    NodeType.COOC: "#3182bd",
    NodeType.SURROUND: "#31a354",
    NodeType.WALL: "#756bb1",
    NodeType.ROOT: "#000000",
}
HIGHLIGHT = "red"


def preorder(root: Node) -> list[Node]:
    """Nodes parents first, left to right (the numbering ``highlight`` uses)."""
    out, stack = [], [root]
    while stack:
        n = stack.pop()
        out.append(n)
        stack.extend(reversed(n.children))
    return out


def subtree_objects(node: Node) -> list[int]:
    """Object indices of a subtree's leaves."""
    return [leaf.object_index for leaf in node.leaves() if leaf.object_index is not None]


def tree_layout(root: Node) -> dict[int, tuple[float, float]]:
    """(x, y) of every node by ``id``: leaves 0, 1, 2... left to right, parents above the
    mean of their children, one unit per level."""
    pos: dict[int, tuple[float, float]] = {}
    counter = [0]

    def visit(node: Node, depth: int) -> float:
        if node.is_leaf:
            x = float(counter[0])
            counter[0] += 1
        else:
            xs = [visit(c, depth + 1) for c in node.children]
            x = sum(xs) / len(xs)
        pos[id(node)] = (x, -float(depth))
        return x

    visit(root, 0)
    return pos


def _resolve(root: Node, highlight: Node | int | None) -> Node | None:
    if highlight is None or isinstance(highlight, Node):
        return highlight
    nodes = preorder(root)
    if not 0 <= highlight < len(nodes):
        raise ValueError(f"highlight: node {highlight} out of range (the tree has {len(nodes)})")
    return nodes[highlight]


def plot_tree(root: Node, ax=None, highlight: Node | int | None = None, labels: bool = True):
    """The tree: nodes coloured by type, leaves labelled; ``highlight`` (a node or its
    pre-order number) is drawn in red with its whole subtree. Returns the axes."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 4))
    node = _resolve(root, highlight)
    marked = {id(n) for n in node.postorder()} if node is not None else set()
    pos = tree_layout(root)
    for n in preorder(root):
        x, y = pos[id(n)]
        for c in n.children:
            cx, cy = pos[id(c)]
            hot = id(c) in marked and id(n) in marked
            ax.plot(
                [x, cx],
                [y, cy],
                color=HIGHLIGHT if hot else "#bbbbbb",
                lw=2.5 if hot else 1,
                zorder=1,
            )
    for n in preorder(root):
        x, y = pos[id(n)]
        hot = id(n) in marked
        ax.scatter(
            [x], [y], s=120 if n.is_leaf else 220, color=NODE_COLORS[n.type], zorder=3,
            edgecolors=HIGHLIGHT if hot else "white", linewidths=2.5 if hot else 1,
        )  # fmt: skip
        if n.is_leaf and labels and n.box is not None:
            ax.text(x, y - 0.18, n.box.category.replace("_", " "), rotation=90, ha="center",
                    va="top", fontsize=7, color=HIGHLIGHT if hot else "black")  # fmt: skip
        elif not n.is_leaf:
            ax.text(x, y + 0.16, n.type.name.lower(), ha="center", va="bottom", fontsize=7,
                    color=HIGHLIGHT if hot else "black")  # fmt: skip
    handles = [
        Line2D([], [], marker="o", ls="", color=c, label=t.name.lower(), markersize=8)
        for t, c in NODE_COLORS.items()
    ]
    ax.legend(handles=handles, loc="lower right", fontsize=7, ncol=3, frameon=False)
    ax.set_ylim(min(p[1] for p in pos.values()) - 2.2, 0.6)
    ax.axis("off")
    return ax


def _outline(ax, box: Box, **kw) -> None:
    from matplotlib.patches import Polygon

    ax.add_patch(Polygon(box.corners2d(), closed=True, fill=False, **kw))


def plot_hierarchy(
    scene: Scene,
    hierarchy,
    highlight: Node | int | None = None,
    view3d: bool = False,
    figsize: tuple[float, float] | None = None,
):
    """The tree of ``hierarchy`` (a :class:`grains_lite.structure.hierarchy.Hierarchy`) beside the
    top-down view of ``scene`` (and a 3-D picture when ``view3d``), the chosen subtree
    highlighted in all. Returns the figure."""
    import matplotlib.pyplot as plt

    root = hierarchy.root
    node = _resolve(root, highlight)
    ncols = 3 if view3d else 2
    widths = [1.6, 1.0, 1.0][:ncols]
    fig, axes = plt.subplots(
        1, ncols, figsize=figsize or (5.5 * ncols + 2, 5.5), gridspec_kw={"width_ratios": widths}
    )
    plot_tree(root, axes[0], node)
    objects = subtree_objects(node) if node is not None else []
    plot_top_down(scene, axes[1], highlight=objects, legend=False)
    if node is not None and node.box is not None and not node.is_leaf:
        _outline(axes[1], node.box, edgecolor=HIGHLIGHT, linestyle="--", linewidth=1.5, zorder=30)
    title = scene.id if node is None else f"{scene.id}: {node.type.name.lower()} highlighted"
    axes[1].set_title(title, fontsize=9)
    if view3d:
        axes[2].imshow(render_png(scene, size=(640, 520), highlight=objects))
        axes[2].axis("off")
    fig.tight_layout()
    return fig
