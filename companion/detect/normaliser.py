"""One channel's per-flight normaliser, shared by the CUSUM detector and the supervised
features: Welford over the warm-up, then an exponentially weighted mean and variance with the
deviation clipped at ``z_cap`` σ (a Huber-type update).

Examples
--------
>>> n = RunningNorm()
>>> [n.z(v, 1.0, True, floor_frac=0.05, dead_frac=1e-4, tau_s=120.0, z_cap=4.0)
...  for v in (1.0, 2.0, 3.0)]
[None, None, None]
>>> round(n.z(5.0, 1.0, False, floor_frac=0.05, dead_frac=1e-4, tau_s=120.0, z_cap=4.0), 3)
3.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class RunningNorm:
    """Running level and spread of one channel of one flight (mutable, sans-IO)."""

    n: int = 0
    mean: float = 0.0
    m2: float = 0.0
    sq: float = 0.0
    var: float = 0.0
    floor: float = 1e-6
    ready: bool = False
    dead: bool = False

    def z(
        self,
        v: float,
        dt_s: float,
        warm: bool,
        *,
        floor_frac: float,
        dead_frac: float,
        tau_s: float,
        z_cap: float,
    ) -> float | None:
        """The z-score of ``v`` (then the update over ``dt_s``); ``None`` while warming up
        (``warm`` or fewer than 2 values) and for a constant channel (warm-up spread below
        ``dead_frac × (1 + RMS)``). σ is floored at ``floor_frac × warm-up RMS + 1e-6``."""
        if warm or self.n < 2:
            self.n += 1
            d = v - self.mean
            self.mean += d / self.n
            self.m2 += d * (v - self.mean)
            self.sq += v * v
            return None
        if not self.ready:
            self.var = self.m2 / (self.n - 1)
            rms = math.sqrt(self.sq / self.n)
            self.floor = floor_frac * rms + 1e-6
            self.dead = math.sqrt(self.var) < dead_frac * (1.0 + rms)
            self.ready = True
        if self.dead:
            return None
        sigma = max(math.sqrt(self.var), self.floor)
        z = (v - self.mean) / sigma
        if dt_s > 0:
            a = 1.0 - math.exp(-dt_s / tau_s)
            lim = z_cap * sigma
            d = min(max(v - self.mean, -lim), lim)
            self.mean += a * d
            self.var = (1.0 - a) * (self.var + a * d * d)
        return z
