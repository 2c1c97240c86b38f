"""The paper's applications (lessons 08-10): hierarchy-guided editing (:mod:`.editing`), 2-D
layout to 3-D scene (:mod:`.layout`) and point-cloud segmentation (:mod:`.segmentation`)."""
