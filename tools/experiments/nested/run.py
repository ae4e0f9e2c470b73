"""The nested and frozen runs behind ``python -m tools.experiments prediction`` (the CLI only
parses arguments and writes files; this module turns flights into results.json blocks)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from companion.features.vectors import Flight
from companion.predict.wcfl import WcflConfig
from tools.experiments.nested import protocol
from tools.experiments.nested.candidates import (
    PAPER_LR,
    PAPER_LR_EPOCHS,
    Candidate,
    declared,
    fit_predict,
)
from tools.experiments.nested.gating import CachedDetector, Detector, shared_detector
from tools.experiments.nested.report import central_blocks, wcfl_blocks
from tools.experiments.nested.select import FitPredict, Selection, nested
from tools.experiments.nested.wcfl_nested import WcflFold, run_variants, variants

Log = Callable[[str], None]


@dataclass(frozen=True)
class RunConfig:
    """Everything a nested / frozen run needs besides the flights."""

    seeds: tuple[int, ...] = protocol.SEEDS
    wcfl_seeds: tuple[int, ...] = protocol.WCFL_SEEDS
    select_seed: int = protocol.SELECT_SEED
    outer_k: int = protocol.OUTER_K
    inner_k: int = protocol.INNER_K
    candidates: tuple[str, ...] | None = None  # None: the declared set
    wcfl: bool = True
    detector: bool = True
    drones: int = 5
    nodes: int = 3
    pretrain_rounds: int = 50
    local_epochs: int = 20
    node_rounds: int = 5
    weights: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 5.0)
    lr_epochs: int = PAPER_LR_EPOCHS

    @property
    def reference(self) -> Candidate:
        """The paper's linear regression as reported (``lr_epochs`` < 3000 only in tests)."""
        return replace(PAPER_LR, epochs=self.lr_epochs)

    def wcfl_config(self, seed: int) -> WcflConfig:
        """The WCFL simulation of this run (``--protocol legs``, the MLP the companion ships)."""
        return WcflConfig(
            drones=self.drones,
            nodes=self.nodes,
            pretrain_rounds=self.pretrain_rounds,
            node_rounds=self.node_rounds,
            local_epochs=self.local_epochs,
            kind="mlp",
            seed=seed,
            protocol="legs",
        )


def detector_for(cfg: RunConfig) -> CachedDetector | None:
    """The shared detector (cached per training set), or ``None`` (off / not installed)."""
    if not cfg.detector:
        return None
    inner = shared_detector()
    return CachedDetector(inner) if inner is not None else None


def candidate_set(cfg: RunConfig, detector: Detector | None) -> list[Candidate]:
    """The declared candidates (gated ones only with a detector), optionally restricted."""
    cands = declared(gated=detector is not None)
    if cfg.candidates is not None:
        keep = set(cfg.candidates)
        unknown = keep - {c.name for c in cands}
        if unknown:
            raise ValueError(f"unknown or unavailable candidate(s): {', '.join(sorted(unknown))}")
        cands = [c for c in cands if c.name in keep]
    return cands


def wcfl_names(cfg: RunConfig, detector: Detector | None) -> list[str]:
    """WCFL variants of this run (``--weights`` restricts w; w = 2 always kept)."""
    keep = {f"w{w:g}" for w in (*cfg.weights, 2.0)}
    return [
        n
        for n in variants(gated=detector is not None)
        if not (n[1:].isdigit() and n != "w0" and n not in keep)
    ]


def fit_predict_for(detector: Detector | None) -> FitPredict:
    """:func:`.candidates.fit_predict` with ``detector`` bound (the nested loops' callable)."""

    def call(
        cands: Sequence[Candidate], train: Sequence[Flight], test: Sequence[Flight], seed: int
    ) -> dict[str, Any]:
        return fit_predict(cands, train, test, seed=seed, detector=detector)

    return call


def select_on_all(flights: Sequence[Flight], cfg: RunConfig) -> Selection:
    """What the nested procedure selects when run on all ``flights`` (the shipped config)."""
    from tools.experiments.nested.select import select

    det = detector_for(cfg)
    return select(
        flights,
        candidate_set(cfg, det),
        fit_predict_for(det),
        seed=cfg.select_seed,
        inner_k=cfg.inner_k,
    )


def frozen_blocks(
    train: Sequence[Flight], test: Sequence[Flight], shipped: str, cfg: RunConfig, log: Log
) -> dict[str, Any]:
    """The shipped candidate trained on ``train``, ``test`` scored; no choice made on ``test``
    (WCFL: the companion's w = 2 and the fixed variants, "selected" = w2)."""
    det = detector_for(cfg)
    cands = {c.name: c for c in declared(gated=True)}
    if shipped not in cands:
        raise ValueError(f"shipped candidate {shipped!r} is not a declared candidate")
    if cands[shipped].gated and det is None:
        raise ValueError(f"shipped candidate {shipped!r} needs companion.detect.offline")

    outer = nested(
        [],
        "frozen",
        [cands[shipped]],
        fit_predict_for(det),
        seeds=cfg.seeds,
        splits=[(list(train), list(test))],
        progress=log,
        fixed=shipped,
        reference=cfg.reference,
    )
    out = central_blocks(outer, cfg.seeds)
    if cfg.wcfl:
        names = wcfl_names(cfg, det)
        per_seed = {}
        scored = None
        for seed in cfg.wcfl_seeds:
            per_seed[seed], scored = run_variants(train, test, cfg.wcfl_config(seed), names, det)
        assert scored is not None
        wf = WcflFold(
            "frozen", 1, tuple(sorted(test, key=lambda f: f.name)), "w2", {}, scored, per_seed
        )
        out.update(wcfl_blocks([wf], cfg.wcfl_seeds))
    out["candidates"] = [shipped]
    return out
