"""Pictures of rooms and trees: procedural meshes and export (:mod:`.meshes`), top-down plots,
3-D views and widgets (:mod:`.render`), a tree beside its room (:mod:`.treeplot`). Imports
only :mod:`grains_lite.scenes` and :mod:`grains_lite.structure`."""
