"""The sampling prior: N(0, I) or a Gaussian fitted to the training codes (model/prior.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from model_helpers import ROOM, random_trees, tiny_config

from grains_lite.model.checkpoint import model_from_checkpoint
from grains_lite.model.data import flatten_trees
from grains_lite.model.network import GrainsVAE
from grains_lite.model.prior import (
    draw,
    fit_prior,
    gaussian_fit,
    training_codes,
    with_fitted_prior,
)
from grains_lite.model.sample import sample_scenes
from grains_lite.model.train import train_model


def test_gaussian_fit_recovers_mean_and_covariance():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 3))
    cov = a @ a.T + 0.1 * np.eye(3)
    codes = rng.multivariate_normal([1.0, -2.0, 0.5], cov, size=20_000)
    mean, chol = gaussian_fit(codes)
    np.testing.assert_allclose(mean, [1.0, -2.0, 0.5], atol=0.05)
    np.testing.assert_allclose(chol @ chol.T, cov, atol=0.1)
    assert np.allclose(chol, np.tril(chol))
    with pytest.raises(ValueError, match="at least 2"):
        gaussian_fit(codes[:1])


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    out = tmp_path_factory.mktemp("prior")
    trees = random_trees(8, seed=11)
    cfg = tiny_config(prior="fitted")
    model, _ = train_model(
        trees,
        ROOM,
        out / "m.pt",
        2,
        cfg=cfg,
        batch_size=4,
        show_progress=False,
        release_out=out / "r.pt",
    )
    return model, trees, out


def test_training_fits_the_prior_to_the_training_codes(fitted):
    model, trees, out = fitted
    codes = training_codes(model, flatten_trees(trees, model.labels, model.normalisation()))
    mean, chol = gaussian_fit(codes)
    np.testing.assert_allclose(model.prior_mean.numpy(), mean, atol=1e-5)
    np.testing.assert_allclose(model.prior_chol.numpy(), chol, atol=1e-5)
    for name in ("m.pt", "r.pt"):  # both checkpoints carry it (the release one in float16)
        back = model_from_checkpoint(out / name)
        torch.testing.assert_close(back.prior_mean, model.prior_mean, atol=2e-3, rtol=2e-3)
        torch.testing.assert_close(back.prior_chol, model.prior_chol, atol=2e-3, rtol=2e-3)


def test_draw_uses_the_fitted_prior_and_the_same_noise(fitted):
    model = fitted[0]
    eps = draw(model, 500, seed=3, prior="standard")
    z = draw(model, 500, seed=3)
    torch.testing.assert_close(z, model.prior_mean + eps @ model.prior_chol.T)
    torch.testing.assert_close(draw(model, 500, seed=3), z)  # same seed, same codes
    assert not torch.allclose(draw(model, 500, seed=4), z)
    # the draws follow the fitted Gaussian, not N(0, I)
    cov = model.prior_chol @ model.prior_chol.T
    big = draw(model, 20_000, seed=5)
    torch.testing.assert_close(big.mean(0), model.prior_mean, atol=0.05, rtol=0)
    torch.testing.assert_close(torch.cov(big.T), cov, atol=0.05, rtol=0)
    with pytest.raises(ValueError, match="unknown prior"):
        draw(model, 2, 0, prior="uniform")


def test_standard_models_have_no_fitted_prior():
    model = GrainsVAE(tiny_config(), ROOM)
    assert not hasattr(model, "prior_chol")
    with pytest.raises(ValueError, match="no fitted prior"):
        draw(model, 2, 0, prior="fitted")
    with pytest.raises(ValueError, match="nothing to fit"):
        fit_prior(model, flatten_trees(random_trees(2), model.labels, model.normalisation()))
    with pytest.raises(ValueError, match="prior"):
        tiny_config(prior="learned")


def test_sample_cli_prior_switch(fitted, tmp_path, capsys):
    from grains_lite.cli import main

    ckpt = str(fitted[2] / "r.pt")
    a = sample_scenes(fitted[0], 3, seed=1)
    b = sample_scenes(fitted[0], 3, seed=1, prior="standard")
    assert [s.to_dict() for s in a] != [s.to_dict() for s in b]
    for prior in ("fitted", "standard"):
        out = tmp_path / f"{prior}.jsonl"
        assert (
            main(["sample", "--checkpoint", ckpt, "-n", "3", "--out", str(out), "--prior", prior])
            == 0
        )
        assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["prior"] == prior


def test_with_fitted_prior_keeps_the_weights(fitted):
    model, trees, _ = fitted
    flat = flatten_trees(trees, model.labels, model.normalisation())
    plain = GrainsVAE(tiny_config(), ROOM)
    plain.load_state_dict(model.state_dict(), strict=False)
    again = with_fitted_prior(plain, flat)
    assert again.cfg.prior == "fitted" and plain.cfg.prior == "standard"
    torch.testing.assert_close(again.prior_chol, model.prior_chol)
    for k, v in plain.state_dict().items():
        torch.testing.assert_close(again.state_dict()[k], v)
