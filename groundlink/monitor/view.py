"""Pure text rendering of a fleet state, shared by --plain and the TUI."""

from __future__ import annotations

from typing import Final

from groundlink.fleet import Alert, FleetState, SwarmSummary, SystemState

COLUMNS: Final = (
    "sys",
    "type",
    "autopilot",
    "mode",
    "armed",
    "bat%",
    "V",
    "A",
    "aspd",
    "gspd",
    "alt",
    "roll",
    "pitch",
    "yaw",
    "loss%",
    "hb",
    "TTF",
    "UPT",
    "DLS",
    "SLS",
    "spd cmd",
)


def _f(value: float | None, fmt: str = ".1f") -> str:
    return "-" if value is None else format(value, fmt)


def system_row(s: SystemState) -> tuple[str, ...]:
    """One table row (strings, in :data:`COLUMNS` order)."""
    c = s.companion
    armed = "-" if s.armed is None else ("ARMED" if s.armed else "disarmed")
    return (
        str(s.sysid),
        s.vehicle_type or "?",
        s.autopilot or "?",
        s.mode or "-",
        armed,
        _f(s.battery_pct, ".0f"),
        _f(s.battery_v, ".2f"),
        _f(s.battery_a, ".1f"),
        _f(s.airspeed_m_s),
        _f(s.groundspeed_m_s),
        _f(s.altitude_m),
        _f(s.roll_deg, ".0f"),
        _f(s.pitch_deg, ".0f"),
        _f(s.yaw_deg, ".0f"),
        _f(s.link_loss_pct),
        _f(s.heartbeat_age_s),
        _f(c.ttf_s, ".0f") if c else "-",
        _f(c.uptime_s, ".0f") if c else "-",
        _f(c.dls, ".2f") if c else "-",
        _f(c.sls, ".2f") if c else "-",
        _f(c.speed_cmd_m_s) if c else "-",
    )


def summary_line(m: SwarmSummary) -> str:
    """The one-line swarm summary."""
    return (
        f"swarm: {m.vehicles} vehicles, {m.armed} armed, {m.link_lost} link lost, "
        f"{m.failing} failing, battery mean {_f(m.mean_battery_pct, '.0f')} % "
        f"min {_f(m.min_battery_pct, '.0f')} %, SLS {_f(m.max_sls, '.2f')}, {m.messages} msgs"
    )


def alert_line(a: Alert) -> str:
    """``ALERT sys 3 low_battery: 12 %``."""
    return f"ALERT sys {a.sysid} {a.kind}" + (f": {a.detail}" if a.detail else "")


def companion_lines(state: FleetState) -> list[str]:
    """``sys 3 companion: <last STATUSTEXT>`` for every system whose companion sent one."""
    return [
        f"sys {s.sysid} companion: {s.companion.last_text}"
        for s in state.systems
        if s.companion is not None and s.companion.last_text
    ]


def render_plain(state: FleetState) -> str:
    """A compact multi-line text view (for --plain, logs and CI)."""
    rows = [COLUMNS] + [system_row(s) for s in state.systems]
    widths = [max(len(r[i]) for r in rows) for i in range(len(COLUMNS))]
    lines = ["  ".join(cell.rjust(widths[i]) for i, cell in enumerate(r)) for r in rows]
    lines.append(summary_line(state.summary))
    lines.extend(alert_line(a) for a in state.alerts)
    lines.extend(companion_lines(state))
    return "\n".join(lines)
