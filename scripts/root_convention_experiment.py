"""Train and score a bedroom model under the other ROOT convention (floor-relative walls).

    python scripts/root_convention_experiment.py --out /tmp/floor [--epochs 60] [--w-floor 1000]
    python scripts/root_convention_experiment.py --out /tmp/chain --convention chain --w-floor 0

Why this script exists: the shipped models use the *chain* convention of
``grains_lite.tree.ROOT_CONVENTION`` (floor -> wall 1 -> wall 2 -> wall 3 -> wall 4, between
the ROOT's children's boxes). A WALL node's box is the bounding box of the wall and its
objects, so with the chain each wall is placed relative to the *group* of the previous wall,
and where a sampled room's walls meet depends on the decoded objects of three other walls.
The paper places every wall relative to the floor instead (``--convention floor``); a room
then closes when each wall is as long as the floor's side it stands on, which this script
asks of the model's own samples with a training term (``--w-floor``, in 1/m^2): for codes
z ~ N(0, I), the mean of sum_k (L_k - floor side_k)^2, the lengths decoded as in sampling
(:func:`grains_lite.model.closure.sampled_wall_lengths`).

The convention is a module constant read by the hierarchy builder, the reconstruction and the
vectorised placement; this script sets it in all of them for its own process only, trains with
``scripts/train_all.py`` (``--work`` and ``--out`` under ``--out``) and leaves the shipped
checkpoints alone. A checkpoint it writes is only meaningful under the same convention: score
it with this script's ``--eval-only``, not with ``grains-lite sample``.

Measured (bedroom, 60 epochs, seed 1, 1,000 samples of seed 12345; closure within 5 cm
before snapping / inside / overlapping scenes / category KL): chain, no term: 10.5% / 0.951 /
0.38 / 0.25; floor, no term: 5.1% / 0.954 / 0.34 / 0.29; floor, ``--w-floor 300``: 51% /
0.942 / 0.30 / 0.30; floor, ``--w-floor 1000``: 55% / 0.924 / 0.25 / 0.44. At 1000 the term
ends at 0.0002 m^2 (the lengths of sampled walls agree with the floor to about 1 cm), so the
rooms that still do not close are open where the walls *stand*: the offsets of the ROOT's
vectors, which a term on the corners themselves would have to ask for.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

import grains_lite.hierarchy
import grains_lite.model.batched
import grains_lite.model.place
import grains_lite.reconstruct
import grains_lite.tree
from grains_lite.model.closure import sampled_wall_lengths
from grains_lite.model.network import GrainsVAE
from grains_lite.tree import NodeType

sys.path.insert(0, str(Path(__file__).resolve().parent))
import train_all  # noqa: E402  (the shipped training command, reused as is)

CONVENTION_USERS = (
    grains_lite.tree,
    grains_lite.hierarchy,
    grains_lite.reconstruct,
    grains_lite.model.place,
)


def set_root_convention(name: str) -> None:
    """Make this process build, reconstruct and place ROOTs with convention ``name``."""
    if name not in ("chain", "floor"):
        raise ValueError(f"unknown ROOT convention {name!r}; expected chain or floor")
    for module in CONVENTION_USERS:
        module.ROOT_CONVENTION = name


def size_stats(model: GrainsVAE, label: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(3,) mean and std that turn label ``label``'s decoded sizes into metres."""
    if model.size_std.ndim == 2:  # per-label normalisation
        return model.size_mean[label], model.size_std[label]
    return model.size_mean, model.size_std


def floor_closure_loss(model: GrainsVAE, z: torch.Tensor) -> torch.Tensor:
    """Mean over codes of sum_k (L_k - floor side_k)^2 in m^2; walls 1 and 3 run along the
    floor's side axis, walls 2 and 4 along its front axis (SPEC's wall order)."""
    kids, _ = model.decoder(NodeType.ROOT)(z)
    mean, std = size_stats(model, model.floor_label)
    floor = model.box_dec(kids[0])[:, :3] * std + mean
    mean, std = size_stats(model, model.wall_label)
    walls = sampled_wall_lengths(model, z) * std[1] + mean[1]
    target = torch.stack([floor[:, 1], floor[:, 0], floor[:, 1], floor[:, 0]], 1)
    return ((walls - target) ** 2).sum(1).mean()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="a folder for the checkpoint, log and eval")
    p.add_argument("--convention", choices=("chain", "floor"), default="floor")
    p.add_argument("--w-floor", type=float, default=1000.0, help="weight of the closure term")
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--eval-only", action="store_true", help="re-score the checkpoint in --out")
    args = p.parse_args(argv)
    set_root_convention(args.convention)
    if args.convention == "floor":  # the closure term of the floor convention
        grains_lite.model.batched.closure_loss = floor_closure_loss
    out = Path(args.out)
    forwarded = ["--rooms", "bedroom", "--epochs", str(args.epochs), "--out", str(out)]
    forwarded += ["--work", str(out / "work"), "--threads", str(args.threads)]
    if args.w_floor:
        forwarded += ["--set", f"w_close={args.w_floor:g}"]
    if args.eval_only:
        forwarded.append("--eval-only")
    return train_all.main(forwarded)


if __name__ == "__main__":
    sys.exit(main())
