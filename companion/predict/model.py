"""Torch regressors for (time to failure, uptime after failure) and their training loop.

* :class:`LinearRegressor` — the paper's model: one linear layer, two outputs.
* :class:`MLPRegressor` — the "better model": one hidden ReLU layer on the same inputs plus the
  elapsed flight time, trained with weight decay (see ``companion.predict.predictor``).

Both are trained full-batch with Adam on the *censored MAE* (:func:`censored_mae`): the mean
absolute error on exact labels, a hinge ``max(0, bound - prediction)`` on lower-bound labels
(a flight that has not failed yet / never failed) and nothing on unknown labels; each output's
loss is normalised by its (sample-weighted) number of labelled rows and the two are averaged.
The learning rate follows the paper: 1e-2, then 1e-3 from epoch 1000, 1e-4 from epoch 2000 on
(:func:`paper_lr`); the epoch counter is global, so federated rounds continue the schedule.

Full-batch training makes a sample weight ``w`` exactly equivalent to repeating the row ``w``
times (the paper's way of weighting the new history); ``tests/companion/predict`` checks it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from companion.features.labels import LABEL_EXACT, LABEL_LOWER

FloatArray = npt.NDArray[np.float64]

LR_STEPS: tuple[float, ...] = (1e-2, 1e-3, 1e-4)
LR_STEP_EPOCHS = 1000


def paper_lr(epoch: int) -> float:
    """The paper's stepped learning rate at global ``epoch`` (0-based)."""
    return LR_STEPS[min(max(epoch, 0) // LR_STEP_EPOCHS, len(LR_STEPS) - 1)]


class LinearRegressor(nn.Module):
    """``y = W x + b`` with two outputs (scaled time to failure, scaled uptime)."""

    def __init__(self, n_inputs: int) -> None:
        super().__init__()
        self.linear = nn.Linear(n_inputs, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predict (n, 2) from (n, n_inputs)."""
        out: torch.Tensor = self.linear(x)
        return out


class MLPRegressor(nn.Module):
    """One hidden ReLU layer, two outputs."""

    def __init__(self, n_inputs: int, hidden: int = 8) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(n_inputs, hidden), nn.ReLU(), nn.Linear(hidden, 2))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predict (n, 2) from (n, n_inputs)."""
        out: torch.Tensor = self.net(x)
        return out


class ElapsedPriorModule(nn.Module):
    """A lookup table on elapsed time: row ``floor(t / bin_s)`` of ``table`` (scaled targets).

    The input's last column is the elapsed time ``t_s / ELAPSED_SCALE_S`` (as the MLP's); the
    other inputs are ignored. ``bin_s`` is a non-trainable parameter so that it travels with the
    weights (``get_weights`` / ``save``). Filled from
    ``tools.experiments.nested.families.ElapsedPrior`` (medians per bin), issue 15.
    """

    def __init__(self, bins: int, elapsed_scale_s: float = 100.0) -> None:
        super().__init__()
        self.table = nn.Parameter(torch.zeros(max(bins, 1), 2, dtype=torch.float64))
        self.bin_s = nn.Parameter(torch.ones(1, dtype=torch.float64), requires_grad=False)
        self.elapsed_scale_s = elapsed_scale_s

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Predict (n, 2) from (n, n_inputs)."""
        # + 1e-6 s: (t / 100) * 100 must not fall just below a bin edge (same in ElapsedPrior)
        t = (x[:, -1] * self.elapsed_scale_s).clamp_min(0.0) + 1e-6
        idx = torch.floor(t / self.bin_s).long().clamp(0, self.table.shape[0] - 1)
        out: torch.Tensor = self.table[idx]
        return out


def build_module(kind: str, n_inputs: int, hidden: int, seed: int) -> nn.Module:
    """A freshly initialised regressor (deterministic for a given ``seed``)."""
    gen_state = torch.random.get_rng_state()
    torch.manual_seed(seed)
    try:
        if kind == "linear":
            return LinearRegressor(n_inputs).double()
        if kind == "mlp":
            return MLPRegressor(n_inputs, hidden).double()
        if kind == "prior":  # ``hidden`` = number of time bins
            return ElapsedPriorModule(hidden).double()
    finally:
        torch.random.set_rng_state(gen_state)
    raise ValueError(f"unknown model kind {kind!r} (linear, mlp or prior)")


def censored_mae(
    pred: torch.Tensor,
    target: torch.Tensor,
    kind: torch.Tensor,
    weight: torch.Tensor,
) -> torch.Tensor:
    """Censored mean absolute error averaged over the two outputs.

    Parameters
    ----------
    pred, target : (n, 2)
    kind : (n, 2) int, ``LABEL_EXACT`` / ``LABEL_LOWER`` / ``LABEL_UNKNOWN``
    weight : (n,) sample weights
    """
    exact = (kind == LABEL_EXACT).to(pred.dtype)
    lower = (kind == LABEL_LOWER).to(pred.dtype)
    err = exact * (pred - target).abs() + lower * torch.relu(target - pred)
    w = weight[:, None]
    denom = ((exact + lower) * w).sum(dim=0).clamp_min(1e-12)
    per_output = (err * w).sum(dim=0) / denom
    has = ((exact + lower).sum(dim=0) > 0).to(pred.dtype)
    return (per_output * has).sum() / has.sum().clamp_min(1.0)


@dataclass(frozen=True)
class FitResult:
    """Outcome of :func:`fit`: the (global epoch, training loss) curve and the epochs run."""

    curve: list[tuple[int, float]]
    epochs: int


def fit(
    module: nn.Module,
    x: FloatArray,
    y: FloatArray,
    kind: npt.NDArray[np.int64],
    weight: FloatArray,
    *,
    epochs: int,
    epoch_offset: int = 0,
    record_every: int = 50,
    weight_decay: float = 0.0,
) -> FitResult:
    """Full-batch Adam (AdamW if ``weight_decay``) on :func:`censored_mae`, paper's lr steps.

    A fresh optimiser state is used per call (a federated round restarts from averaged weights).
    """
    if epochs <= 0 or x.shape[0] == 0:
        return FitResult([], 0)
    xt = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float64))
    yt = torch.from_numpy(np.ascontiguousarray(y, dtype=np.float64))
    kt = torch.from_numpy(np.ascontiguousarray(kind, dtype=np.int64))
    wt = torch.from_numpy(np.ascontiguousarray(weight, dtype=np.float64))
    opt: torch.optim.Optimizer
    if weight_decay > 0:
        opt = torch.optim.AdamW(
            module.parameters(), lr=paper_lr(epoch_offset), weight_decay=weight_decay
        )
    else:
        opt = torch.optim.Adam(module.parameters(), lr=paper_lr(epoch_offset))
    curve: list[tuple[int, float]] = []
    module.train()
    for e in range(epochs):
        g = epoch_offset + e
        lr = paper_lr(g)
        for group in opt.param_groups:
            group["lr"] = lr
        opt.zero_grad()
        loss = censored_mae(module(xt), yt, kt, wt)
        loss.backward()  # type: ignore[no-untyped-call]
        opt.step()
        if e % record_every == 0 or e == epochs - 1:
            curve.append((g + 1, float(loss.detach())))
    module.eval()
    return FitResult(curve, epochs)


def forward_numpy(module: nn.Module, x: FloatArray) -> FloatArray:
    """Evaluate ``module`` on a numpy batch without gradients."""
    with torch.no_grad():
        out = module(torch.from_numpy(np.ascontiguousarray(x, dtype=np.float64)))
    result: FloatArray = out.numpy().astype(np.float64)
    return result


def get_weights(module: nn.Module) -> list[FloatArray]:
    """Parameters as plain float64 arrays, in ``module.parameters()`` order."""
    return [p.detach().numpy().astype(np.float64).copy() for p in module.parameters()]


def set_weights(module: nn.Module, weights: Sequence[FloatArray]) -> None:
    """Load plain arrays into ``module`` (shapes must match exactly)."""
    params = list(module.parameters())
    if len(weights) != len(params):
        raise ValueError(f"expected {len(params)} weight arrays, got {len(weights)}")
    for p, w in zip(params, weights, strict=True):
        arr = np.asarray(w, dtype=np.float64)
        if tuple(arr.shape) != tuple(p.shape):
            raise ValueError(f"weight shape {arr.shape} does not match {tuple(p.shape)}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("weights contain NaN or infinity")
    with torch.no_grad():
        for p, w in zip(params, weights, strict=True):
            p.copy_(torch.from_numpy(np.asarray(w, dtype=np.float64)))
