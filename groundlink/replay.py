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
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from groundlink.fleet import FleetConfig, FleetReducer, FleetState
from groundlink.link import Endpoint, Link, open_link
from groundlink.predict import FlightPredictor, PredictionPoint
from groundlink.tlog import Frame, TlogCounts, iter_tlog

MAX_GAP_S: Final = 5.0
SAMPLE_PERIOD_S: Final = 1.0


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
        self.predictions: list[PredictionPoint] = []
        self.origin_s: float | None = None
        self.timeline_s = 0.0
        """Monotonic log time since the first frame (backward steps count 0, long gaps capped)."""
        self._prev_s: float | None = None
        self._next_sample_s = 0.0

    def frames(self, data: bytes) -> Any:
        """Iterate the valid frames of ``data`` (counted in :attr:`counts`)."""
        return iter_tlog(data, self.counts)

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
                "battery": {
                    "start_pct": s.battery_start_pct,
                    "end_pct": s.battery_pct,
                    "min_pct": s.battery_min_pct,
                    "start_v": s.battery_start_v,
                    "end_v": s.battery_v,
                    "min_v": s.battery_min_v,
                },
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
                {"sysid": p.sysid, "t_s": p.t_s, "ttf_s": p.ttf_s, "uptime_s": p.uptime_s}
                for p in self.predictions
            ]
        return out


def run_max(session: ReplaySession, data: bytes) -> int:
    """Replay ``data`` as fast as possible (no I/O): the hot path the benchmark measures."""
    step = session.step
    n = 0
    for frame in session.frames(data):
        step(frame)
        n += 1
    session.finish()
    return n


async def replay(
    session: ReplaySession,
    data: bytes,
    *,
    rate: float | None,
    forward: Endpoint | None = None,
    display: Callable[[FleetState], None] | None = None,
    display_period_s: float = 1.0,
    clock: Callable[[], float] = time.monotonic,
) -> float:
    """Replay ``data`` at ``rate`` x real time (``None`` = max), forwarding and displaying.

    Returns the wall-clock seconds taken.
    """
    link: Link | None = await open_link(forward) if forward is not None else None
    start = clock()
    next_display = start + display_period_s
    try:
        for i, frame in enumerate(session.frames(data)):
            t_log = session.step(frame)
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


def write_plot(session: ReplaySession, path: Path, title: str = "") -> None:
    """Battery, speed and (with predictions) time to failure against log time, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_axes = 3 if session.predictor is not None else 2
    fig, axes = plt.subplots(n_axes, 1, sharex=True, figsize=(9, 2.6 * n_axes))
    sysids = sorted({s.sysid for s in session.samples})
    ax_bat, ax_spd = axes[0], axes[1]
    ax_v = ax_bat.twinx()
    for sid in sysids:
        rows = [s for s in session.samples if s.sysid == sid]
        t = [s.t_s for s in rows]
        pct = [s.battery_pct if s.battery_pct is not None else float("nan") for s in rows]
        volts = [s.battery_v if s.battery_v is not None else float("nan") for s in rows]
        gs = [s.groundspeed_m_s if s.groundspeed_m_s is not None else float("nan") for s in rows]
        aspd = [s.airspeed_m_s if s.airspeed_m_s is not None else float("nan") for s in rows]
        ax_bat.plot(t, pct, label=f"sys {sid} %")
        ax_v.plot(t, volts, linestyle="--", label=f"sys {sid} V")
        ax_spd.plot(t, gs, label=f"sys {sid} groundspeed")
        ax_spd.plot(t, aspd, linestyle=":", label=f"sys {sid} airspeed")
    if not any(s.battery_pct is not None for s in session.samples):
        ax_bat.text(0.5, 0.5, "no battery % reported", transform=ax_bat.transAxes, ha="center")
    if session.predictor is not None and not session.predictions:
        axes[2].text(0.5, 0.5, "no predictions", transform=axes[2].transAxes, ha="center")
    ax_bat.set_ylabel("battery %")
    ax_v.set_ylabel("battery V")
    ax_spd.set_ylabel("speed m/s")
    _legend(ax_bat, "upper left")
    _legend(ax_v, "upper right")
    _legend(ax_spd, "upper right")
    if session.predictor is not None:
        ax_p = axes[2]
        for sid in sorted({p.sysid for p in session.predictions}):
            rows_p = [p for p in session.predictions if p.sysid == sid]
            ax_p.plot([p.t_s for p in rows_p], [p.ttf_s for p in rows_p], label=f"sys {sid} TTF")
            ax_p.plot(
                [p.t_s for p in rows_p],
                [p.uptime_s for p in rows_p],
                linestyle="--",
                label=f"sys {sid} uptime",
            )
        ax_p.set_ylabel("predicted s")
        _legend(ax_p, "upper right")
    axes[-1].set_xlabel("log time (s)")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
