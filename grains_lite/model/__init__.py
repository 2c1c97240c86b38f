"""GRAINS' recursive VAE: modules, the recursive and batched paths, training and sampling.

Taught in ``notebooks/04_encoders_decoders.ipynb``, ``05_training.ipynb`` and
``06_sampling.ipynb``. Modules: :mod:`.config` (sizes and weights), :mod:`.modules` (the six
encoder/decoder pairs, classifier, sampler), :mod:`.network` (the whole model),
:mod:`.encode` (plain recursive reference), :mod:`.data` (trees -> tensors),
:mod:`.batched` (the fast path), :mod:`.train`, :mod:`.sample`, :mod:`.checkpoint`.
"""

from grains_lite.model.config import GrainsConfig
from grains_lite.model.network import GrainsVAE
from grains_lite.model.sample import decode_latent, encode_scene, load_model, sample_scenes

__all__ = [
    "GrainsConfig",
    "GrainsVAE",
    "decode_latent",
    "encode_scene",
    "load_model",
    "sample_scenes",
]
