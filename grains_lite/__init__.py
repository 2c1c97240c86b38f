"""grains_lite: GRAINS, the recursive VAE for indoor scenes, small enough for a laptop CPU.

Start with ``notebooks/00_welcome.ipynb``. The folders are the method's layers, in the order
the lessons meet them; a layer imports only the layers above it in this list:

- :mod:`grains_lite.scenes`        labels, the scene format, geometry, synthetic data, statistics
- :mod:`grains_lite.structure`     the 28-D relative position, trees, hierarchies, the authors' files
- :mod:`grains_lite.model`         the RvNN-VAE: encoders, decoders, training, sampling
- :mod:`grains_lite.viz`           meshes, plots and 3-D views (beside the model: scenes and structure only)
- :mod:`grains_lite.evaluation`    metrics, the paper's analyses, reports
- :mod:`grains_lite.applications`  editing, layout to scene, segmentation

Beside them: :mod:`grains_lite.atomic` and :mod:`grains_lite.checks` (used by every layer),
:mod:`grains_lite.lesson` (the lessons' setup), :mod:`grains_lite.bench` and
:mod:`grains_lite.cli` (the ``grains-lite`` command, on top of everything). The contract is
``[tool.importlinter]`` in ``pyproject.toml``.
"""

import importlib.abc
import sys

__version__ = "0.1.0"

# Where the modules of the flat package went: ``import grains_lite.scene`` says so.
MOVED = {
    "labels": "scenes.labels",
    "scene": "scenes.format",
    "geometry": "scenes.geometry",
    "synth": "scenes.synth",
    "messy": "scenes.messy",
    "stats": "scenes.stats",
    "relpos": "structure.relpos",
    "tree": "structure.tree",
    "hierarchy": "structure.hierarchy",
    "hierarchy_reference": "structure.hierarchy_reference",
    "reconstruct": "structure.reconstruct",
    "grains_format": "structure.grains_format",
    "collisions": "model.collisions",
    "metrics": "evaluation.metrics",
    "analysis": "evaluation.analysis",
    "kernel": "evaluation.kernel",
    "realfake": "evaluation.realfake",
    "baseline": "evaluation.baseline",
    "report": "evaluation.report",
    "editing": "applications.editing",
    "layout": "applications.layout",
    "segmentation": "applications.segmentation",
    "render": "viz.render",
    "meshes": "viz.meshes",
    "treeplot": "viz.treeplot",
}


# Modules whose contents went to several layers.
SPLIT = {
    "model.variants": (
        "grains_lite.model.config (the switches, ABLATIONS, check_config, is_default, describe, "
        "rel_mask), .roles (sampling roles, node_types), .data (prepare_trees, check_batch), "
        ".network (mask_rel, leaf_input, top_noise, label sizes) and .place (label_indices, "
        "decode_local, absolute_poses)"
    ),
}


class _MovedFinder(importlib.abc.MetaPathFinder):
    """Right after the path finder on ``sys.meta_path``: asked only for what no file of the
    package provides (and before an editable install of another checkout could answer)."""

    def find_spec(self, fullname, path=None, target=None):
        prefix, _, rest = fullname.partition(".")
        if prefix == "grains_lite":
            new = MOVED.get(rest)
            if new is not None:
                raise ModuleNotFoundError(
                    f"grains_lite.{rest} moved to grains_lite.{new}", name=fullname
                )
            if rest in SPLIT:
                raise ModuleNotFoundError(
                    f"grains_lite.{rest} was split by layer: {SPLIT[rest]}", name=fullname
                )
        return None


if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
    _after = [i for i, f in enumerate(sys.meta_path) if getattr(f, "__name__", "") == "PathFinder"]
    sys.meta_path.insert(_after[0] + 1 if _after else len(sys.meta_path), _MovedFinder())


def __getattr__(name: str):
    """``from grains_lite import scene`` says where it went, too."""
    if name in MOVED:
        raise ImportError(f"grains_lite.{name} moved to grains_lite.{MOVED[name]}", name=name)
    raise AttributeError(f"module 'grains_lite' has no attribute {name!r}")
