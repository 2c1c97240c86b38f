"""How good generated rooms are (lesson 07): plausibility metrics (:mod:`.metrics`), the
paper's analyses (:mod:`.analysis`), a graph kernel (:mod:`.kernel`), a real-vs-generated
classifier (:mod:`.realfake`), a baseline without hierarchy (:mod:`.baseline`) and
``grains-lite report`` (:mod:`.report`); and, for lesson 13, which node of a decoded hierarchy
relates two colliding objects (:mod:`.collision_pairs`)."""
