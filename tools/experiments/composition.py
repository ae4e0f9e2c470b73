"""Run every composition approach on the same requests and true failures (paper section V).

Writes ``results.json``, ``results.csv`` (one row per request and approach), ``run.json`` (the
configuration and extra comparisons) and the paper's four figures (``successful.png``,
``on_time.png``, ``delivery_time.png``, ``execution_time.png``) into ``--out``.

Requests are split over ``--workers`` processes (``--executor ray``: Ray tasks, see
``docs/fleet.md``); each request's failures are drawn from
``(seed, request_id)`` only, so every result except the measured execution times is identical to
a serial run.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from companion import strict_json
from companion.core.compose import (
    APPROACHES,
    DEFAULT_LOSS_BOUND_S,
    SPEEDS_KMH,
    NoFailurePredictor,
    make_composer,
)
from companion.core.compose.base import Composer, Degradation, Predictor
from companion.core.compose.risk import (
    ForecastSpread,
    RiskComposer,
    ScaledSpread,
    validate_risk_q,
)
from companion.core.energy import DroneProfile, get_profile
from companion.core.envelope import Envelope, phases_within
from companion.core.flight_phases import DEFAULT_PHASES
from companion.core.model import Request
from companion.core.plan_within import composer_within
from companion.core.requests import RequestParams, generate_requests, nominal_delivery_s
from companion.core.sim import (
    DEFAULT_RHO_S,
    FailureModel,
    FailureScenario,
    MissionResult,
    ScenarioPredictor,
    draw_calibrated_scenario,
    draw_scenario,
    run_mission,
)
from companion.core.skyway import SkywayError, SkywayNetwork, network_or_default
from tools._cli import ToolError, request_progress
from tools.executors import (
    ExecutorSpec,
    add_executor_arguments,
    map_ordered,
    parse_executor,
    per_process,
)

HELP = "run all composition approaches on the same requests and failures; write results + figures"

FIGURES = {
    "successful.png": ("successful", "Number of successful requests", "requests"),
    "on_time.png": ("on_time", "Number of on-time requests", "requests"),
    "delivery_time.png": ("mean_delivery_s", "Average delivery time (successful)", "seconds"),
    "execution_time.png": ("mean_exec_ms", "Average execution time per request", "ms (CPU)"),
}


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything a run depends on (except the machine)."""

    n_requests: int = 1700
    seed: int = 1700
    network: str | None = None
    profile: str = "paper"
    approaches: tuple[str, ...] = APPROACHES
    failures: FailureModel = field(default_factory=FailureModel)
    exact_predictions: bool = False
    rho_s: float = DEFAULT_RHO_S
    charger_power_w: float | None = None
    noise: str = "gaussian"
    """``gaussian``: :func:`draw_scenario` (the default); ``calibrated``: the truth drawn around
    the prediction with the interval model (:func:`draw_calibrated_scenario`)."""
    intervals: str | None = None
    """Interval model JSON (default ``companion/data/intervals_default.json``)."""
    risk: tuple[float, ...] = ()
    """Risk levels Q to sweep (each request flown once per Q); empty: point forecasts."""
    spread_scale: float = 1.0
    """Deviations of the calibrated spread scaled by this (noise and quantiles alike)."""
    speeds_kmh: tuple[float, ...] = SPEEDS_KMH
    max_speed_kmh: float | None = None
    """An envelope's top speed (issue 17): the speed set and the profile's base/max capped."""
    loss_bound_s: float = DEFAULT_LOSS_BOUND_S
    """The optimal's loss bound per plan (0: exact; docs/composition.md "Fifth attempt")."""


def _row(r: MissionResult, req: Request) -> dict[str, Any]:
    return {
        "request_id": r.request_id,
        "approach": r.approach,
        "success": r.success,
        "on_time": r.on_time,
        "delivery_s": None if r.delivery_s is None else round(r.delivery_s, 3),
        "exec_ms": r.exec_ms,
        "outcome": r.outcome,
        "reason": r.reason,
        "legs": len(r.legs),
        "stops": r.stops,
        "infeasible_legs": sum(1 for leg in r.legs if not leg.feasible),
        "decisions": " ".join(leg.decision.value for leg in r.legs),
        "route": " ".join(map(str, r.route)),
        "window_start_s": req.window.start_s,
        "window_end_s": req.window.end_s,
    }


class _Worker:
    """Per-process state: network, profile, requests and composers, built once."""

    def __init__(self, cfg: ExperimentConfig) -> None:
        self.cfg = cfg
        self.net: SkywayNetwork = network_or_default(cfg.network)
        self.profile: DroneProfile = get_profile(cfg.profile)
        if cfg.charger_power_w is not None:
            self.profile = replace(self.profile, charger_power_w=cfg.charger_power_w)
        self.requests: list[Request] = generate_requests(
            self.net, self.profile, RequestParams(n_requests=cfg.n_requests, seed=cfg.seed)
        )
        top = None if cfg.max_speed_kmh is None else cfg.max_speed_kmh / 3.6
        env = Envelope(max_speed_m_s=top, source="--max-speed-kmh")
        self.flight = phases_within(DEFAULT_PHASES, env)  # the composers' (composer_within)
        self.composers: dict[str, Composer] = {  # requests' windows stay the profile's own
            a: composer_within(
                a, self.net, self.profile, env, cfg.speeds_kmh, loss_bound_s=cfg.loss_bound_s
            )
            for a in cfg.approaches
        }
        self.model = cfg.failures.exact() if cfg.exact_predictions else cfg.failures
        self.spread: ForecastSpread | None = None
        if cfg.noise == "calibrated" or cfg.risk:
            from companion.predict.intervals import load_intervals

            self.spread = load_intervals(cfg.intervals)
            if cfg.spread_scale != 1.0:
                self.spread = ScaledSpread(self.spread, cfg.spread_scale)

    def scenario(self, req: Request) -> FailureScenario:
        try:
            path = self.net.shortest_path(req.source_node, req.destination_node)
            nominal = nominal_delivery_s(self.net, self.profile, path, req.packages_kg)
        except SkywayError:
            nominal = 0.0
        if self.cfg.noise == "calibrated" and self.spread is not None:
            return draw_calibrated_scenario(self.model, req, nominal, self.cfg.seed, self.spread)
        return draw_scenario(self.model, req, nominal, self.cfg.seed)

    def run_request(self, index: int) -> list[dict[str, Any]]:
        req = self.requests[index]
        scen = self.scenario(req)
        if not self.cfg.risk:
            return self._rows(req, scen, self.composers)
        rows: list[dict[str, Any]] = []
        for q in self.cfg.risk:
            assert self.spread is not None
            wrapped: dict[str, Composer] = {
                n: c if n == "baseline" else RiskComposer(c, q, self.spread)
                for n, c in self.composers.items()
            }
            rows.extend({**r, "risk_q": q} for r in self._rows(req, scen, wrapped))
        return rows

    def _rows(
        self, req: Request, scen: FailureScenario, composers: dict[str, Composer]
    ) -> list[dict[str, Any]]:
        rows = []
        for name, comp in composers.items():
            predictor: Predictor
            true: tuple[Degradation | None, ...]
            if name == "baseline":
                predictor, true = NoFailurePredictor(), (None,) * len(req.packages_kg)
            else:
                predictor, true = ScenarioPredictor(self.profile, scen), scen.true
            res = run_mission(
                comp,
                self.net,
                self.profile,
                req,
                predictor,
                true,
                self.cfg.rho_s,
                clock=time.process_time,
                flight=self.flight,
            )
            rows.append(_row(res, req))
        return rows


def _chunk_rows(cfg: ExperimentConfig, indices: Sequence[int]) -> list[dict[str, Any]]:
    """One work item of the executors: the rows of a chunk of requests (pure in ``cfg``)."""
    w = per_process("composition", cfg, _Worker)
    return [row for i in indices for row in w.run_request(i)]


def _chunks(n: int, size: int) -> Iterator[list[int]]:
    for a in range(0, n, size):
        yield list(range(a, min(n, a + size)))


def run_experiment(
    cfg: ExperimentConfig,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    executor: ExecutorSpec | None = None,
) -> list[dict[str, Any]]:
    """All rows (request-major, approaches in ``cfg.approaches`` order); ``executor`` (default:
    ``workers`` local processes) runs chunks of requests, with the serial run's rows."""
    n = cfg.n_requests
    spec = executor or ExecutorSpec("local", max(1, workers))
    rows: list[dict[str, Any]] = []
    if spec.kind == "local" and spec.workers <= 1:
        w = _Worker(cfg)
        for i in range(n):
            rows.extend(w.run_request(i))
            if progress:
                progress(i + 1, n)
        return rows
    size = max(1, min(25, math.ceil(n / (spec.workers * 8))))

    def chunk_progress(done: int, total: int) -> None:
        if progress:
            progress(min(n, done * size), n)

    chunks = list(_chunks(n, size))
    for chunk_rows in map_ordered(_chunk_rows, cfg, chunks, spec, chunk_progress):
        rows.extend(chunk_rows)
    return rows


def percentile(values: Sequence[float], q: float) -> float:
    if not values:
        return 0.0
    s = sorted(values)
    k = (len(s) - 1) * q / 100.0
    lo, hi = math.floor(k), math.ceil(k)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


def _mean(xs: Sequence[float], digits: int = 3) -> float | None:
    return round(sum(xs) / len(xs), digits) if xs else None


def summarise(
    rows: Sequence[dict[str, Any]], cfg: ExperimentConfig, network: str | None = None
) -> dict[str, Any]:
    """The ``results.json`` document.

    Per approach: ``successful``, ``on_time``, ``mean_delivery_s`` (over successful requests,
    0.0 when none), ``mean_exec_ms``, ``p99_exec_ms`` (the paper's figures, kept as they were),
    and the delivery categories: ``early`` / ``late`` / ``non_simultaneous`` (successful but
    outside the window or not together), ``failed`` (hard failure or no route), ``rejected``
    (no route can carry the payload), ``mean_on_time_delivery_s`` (over on-time requests only),
    ``mean_delivery_held_s`` (over successful requests, an early arrival counted when the window
    opens, which is when the package can be handed over), ``mean_early_by_s`` /
    ``mean_late_by_s`` (how far outside the window). Means are ``null`` when there is nothing
    to average. ``network`` names the network when given.
    """
    out: dict[str, Any] = {"requests": cfg.n_requests, "approaches": {}}
    if network is not None:
        out["network"] = network
    for a in cfg.approaches:
        mine = [r for r in rows if r["approach"] == a]
        ok = [r for r in mine if r["success"]]
        delivered = [r["delivery_s"] for r in ok]
        composed = [r["exec_ms"] for r in mine if r["outcome"] != "rejected"]
        early = [r for r in ok if r["outcome"] == "early"]
        late = [r for r in ok if r["outcome"] == "late"]
        on_time = [r["delivery_s"] for r in mine if r["on_time"]]
        held = [max(r["delivery_s"], r.get("window_start_s", 0.0)) for r in ok]
        out["approaches"][a] = {
            "successful": len(ok),
            "on_time": sum(1 for r in mine if r["on_time"]),
            "mean_delivery_s": round(sum(delivered) / len(delivered), 3) if delivered else 0.0,
            "mean_exec_ms": round(sum(composed) / len(composed), 4) if composed else 0.0,
            "p99_exec_ms": round(percentile(composed, 99.0), 4),
            "early": len(early),
            "late": len(late),
            "non_simultaneous": sum(1 for r in ok if r["outcome"] == "non_simultaneous"),
            "failed": sum(1 for r in mine if not r["success"] and r["outcome"] != "rejected"),
            "rejected": sum(1 for r in mine if r["outcome"] == "rejected"),
            "mean_on_time_delivery_s": _mean(on_time),
            "mean_delivery_held_s": _mean(held),
            "mean_early_by_s": _mean([r["window_start_s"] - r["delivery_s"] for r in early]),
            "mean_late_by_s": _mean([r["delivery_s"] - r["window_end_s"] for r in late]),
        }
    return out


def compare(rows: Sequence[dict[str, Any]], a: str, b: str) -> dict[str, Any]:
    """Per-request delivery of ``a`` against ``b`` where both delivered."""
    da = {r["request_id"]: r["delivery_s"] for r in rows if r["approach"] == a and r["success"]}
    db = {r["request_id"]: r["delivery_s"] for r in rows if r["approach"] == b and r["success"]}
    both = sorted(set(da) & set(db))
    later = [i for i in both if da[i] > db[i] + 0.5]
    risky = {
        r["request_id"] for r in rows if r["approach"] == b and r.get("infeasible_legs", 0) > 0
    }
    return {
        "both_delivered": len(both),
        f"{a}_later_than_{b}_by_more_than_0.5s": len(later),
        f"of_which_{b}_flew_below_the_reserve": sum(1 for i in later if i in risky),
        "worst_excess_s": round(max((da[i] - db[i] for i in both), default=0.0), 3),
        "mean_delivery_s": {
            a: round(sum(da[i] for i in both) / len(both), 3) if both else 0.0,
            b: round(sum(db[i] for i in both) / len(both), 3) if both else 0.0,
        },
        "examples_later": later[:10],
    }


def exec_percentiles(rows: Sequence[dict[str, Any]], approaches: Sequence[str]) -> dict[str, Any]:
    """p50 / p99 CPU composition time per request of each approach."""
    res = {}
    for a in approaches:
        xs = [r["exec_ms"] for r in rows if r["approach"] == a and r["outcome"] != "rejected"]
        res[a] = {"p50_ms": round(percentile(xs, 50), 4), "p99_ms": round(percentile(xs, 99), 4)}
    return res


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """One row per request and approach (and risk level, with a ``risk_q`` column)."""
    cols = [
        "request_id",
        "approach",
        "success",
        "on_time",
        "delivery_s",
        "exec_ms",
        "outcome",
        "reason",
        "legs",
        "stops",
        "infeasible_legs",
        "decisions",
        "route",
        "window_start_s",
        "window_end_s",
    ]
    if rows and "risk_q" in rows[0]:
        cols.append("risk_q")
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r[k] is None else r[k]) for k in cols})


def network_label(path: str | None, net: SkywayNetwork) -> str:
    """How figures name a network: its ``name`` field, else the file stem, else the default."""
    if net.name:
        return net.name
    if path is not None:
        return Path(path).stem
    return f"default Manhattan {len(net.nodes)}"


OUTCOME_BARS = (
    ("on_time", "on time", "#228833"),
    ("early", "early", "#66ccee"),
    ("late", "late", "#ccbb44"),
    ("non_simultaneous", "not together", "#aa3377"),
    ("failed", "failed", "#ee6677"),
    ("rejected", "rejected", "#bbbbbb"),
)


def write_figures(summary: dict[str, Any], out: Path) -> list[Path]:
    """The paper's four bar charts and ``delivery_outcomes.png`` (on time / early / late ...).

    Titles name the network. A mean with nothing to average (no deliveries, every request
    rejected) is not drawn as a 0 bar: the approach's slot says "no deliveries" / "none composed".
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary["approaches"])
    rows = summary["approaches"]
    where = f"{summary['requests']} requests, network {summary.get('network', 'default')}"
    paths = []
    for fname, (key, title, unit) in FIGURES.items():
        fig, ax = plt.subplots(figsize=(7.5, 4.0))
        if key == "mean_delivery_s":
            has = [rows[a]["successful"] > 0 for a in names]
        elif key == "mean_exec_ms":
            has = [rows[a].get("rejected", 0) < summary["requests"] for a in names]
        else:
            has = [True] * len(names)
        xs = [i for i, h in enumerate(has) if h]
        vals = [float(rows[names[i]][key]) for i in xs]
        fmt = "%.4g" if key == "mean_exec_ms" else "%.0f"
        if key == "mean_delivery_s":
            bars = ax.bar([i - 0.2 for i in xs], vals, 0.4, color="#4477aa", label="successful")
            ax.bar_label(bars, fmt=fmt, fontsize=7)
            ot = [(i, rows[names[i]].get("mean_on_time_delivery_s")) for i in xs]
            shown = [(i, float(v)) for i, v in ot if v is not None]
            b2 = ax.bar(
                [i + 0.2 for i, _ in shown],
                [v for _, v in shown],
                0.4,
                color="#228833",
                label="on time only",
            )
            ax.bar_label(b2, fmt=fmt, fontsize=7)
            if xs:
                ax.legend(fontsize=8, loc="lower right")
        else:
            bars = ax.bar(xs, vals, color="#4477aa")
            ax.bar_label(bars, fmt=fmt, fontsize=8)
        top = max(vals, default=1.0) or 1.0
        if not xs:
            rejected = min(rows[a].get("rejected", 0) for a in names)
            ax.text(
                0.5,
                0.5,
                f"no deliveries by any approach ({rejected} of {summary['requests']} requests "
                "rejected by every approach)",
                ha="center",
                va="center",
                transform=ax.transAxes,
                fontsize=9,
            )
            ax.set_yticks([])
        for i, h in enumerate(has):
            if xs and not h:
                note = "no deliveries" if key == "mean_delivery_s" else "none composed"
                ax.text(i, top * 0.05, note, ha="center", va="bottom", rotation=90, fontsize=8)
        ax.set_xticks(range(len(names)), names)
        ax.set_xlim(-0.6, len(names) - 0.4)
        ax.set_title(f"{title}\n({where})", fontsize=10)
        ax.set_ylabel(unit)
        if key == "mean_exec_ms" and vals and min(vals) > 0:
            ax.set_yscale("log")
            ax.set_ylim(min(vals) / 2.0, top * 2.5)
        else:
            ax.set_ylim(0, top * 1.12)
        ax.tick_params(axis="x", rotation=20)
        fig.tight_layout()
        p = out / fname
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    paths.append(_outcome_figure(summary, where, out, plt))
    return paths


def _outcome_figure(summary: dict[str, Any], where: str, out: Path, plt: Any) -> Path:
    names = list(summary["approaches"])
    rows = summary["approaches"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    bottom = [0.0] * len(names)
    for key, label, colour in OUTCOME_BARS:
        vals = [float(rows[a].get(key, 0)) for a in names]
        ax.bar(range(len(names)), vals, bottom=bottom, color=colour, label=label)
        bottom = [b + v for b, v in zip(bottom, vals, strict=True)]
    for i, a in enumerate(names):
        ax.text(i, bottom[i], f"{rows[a]['on_time']}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(names)), names)
    ax.set_ylim(0, max(bottom, default=1.0) * 1.12 or 1.0)
    ax.set_ylabel("requests")
    ax.set_title(f"Delivery against the window (label: on time)\n({where})", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.tick_params(axis="x", rotation=20)
    fig.tight_layout()
    p = out / "delivery_outcomes.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line flags."""
    fm = FailureModel()
    parser.add_argument("--requests", type=int, default=1700, help="number of requests (1700)")
    parser.add_argument("--seed", type=int, default=1700, help="seed of requests and failures")
    parser.add_argument("--network", help="skyway network file (default: the embedded 208 nodes)")
    parser.add_argument("--out", default="results/composition", help="output folder")
    parser.add_argument(
        "--workers", type=int, default=min(2, os.cpu_count() or 1), help="processes (2)"
    )
    add_executor_arguments(parser, workers=False)
    parser.add_argument("--profile", default="paper", help="drone profile (paper, phantom3)")
    parser.add_argument(
        "--approaches", default=",".join(APPROACHES), help="comma-separated approaches"
    )
    parser.add_argument(
        "--exact-predictions",
        action="store_true",
        help="predict the true failures perfectly (no noise, misses, false alarms)",
    )
    parser.add_argument(
        "--charger-w", type=float, help="pad charger power in W (default: the profile's)"
    )
    parser.add_argument(
        "--speeds-kmh", help="comma-separated composer speed set, km/h (default 70,75,...,120)"
    )
    parser.add_argument(
        "--max-speed-kmh",
        type=float,
        help="an envelope's top speed, km/h: caps the speed set and base speed (phantom3 57.6)",
    )
    add_loss_bound_argument(parser)
    parser.add_argument("--failure-prob", type=float, default=fm.failure_prob)
    parser.add_argument("--miss-prob", type=float, default=fm.miss_prob)
    parser.add_argument("--false-alarm-prob", type=float, default=fm.false_alarm_prob)
    parser.add_argument("--onset-noise-s", type=float, default=fm.onset_noise_s)
    parser.add_argument("--multiplier-noise", type=float, default=fm.multiplier_noise)
    parser.add_argument(
        "--noise",
        choices=("gaussian", "calibrated"),
        default="gaussian",
        help="prediction noise: gaussian (the --onset-noise-s / --multiplier-noise model, "
        "default) or calibrated (truth drawn around the prediction with the interval model)",
    )
    parser.add_argument(
        "--intervals", help="interval model JSON (default companion/data/intervals_default.json)"
    )
    parser.add_argument(
        "--spread-scale",
        type=float,
        default=1.0,
        help="scale the calibrated spread's deviations (noise and --risk quantiles; 1)",
    )
    parser.add_argument(
        "--risk",
        help="plan against the Q-quantile of each forecast; comma-separated sweep, e.g. "
        "0.5,0.3,0.1 (default: the point forecast)",
    )


def config_from_args(args: argparse.Namespace) -> ExperimentConfig:
    """Validate flags into a config; :class:`ToolError` names the bad one."""
    if args.requests < 1:
        raise ToolError(f"--requests must be >= 1, got {args.requests}")
    if args.workers < 1:
        raise ToolError(f"--workers must be >= 1, got {args.workers}")
    approaches = tuple(a.strip() for a in args.approaches.split(",") if a.strip())
    if not approaches:
        raise ToolError("--approaches is empty")
    for a in approaches:
        try:
            make_composer(a, network_or_default(None), get_profile("paper"))
        except ValueError as exc:
            raise ToolError(str(exc)) from None
    try:
        get_profile(args.profile)
        failures = FailureModel(
            failure_prob=args.failure_prob,
            miss_prob=args.miss_prob,
            false_alarm_prob=args.false_alarm_prob,
            onset_noise_s=args.onset_noise_s,
            multiplier_noise=args.multiplier_noise,
        )
    except (KeyError, ValueError) as exc:
        raise ToolError(str(exc.args[0] if exc.args else exc)) from None
    if args.charger_w is not None and not args.charger_w > 0.0:
        raise ToolError(f"--charger-w must be > 0, got {args.charger_w}")
    if args.network is not None:
        network_or_default(args.network)  # fail fast with a one-line error
    risk = parse_risk(args.risk)
    if not (math.isfinite(args.spread_scale) and args.spread_scale >= 0.0):
        raise ToolError(f"--spread-scale must be a finite number >= 0, got {args.spread_scale}")
    if args.noise == "calibrated" and args.exact_predictions:
        raise ToolError("--noise calibrated and --exact-predictions contradict each other")
    if args.noise == "calibrated" or risk or args.intervals:
        from companion.predict.intervals import IntervalError, load_intervals

        try:
            load_intervals(args.intervals)
        except IntervalError as exc:
            raise ToolError(str(exc)) from None
    speeds = SPEEDS_KMH
    if args.speeds_kmh is not None:
        try:
            speeds = tuple(sorted(float(v) for v in args.speeds_kmh.split(",") if v.strip()))
        except ValueError:
            raise ToolError(f"--speeds-kmh: not numbers: {args.speeds_kmh!r}") from None
        if not speeds or not all(math.isfinite(v) and v > 0.0 for v in speeds):
            raise ToolError(f"--speeds-kmh must be positive numbers, got {args.speeds_kmh!r}")
    check_loss_bound(args.loss_bound_s)
    top = args.max_speed_kmh
    if top is not None and not (math.isfinite(top) and top > 0.0):
        raise ToolError(f"--max-speed-kmh must be > 0, got {top}")
    return ExperimentConfig(
        n_requests=args.requests,
        seed=args.seed,
        network=args.network,
        profile=args.profile,
        approaches=approaches,
        failures=failures,
        exact_predictions=args.exact_predictions,
        charger_power_w=args.charger_w,
        noise=args.noise,
        intervals=args.intervals,
        risk=risk,
        spread_scale=args.spread_scale,
        speeds_kmh=speeds,
        max_speed_kmh=top,
        loss_bound_s=args.loss_bound_s,
    )


def add_loss_bound_argument(parser: argparse.ArgumentParser) -> None:
    """``--loss-bound-s`` (the optimal's; also the composer bench's)."""
    parser.add_argument(
        "--loss-bound-s",
        type=float,
        default=DEFAULT_LOSS_BOUND_S,
        help="the optimal's plans may deliver up to this many seconds later than the optimum "
        f"(a proven bound per plan; {DEFAULT_LOSS_BOUND_S:g}: exact)",
    )


def check_loss_bound(value: float) -> None:
    """:class:`ToolError` unless ``value`` is a finite number >= 0."""
    if not (math.isfinite(value) and value >= 0.0):
        raise ToolError(f"--loss-bound-s must be a finite number >= 0, got {value}")


def parse_risk(text: str | None) -> tuple[float, ...]:
    """``--risk`` as a tuple of distinct levels in (0, 1), in the given order."""
    if text is None:
        return ()
    out: list[float] = []
    for part in text.split(","):
        if not part.strip():
            continue
        try:
            q = validate_risk_q(float(part))
        except ValueError as exc:
            raise ToolError(f"--risk: {exc} ({part.strip()!r})") from None
        if q not in out:
            out.append(q)
    if not out:
        raise ToolError("--risk is empty")
    return tuple(out)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``python -m tools.experiments composition``."""
    cfg = config_from_args(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    spec = parse_executor(args.executor, args.workers, args.address)
    all_rows = run_experiment(cfg, args.workers, request_progress("composition"), spec)
    wall = time.monotonic() - start
    label = network_label(cfg.network, network_or_default(cfg.network))
    rows = [r for r in all_rows if r.get("risk_q") == cfg.risk[0]] if cfg.risk else all_rows
    summary = summarise(rows, cfg, label)
    if cfg.risk:
        from tools.experiments.composition_risk import print_sweep, risk_sweep, sweep_figure

        summary["noise"] = cfg.noise
        summary["risk_sweep"] = risk_sweep(all_rows, cfg)
        sweep_figure(summary, out / "risk_sweep.png")
    (out / "results.json").write_text(strict_json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    write_csv(all_rows, out / "results.csv")
    extra: dict[str, Any] = {
        "config": {
            **asdict(cfg),
            "approaches": list(cfg.approaches),
            "workers": args.workers,
            "executor": args.executor,
        },
        "wall_s": round(wall, 1),
        "exec_percentiles": exec_percentiles(rows, cfg.approaches),
        "outcomes": {
            a: _count(r["outcome"] for r in rows if r["approach"] == a) for a in cfg.approaches
        },
    }
    if "optimal" in cfg.approaches and "exhaustive" in cfg.approaches:
        extra["optimal_vs_exhaustive"] = compare(rows, "optimal", "exhaustive")
    (out / "run.json").write_text(strict_json.dumps(extra, indent=1) + "\n", encoding="utf-8")
    write_figures(summary, out)
    _print_table(summary, extra["exec_percentiles"])
    if cfg.risk:
        print_sweep(summary)
    logging.getLogger("tools.experiments").info(
        "wrote %s/results.json, results.csv, run.json and 5 figures in %.0f s", out, wall
    )
    return 0


def _count(xs: Iterator[str]) -> dict[str, int]:
    c: dict[str, int] = {}
    for x in xs:
        c[x] = c.get(x, 0) + 1
    return dict(sorted(c.items()))


def _print_table(summary: dict[str, Any], pct: dict[str, Any]) -> None:
    print(f"network {summary.get('network', 'default')}, {summary['requests']} requests")
    print(
        f"{'approach':<11} {'successful':>10} {'on_time':>8} {'early':>6} {'late':>5} "
        f"{'delivery_s':>11} {'on_time_s':>10} {'mean_ms':>9} {'p50_ms':>9} {'p99_ms':>9}"
    )
    for a, s in summary["approaches"].items():
        delivery = f"{s['mean_delivery_s']:.1f}" if s["successful"] else "-"
        on_time_s = s.get("mean_on_time_delivery_s")
        print(
            f"{a:<11} {s['successful']:>10} {s['on_time']:>8} {s.get('early', 0):>6} "
            f"{s.get('late', 0):>5} {delivery:>11} "
            f"{'-' if on_time_s is None else f'{on_time_s:.1f}':>10} "
            f"{s['mean_exec_ms']:>9.3f} {pct[a]['p50_ms']:>9.3f} {s['p99_exec_ms']:>9.3f}"
        )
