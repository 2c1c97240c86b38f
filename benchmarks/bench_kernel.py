"""Speed of the scene graph kernel: 1,000 generated x 3,000 training bedrooms.

Run: ``python benchmarks/bench_kernel.py``. Prints the median of three runs of each step and
the ratio of the fast kernel to the product-graph recursion on a small sample.
"""

from __future__ import annotations

import numpy as np
from common import timed

from grains_lite.evaluation.kernel import build_walks, kernel_matrix, walk_kernel_dense
from grains_lite.scenes.synth import generate_scenes


def main() -> None:
    gen = generate_scenes("bedroom", 1000, 1)
    train = generate_scenes("bedroom", 3000, 2)
    t_walks, (wg, wt) = timed(lambda: (build_walks(gen), build_walks(train)), 1)
    t_cross, k = timed(lambda: kernel_matrix(wg, wt))
    t_self, _ = timed(lambda: kernel_matrix(wg))
    small = 20
    t_dense, _ = timed(
        lambda: np.array([[walk_kernel_dense(a, b) for b in train[:small]] for a in gen[:small]]),
        1,
    )
    t_fast, _ = timed(lambda: kernel_matrix(gen[:small], train[:small]), 1)
    print(f"walks of 4,000 scenes        {t_walks:8.2f} s")
    print(f"kernel 1,000 x 3,000         {t_cross:8.2f} s (median of 3), mean {k.mean():.4f}")
    print(f"kernel 1,000 x 1,000         {t_self:8.2f} s (median of 3)")
    print(f"dense recursion {small}x{small}       {t_dense:8.2f} s; fast (walks included) "
          f"{t_fast:.2f} s; ratio {t_dense / t_fast:.1f}x")  # fmt: skip


if __name__ == "__main__":
    main()
