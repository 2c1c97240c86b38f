"""grains_lite: GRAINS, the recursive VAE for indoor scenes, small enough for a laptop CPU.

Start with ``notebooks/00_welcome.ipynb``. One module per concept:

- :mod:`grains_lite.labels`       the label sets of the four room types
- :mod:`grains_lite.scene`        boxes, scenes, ``.jsonl`` files and validation
- :mod:`grains_lite.synth`        the synthetic scene generator
- :mod:`grains_lite.meshes`       procedural meshes per category, retrieval and export
- :mod:`grains_lite.render`       top-down plots and pyvista 3-D views
- :mod:`grains_lite.relpos`       the 28-D relative position of one box w.r.t. another
- :mod:`grains_lite.tree`         the hierarchy data structure
- :mod:`grains_lite.hierarchy`    building a hierarchy from a flat scene
- :mod:`grains_lite.reconstruct`  building the scene back from a hierarchy
- :mod:`grains_lite.grains_format` the authors' ``.mat`` files
- :mod:`grains_lite.model`        the RvNN-VAE: encoders, decoders, training, sampling
- :mod:`grains_lite.cli`          the ``grains-lite`` command
"""

__version__ = "0.1.0"
