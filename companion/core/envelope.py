"""What bounds a plan for one vehicle: its :class:`Envelope`, and planning within it (pure).

An envelope holds the limits the vehicle itself states (its autopilot's parameters, read with
the MAVLink parameter protocol, :mod:`companion.link.params`; its pack voltage from telemetry)
or that were measured in flight. ``None`` in a field means *unknown, not bounding*. The swarm
flies together, so the leader plans at the slowest member (:func:`swarm_envelope`): the
composers' speed set is capped by :func:`speeds_within` and the drone profile (speed band,
battery) by :func:`profile_within`; the vertical/transition phases by :func:`phases_within`.

Examples
--------
>>> a = Envelope(max_speed_m_s=5.0, climb_m_s=2.5, battery_mah=3300.0, source="a")
>>> b = Envelope(max_speed_m_s=12.0, accel_m_s2=1.0, source="b")
>>> s = swarm_envelope([a, b])
>>> s.max_speed_m_s, s.climb_m_s, s.accel_m_s2, s.battery_mah
(5.0, 2.5, 1.0, 3300.0)
>>> speeds_within((70.0, 80.0, 90.0), Envelope(max_speed_m_s=25.0))
(70.0, 80.0, 90.0)
>>> speeds_within((70.0, 80.0, 90.0), Envelope(max_speed_m_s=80.0 / 3.6))
(70.0, 80.0)
>>> speeds_within((70.0, 80.0, 90.0), Envelope(max_speed_m_s=5.0))
(18.0,)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

from companion.core.energy import DroneProfile
from companion.core.flight_phases import FlightPhases

_KMH_PER_M_S = 3.6
_SPEED_EPS_KMH = 1e-4
"""A set speed within this of the envelope's maximum counts as within it (float rounding: a
speed parameter travels as a MAVLink float32, 3333.33 cm/s arrives as 119.999997 km/h)."""
_MIN_GAP_KMH = 0.01
"""The cap joins the set only if at least this much above the fastest speed kept (WPNAV_SPEED
2916.67 cm/s is 105.0001 km/h: the set keeps 105, not 105 and 105.0001)."""


class EnvelopeError(ValueError):
    """A meaningless envelope value (negative, zero or not finite)."""


@dataclass(frozen=True)
class Envelope:
    """What bounds a plan for one vehicle (None = unknown / not bounding).

    ``max_speed_m_s`` is the horizontal speed the vehicle will actually fly (whatever a speed
    command asks); ``climb_m_s``/``descent_m_s`` the vertical rates of its position controller;
    ``accel_m_s2`` its horizontal acceleration; ``battery_mah``/``battery_v`` the pack's capacity
    and (nominal or measured) voltage; ``source`` says where the numbers came from, e.g.
    ``"ArduPilot params WPNAV_SPEED=500 ..."``, ``"config"``, ``"flown"``.
    """

    max_speed_m_s: float | None = None
    climb_m_s: float | None = None
    descent_m_s: float | None = None
    accel_m_s2: float | None = None
    battery_mah: float | None = None
    battery_v: float | None = None
    source: str = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "source":
                continue
            v = getattr(self, f.name)
            if v is not None and not (math.isfinite(v) and v > 0.0):
                raise EnvelopeError(f"envelope {f.name} must be positive and finite, got {v!r}")

    @property
    def known(self) -> bool:
        """Whether any field bounds anything."""
        return any(getattr(self, f.name) is not None for f in fields(self) if f.name != "source")

    def describe(self) -> str:
        """One line: the known fields with their units, then the source.

        Examples
        --------
        >>> Envelope(max_speed_m_s=5.0, climb_m_s=2.5, source="params").describe()
        'max 5.0 m/s, climb 2.5 m/s (params)'
        >>> Envelope().describe()
        'unknown'
        """
        parts = []
        for name, label, unit in _FIELDS_SHOWN:
            v = getattr(self, name)
            if v is not None:
                parts.append(
                    f"{label} {v:g} {unit}" if unit == "mAh" else f"{label} {v:.1f} {unit}"
                )
        text = ", ".join(parts) if parts else "unknown"
        return f"{text} ({self.source})" if self.source and parts else text


_FIELDS_SHOWN = (
    ("max_speed_m_s", "max", "m/s"),
    ("climb_m_s", "climb", "m/s"),
    ("descent_m_s", "descent", "m/s"),
    ("accel_m_s2", "accel", "m/s²"),
    ("battery_mah", "battery", "mAh"),
    ("battery_v", "at", "V"),
)


def _tighter(x: float | None, y: float | None) -> float | None:
    if x is None:
        return y
    if y is None:
        return x
    return min(x, y)


def merge(a: Envelope, b: Envelope) -> Envelope:
    """The tighter bound of each field (an unknown field takes the other's); the sources are
    joined, each once.

    Examples
    --------
    >>> m = merge(Envelope(5.0, source="x"), Envelope(max_speed_m_s=4.0, climb_m_s=1.0))
    >>> m.max_speed_m_s, m.climb_m_s, m.battery_mah, m.source
    (4.0, 1.0, None, 'x')
    """
    vals = {
        f.name: _tighter(getattr(a, f.name), getattr(b, f.name))
        for f in fields(Envelope)
        if f.name != "source"
    }
    source = "; ".join(dict.fromkeys(s for s in (a.source, b.source) if s))
    return Envelope(**vals, source=source)


def swarm_envelope(envs: Sequence[Envelope]) -> Envelope:
    """The slowest member bounds the swarm: :func:`merge` over every drone's envelope.

    Examples
    --------
    >>> swarm_envelope([]).known
    False
    >>> swarm_envelope([Envelope(max_speed_m_s=8.0), Envelope(max_speed_m_s=6.0)]).max_speed_m_s
    6.0
    """
    out = Envelope()
    for e in envs:
        out = merge(out, e)
    return out


def speeds_within(speeds_kmh: Sequence[float], env: Envelope) -> tuple[float, ...]:
    """The composer speed set capped by the envelope (never empty: at least the max speed itself).

    Speeds above the envelope's ``max_speed_m_s`` are dropped; when the cap falls between two
    set speeds (or below all of them) the cap itself joins the set, so the swarm may always fly as
    fast as its slowest member can. Sorted ascending; unchanged with no known maximum.

    Examples
    --------
    >>> speeds_within((90.0, 70.0), Envelope())
    (70.0, 90.0)
    >>> speeds_within((70.0, 80.0, 90.0), Envelope(max_speed_m_s=85.0 / 3.6))
    (70.0, 80.0, 85.0)
    >>> speeds_within((70.0, 80.0, 90.0), Envelope(max_speed_m_s=29.1667))
    (70.0, 80.0, 90.0)
    >>> speeds_within((70.0, 80.0, 105.0, 120.0), Envelope(max_speed_m_s=29.1667))
    (70.0, 80.0, 105.0)
    >>> speeds_within((115.0, 120.0), Envelope(max_speed_m_s=33.333332))  # 120 km/h as float32
    (115.0, 120.0)
    """
    if not speeds_kmh:
        raise EnvelopeError("the speed set is empty")
    ordered = tuple(sorted(float(v) for v in speeds_kmh))
    if env.max_speed_m_s is None:
        return ordered
    cap_kmh = env.max_speed_m_s * _KMH_PER_M_S
    kept = [v for v in ordered if v <= cap_kmh + _SPEED_EPS_KMH]
    if not kept or (kept[-1] < cap_kmh - _MIN_GAP_KMH and kept[-1] < ordered[-1]):
        kept.append(round(cap_kmh, 6))
    return tuple(kept)


def _cap_m_s(max_speed_m_s: float) -> float:
    """The cap as the speed set holds it (km/h rounded to 1e-6, back to m/s)."""
    return round(max_speed_m_s * _KMH_PER_M_S, 6) / _KMH_PER_M_S


def profile_within(profile: DroneProfile, env: Envelope) -> DroneProfile:
    """The profile with its speed band capped and its battery replaced by the envelope's.

    The band's ``max``, ``base`` and ``min`` speeds are capped at ``env.max_speed_m_s`` (so the
    base speed is one the vehicle flies); a known ``battery_mah`` and/or ``battery_v`` replaces
    the capacity, and the energy ``battery_capacity_j = mAh × V × 3.6``. Climb, descent and
    acceleration are not part of a :class:`DroneProfile`: see :func:`phases_within`.

    Examples
    --------
    >>> from companion.core.energy import PAPER_PROFILE
    >>> p = profile_within(PAPER_PROFILE, Envelope(max_speed_m_s=5.0, battery_mah=3300.0))
    >>> p.max_speed_m_s, p.base_speed_m_s, p.min_speed_m_s
    (5.0, 5.0, 5.0)
    >>> round(p.battery_capacity_j), p.battery_voltage_v
    (180576, 15.2)
    >>> profile_within(PAPER_PROFILE, Envelope()) == PAPER_PROFILE
    True
    """
    changes: dict[str, float] = {}
    cap = None if env.max_speed_m_s is None else _cap_m_s(env.max_speed_m_s)
    if cap is not None:
        for name in ("max_speed_m_s", "base_speed_m_s", "min_speed_m_s"):
            if getattr(profile, name) > cap + _SPEED_EPS_KMH / _KMH_PER_M_S:
                changes[name] = cap
    if env.battery_mah is not None or env.battery_v is not None:
        mah = profile.battery_capacity_mah if env.battery_mah is None else env.battery_mah
        volts = profile.battery_voltage_v if env.battery_v is None else env.battery_v
        changes.update(
            battery_capacity_mah=mah,
            battery_voltage_v=volts,
            battery_capacity_j=mah * 1e-3 * volts * 3600.0,
        )
    return replace(profile, **changes) if changes else profile  # type: ignore[arg-type]


def phases_within(phases: FlightPhases, env: Envelope) -> FlightPhases:
    """The leg's vertical/transition phases with the envelope's climb, descent and acceleration.

    A known ``climb_m_s`` replaces the climb rate, ``descent_m_s`` the descent rate (capped
    below by the landing rate it never goes under), ``accel_m_s2`` the horizontal acceleration.

    Examples
    --------
    >>> from companion.core.flight_phases import DEFAULT_PHASES
    >>> fp = phases_within(DEFAULT_PHASES, Envelope(climb_m_s=2.5, accel_m_s2=1.0))
    >>> fp.climb_rate_m_s, fp.accel_m_s2, fp.descent_rate_m_s
    (2.5, 1.0, 2.0)
    """
    changes: dict[str, float] = {}
    if env.climb_m_s is not None:
        changes["climb_rate_m_s"] = env.climb_m_s
    if env.descent_m_s is not None:
        changes["descent_rate_m_s"] = max(env.descent_m_s, phases.land_rate_m_s)
    if env.accel_m_s2 is not None:
        changes["accel_m_s2"] = env.accel_m_s2
    return replace(phases, **changes) if changes else phases


def envelope_to_dict(env: Envelope) -> dict[str, float | str | None]:
    """Plain data for the wire and the report (inverse: :func:`envelope_from_dict`)."""
    return {f.name: getattr(env, f.name) for f in fields(Envelope)}


def envelope_from_dict(d: object) -> Envelope:
    """An envelope from plain data; ``ValueError`` (or :class:`EnvelopeError`) if malformed.

    Unknown keys are ignored (a newer companion's field), missing ones are ``None``.

    Examples
    --------
    >>> envelope_from_dict({"max_speed_m_s": 5, "source": "p", "new_field": 1}).max_speed_m_s
    5.0
    """
    if not isinstance(d, dict):
        raise ValueError(f"envelope must be an object, got {type(d).__name__}")
    vals: dict[str, float | None] = {}
    for f in fields(Envelope):
        if f.name == "source":
            continue
        v = d.get(f.name)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)):
            raise ValueError(f"envelope {f.name} must be a number, got {v!r}")
        vals[f.name] = None if v is None else float(v)
    return Envelope(**vals, source=str(d.get("source", "")))
