"""Where sampling draws its root codes from: N(0, I), or a Gaussian fitted to the training codes.

Taught in ``notebooks/11_beyond_the_paper.ipynb``, section 3. The VAE is trained so that each room's posterior
N(mu, sigma^2) stays close to N(0, I), but the codes of all training rooms together (the
*aggregate posterior*) need not fill N(0, I): many of its directions carry nothing (their mu
is near 0 for every room) while the few that carry the room are narrower or wider than 1 and
correlated. Codes drawn from N(0, I) then land where the decoder has seen no room.

``GrainsConfig.prior = "fitted"`` keeps a full-covariance Gaussian N(m, C) of the training
set's posterior means, fitted once after training (ex-post density estimation, as in Ghosh et
al. 2020, "From variational to deterministic autoencoders"), and samples from it:
z = m + L eps with C = L L^T and eps ~ N(0, I), so the same seed gives the same scenes and
``prior="standard"`` (the paper's) draws the same eps.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch

from grains_lite.model.batched import encode_batch
from grains_lite.model.data import FlatTrees, make_batch
from grains_lite.model.network import GrainsVAE

PRIORS = ("standard", "fitted")
RIDGE = 1e-6  # added to the covariance's diagonal, so that it has a Cholesky factor
FIT_BATCH = 500  # trees encoded at once while fitting


@torch.no_grad()
def training_codes(model: GrainsVAE, flat: FlatTrees, batch_size: int = FIT_BATCH) -> np.ndarray:
    """The posterior means mu (n_trees, top_code) of every training tree, in float64."""
    p = next(model.parameters())
    out = []
    for lo in range(0, flat.n_trees, batch_size):
        ids = np.arange(lo, min(lo + batch_size, flat.n_trees))
        mu, _ = model.sampler(encode_batch(model, make_batch(flat, ids).to(p.device)))
        out.append(mu.double().cpu().numpy())
    return np.concatenate(out)


def gaussian_fit(codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean (d,) and lower Cholesky factor (d, d) of the codes' covariance (plus a ridge)."""
    if len(codes) < 2:
        raise ValueError(f"fitting a prior needs at least 2 training codes, got {len(codes)}")
    mean = codes.mean(0)
    cov = np.cov(codes, rowvar=False) + RIDGE * np.eye(codes.shape[1])
    return mean, np.linalg.cholesky(cov)


def fit_prior(model: GrainsVAE, flat: FlatTrees) -> None:
    """Fit the model's prior to its training trees (in place; only for ``prior="fitted"``)."""
    if model.cfg.prior != "fitted":
        raise ValueError(f"GrainsConfig.prior={model.cfg.prior!r}: nothing to fit")
    was_training = model.training
    model.eval()
    mean, chol = gaussian_fit(training_codes(model, flat))
    model.prior_mean.copy_(torch.as_tensor(mean, dtype=model.prior_mean.dtype))
    model.prior_chol.copy_(torch.as_tensor(chol, dtype=model.prior_chol.dtype))
    model.train(was_training)


def draw(model: GrainsVAE, n: int, seed: int, prior: str | None = None) -> torch.Tensor:
    """n root codes from the model's prior (``prior``: override it, "standard" or "fitted"),
    from their own seeded generator."""
    return next(draw_chunks(model, n, seed, prior, chunk=max(n, 1)))


def draw_chunks(
    model: GrainsVAE, n: int, seed: int, prior: str | None = None, chunk: int = 4096
) -> Iterator[torch.Tensor]:
    """The codes of :func:`draw`, ``chunk`` rows at a time from one generator. With ``chunk``
    a multiple of 16 they are the very same codes (torch draws normals 16 at a time)."""
    prior = prior or model.cfg.prior
    if prior not in PRIORS:
        raise ValueError(f"unknown prior {prior!r}; expected one of {PRIORS}")
    if prior == "fitted" and model.cfg.prior != "fitted":
        raise ValueError("this model has no fitted prior (it was trained with prior='standard')")
    gen = torch.Generator().manual_seed(seed)
    p = next(model.parameters())
    for lo in range(0, max(n, 1), chunk):
        eps = torch.randn(min(chunk, n - lo), model.cfg.top_code, generator=gen).to(p.device)
        yield eps if prior == "standard" else model.prior_mean + eps @ model.prior_chol.T


def with_fitted_prior(model: GrainsVAE, flat: FlatTrees) -> GrainsVAE:
    """A copy of a trained model with ``prior="fitted"``, fitted to ``flat`` (to compare the two
    priors on a model trained with the standard one)."""
    import dataclasses

    out = GrainsVAE(dataclasses.replace(model.cfg, prior="fitted"), model.room_type)
    out.load_state_dict(model.state_dict(), strict=False)
    out.to(next(model.parameters()).device)
    fit_prior(out, flat)
    return out.eval()
