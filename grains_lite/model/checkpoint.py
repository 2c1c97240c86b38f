"""Saving and loading models: one file holds everything needed to sample or to resume.

Taught in ``notebooks/05_training.ipynb``. A checkpoint is a ``torch.save`` dict with the
weights, the config, the room type, the label set, the normalisation (buffers of the
model) and the ROOT convention the model was trained with
(``GrainsConfig.root_convention``, also kept as the ``root_convention`` key), and for resumable
checkpoints the optimizer state, the epoch, the RNG states and the training log. Shipped
checkpoints keep the weights in float16 and drop the optimizer (``release=True``); loading
upcasts to float32. Files are written atomically, and the same model gives the same bytes:
the training log inside keeps no timings (:data:`TIMING_KEYS`), and ``torch.save`` writes to
an open file, so its zip entries are named ``archive/...`` rather than after the temporary
file's name.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from grains_lite.atomic import atomic_write
from grains_lite.model.config import GrainsConfig
from grains_lite.model.network import GrainsVAE
from grains_lite.scenes.labels import labels_for

FORMAT = "grains_lite.rvnn_vae/1"
TIMING_KEYS = ("seconds", "cpu_seconds")  # per-epoch log entries that vary between reruns


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; the message names the file and what is wrong."""


def save_checkpoint(
    path: str | os.PathLike,
    model: GrainsVAE,
    *,
    optimizer: torch.optim.Optimizer | None = None,
    epoch: int = 0,
    rng: dict | None = None,
    extra: dict | None = None,
    release: bool = False,
) -> None:
    """Write ``path`` atomically; ``release`` stores float16 weights and no optimizer."""
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    if release:
        state = {k: v.half() if v.is_floating_point() else v for k, v in state.items()}
    ckpt = {
        "format": FORMAT,
        "room_type": model.room_type,
        "labels": list(model.labels),
        "config": model.cfg.to_dict(),
        "root_convention": model.cfg.root_convention,
        "model": state,
        "epoch": epoch,
        "release": release,
        "extra": _without_timings(extra or {}),
    }
    if not release and optimizer is not None:
        ckpt["optimizer"] = optimizer.state_dict()
    if not release and rng is not None:
        ckpt["rng"] = rng

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:  # a file object: entries named archive/..., not after tmp
            torch.save(ckpt, f)

    atomic_write(path, write)


def _without_timings(extra: dict) -> dict:
    """``extra`` with the wall-clock figures taken out of its log (reruns give equal bytes)."""
    if "log" not in extra:
        return extra
    log = [{k: v for k, v in e.items() if k not in TIMING_KEYS} for e in extra["log"]]
    return {**extra, "log": log}


def read_checkpoint(path: str | os.PathLike) -> dict:
    """The raw checkpoint dict, with clear errors for missing, garbage or foreign files."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"{path}: no such checkpoint")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a file that is not a checkpoint
        why = str(e).split(". ")[0].strip() or type(e).__name__  # torch adds paragraphs
        raise CheckpointError(f"{path}: not a readable checkpoint ({why})") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a grains_lite RvNN-VAE checkpoint (format {FORMAT})")
    for key in ("room_type", "labels", "config", "model"):
        if key not in ckpt:
            raise CheckpointError(f"{path}: checkpoint is missing {key!r}")
    if not isinstance(ckpt["model"], dict):
        raise CheckpointError(f"{path}: checkpoint weights are not a state dict")
    for name, t in ckpt["model"].items():
        if isinstance(t, torch.Tensor) and t.is_floating_point() and not torch.isfinite(t).all():
            raise CheckpointError(f"{path}: weight {name!r} holds NaN or infinite values")
    return ckpt


def model_from_checkpoint(path: str | os.PathLike, ckpt: dict | None = None) -> GrainsVAE:
    """A float32 model in eval mode from a checkpoint."""
    ckpt = read_checkpoint(path) if ckpt is None else ckpt
    room = ckpt["room_type"]
    try:
        labels = labels_for(room)
    except KeyError as e:
        raise CheckpointError(f"{path}: {e.args[0]}") from None
    if list(labels) != list(ckpt["labels"]):
        raise CheckpointError(f"{path}: label set differs from the {room} label set")
    try:
        cfg = stored_config(path, ckpt)
        model = GrainsVAE(cfg, room)
        state = {k: v.float() if v.is_floating_point() else v for k, v in ckpt["model"].items()}
        model.load_state_dict(state)
    except (TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{path}: weights do not match the stored config ({e})") from e
    model.eval()
    return model


def stored_config(path: str | os.PathLike, ckpt: dict) -> GrainsConfig:
    """The checkpoint's config, its ROOT convention included (the ``root_convention`` key;
    checkpoints that predate the key were trained with the authors' chain)."""
    d = dict(ckpt["config"])
    convention = ckpt.get("root_convention", "chain")
    if d.setdefault("root_convention", convention) != convention:
        raise CheckpointError(
            f"{path}: the config's ROOT convention {d['root_convention']!r} is not the "
            f"checkpoint's {convention!r}"
        )
    return GrainsConfig.from_dict(d)


def check_compatible(path: str | os.PathLike, ckpt: dict, room: str, cfg: GrainsConfig) -> None:
    """Refuse to resume from a checkpoint of another room type or config."""
    if ckpt["room_type"] != room:
        raise CheckpointError(
            f"{path}: checkpoint is for room type {ckpt['room_type']!r}, not {room!r}"
        )
    stored = stored_config(path, ckpt)
    if stored != cfg:
        diff = [
            f"{k}: {v} (checkpoint) vs {cfg.to_dict()[k]} (requested)"
            for k, v in stored.to_dict().items()
            if cfg.to_dict()[k] != v
        ]
        raise CheckpointError(f"{path}: checkpoint config differs: {'; '.join(diff)}")
    if ckpt.get("release") or "optimizer" not in ckpt:
        raise CheckpointError(
            f"{path}: a release checkpoint (float16, no optimizer state) cannot be resumed exactly"
        )


def rng_state() -> dict:
    return {"torch": torch.get_rng_state()}


def set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
