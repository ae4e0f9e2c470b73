"""Recursive least squares with time-based forgetting: the model residuals of the detector.

Keipour, Mousaei & Scherer (ICRA 2019, "Automatic real-time anomaly detection for autonomous
aerial vehicles") fit, online with RLS, the relation between correlated input/output signals of
the aircraft and flag samples the model does not explain. :class:`Rls` is that estimator (the
textbook exponentially weighted RLS, e.g. Haykin, *Adaptive Filter Theory*, ch. 10) with the
forgetting factor set per update from the elapsed time, ``lambda = exp(-dt / tau_s)``, so the
memory is ``tau_s`` seconds whatever the sample rate. :class:`RlsPair` predicts an output
channel from its previous value and the newest input channels (an ARX(1) model) and returns
the *a priori* residual.

Examples
--------
>>> r = Rls(2, tau_s=50.0)
>>> for i in range(200):
...     u = float(i % 7)
...     _ = r.update((1.0, u), 3.0 + 2.0 * u, 0.05)
>>> [round(v, 2) for v in r.theta]
[3.0, 2.0]
>>> round(r.predict((1.0, 1.0)), 2)
5.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

P0 = 1e3
"""Initial covariance scale (a vague prior on the coefficients)."""


@dataclass
class Rls:
    """Exponentially weighted recursive least squares ``y ~ theta . phi`` (sans-IO).

    Plain Python lists: the models are 3-4 coefficients, where numpy's per-call overhead would
    dominate (the companion runs several per telemetry message).
    """

    n: int
    tau_s: float
    theta: list[float] = field(init=False)
    p: list[list[float]] = field(init=False)
    updates: int = 0

    def __post_init__(self) -> None:
        self.theta = [0.0] * self.n
        self.p = _eye(self.n)

    def predict(self, phi: Sequence[float]) -> float:
        """The model's prediction for regressor ``phi``."""
        return sum(t * x for t, x in zip(self.theta, phi, strict=True))

    def update(self, phi: Sequence[float], y: float, dt_s: float) -> float:
        """Fold in one observation ``(phi, y)``, ``dt_s`` after the previous; the a priori error."""
        x = [float(v) for v in phi]
        lam = math.exp(-max(dt_s, 0.0) / self.tau_s)
        lam = min(max(lam, 0.5), 1.0)
        err = y - self.predict(x)
        n = self.n
        p = self.p
        px = [sum(p[i][j] * x[j] for j in range(n)) for i in range(n)]
        denom = lam + sum(x[i] * px[i] for i in range(n))
        gain = [v / denom for v in px]
        self.theta = [self.theta[i] + gain[i] * err for i in range(n)]
        self.p = [[(p[i][j] - gain[i] * px[j]) / lam for j in range(n)] for i in range(n)]
        trace = sum(self.p[i][i] for i in range(n))
        if not math.isfinite(trace) or trace > 1e9:
            self.p = _eye(n)  # numerical blow-up: restart the covariance
        self.updates += 1
        return err


def _eye(n: int) -> list[list[float]]:
    return [[P0 if i == j else 0.0 for j in range(n)] for i in range(n)]


@dataclass
class RlsPair:
    """ARX(1) RLS residual of ``output`` given ``inputs``: ``y_t ~ [1, y_{t-1}, u_t...]``.

    ``step(values, t_s)`` takes one sample's channel values; it returns the residual when the
    sample carries a new finite ``output`` and every input has been seen, else ``None``.
    """

    output: str
    inputs: tuple[str, ...]
    tau_s: float = 20.0
    min_updates: int = 20
    gap_s: float = 1.0
    _rls: Rls = field(init=False)
    _u: dict[str, float] = field(default_factory=dict)
    _y: float | None = None
    _t: float | None = None

    def __post_init__(self) -> None:
        self._rls = Rls(2 + len(self.inputs), self.tau_s)

    @property
    def name(self) -> str:
        """The derived channel's name."""
        return f"rls:{self.output}"

    def step(self, values: Mapping[str, float], t_s: float) -> float | None:
        """Update from one sample; the a priori residual once the model is warm."""
        for c in self.inputs:
            v = values.get(c)
            if v is not None and math.isfinite(v):
                self._u[c] = v
        y = values.get(self.output)
        if y is None or not math.isfinite(y):
            return None
        out: float | None = None
        if self._t is not None and t_s - self._t > self.gap_s:
            self._y = None  # no prediction across a gap (a link outage, a landing)
        if self._y is not None and self._t is not None and len(self._u) == len(self.inputs):
            phi = (1.0, self._y, *(self._u[c] for c in self.inputs))
            err = self._rls.update(phi, y, t_s - self._t)
            out = err if self._rls.updates > self.min_updates else None
        self._y, self._t = y, t_s
        return out
