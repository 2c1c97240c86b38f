"""One evaluation report of a set of generated scenes: ``grains-lite report``.

Taught in ``notebooks/07_evaluation.ipynb``. :func:`make_report` runs every analysis of the
evaluation on generated scenes against a held-out reference set (the room type's test split)
and the training set, writes the figures as PNG and every number to ``report.json``:

- ``metrics``: :func:`grains_lite.evaluation.metrics.evaluate` (validity, wall closure, inside,
  overlap, support, category KL, copies, objects per scene), samples against the reference,
  copies counted against the training set;
- ``cooccurrence``: :func:`grains_lite.evaluation.analysis.cooccurrence_similarity` of training vs
  generated (mean similarity over frequent pairs, the worst pairs);
- ``relative_positions``: :func:`grains_lite.evaluation.analysis.compare_relative_positions`
  (energy distance and histogram total variation per label pair);
- ``kernel``: :func:`grains_lite.evaluation.kernel.nearest` summaries (nearest training scene,
  nearest other generated scene);
- ``real_vs_fake``: :func:`grains_lite.evaluation.realfake.real_vs_fake` (reference = real);
- ``reference``: the same analyses for the reference set itself (held-out real scenes
  against the training set; its metrics are ``evaluate(reference, train, train)``), the
  yardstick each generated number is read against: a model can hardly do better than real
  scenes it has never seen. The nearest other scene of a reference scene is searched among
  the reference scenes, so with fewer reference than generated scenes (500 vs 1,000) the
  reference's nearest-other similarity is a little lower for that reason alone;
- ``protocol``: sizes of the sets and settings. Time per part (``seconds``) is returned and
  printed but not written, so that the same command and seed write the same bytes.

Generated scenes that fail the format check count in ``metrics.valid`` and are left out of
everything else.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from grains_lite.atomic import atomic_write
from grains_lite.evaluation.analysis import (
    RELPOS_PAIRS,
    compare_relative_positions,
    cooccurrence_similarity,
    plot_cooccurrence,
    plot_relative_positions,
)
from grains_lite.evaluation.kernel import build_walks, nearest, plot_nearest_gallery
from grains_lite.evaluation.kernel import plot_similarity_histograms as plot_kernel_histograms
from grains_lite.evaluation.metrics import evaluate
from grains_lite.evaluation.realfake import real_vs_fake
from grains_lite.scenes.format import Scene, check_scene_dict

REPORT_KEYS = (
    "room_type",
    "name",
    "metrics",
    "cooccurrence",
    "relative_positions",
    "kernel",
    "real_vs_fake",
    "reference",
    "protocol",
    "figures",
)
TIMINGS = "seconds"  # in the returned report and printed; kept out of report.json
FIG_DPI = 60


def valid_scenes(scenes: list[Scene]) -> list[Scene]:
    """The scenes that pass the format check (one floor, four walls, known labels...)."""
    return [s for s in scenes if not check_scene_dict(s.to_dict(), s.room_type)]


def _clean(x):
    """JSON-safe: numpy scalars to Python, nan and inf to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _save(fig, path: Path) -> str:
    import matplotlib.pyplot as plt

    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=FIG_DPI, format="png"))
    plt.close(fig)
    return path.name


def make_report(
    samples: list[Scene],
    reference: list[Scene],
    train: list[Scene],
    out_dir: str | os.PathLike,
    *,
    name: str = "generated",
    seed: int = 0,
    max_kernel_train: int | None = None,
    realfake: dict | None = None,
    figures: bool = True,
    extra: dict | None = None,
) -> dict:
    """Run every analysis, write ``out_dir/report.json`` (and PNGs), return the report.

    ``max_kernel_train``: compare with a seeded random subset of that many training scenes in
    the kernel (default: all). ``realfake``: keyword arguments of
    :func:`grains_lite.evaluation.realfake.real_vs_fake` (repeats, epochs, size...). ``extra`` is stored
    under ``"extra"`` (e.g. the sampler's own report).
    """
    if not reference or not train:
        raise ValueError("make_report: reference and train must be non-empty")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    room = reference[0].room_type
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    metrics = evaluate(samples, reference, train)
    seconds["metrics"] = time.perf_counter() - t0
    good = valid_scenes(samples)
    report: dict = {
        "room_type": room,
        "name": name,
        "metrics": metrics,
        "figures": [],
        "seconds": seconds,
    }
    if len(good) < 4:
        report.update(cooccurrence=None, relative_positions=None, kernel=None)
        report.update(real_vs_fake=None, reference=None, protocol={"n_valid": len(good)})
        atomic_write(out / "report.json", lambda tmp: Path(tmp).write_text(_dump(report)))
        return report

    t0 = time.perf_counter()
    co = cooccurrence_similarity(train, good)
    co_ref = cooccurrence_similarity(train, reference)
    rel = compare_relative_positions(train, good)
    rel_ref = compare_relative_positions(train, reference)
    seconds["analysis"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    sub = np.arange(len(train))
    if max_kernel_train is not None and len(train) > max_kernel_train:
        rng = np.random.default_rng(seed)
        sub = np.sort(rng.choice(len(train), max_kernel_train, replace=False))
    train_k = [train[i] for i in sub]
    walks_train = build_walks(train_k)
    nn = nearest(good, train_k, train_walks=walks_train)
    nn_ref = nearest(reference, train_k, train_walks=walks_train)
    seconds["kernel"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    rf_kw = {"seed": seed, **(realfake or {})}
    rf = real_vs_fake(reference, good, **rf_kw)
    seconds["real_vs_fake"] = time.perf_counter() - t0

    report.update(
        cooccurrence=co.summary(),
        relative_positions=rel,
        kernel=nn.summary(),
        real_vs_fake=rf.summary(),
        reference={
            "cooccurrence": co_ref.summary(),
            "relative_positions": rel_ref,
            "kernel": nn_ref.summary(),
            # the test split as if it were samples, against the training split: KL(train ||
            # test) is the finite-sample KL two real sets of these sizes have
            "metrics": evaluate(reference, train, train),
        },
        protocol={
            "n_samples": len(samples),
            "n_valid": len(good),
            "n_reference": len(reference),
            "n_train": len(train),
            "n_kernel_train": len(train_k),
            "seed": seed,
            "frequent_label_fraction": 0.05,
            "relpos_pairs": [list(p) for p in RELPOS_PAIRS.get(room, ())],
        },
    )
    if extra is not None:
        report["extra"] = extra

    if figures:
        t0 = time.perf_counter()
        figs = report["figures"]
        figs.append(_save(plot_cooccurrence(co, f"{room}: {name} vs training"), out / "cooc.png"))
        for target, ref in RELPOS_PAIRS.get(room, ()):
            fig = plot_relative_positions(
                train, good, target, ref, max_points=800, names=("training", name)
            )
            figs.append(_save(fig, out / f"relpos_{target}_in_{ref}.png"))
        figs.append(_save(plot_kernel_histograms(nn, nn_ref), out / "kernel_hist.png"))
        pick = _gallery_rows(good, 3, seed)
        fig = plot_nearest_gallery(good, train_k, _local(nn, sub), pick)
        figs.append(_save(fig, out / "kernel_gallery.png"))
        seconds["figures"] = time.perf_counter() - t0
    atomic_write(out / "report.json", lambda tmp: Path(tmp).write_text(_dump(report)))
    return report


def _local(nn, sub):
    """``nn`` with training indices into the compared subset (for the gallery)."""
    import dataclasses

    pos = {int(g): i for i, g in enumerate(sub)}
    return dataclasses.replace(nn, train_index=np.array([pos[int(t)] for t in nn.train_index]))


def _gallery_rows(scenes: list[Scene], k: int, seed: int) -> list[int]:
    """k scenes of increasing object count (low, middle, high), as in the paper's gallery."""
    counts = np.array([len(s.furniture) for s in scenes])
    order = np.argsort(counts, kind="stable")
    qs = np.linspace(0.1, 0.9, k)
    return [int(order[int(q * (len(order) - 1))]) for q in qs]


def _dump(report: dict) -> str:
    """report.json's text: everything but the timings (they differ from run to run)."""
    return json.dumps(_clean(_without_timings(report)), indent=1, sort_keys=False) + "\n"


def _without_timings(value):
    """``value`` with every ``seconds`` entry left out, at any depth."""
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k != TIMINGS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value
