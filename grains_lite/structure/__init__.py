"""Hierarchies of boxes (lessons 02-03): the 28-D relative position (:mod:`.relpos`), the tree
(:mod:`.tree`), building a hierarchy from a scene (:mod:`.hierarchy`, with the readable
:mod:`.hierarchy_reference` it is tested against), the scene back from a hierarchy
(:mod:`.reconstruct`, and :mod:`.placement` for many trees at once), the groups of the rooms'
hierarchies counted (:mod:`.groups`) and the authors' ``.mat`` files (:mod:`.grains_format`). Imports only
:mod:`grains_lite.scenes`."""
