"""Real versus generated: can a small CNN tell top-down renders of the two sets apart?

Taught in ``notebooks/07_evaluation.ipynb``. Later scene generators (ATISS, DiffuScene) report
the accuracy of a classifier trained to separate real from synthesised top views: 50% means
the two sets cannot be told apart; 100% means every generated scene gives itself away.

**Renders** (:func:`rasterize`, plain numpy, no matplotlib): a ``CHANNELS x size x size``
image (size 64 by default) of a fixed window of ``2 * EXTENT`` = 8 m centred on the room
centre (so 12.5 cm per pixel; room size is visible). Channel 0 is the floor rectangle; channels
1-4 are furniture by group (:data:`GROUPS`: beds and seats; tables and other surfaces;
storage and tall pieces; everything else, small, raised or flat). Inside a box the value rises
linearly from 0.5 at its back to 1.0 at its front, so orientation is visible; overlapping
boxes of a group add up (capped at 2), so collisions show as brighter pixels.

**Classifier** (:class:`SmallCNN`): a 4x4 convolution with stride 2 (8 channels), then two
3x3 convolutions (16, 32 channels) each followed by 2x2 max pooling, ReLU after each
convolution (group normalisation before it, 2 groups: no running statistics, so few steps suffice), global average pooling, one linear layer to a logit; about 6k weights. It runs on
one CPU thread (``threads``): convolutions this small gain little from more.

**Protocol** (:func:`real_vs_fake`): ``n = min(len(real), len(fake), max_per_class)`` scenes
of each set (seeded shuffle); each class split ``train_frac`` = 75% / 25% into training and
held-out test images, so both splits are balanced. Training: ``epochs`` (12) epochs of Adam
(learning rate 2e-3, batch 32, binary cross-entropy) with random flips of x and y (rooms
have no preferred handedness). The score is the accuracy on the held-out 25%. This is
repeated ``repeats`` (3) times with seeds ``seed, seed + 1, ...`` (a new shuffle, split and
initialisation each time); the result gives the mean, the standard deviation and every run.
In the reports, "real" is the held-out test set of the room type (never seen by the
generative model) and "fake" the generated scenes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from grains_lite.scenes.format import Scene, box_array
from grains_lite.scenes.labels import FLOOR, WALL

EXTENT = 4.0  # m: the window is [-EXTENT, EXTENT]^2
SIZE = 64  # pixels per side
GROUPS: dict[str, int] = {
    **dict.fromkeys(("bed", "sofa", "chair", "ottoman", "table_and_chair"), 1),
    **dict.fromkeys(
        ("desk", "table", "dressing_table", "tv_stand", "stand", "workplace", "kitchen_set",
         "sink", "grill", "fireplace", "dresser"),
        2,
    ),
    **dict.fromkeys(
        ("wardrobe_cabinet", "shelving", "kitchen_cabinet", "mirror", "whiteboard", "heater"), 3
    ),
}  # fmt: skip
OTHER = 4  # group of every category not listed
CHANNELS = 5


def rasterize(scenes: Sequence[Scene], size: int = SIZE, extent: float = EXTENT) -> np.ndarray:
    """Top-down images, shape ``(len(scenes), CHANNELS, size, size)``, float32 in [0, 2]."""
    step = 2 * extent / size
    ticks = -extent + step * (np.arange(size) + 0.5)
    gx, gy = np.meshgrid(ticks, ticks[::-1], indexing="xy")  # row 0 = top (+y)
    pix = np.stack([gx.ravel(), gy.ravel()], axis=1)  # (P, 2)
    out = np.zeros((len(scenes), CHANNELS, size * size), dtype=np.float32)
    for k, s in enumerate(scenes):
        boxes = [o for o in s.objects if o.category != WALL]
        if not boxes:
            continue
        arr = box_array(boxes)
        chan = np.array(
            [0 if o.category == FLOOR else GROUPS.get(o.category, OTHER) for o in boxes]
        )
        c, sn = np.cos(arr[:, 6]), np.sin(arr[:, 6])
        d = pix[None, :, :] - arr[:, None, 0:2]  # (N, P, 2)
        u = d[..., 0] * c[:, None] + d[..., 1] * sn[:, None]  # along the front
        v = -d[..., 0] * sn[:, None] + d[..., 1] * c[:, None]  # along the side
        hf, hs = arr[:, 3:4] / 2, arr[:, 4:5] / 2
        inside = (np.abs(u) <= hf) & (np.abs(v) <= hs)
        ramp = 0.75 + 0.25 * np.clip(u / np.maximum(hf, 1e-6), -1, 1)
        val = np.where(inside, np.where(chan[:, None] == 0, 1.0, ramp), 0.0)
        for ch in np.unique(chan):
            out[k, ch] = np.minimum(val[chan == ch].sum(0), 2.0)
    return out.reshape(len(scenes), CHANNELS, size, size)


class SmallCNN(nn.Module):
    """Three conv + pool stages, global average pooling, a linear logit."""

    def __init__(self, channels: int = CHANNELS, width: int = 8):
        super().__init__()
        w = width
        self.features = nn.Sequential(
            nn.Conv2d(channels, w, 4, stride=2, padding=1), nn.GroupNorm(2, w), nn.ReLU(),
            nn.Conv2d(w, 2 * w, 3, padding=1), nn.GroupNorm(2, 2 * w), nn.ReLU(), nn.MaxPool2d(2),
            nn.Conv2d(2 * w, 4 * w, 3, padding=1), nn.GroupNorm(2, 4 * w), nn.ReLU(),
            nn.MaxPool2d(2),
        )  # fmt: skip
        self.head = nn.Linear(4 * w, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x).mean((-1, -2))).squeeze(-1)


@dataclass
class RealFakeResult:
    """Held-out accuracies of every repeat and their summary."""

    accuracies: list[float]
    n_per_class: int
    n_test: int
    settings: dict

    @property
    def mean(self) -> float:
        return float(np.mean(self.accuracies))

    @property
    def std(self) -> float:
        return float(np.std(self.accuracies))

    def summary(self) -> dict:
        return {
            "accuracy_mean": self.mean,
            "accuracy_std": self.std,
            "accuracies": [round(a, 4) for a in self.accuracies],
            "n_per_class": self.n_per_class,
            "n_test_images": self.n_test,
            **self.settings,
        }


def train_classifier(
    x: torch.Tensor, y: torch.Tensor, epochs: int, seed: int, batch: int = 32, lr: float = 2e-3
) -> SmallCNN:
    """Fit a :class:`SmallCNN` on images ``x`` (N, C, H, W) with labels ``y`` (N,) in {0, 1}."""
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    model = SmallCNN(x.shape[1])
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    loss_fn = nn.BCEWithLogitsLoss()
    model.train()
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        for lo in range(0, len(x), batch):
            idx = perm[lo : lo + batch]
            xb = x[idx]
            flip = torch.rand(2, generator=gen) < 0.5
            if flip[0]:
                xb = xb.flip(-1)
            if flip[1]:
                xb = xb.flip(-2)
            loss = loss_fn(model(xb), y[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
    model.eval()
    return model


def real_vs_fake(
    real: Sequence[Scene],
    fake: Sequence[Scene],
    repeats: int = 3,
    epochs: int = 12,
    size: int = SIZE,
    train_frac: float = 0.75,
    max_per_class: int = 1000,
    seed: int = 0,
    threads: int = 1,
) -> RealFakeResult:
    """The protocol of the module docstring; returns every held-out accuracy."""
    old_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        return _real_vs_fake(real, fake, repeats, epochs, size, train_frac, max_per_class, seed)
    finally:
        torch.set_num_threads(old_threads)


def _real_vs_fake(real, fake, repeats, epochs, size, train_frac, max_per_class, seed):
    n = min(len(real), len(fake), max_per_class)
    if n < 4:
        raise ValueError(f"real_vs_fake: need at least 4 scenes per class, got {n}")
    xr = torch.from_numpy(rasterize(real, size))
    xf = torch.from_numpy(rasterize(fake, size))
    n_train = int(round(train_frac * n))
    accs = []
    for r in range(repeats):
        rng = np.random.default_rng(seed + r)
        ir = torch.as_tensor(rng.permutation(len(real))[:n])
        jf = torch.as_tensor(rng.permutation(len(fake))[:n])
        x_tr = torch.cat([xr[ir[:n_train]], xf[jf[:n_train]]])
        y_tr = torch.cat([torch.ones(n_train), torch.zeros(n_train)])
        x_te = torch.cat([xr[ir[n_train:]], xf[jf[n_train:]]])
        y_te = torch.cat([torch.ones(n - n_train), torch.zeros(n - n_train)])
        model = train_classifier(x_tr, y_tr, epochs, seed + r)
        with torch.no_grad():
            pred = (model(x_te) > 0).float()
        accs.append(float((pred == y_te).float().mean()))
    settings = {
        "render_size": size,
        "window_m": 2 * EXTENT,
        "channels": CHANNELS,
        "train_frac": train_frac,
        "epochs": epochs,
        "repeats": repeats,
        "seed": seed,
    }
    return RealFakeResult(accs, n, 2 * (n - n_train), settings)


def plot_renders(scenes: Sequence[Scene], ncols: int = 6, size: int = SIZE):
    """The classifier's view of a few scenes (furniture groups as RGB, floor as grey)."""
    import matplotlib.pyplot as plt

    imgs = rasterize(scenes, size)
    nrows = max(1, -(-len(scenes) // ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(1.6 * ncols, 1.6 * nrows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, img, s in zip(axes.ravel(), imgs, scenes, strict=False):
        rgb = 0.25 * img[0][..., None] * np.ones(3)
        rgb = rgb + np.stack([img[1], img[2], img[3]], -1) * 0.75 + 0.4 * img[4][..., None]
        ax.imshow(np.clip(rgb, 0, 1))
        ax.set_title(s.id[-10:], fontsize=6)
    fig.tight_layout()
    return fig
