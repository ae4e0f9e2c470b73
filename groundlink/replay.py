"""``groundlink replay``: feed a recorded tlog through the fleet reducer, paced, and report on it.

:class:`ReplaySession` is the pure core (frames in; samples, predictions and the report out).
:func:`replay` is the asyncio edge: pacing at ``rate`` x real time (``None`` = as fast as
possible), optional forwarding of every frame to a ``udpout:``/``tcp:`` link, and a display
callback once per wall-clock second.

Pacing follows the tlog timestamps; a timestamp earlier than the previous one (non-monotonic log)
is replayed immediately, and a forward jump longer than :data:`MAX_GAP_S` is shortened to it so a
corrupted timestamp cannot stall a replay.
"""

from __future__ import annotations

import asyncio
import json
import math
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from companion.mavlink.dialect import MESSAGE_IDS
from groundlink.fleet import FleetConfig, FleetReducer, FleetState
from groundlink.link import Endpoint, Link, open_link
from groundlink.predict import FlightPredictor, PredictionPoint
from groundlink.tlog import Frame, TlogCounts, iter_tlog_stream

MAX_GAP_S: Final = 5.0
SAMPLE_PERIOD_S: Final = 1.0
BATTERY_MSGIDS: Final = frozenset({MESSAGE_IDS["SYS_STATUS"], MESSAGE_IDS["BATTERY_STATUS"]})
OOD_WARN_SHARE: Final = 0.1
"""A system gets the out-of-domain warning when at least this share of its predictions is
outside the model's domain."""
PROGRESS_EVERY_FRAMES: Final = 1024

TlogSource = bytes | Iterable[bytes]
"""A whole tlog in memory, or its bytes in chunks (:class:`groundlink.tlog_file.TlogFile`)."""


@dataclass(frozen=True)
class Sample:
    """One vehicle's values at one second of the log (for the plot and the report)."""

    sysid: int
    t_s: float
    battery_pct: float | None
    battery_v: float | None
    groundspeed_m_s: float | None
    airspeed_m_s: float | None
    altitude_m: float | None


@dataclass(frozen=True)
class BatteryPoint:
    """One vehicle's battery after one SYS_STATUS / BATTERY_STATUS message (the one series the
    report's start/end/minimum and the plot both read)."""

    sysid: int
    t_s: float
    battery_pct: float | None
    battery_v: float | None


class ReplaySession:
    """Pure replay core: frames in, fleet state, samples and report out.

    Parameters
    ----------
    config
        Fleet alert thresholds.
    predictor
        Optional ``--predict`` model.
    """

    def __init__(
        self, config: FleetConfig | None = None, predictor: FlightPredictor | None = None
    ) -> None:
        self.reducer = FleetReducer(config)
        self.predictor = predictor
        self.counts = TlogCounts()
        self.samples: list[Sample] = []
        self.battery: list[BatteryPoint] = []
        self.predictions: list[PredictionPoint] = []
        self.origin_s: float | None = None
        self.timeline_s = 0.0
        """Monotonic log time since the first frame (backward steps count 0, long gaps capped)."""
        self._prev_s: float | None = None
        self._next_sample_s = 0.0

    def frames(self, source: TlogSource) -> Iterator[Frame]:
        """Iterate the valid frames of ``source`` (counted in :attr:`counts`), streaming."""
        chunks: Iterable[bytes] = (source,) if isinstance(source, bytes) else source
        return iter_tlog_stream(chunks, self.counts)

    def step(self, frame: Frame) -> float:
        """Fold one frame; return the monotonic log time (s) it should be played at."""
        now_s = frame.timestamp_us * 1e-6
        prev = self._prev_s
        if prev is None:
            self.origin_s = now_s
        else:
            gap = now_s - prev
            if gap > 0:
                self.timeline_s += gap if gap < MAX_GAP_S else MAX_GAP_S
        self._prev_s = now_s
        self.reducer.apply(frame, now_s)
        if frame.msgid in BATTERY_MSGIDS:
            self._battery(frame.sysid)
        if self.predictor is not None:
            points = self.predictor.feed(frame, now_s)
            if points:
                self.predictions.extend(points)
        if self.timeline_s >= self._next_sample_s:
            self._sample(now_s)
            self._next_sample_s += SAMPLE_PERIOD_S * (
                1 + int((self.timeline_s - self._next_sample_s) // SAMPLE_PERIOD_S)
            )
        return self.timeline_s

    def finish(self) -> None:
        """End of the log: last sample, last predictions."""
        if self._prev_s is not None:
            self._sample(self._prev_s)
        if self.predictor is not None:
            self.predictions.extend(self.predictor.finish())

    def _battery(self, sysid: int) -> None:
        known = self.reducer.battery_of(sysid)
        if known is None:
            return
        pct, volts = known
        if pct is None and volts is None:
            return
        self.battery.append(BatteryPoint(sysid, round(self.timeline_s, 3), pct, volts))

    def battery_summary(self, sysid: int) -> dict[str, float | None]:
        """Start, end and minimum battery % and V of ``sysid`` from :attr:`battery`."""
        rows = [b for b in self.battery if b.sysid == sysid]
        pct = [b.battery_pct for b in rows if b.battery_pct is not None]
        volts = [b.battery_v for b in rows if b.battery_v is not None]
        return {
            "start_pct": pct[0] if pct else None,
            "end_pct": pct[-1] if pct else None,
            "min_pct": min(pct) if pct else None,
            "start_v": volts[0] if volts else None,
            "end_v": volts[-1] if volts else None,
            "min_v": min(volts) if volts else None,
        }

    def domain_summary(self) -> dict[int, dict[str, Any]]:
        """Per system: how far its telemetry was from the predictor's training data."""
        out: dict[int, dict[str, Any]] = {}
        for sid in sorted({p.sysid for p in self.predictions}):
            rows = [p for p in self.predictions if p.sysid == sid and p.in_domain is not None]
            if not rows:
                continue
            zs = sorted(p.ood_z for p in rows if p.ood_z is not None)
            outside = [p for p in rows if not p.in_domain]
            finite = [z for z in zs if math.isfinite(z)]
            out[sid] = {
                "predictions": len(rows),
                "out_of_domain": len(outside),
                "out_of_domain_pct": round(100.0 * len(outside) / len(rows), 1),
                "ood_z_median": _round_z(finite[len(finite) // 2]) if finite else None,
                "ood_z_max": _round_z(zs[-1]) if zs else None,
                "in_domain": len(outside) < OOD_WARN_SHARE * len(rows),
                "reason": _commonest_reason(outside),
            }
        return out

    def domain_warnings(self, warn_z: float) -> list[str]:
        """One line per system whose telemetry is outside the predictor's training data."""
        lines = []
        for sid, d in self.domain_summary().items():
            if d["in_domain"]:
                continue
            med = d["ood_z_median"]
            dist = f"median distance {med:.1f} z" if med is not None else "no feature measured"
            lines.append(
                f"system {sid}: telemetry outside the predictor's training data in "
                f"{d['out_of_domain']} of {d['predictions']} predictions ({d['reason']}; "
                f"{dist}, threshold {warn_z:g} z): its predictions are unreliable"
            )
        return lines

    def _sample(self, now_s: float) -> None:
        t = round(self.timeline_s, 3)
        for s in self.state(now_s).systems:
            if s.is_gcs:
                continue
            self.samples.append(
                Sample(
                    s.sysid,
                    t,
                    s.battery_pct,
                    s.battery_v,
                    s.groundspeed_m_s,
                    s.airspeed_m_s,
                    s.altitude_m,
                )
            )

    def state(self, now_s: float | None = None) -> FleetState:
        """The fleet at ``now_s`` (default: the last frame's time)."""
        t = now_s if now_s is not None else (self._prev_s or 0.0)
        return self.reducer.snapshot(t)

    def report(self, *, source: str = "", wall_s: float | None = None) -> dict[str, Any]:
        """The report JSON (``duration_s``, ``messages``, ``systems``, ``predictions``...)."""
        summary = self.counts.frozen()
        state = self.state()
        systems: dict[str, Any] = {}
        for s in state.systems:
            systems[str(s.sysid)] = {
                "type": s.vehicle_type,
                "autopilot": s.autopilot,
                "is_gcs": s.is_gcs,
                "modes_seen": list(s.modes_seen),
                "messages": s.messages,
                "link_loss_pct": round(s.link_loss_pct, 3),
                "battery": self.battery_summary(s.sysid),
            }
        out: dict[str, Any] = {
            "source": source,
            "duration_s": round(summary.duration_s, 6),
            "messages": {
                "total": summary.total,
                "by_type": dict(summary.by_type),
                "bad_bytes": summary.bad_bytes,
                "bad_chunks": summary.bad_chunks,
                "truncated_bytes": summary.truncated_bytes,
                "timestamp_backsteps": summary.timestamp_backsteps,
                "mavlink1": summary.v1_frames,
                "mavlink2": summary.v2_frames,
            },
            "systems": systems,
            "alerts_at_end": [
                {"sysid": a.sysid, "kind": a.kind, "detail": a.detail} for a in state.alerts
            ],
        }
        if wall_s is not None:
            out["replay"] = {
                "wall_s": round(wall_s, 6),
                "messages_per_s": round(summary.total / wall_s, 1) if wall_s > 0 else None,
            }
        if self.predictor is not None:
            out["predictions"] = [
                {
                    "sysid": p.sysid,
                    "t_s": p.t_s,
                    "ttf_s": p.ttf_s,
                    "uptime_s": p.uptime_s,
                    "ood_z": _round_z(p.ood_z),
                    "in_domain": p.in_domain,
                }
                for p in self.predictions
            ]
            out["prediction_domain"] = {str(k): v for k, v in self.domain_summary().items()}
        return out


def _round_z(z: float | None) -> float | None:
    """A distance for JSON: 3 decimals, ``None`` for unknown or infinite."""
    return round(z, 3) if z is not None and math.isfinite(z) else None


def _commonest_reason(points: list[PredictionPoint]) -> str:
    counts: dict[str, int] = {}
    for p in points:
        counts[p.reason] = counts.get(p.reason, 0) + 1
    return max(counts, key=lambda r: counts[r]) if counts else ""


def run_max(session: ReplaySession, data: TlogSource) -> int:
    """Replay ``data`` (bytes or chunks) as fast as possible: the hot path the benchmark
    measures."""
    step = session.step
    n = 0
    for frame in session.frames(data):
        step(frame)
        n += 1
    session.finish()
    return n


async def replay(
    session: ReplaySession,
    data: TlogSource,
    *,
    rate: float | None,
    forward: Endpoint | None = None,
    display: Callable[[FleetState], None] | None = None,
    display_period_s: float = 1.0,
    clock: Callable[[], float] = time.monotonic,
    progress: Callable[[int], None] | None = None,
) -> float:
    """Replay ``data`` (bytes or chunks) at ``rate`` x real time (``None`` = max), forwarding
    and displaying.

    ``progress(bytes_done)`` is called every :data:`PROGRESS_EVERY_FRAMES` frames (every frame
    when paced) with the file bytes read so far (``session.counts.bytes_read``: garbage skipped
    counts as read) and once at the end with all of them. Returns the wall-clock seconds taken.
    """
    link: Link | None = await open_link(forward) if forward is not None else None
    start = clock()
    next_display = start + display_period_s
    counts = session.counts
    shown = [0]

    def report_progress(n: int) -> None:
        if progress is not None and n > shown[0]:
            shown[0] = n
            progress(n)

    def reading(chunks: Iterable[bytes]) -> Iterator[bytes]:
        """Report progress as chunks are read too (a garbage file yields no frame to report)."""
        done = 0
        for chunk in chunks:
            report_progress(done)
            done += len(chunk)
            yield chunk

    source = data if isinstance(data, bytes) or progress is None else reading(data)
    try:
        for i, frame in enumerate(session.frames(source)):
            t_log = session.step(frame)
            if progress is not None and (rate is not None or i % PROGRESS_EVERY_FRAMES == 0):
                report_progress(counts.bytes_read)  # paced: every frame
            if rate is not None:
                delay = start + t_log / rate - clock()
                if delay > 0:
                    await asyncio.sleep(delay)
            elif i % 512 == 0:
                await asyncio.sleep(0)
            if link is not None:
                link.send(frame.raw)
                if i % 256 == 0:
                    await link.drain()
            if display is not None and clock() >= next_display:
                next_display += display_period_s
                display(session.state())
        session.finish()
        report_progress(counts.bytes_read)
        if link is not None:
            await link.drain()
            await asyncio.sleep(0)
    finally:
        if link is not None:
            await link.close()
    if display is not None:
        display(session.state())
    return clock() - start


def write_report(report: dict[str, Any], path: Path) -> None:
    """Write the report JSON."""
    path.write_text(json.dumps(report, indent=2, sort_keys=False) + "\n", encoding="utf-8")


def _legend(ax: Any, loc: str) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc=loc, fontsize=7)


def _nan(v: float | None) -> float:
    return v if v is not None else float("nan")


def _no_data(ax: Any, text: str) -> None:
    """Say so on an axis that has nothing to draw (instead of an empty, scaled axis)."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")
    ax.set_yticks([])


def _ood_runs(points: list[PredictionPoint]) -> list[tuple[float, float]]:
    """(start, end) log times of consecutive out-of-domain predictions."""
    runs: list[tuple[float, float]] = []
    for p in points:
        if p.in_domain is not False:
            continue
        if runs and p.t_s - runs[-1][1] <= 1.5 * SAMPLE_PERIOD_S:
            runs[-1] = (runs[-1][0], p.t_s)
        else:
            runs.append((p.t_s, p.t_s))
    return runs


def plot_title(session: ReplaySession, name: str) -> str:
    """``name``, its vehicles and log length (the figure's title)."""
    state = session.state()
    vehicles = ", ".join(
        f"sys {s.sysid} {s.vehicle_type or '?'} ({s.autopilot or '?'})"
        for s in state.systems
        if not s.is_gcs
    )
    head = name or "replay"
    return f"{head}: {vehicles or 'no vehicle'}, {session.counts.frozen().duration_s:.0f} s of log"


def write_plot(session: ReplaySession, path: Path, title: str = "") -> None:
    """Battery, speed and (with predictions) time to failure against log time, as a PNG.

    The battery panel draws :attr:`ReplaySession.battery` (every battery message: the series the
    report's start/end/minimum come from); a panel with nothing to draw says so; predictions
    outside the model's domain are drawn grey over a hatched band. ``title`` (e.g. the file name)
    heads the figure with the vehicles and the log length.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_axes = 3 if session.predictor is not None else 2
    fig, axes = plt.subplots(n_axes, 1, sharex=True, figsize=(9, 2.6 * n_axes))
    ax_bat, ax_spd = axes[0], axes[1]
    sysids = sorted({s.sysid for s in session.samples} | {b.sysid for b in session.battery})
    has_pct = any(b.battery_pct is not None for b in session.battery)
    has_v = any(b.battery_v is not None for b in session.battery)
    ax_v = ax_bat.twinx() if has_pct and has_v else ax_bat
    for sid in sysids:
        bat = [b for b in session.battery if b.sysid == sid]
        t_b = [b.t_s for b in bat]
        if has_pct:
            ax_bat.plot(t_b, [_nan(b.battery_pct) for b in bat], label=f"sys {sid} %")
        if has_v:
            volts = [_nan(b.battery_v) for b in bat]
            style = "--" if has_pct else "-"
            (vline,) = ax_v.plot(t_b, volts, linestyle=style, linewidth=1.0, label=f"sys {sid} V")
            low = min(
                (b for b in bat if b.battery_v is not None),
                key=lambda b: b.battery_v or 0.0,
                default=None,
            )
            if low is not None and low.battery_v is not None:  # the report's min_v
                ax_v.plot([low.t_s], [low.battery_v], "v", color=vline.get_color(), markersize=4)
                ax_v.annotate(
                    f"min {low.battery_v:.4g} V",
                    (low.t_s, low.battery_v),
                    textcoords="offset points",
                    xytext=(6, 0),
                    fontsize=7,
                    va="center",
                )
        rows = [s for s in session.samples if s.sysid == sid]
        t = [s.t_s for s in rows]
        if any(s.groundspeed_m_s is not None for s in rows):
            gs = [_nan(s.groundspeed_m_s) for s in rows]
            ax_spd.plot(t, gs, label=f"sys {sid} groundspeed")
        if any(s.airspeed_m_s is not None for s in rows):
            aspd = [_nan(s.airspeed_m_s) for s in rows]
            ax_spd.plot(t, aspd, linestyle=":", label=f"sys {sid} airspeed")
    if has_pct:
        ax_bat.set_ylabel("battery %")
        if has_v:
            ax_v.set_ylabel("battery V")
            _legend(ax_v, "upper right")
    elif has_v:
        ax_bat.set_ylabel("battery V")
        ax_bat.set_title("battery voltage (no battery % reported)", fontsize=8)
    else:
        _no_data(ax_bat, "no battery data in this log (no SYS_STATUS / BATTERY_STATUS values)")
        ax_bat.set_ylabel("battery")
    _legend(ax_bat, "upper left")
    ax_spd.set_ylabel("speed m/s")
    if not ax_spd.get_legend_handles_labels()[0]:
        _no_data(ax_spd, "no speed reported (no VFR_HUD)")
    _legend(ax_spd, "upper right")
    if session.predictor is not None:
        _plot_predictions(session, axes[2])
    axes[-1].set_xlabel("log time (s)")
    fig.suptitle(plot_title(session, title), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot_predictions(session: ReplaySession, ax: Any) -> None:
    ax.set_ylabel("predicted s")
    if not session.predictions:
        _no_data(ax, "no predictions")
        return
    any_ood = False
    for sid in sorted({p.sysid for p in session.predictions}):
        rows = [p for p in session.predictions if p.sysid == sid]
        t = [p.t_s for p in rows]
        ttf = [p.ttf_s for p in rows]
        up = [p.uptime_s for p in rows]
        inside = [p.in_domain is not False for p in rows]
        (line,) = ax.plot(
            t,
            [v if ok else float("nan") for v, ok in zip(ttf, inside, strict=True)],
            label=f"sys {sid} TTF",
        )
        ax.plot(
            t,
            [v if ok else float("nan") for v, ok in zip(up, inside, strict=True)],
            linestyle="--",
            color=line.get_color(),
            label=f"sys {sid} uptime",
        )
        if not all(inside):
            any_ood = True
            ax.plot(
                t,
                [v if not ok else float("nan") for v, ok in zip(ttf, inside, strict=True)],
                color="0.6",
            )
            ax.plot(
                t,
                [v if not ok else float("nan") for v, ok in zip(up, inside, strict=True)],
                color="0.6",
                linestyle="--",
            )
        for a, b in _ood_runs(rows):
            ax.axvspan(a - 0.5, b + 0.5, facecolor="0.92", edgecolor="0.7", hatch="//", linewidth=0)
    if any_ood:
        from matplotlib.patches import Patch

        handles, labels = ax.get_legend_handles_labels()
        handles.append(Patch(facecolor="0.92", edgecolor="0.7", hatch="//"))
        labels.append("outside the model's training data (drawn grey: unreliable)")
        ax.legend(handles, labels, loc="best", fontsize=7)
    else:
        _legend(ax, "upper right")
