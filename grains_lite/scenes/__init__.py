"""Rooms as labelled oriented boxes (lesson 01): the label sets (:mod:`.labels`), the scene
format and its files (:mod:`.format`), geometric predicates (:mod:`.geometry`), the synthetic
generator (:mod:`.synth`) and its messy variant (:mod:`.messy`), dataset statistics
(:mod:`.stats`). The bottom layer: it imports nothing else of the package but
:mod:`grains_lite.atomic`."""
