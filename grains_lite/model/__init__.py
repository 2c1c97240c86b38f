"""GRAINS' recursive VAE, in layers (each imports only those before it; ``pyproject.toml``'s
import contract checks it):

1. :mod:`.config` (sizes, weights, switches, the shipped config and recipe), :mod:`.roles`
   (what each node may be while sampling), :mod:`.collisions` (the clean-up of sampled rooms);
2. :mod:`.modules` (the six encoder/decoder pairs, classifier, sampler), :mod:`.network`;
3. :mod:`.data` (trees -> tensors, normalisation, the ablations' hierarchies);
4. :mod:`.losses`, :mod:`.closure`;
5. :mod:`.encode` (the recursive path, as in the paper) beside :mod:`.batched` (the fast path);
6. :mod:`.place` (all sampled trees placed at once);
7. :mod:`.checkpoint`, :mod:`.prior`, :mod:`.overlap` (sampled rooms placed in torch);
8. :mod:`.train`, :mod:`.guide`; 9. :mod:`.sample`.

Taught in ``notebooks/04_encoders_decoders.ipynb``, ``05_training.ipynb`` and
``06_sampling.ipynb``.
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
