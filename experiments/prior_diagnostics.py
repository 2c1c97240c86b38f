"""Do sampled rooms collide because of where the codes come from? Rooms of one model decoded
from codes of several origins, scored alike.

    python experiments/prior_diagnostics.py --room bedroom [--checkpoint PATH] [-n 1000]

Origins: the posterior means of ``-n`` training rooms (their reconstructions, decoded freely:
the classifier chooses the node types), N(0, t^2 I) for t = 1 (the paper's prior), 0.7 and
0.5 (a lower temperature), and a full-covariance Gaussian fitted to those posterior means.
Each is decoded, placed and scored against the test split with
:func:`grains_lite.evaluation.metrics.evaluate` (rooms with overlapping floor objects, objects
inside, category KL), and the spread of the posterior means is printed. Codes are seeded.
The measured table is in experiments/results.md, "Where the codes come from".
"""

from __future__ import annotations

import argparse
import sys

import torch

from grains_lite.evaluation.metrics import evaluate
from grains_lite.lesson import DATA
from grains_lite.model.sample import decode_codes, encode_scenes, latent, load_model
from grains_lite.scenes.format import load_scenes

SEED = 12345


def score(model, z: torch.Tensor, test: list) -> dict:
    scenes, _, _ = decode_codes(model, z, [str(i) for i in range(len(z))])
    e = evaluate(scenes, test)
    return {k: e[k] for k in ("overlap_scenes", "inside", "category_kl")}


def fitted_codes(mu: torch.Tensor, n: int, seed: int) -> torch.Tensor:
    """``n`` draws of a Gaussian with the mean and covariance of ``mu``."""
    mean, cov = mu.mean(0).double(), torch.cov(mu.T.double())
    chol = torch.linalg.cholesky(cov + 1e-6 * torch.eye(len(mean), dtype=torch.float64))
    eps = torch.randn(
        n, len(mean), generator=torch.Generator().manual_seed(seed), dtype=torch.float64
    )
    return (mean + eps @ chol.T).float()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--room", default="bedroom")
    p.add_argument("--checkpoint", default=None)
    p.add_argument("-n", type=int, default=1000)
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    model = load_model(a.checkpoint or DATA / "checkpoints" / f"{a.room}.pt")
    train = load_scenes(DATA / a.room / "train.jsonl")[: a.n]
    test = load_scenes(DATA / a.room / "test.jsonl")
    mu = torch.from_numpy(encode_scenes(model, train)).float()
    rows = {"posterior means (reconstructions)": mu}
    for t in (1.0, 0.7, 0.5):
        rows[f"N(0, {t:g}^2 I)"] = latent(model, a.n, SEED) * t
    rows["Gaussian fitted to the means"] = fitted_codes(mu, a.n, SEED)
    print("| codes | overlapping rooms | objects inside | category KL |")
    print("|---|---|---|---|")
    for name, z in rows.items():
        s = score(model, z, test)
        print(
            f"| {name} | {s['overlap_scenes']:.3f} | {s['inside']:.3f} | {s['category_kl']:.3f} |"
        )
    print(
        f"posterior means: mean square {float(mu.pow(2).mean()):.3f} per coordinate, "
        f"std across rooms {float(mu.std(0).mean()):.3f} (N(0, I): 1, 1)",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
