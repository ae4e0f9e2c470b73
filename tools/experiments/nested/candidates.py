"""The declared candidate set of the nested evaluation and one call that fits and predicts it.

Declared before any outer score was looked at (docs/prediction.md, "How we got here"). Every
candidate predicts (time to failure, uptime) in seconds for every 1-s row of a flight:

* ``paper_lr`` — the paper's linear regression (``Predictor`` kind ``linear``: z-scores + mask,
  Adam on the censored MAE, 3,000 epochs on the paper's 1e-2 → 1e-3 → 1e-4 steps).
* ``mlp_h{8,16}_e{1000,2000,3000}`` — ``Predictor`` kind ``mlp`` (the same inputs + elapsed
  time, AdamW decay 0.1) trained in 1,000-epoch calls along the paper's schedule; the
  snapshots after 1,000 / 2,000 / 3,000 epochs are three candidates of one training.
* ``ridge_{sensors,sensors_elapsed,sensors_elapsed_delta,elapsed}_a{1,100}`` — closed-form
  ridge per target (:mod:`.families`).
* ``prior_b{5,10,20}`` — the monotone elapsed-time prior with 5 / 10 / 20-s bins.
* ``gated_<any of the above>`` — the same with time to failure 0 from the shared online
  detector's first alarm on (:mod:`.gating`; only when the detector is installed).

The reference models reported but never selected: ``mean`` (training mean of the exact labels)
and ``paper_lr``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
import torch

from companion.features.standardise import Standardiser
from companion.features.vectors import Flight
from companion.predict.predictor import History, MeanBaseline, Predictor
from tools.experiments.nested.families import ElapsedPrior, Ridge, design
from tools.experiments.nested.gating import Detector, gate

FloatArray = npt.NDArray[np.float64]

MLP_CHUNK_EPOCHS = 1000
PAPER_LR_EPOCHS = 3000


@dataclass(frozen=True)
class Candidate:
    """One declared configuration (family, features, hyper-parameters, gating)."""

    family: str  # "mean", "paper_lr", "mlp", "ridge", "prior"
    features: str = "sensors_elapsed"
    hidden: int = 0
    epochs: int = 0
    alpha: float = 0.0
    bin_s: float = 0.0
    gated: bool = False

    @property
    def name(self) -> str:
        """Stable name (used in results.json and the provenance)."""
        if self.family == "mlp":
            base = f"mlp_h{self.hidden}_e{self.epochs}"
        elif self.family == "ridge":
            base = f"ridge_{self.features}_a{self.alpha:g}"
        elif self.family == "prior":
            base = f"prior_b{self.bin_s:g}"
        else:
            base = self.family
        return f"gated_{base}" if self.gated else base

    @property
    def base(self) -> Candidate:
        """The ungated candidate."""
        return replace(self, gated=False)


MEAN = Candidate("mean")
PAPER_LR = Candidate("paper_lr", features="sensors", epochs=PAPER_LR_EPOCHS)
RIDGE_FEATURES = ("sensors", "sensors_elapsed", "sensors_elapsed_delta", "elapsed")


def declared(*, gated: bool) -> list[Candidate]:
    """The candidate set, in declared order (ties go to the earlier one)."""
    base = [PAPER_LR]
    base += [Candidate("prior", features="elapsed", bin_s=b) for b in (5.0, 10.0, 20.0)]
    base += [Candidate("ridge", features=f, alpha=a) for f in RIDGE_FEATURES for a in (1.0, 100.0)]
    base += [Candidate("mlp", hidden=h, epochs=e) for h in (8, 16) for e in (1000, 2000, 3000)]
    return base + ([replace(c, gated=True) for c in base] if gated else [])


def by_name(name: str) -> Candidate:
    """The declared (or reference) candidate called ``name``."""
    for c in [MEAN, *declared(gated=True)]:
        if c.name == name:
            return c
    raise ValueError(f"unknown candidate {name!r}")


def _ridge_x(flights: list[Flight], std: Standardiser, features: str) -> FloatArray:
    return design(
        flights,
        std,
        sensors=features.startswith("sensors"),
        elapsed="elapsed" in features,
        delta=features.endswith("delta"),
    )


def fit_predict(
    cands: Sequence[Candidate],
    train: Sequence[Flight],
    targets: Sequence[Flight],
    *,
    seed: int,
    detector: Detector | None = None,
) -> dict[str, FloatArray]:
    """Fit every candidate of ``cands`` on ``train`` only and predict the rows of ``targets``
    (``History.from_flights(targets)`` order); trainings are shared where they can be (one MLP
    training gives all its epoch snapshots). Returns ``{candidate.name: (n, 2) seconds}``."""
    train_l, targ_l = list(train), list(targets)
    h_tr = History.from_flights(train_l)
    h_te = History.from_flights(targ_l)
    bases = {c.base for c in cands}
    out: dict[str, FloatArray] = {}
    std = Standardiser.fit(h_tr.x)
    torch.manual_seed(seed)
    for c in sorted(bases, key=lambda c: c.name):
        if c.family == "mean":
            out[c.name] = MeanBaseline(h_tr).predict_history(h_te)
        elif c.family == "paper_lr":
            m = Predictor.create("linear", h_tr, seed=seed)
            m.train(h_tr, epochs=c.epochs, record_every=c.epochs)
            out[c.name] = m.predict_history(h_te)
        elif c.family == "prior":
            p = ElapsedPrior.fit(h_tr.t_s, h_tr.y, h_tr.kind, bin_s=c.bin_s)
            out[c.name] = p.predict(h_te.t_s)
        elif c.family == "ridge":
            r = Ridge.fit(_ridge_x(train_l, std, c.features), h_tr.y, h_tr.kind, alpha=c.alpha)
            out[c.name] = r.predict(_ridge_x(targ_l, std, c.features))
    mlps = sorted({(c.hidden, c.epochs) for c in bases if c.family == "mlp"})
    for hidden in sorted({h for h, _ in mlps}):
        wanted = {e for h, e in mlps if h == hidden}
        m = Predictor.create("mlp", h_tr, hidden=hidden, seed=seed)
        done = 0
        while done < max(wanted):
            step = min(MLP_CHUNK_EPOCHS, max(wanted) - done)
            m.train(h_tr, epochs=step, record_every=step)
            done += step
            if done in wanted:
                out[Candidate("mlp", hidden=hidden, epochs=done).name] = m.predict_history(h_te)
    if any(c.gated for c in cands):
        if detector is None:
            raise ValueError("gated candidates need a detector")
        cfg = detector.fit(train_l, seed=seed)
        alarms = [detector.alarm(f, cfg) for f in targ_l]
        for c in cands:
            if c.gated:
                out[c.name] = gate(out[c.base.name], targ_l, alarms)
    return {c.name: out[c.name] for c in cands}


def train_mlp_chunked(train: Sequence[Flight], hidden: int, epochs: int, seed: int) -> Predictor:
    """The MLP of candidate ``mlp_h{hidden}_e{epochs}`` as a :class:`Predictor` (to ship)."""
    h_tr = History.from_flights(list(train))
    torch.manual_seed(seed)
    m = Predictor.create("mlp", h_tr, hidden=hidden, seed=seed)
    done = 0
    while done < epochs:
        step = min(MLP_CHUNK_EPOCHS, epochs - done)
        m.train(h_tr, epochs=step, record_every=step)
        done += step
    return m
