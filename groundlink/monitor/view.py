"""Pure text rendering of a fleet state, shared by --plain and the TUI.

The table's columns are :data:`ALL_COLUMNS`, each with a header that carries its unit (speeds in
m/s everywhere, like the companion's ``SPEED_CMD``), a width and a priority. At a given terminal
width :func:`columns_for_width` keeps the priority-0 columns (identity, battery, prediction and
alert) and adds the others by priority while they fit, so an 80-column terminal still shows what
the product exists for. Predictions made from telemetry outside the model's training data
(companion ``OOD`` above :data:`~companion.mavlink.names.OOD_WARN_Z`) end in :data:`OOD_MARK`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Final

from companion.mavlink.names import OOD_WARN_Z
from groundlink.fleet import Alert, FleetState, LogEntry, SwarmSummary, SystemState

OOD_MARK: Final = "?"
OOD_LEGEND: Final = f"{OOD_MARK} = prediction outside training data (OOD z > {OOD_WARN_Z:g})"
CELL_PADDING: Final = 2
"""Characters a table cell adds around its text (textual's DataTable: one each side)."""
PLAIN_WIDTH: Final = 120
"""The width --plain lays its table out for."""

SEVERITY_NAMES: Final = (
    "EMERG", "ALERT", "CRIT", "ERROR", "WARN", "NOTICE", "INFO", "DEBUG",
)  # fmt: skip
"""MAV_SEVERITY 0..7, short."""

ALERT_SHORT: Final = {
    "hard_failure": "HARD",
    "soft_failure_confirmed": "FAIL",
    "soft_failure_predicted": "PRED",
    "link_lost": "LINK",
    "low_battery": "BATT",
}
"""Alert kinds as the table's alert column shows them."""


def _f(value: float | None, fmt: str = ".1f") -> str:
    return "-" if value is None else format(value, fmt)


def _ood(s: SystemState) -> bool:
    return s.companion is not None and s.companion.out_of_domain


def _pred(s: SystemState, value: float | None, fmt: str) -> str:
    text = _f(value, fmt)
    return text + OOD_MARK if _ood(s) and text != "-" else text


def _comp(s: SystemState, attr: str, fmt: str) -> str:
    value = getattr(s.companion, attr) if s.companion is not None else None
    return _f(value, fmt)


def _ttf(s: SystemState) -> str:
    c = s.companion
    if c is None or c.ttf_s is None or c.ttf_s < 0:
        return "-"
    return _pred(s, c.ttf_s, ".0f")


def _uptime(s: SystemState) -> str:
    c = s.companion
    if c is None or c.uptime_s is None or c.uptime_s < 0:
        return "-"
    return _pred(s, c.uptime_s, ".0f")


def _armed(s: SystemState) -> str:
    return "-" if s.armed is None else ("ARM" if s.armed else "dis")


def _gps(s: SystemState) -> str:
    if s.gps_fix is None:
        return "-"
    return f"{s.gps_fix}/{s.gps_sats}" if s.gps_sats is not None else s.gps_fix


def _health(s: SystemState, width: int = 7) -> str:
    """``OK``, ``GPS EKF`` or, when that does not fit, the first problem and how many more."""
    if s.health is None:
        return "-"
    text = s.health.short
    if len(text) <= width:
        return text
    parts = text.split()
    return f"{parts[0][: width - 2]}+{len(parts) - 1}"


def _leg(s: SystemState) -> str:
    c = s.companion
    if c is None or c.leg is None:
        return "-"
    if c.delivered:
        return "done"
    return f"{c.leg}/{c.legs}" if c.legs else str(c.leg)


def _eta(s: SystemState) -> str:
    c = s.companion
    if c is None or c.eta_s is None:
        return "-"
    mark = {"early": "E", "on time": "", "late": "L"}.get(c.eta_vs_window or "on time", "")
    return f"{c.eta_s:.0f}{mark}"


def _window(s: SystemState) -> str:
    c = s.companion
    if c is None or c.window_start_s is None or c.window_end_s is None:
        return "-"
    return f"{c.window_start_s:.0f}-{c.window_end_s:.0f}"


def alert_kinds(state: FleetState) -> dict[int, list[str]]:
    """Active alert kinds per system, most severe first."""
    out: dict[int, list[str]] = {}
    for a in state.alerts:
        out.setdefault(a.sysid, []).append(a.kind)
    return out


@dataclass(frozen=True)
class Column:
    """One table column."""

    key: str
    header: str
    """With the unit, e.g. ``gspd m/s``."""
    width: int
    """Characters the cells need (without padding)."""
    priority: int
    """0: always shown; higher numbers are dropped first when the terminal is narrow."""
    cell: Callable[[SystemState], str]


ALERT_COLUMN_KEY: Final = "alert"

ALL_COLUMNS: Final = (
    Column("sys", "sys", 3, 0, lambda s: str(s.sysid)),
    Column("type", "type", 9, 6, lambda s: s.vehicle_type or "?"),
    Column("autopilot", "autopilot", 9, 8, lambda s: s.autopilot or "?"),
    Column("mode", "mode", 9, 1, lambda s: s.mode or "-"),
    Column("armed", "arm", 3, 1, _armed),
    Column("bat", "bat %", 5, 0, lambda s: _f(s.battery_pct, ".0f")),
    Column("volts", "V", 5, 3, lambda s: _f(s.battery_v, ".1f")),
    Column("amps", "A", 5, 2, lambda s: _f(s.battery_a, ".1f")),
    Column("gps", "GPS/sat", 7, 2, _gps),
    Column("health", "health", 7, 1, lambda s: _health(s)),
    Column("gspd", "gspd m/s", 8, 3, lambda s: _f(s.groundspeed_m_s)),
    Column("aspd", "aspd m/s", 8, 7, lambda s: _f(s.airspeed_m_s)),
    Column("alt", "alt m", 5, 3, lambda s: _f(s.altitude_m, ".0f")),
    Column("lat", "lat °", 9, 7, lambda s: _f(s.lat_deg, ".5f")),
    Column("lon", "lon °", 10, 7, lambda s: _f(s.lon_deg, ".5f")),
    Column("leg", "leg", 4, 1, _leg),
    Column("next", "next", 4, 4, lambda s: _f_int(s.companion.next_node if s.companion else None)),
    Column("dist", "dist m", 6, 2, lambda s: _comp(s, "node_dist_m", ".0f")),
    Column("mission", "t s", 5, 5, lambda s: _comp(s, "mission_s", ".0f")),
    Column("eta", "ETA s", 5, 2, _eta),
    Column("window", "win s", 9, 4, _window),
    Column("ttf", "TTF s", 6, 0, _ttf),
    Column("upt", "UPT s", 6, 4, _uptime),
    Column("dls", "DLS", 5, 0, lambda s: _pred(s, s.companion.dls if s.companion else None, ".2f")),
    Column("sls", "SLS", 5, 4, lambda s: _pred(s, s.companion.sls if s.companion else None, ".2f")),
    Column("cmd", "cmd m/s", 7, 3, lambda s: _comp(s, "speed_cmd_m_s", ".1f")),
    Column("loss", "loss %", 6, 5, lambda s: _f(s.link_loss_pct)),
    Column("hb", "hb s", 4, 5, lambda s: _f(s.heartbeat_age_s)),
    Column("roll", "roll °", 6, 9, lambda s: _f(s.roll_deg, ".0f")),
    Column("pitch", "pitch °", 7, 9, lambda s: _f(s.pitch_deg, ".0f")),
    Column("yaw", "yaw °", 5, 9, lambda s: _f(s.yaw_deg, ".0f")),
    Column(ALERT_COLUMN_KEY, "alert", 9, 0, lambda s: "-"),  # filled from the alerts
)  # fmt: skip
"""Every column, in display order."""

COLUMNS: Final = tuple(c.header for c in ALL_COLUMNS)


def _f_int(value: int | None) -> str:
    return "-" if value is None else str(value)


def columns_for_width(width: int, scrollbar: int = 2) -> tuple[Column, ...]:
    """The columns that fit ``width`` characters: all priority-0 ones, then by priority.

    Parameters
    ----------
    width
        Terminal (or widget) width in characters.
    scrollbar
        Characters reserved for a vertical scrollbar.
    """
    budget = width - scrollbar
    chosen = {c.key for c in ALL_COLUMNS if c.priority == 0}
    used = sum(c.width + CELL_PADDING for c in ALL_COLUMNS if c.key in chosen)
    for c in sorted(ALL_COLUMNS, key=lambda c: c.priority):
        if c.key in chosen:
            continue
        need = c.width + CELL_PADDING
        if used + need <= budget:
            chosen.add(c.key)
            used += need
    return tuple(c for c in ALL_COLUMNS if c.key in chosen)


def alert_cell(kinds: Iterable[str], ood: bool) -> str:
    """``PRED?``, ``FAIL+1``: the most severe alert, how many more, the OOD mark."""
    names = [ALERT_SHORT.get(k, k) for k in kinds]
    if not names:
        return "-"
    text = names[0] + (OOD_MARK if ood and names[0] == "PRED" else "")
    return text + (f"+{len(names) - 1}" if len(names) > 1 else "")


def system_cells(
    s: SystemState, columns: tuple[Column, ...], kinds: Iterable[str] = ()
) -> tuple[str, ...]:
    """One table row (strings, in ``columns`` order)."""
    alert = alert_cell(kinds, _ood(s))
    return tuple(alert if c.key == ALERT_COLUMN_KEY else c.cell(s) for c in columns)


def system_row(s: SystemState) -> tuple[str, ...]:
    """One table row with every column (strings, in :data:`ALL_COLUMNS` order)."""
    return system_cells(s, ALL_COLUMNS)


def mission_clock_s(state: FleetState) -> float | None:
    """The swarm's mission clock: the latest ``MISSION_S`` any companion reported."""
    clocks = [
        s.companion.mission_s
        for s in state.systems
        if s.companion is not None and s.companion.mission_s is not None
    ]
    return max(clocks) if clocks else None


def summary_line(m: SwarmSummary, mission_s: float | None = None) -> str:
    """The one-line swarm summary."""
    clock = f", mission clock T+{mission_s:.0f} s" if mission_s is not None else ""
    return (
        f"swarm: {m.vehicles} vehicles, {m.armed} armed, {m.link_lost} link lost, "
        f"{m.failing} failing, battery mean {_f(m.mean_battery_pct, '.0f')} % "
        f"min {_f(m.min_battery_pct, '.0f')} %, SLS {_f(m.max_sls, '.2f')}, {m.messages} msgs"
        f"{clock}"
    )


def alert_line(a: Alert) -> str:
    """``ALERT sys 3 low_battery: 12 %``."""
    return f"ALERT sys {a.sysid} {a.kind}" + (f": {a.detail}" if a.detail else "")


def ood_lines(state: FleetState) -> list[str]:
    """One warning per vehicle whose prediction comes from outside the training data."""
    out = []
    for s in state.systems:
        c = s.companion
        if c is not None and c.out_of_domain and c.ood_z is not None:
            out.append(
                f"sys {s.sysid}: prediction outside training data "
                f"(OOD z {c.ood_z:.1f} > {OOD_WARN_Z:g}): treat TTF/DLS with caution"
            )
    return out


def companion_lines(state: FleetState) -> list[str]:
    """``sys 3 companion: <last STATUSTEXT>`` for every system whose companion sent one."""
    return [
        f"sys {s.sysid} companion: {s.companion.last_text}"
        for s in state.systems
        if s.companion is not None and s.companion.last_text
    ]


def clock_text(time_s: float, utc: bool = True) -> str:
    """``HH:MM:SS`` (UTC) of a UNIX time."""
    return time.strftime("%H:%M:%S", time.gmtime(time_s) if utc else time.localtime(time_s))


def log_line(e: LogEntry) -> str:
    """``12:03:44 T+473 s sys 3 vehicle WARN PreArm: ...`` (UTC, then the mission clock)."""
    sev = SEVERITY_NAMES[e.severity] if 0 <= e.severity < len(SEVERITY_NAMES) else str(e.severity)
    mission = f" T+{e.mission_s:.0f} s" if e.mission_s is not None else ""
    return f"{clock_text(e.time_s)}{mission} sys {e.sysid} {e.source} {sev} {e.text}"


def detail_lines(s: SystemState, state: FleetState) -> list[str]:
    """Everything about one vehicle, for the detail pane."""
    c = s.companion
    armed = "-" if s.armed is None else ("ARMED" if s.armed else "disarmed")
    lines = [
        f"sys {s.sysid} {s.vehicle_type or '?'} {s.autopilot or '?'}  mode {s.mode or '-'} "
        f"{armed}  status {s.system_status or '-'}",
        f"battery {_f(s.battery_pct, '.0f')} %  {_f(s.battery_v, '.2f')} V  "
        f"{_f(s.battery_a, '.1f')} A"
        + ("  (charging)" if s.battery_a is not None and s.battery_a < 0 else "")
        + f"  GPS {s.gps_fix or '-'} {_f_int(s.gps_sats)} sats  "
        f"pos {_f(s.lat_deg, '.6f')}, {_f(s.lon_deg, '.6f')}  alt {_f(s.altitude_m)} m  "
        f"gspd {_f(s.groundspeed_m_s)} m/s",
    ]
    h = s.health
    if h is not None:
        text = f"health {h.short}"
        if h.ekf_ok is False and h.ekf_detail:
            text += f" (EKF: {h.ekf_detail})"
        if h.prearm_text:
            text += f"  {h.prearm_text}"
        lines.append(text)
    if c is not None:
        eta = _f(c.eta_s, ".0f")
        vs = f" ({c.eta_vs_window})" if c.eta_vs_window else ""
        lines.append(
            f"mission clock T+{_f(c.mission_s, '.0f')} s  window {_window(s)} s  "
            f"destination ETA {eta} s{vs}"
        )
        lines.append(
            f"leg {_leg(s)}  next node {_f_int(c.next_node)} at {_f(c.node_dist_m, '.0f')} m  "
            f"leg end ETA {_f(c.leg_eta_s, '.0f')} s"
        )
        pred = (
            f"prediction TTF {_ttf(s)} s  uptime {_uptime(s)} s  DLS "
            f"{_pred(s, c.dls, '.2f')}  SLS {_pred(s, c.sls, '.2f')}  speed cmd "
            f"{_f(c.speed_cmd_m_s)} m/s"
        )
        if c.out_of_domain and c.ood_z is not None:
            pred += f"  outside training data (OOD z {c.ood_z:.1f} > {OOD_WARN_Z:g})"
        lines.append(pred)
    kinds = alert_kinds(state).get(s.sysid, [])
    if kinds:
        lines.append("alerts: " + ", ".join(kinds))
    return lines


def render_table(
    state: FleetState, columns: tuple[Column, ...] = ALL_COLUMNS, sep: str = "  "
) -> list[str]:
    """The table as right-aligned text lines, header first."""
    kinds = alert_kinds(state)
    rows = [tuple(c.header for c in columns)] + [
        system_cells(s, columns, kinds.get(s.sysid, ())) for s in state.systems
    ]
    widths = [max(len(r[i]) for r in rows) for i in range(len(columns))]
    return [sep.join(cell.rjust(widths[i]) for i, cell in enumerate(r)) for r in rows]


def render_plain(state: FleetState, width: int = PLAIN_WIDTH, log_after: int | None = None) -> str:
    """A compact multi-line text view (for --plain, logs and CI).

    Parameters
    ----------
    state
        The fleet state.
    width
        Lay the table out for this many characters.
    log_after
        First list the message-log entries with a sequence number above this (``None``: end
        with the companions' last messages instead), so the view itself always ends the output.
    """
    columns = columns_for_width(width, scrollbar=0)
    lines: list[str] = []
    if log_after is not None:
        lines.extend(log_line(e) for e in state.log if e.seq > log_after)
    lines.extend(render_table(state, columns))
    lines.append(summary_line(state.summary, mission_clock_s(state)))
    lines.extend(alert_line(a) for a in state.alerts)
    ood = ood_lines(state)
    lines.extend(ood)
    if ood:
        lines.append(OOD_LEGEND)
    if log_after is None:
        lines.extend(companion_lines(state))
    return "\n".join(lines)
