"""Train and score a bedroom model with another ROOT convention, to compare with ours.

    python experiments/root_convention_experiment.py --convention chain --w-close 0 --out /tmp/chain
    python experiments/root_convention_experiment.py --convention walls --w-close 100 --out /tmp/w100

What the ROOT's four vectors relate (``GrainsConfig.root_convention``):

- ``chain`` (the authors' files): floor -> wall 1 -> wall 2 -> wall 3 -> wall 4, between the
  children's boxes. A WALL node's box bounds the wall *and its objects*, so each wall is placed
  from the group of the previous one, and where a sampled room's walls meet depends on the
  objects decoded against three other walls. The chain's one-hot codes also vary from room to
  room, and samples mix them.
- ``floor`` (the paper): floor -> each child's box: the same group boxes, one step each.
- ``walls`` (ours): floor -> each wall leaf. In every training room the four vectors are then the
  same (flush against a floor edge, attached on both axes, zero offsets), and a sampled room
  closes when each wall is as long as its side of the floor, which the closure term
  (``--w-close``; :mod:`grains_lite.model.closure`) asks of the model's own samples.

The script trains with ``scripts/train_all.py`` (the shipped recipe with ``w_close`` and
``root_convention`` set; checkpoint, log and eval under ``--out``). A checkpoint records its
convention, and its trees are built, placed and closed in it.

Measured (bedroom, 60 epochs, seed 1, 1,000 samples of seed 12345; closed within 5 cm before
snapping / objects inside / scenes with an overlap / category KL):

| convention | w_close | closed | inside | overlap | KL |
|---|---|---|---|---|---|
| chain | 0 | 10.5% | 0.951 | 0.38 | 0.25 |
| floor | 0 | 5.1% | 0.954 | 0.34 | 0.29 |
| floor | 300 | 51% | 0.942 | 0.30 | 0.30 |
| floor | 1000 | 55% | 0.924 | 0.25 | 0.44 |
| walls | 0 | 20.6% | 0.947 | 0.32 | 0.29 |
| walls | 100 | 98.8% | 0.955 | 0.37 | 0.32 |
| walls | 300 | 98.7% | 0.935 | 0.29 | 0.33 |
| walls | 1000 | 99.9% | 0.919 | 0.31 | 0.37 |

With ``floor`` the term brings the walls' lengths within about 1 cm of the floor's sides, yet
rooms stay open: the group boxes move the walls. With ``walls`` the same term closes them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import grains_lite.structure.tree

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
import train_all  # noqa: E402  (the shipped training command, reused as is)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="a folder for the checkpoint, log and eval")
    p.add_argument(
        "--convention", choices=grains_lite.structure.tree.ROOT_CONVENTIONS, required=True
    )
    p.add_argument("--w-close", type=float, default=0.0, help="weight of the closure term")
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--eval-only", action="store_true", help="re-score the checkpoint in --out")
    args = p.parse_args(argv)
    out = Path(args.out)
    forwarded = ["--rooms", "bedroom", "--epochs", str(args.epochs), "--out", str(out)]
    forwarded += ["--work", str(out / "work"), "--threads", str(args.threads)]
    forwarded += [
        "--set",
        f"w_close={args.w_close:g}",
        "--set",
        f"root_convention={args.convention}",
    ]
    if args.eval_only:
        forwarded.append("--eval-only")
    return train_all.main(forwarded)


if __name__ == "__main__":
    sys.exit(main())
