"""Scenario files (TOML): per-drone payload, start node, soft failures, link loss; ground truth.

A scenario says what happens to each drone of the swarm; the mock makes it happen and writes the
*ground truth* (when failures began, their multipliers, when each battery crossed each level,
charging stops) as JSON so predictions can be compared with it. See ``docs/sitl_mock.md`` and
``sitl_mock/scenarios/demo.toml``.

Examples
--------
>>> s = loads_scenario('''
... [swarm]
... seed = 3
... [[drone]]
... id = 2
... payload_kg = 0.5
... [drone.soft_failure]
... at_s = 60
... multiplier = 1.5
... ''', "demo.toml")
>>> s.drone(2).soft_failure.multiplier
1.5
>>> s.drone(1).payload_kg
0.0
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.core.energy import PROFILES
from sitl_mock.dynamics import Wind

FORMAT = "sitl-mock-scenario/1"
TRUTH_FORMAT = "sitl-mock-truth/1"
BATTERY_LEVELS_PCT = (90.0, 80.0, 70.0, 60.0, 50.0, 40.0, 30.0, 20.0, 10.0, 5.0, 0.0)
"""Levels whose (downward) crossings the ground truth records."""


class ScenarioError(ValueError):
    """A malformed scenario file; the message is one line: ``file:line: problem``."""


@dataclass(frozen=True)
class SoftFailureSpec:
    """A soft failure: from ``at_s`` on, consumption × ``multiplier``, with a telemetry signature.

    The signature imitates the ALFA flights after a fault: IMU noise × ``imu_noise_scale``,
    an airspeed error of ``airspeed_error_m_s`` and a cross-track error of ``xtrack_error_m``
    (both oscillating around those amplitudes).

    Before the onset, a *precursor* (motor/bearing wear) grows linearly over the last
    ``precursor_s`` seconds: while the motors run, the accelerometer shows a rectified vibration
    offset rising to ``precursor_vibration_m_s2`` and accelerometer/gyro noise and a
    motor-current ripple grow with it (see :mod:`sitl_mock.signature`). Consumption is not
    changed by the precursor; only the onset multiplies it. ``precursor_s = 0`` turns it off.
    """

    at_s: float
    multiplier: float
    imu_noise_scale: float = 3.0
    airspeed_error_m_s: float = 1.5
    xtrack_error_m: float = 3.0
    precursor_s: float = 240.0
    precursor_vibration_m_s2: float = 0.8


@dataclass(frozen=True)
class LinkLoss:
    """No datagram in or out during ``[start_s, end_s)`` (simulated seconds)."""

    start_s: float
    end_s: float


@dataclass(frozen=True)
class DroneSpec:
    """What one drone starts with and what happens to it."""

    sysid: int
    payload_kg: float = 0.0
    start_node: int | None = None
    battery_pct: float = 100.0
    soft_failure: SoftFailureSpec | None = None
    link_loss: tuple[LinkLoss, ...] = ()
    reboot_at_s: float | None = None
    """Simulated time of a brown-out: the autopilot restarts (``Vehicle.reboot``)."""
    power_scale: float = 1.0
    """This airframe draws ``power_scale`` times the energy model's power, always (a vehicle
    whose power curve differs from the profile's; a soft failure multiplies on top)."""

    def link_down(self, now_s: float) -> bool:
        """True while a link-loss window is open."""
        return any(w.start_s <= now_s < w.end_s for w in self.link_loss)


@dataclass(frozen=True)
class Scenario:
    """A whole scenario; drones not listed get :class:`DroneSpec` defaults."""

    seed: int = 1
    profile: str = "paper"
    start_node: int = 0
    wind: Wind = field(default_factory=Wind)
    drones: dict[int, DroneSpec] = field(default_factory=dict)
    source: str = "<default>"
    lines: dict[str, int] = field(default_factory=dict, compare=False)
    """Source line of fields, for errors found later (``drone.<id>.start_node``)."""

    def drone(self, sysid: int) -> DroneSpec:
        """The spec of drone ``sysid`` (defaults if not listed)."""
        spec = self.drones.get(sysid)
        return spec if spec is not None else DroneSpec(sysid=sysid)

    def start_node_of(self, sysid: int) -> int:
        """The node a drone starts at (its own, else the swarm's)."""
        own = self.drone(sysid).start_node
        return self.start_node if own is None else own

    def check_nodes(self, node_ids: set[int]) -> None:
        """Raise :class:`ScenarioError` if a start node is not in the network."""
        if self.start_node not in node_ids:
            line = self.lines.get("swarm.start_node", 0)
            raise ScenarioError(
                f"{self.source}:{line}: start_node {self.start_node} is not a network node"
            )
        for spec in self.drones.values():
            if spec.start_node is not None and spec.start_node not in node_ids:
                line = self.lines.get(f"drone.{spec.sysid}.start_node", 0)
                raise ScenarioError(
                    f"{self.source}:{line}: drone {spec.sysid}: start_node {spec.start_node} "
                    "is not a network node"
                )


# --- parsing ----------------------------------------------------------------------------------

_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-]+)\s*\]\]?")


class _Locator:
    """Maps table/key paths to source lines (tomllib gives no positions for valid documents)."""

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()
        self.blocks: list[tuple[str, int]] = []  # (header name, line number)
        for i, line in enumerate(self.lines, 1):
            m = _HEADER.match(line)
            if m:
                self.blocks.append((m.group(2), i))

    def _range(
        self, table: str, index: int, within: tuple[int, int] | None = None
    ) -> tuple[int, int]:
        lo, hi = within if within else (1, len(self.lines) + 1)
        count = -1
        for k, (name, ln) in enumerate(self.blocks):
            if name == table and lo <= ln < hi:
                count += 1
                if count == index:
                    end = hi
                    for name2, ln2 in self.blocks[k + 1 :]:
                        if ln2 >= hi:
                            break
                        if not name2.startswith(table + "."):
                            end = ln2
                            break
                    return ln, end
        return lo, lo

    def line(self, path: tuple[tuple[str, int], ...], key: str | None = None) -> int:
        """Line of ``key`` inside the table reached by ``path`` ((name, array index) pairs)."""
        within: tuple[int, int] | None = None
        for name, index in path:
            within = self._range(name, index, within)
        lo, hi = within if within else (1, len(self.lines) + 1)
        if not path:  # top level: the lines before the first table header
            hi = self.blocks[0][1] if self.blocks else hi
        if key is None:
            return lo
        pat = re.compile(rf"^\s*{re.escape(key)}\s*=")
        matches = [
            i for i in range(lo, min(hi, len(self.lines) + 1)) if pat.match(self.lines[i - 1])
        ]
        nested = [ln for _, ln in self.blocks if lo < ln < hi]
        own = [i for i in matches if not any(ln <= i for ln in nested)]
        return (own or matches or [lo])[0]


def _num(
    d: dict[str, Any],
    key: str,
    default: float | None,
    err: Any,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
) -> float:
    if key not in d:
        if default is None:
            err(key, f"missing required key {key!r}")
        return float(default if default is not None else 0.0)
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
        err(key, f"{key} must be a number, got {v!r}")
    x = float(v)
    if x < lo or x > hi or (lo_open and x <= lo):
        rng = f"({lo:g}, {hi:g}]" if lo_open else f"[{lo:g}, {hi:g}]"
        err(key, f"{key} = {x:g} is outside {rng}")
    return x


def _int(d: dict[str, Any], key: str, default: int | None, err: Any, lo: int = 0) -> int:
    if key not in d:
        if default is None:
            err(key, f"missing required key {key!r}")
        return int(default or 0)
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int):
        err(key, f"{key} must be an integer, got {v!r}")
    if v < lo:
        err(key, f"{key} = {v} must be >= {lo}")
    return int(v)


def _unknown(d: dict[str, Any], allowed: set[str], err: Any) -> None:
    for k in d:
        if k not in allowed:
            err(k, f"unknown key {k!r} (known: {', '.join(sorted(allowed))})")


def loads_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse scenario text; :class:`ScenarioError` (``file:line: problem``) if malformed."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"line (\d+)", msg)
        line = m.group(1) if m else "1"
        problem = re.sub(r"\s*\(at line \d+, column \d+\)", "", msg)
        raise ScenarioError(f"{source}:{line}: TOML syntax error: {problem}") from None
    loc = _Locator(text)
    lines: dict[str, int] = {}

    def fail(path: tuple[tuple[str, int], ...], key: str | None, problem: str) -> None:
        raise ScenarioError(f"{source}:{loc.line(path, key)}: {problem}")

    _unknown(doc, {"format", "swarm", "drone"}, lambda k, p: fail((), k, p))
    if "format" in doc and doc["format"] != FORMAT:
        fail((), "format", f"format must be {FORMAT!r}, got {doc['format']!r}")
    swarm = doc.get("swarm", {})
    if not isinstance(swarm, dict):
        fail((), "swarm", "[swarm] must be a table")
    sp: tuple[tuple[str, int], ...] = (("swarm", 0),)

    def serr(k: str, p: str) -> None:
        fail(sp, k, f"[swarm] {p}")

    _unknown(swarm, {"seed", "profile", "start_node", "wind_north_m_s", "wind_east_m_s"}, serr)
    seed = _int(swarm, "seed", 1, serr)
    profile = swarm.get("profile", "paper")
    if profile not in PROFILES:
        serr("profile", f"unknown profile {profile!r} (known: {', '.join(PROFILES)})")
    start_node = _int(swarm, "start_node", 0, serr)
    lines["swarm.start_node"] = loc.line(sp, "start_node")
    wind = Wind(
        _num(swarm, "wind_north_m_s", 0.0, serr, -30.0, 30.0),
        _num(swarm, "wind_east_m_s", 0.0, serr, -30.0, 30.0),
    )
    max_payload = PROFILES[str(profile)].max_payload_kg
    raw_drones = doc.get("drone", [])
    if not isinstance(raw_drones, list):
        fail((), "drone", "drone must be an array of tables: write [[drone]]")
    drones: dict[int, DroneSpec] = {}
    for i, d in enumerate(raw_drones):
        dp: tuple[tuple[str, int], ...] = (("drone", i),)

        def derr(k: str, p: str, dp: tuple[tuple[str, int], ...] = dp, i: int = i) -> None:
            fail(dp, k, f"drone #{i + 1}: {p}")

        if not isinstance(d, dict):
            fail((), "drone", f"drone #{i + 1} must be a table: write [[drone]]")

        _unknown(
            d,
            {"id", "payload_kg", "start_node", "battery_pct", "soft_failure", "link_loss",
             "reboot_at_s", "power_scale"},
            derr,
        )  # fmt: skip
        sysid = _int(d, "id", None, derr, lo=1)
        if sysid > 255:
            derr("id", f"id = {sysid} must be <= 255")
        if sysid in drones:
            derr("id", f"drone id {sysid} listed twice")
        payload = _num(d, "payload_kg", 0.0, derr, 0.0, max_payload)
        node = _int(d, "start_node", -1, derr, lo=-1) if "start_node" in d else None
        lines[f"drone.{sysid}.start_node"] = loc.line(dp, "start_node")
        battery = _num(d, "battery_pct", 100.0, derr, 0.0, 100.0, lo_open=True)
        soft: SoftFailureSpec | None = None
        if "soft_failure" in d:
            sf = d["soft_failure"]
            fp = (*dp, ("drone.soft_failure", 0))
            if not isinstance(sf, dict):
                derr("soft_failure", "soft_failure must be a table")

            def ferr(k: str, p: str, fp: tuple[tuple[str, int], ...] = fp, i: int = i) -> None:
                fail(fp, k, f"drone #{i + 1} soft_failure: {p}")

            _unknown(
                sf,
                {
                    "at_s",
                    "multiplier",
                    "imu_noise_scale",
                    "airspeed_error_m_s",
                    "xtrack_error_m",
                    "precursor_s",
                    "precursor_vibration_m_s2",
                },
                ferr,
            )
            soft = SoftFailureSpec(
                at_s=_num(sf, "at_s", None, ferr, 0.0),
                multiplier=_num(sf, "multiplier", None, ferr, 1.0, 20.0),
                imu_noise_scale=_num(sf, "imu_noise_scale", 3.0, ferr, 0.0, 100.0),
                airspeed_error_m_s=_num(sf, "airspeed_error_m_s", 1.5, ferr, 0.0, 50.0),
                xtrack_error_m=_num(sf, "xtrack_error_m", 3.0, ferr, 0.0, 500.0),
                precursor_s=_num(sf, "precursor_s", 240.0, ferr, 0.0, 86400.0),
                precursor_vibration_m_s2=_num(sf, "precursor_vibration_m_s2", 0.8, ferr, 0.0, 20.0),
            )
        reboot_at = _num(d, "reboot_at_s", None, derr, 0.0) if "reboot_at_s" in d else None
        power_scale = _num(d, "power_scale", 1.0, derr, 0.05, 20.0)
        windows: list[LinkLoss] = []
        raw_ll = d.get("link_loss", [])
        if not isinstance(raw_ll, list):
            derr("link_loss", "link_loss must be an array of tables: write [[drone.link_loss]]")
        for j, w in enumerate(raw_ll):
            wp = (*dp, ("drone.link_loss", j))

            def werr(
                k: str, p: str, wp: tuple[tuple[str, int], ...] = wp, i: int = i, j: int = j
            ) -> None:
                fail(wp, k, f"drone #{i + 1} link_loss #{j + 1}: {p}")

            if not isinstance(w, dict):
                werr("link_loss", "each link_loss must be a table")
            _unknown(w, {"start_s", "end_s"}, werr)
            start = _num(w, "start_s", None, werr, 0.0)
            end = _num(w, "end_s", None, werr, 0.0)
            if end <= start:
                werr("end_s", f"end_s ({end:g}) must be after start_s ({start:g})")
            windows.append(LinkLoss(start, end))
        drones[sysid] = DroneSpec(
            sysid=sysid,
            payload_kg=payload,
            start_node=node,
            battery_pct=battery,
            soft_failure=soft,
            link_loss=tuple(windows),
            reboot_at_s=reboot_at,
            power_scale=power_scale,
        )
    return Scenario(
        seed=seed,
        profile=str(profile),
        start_node=start_node,
        wind=wind,
        drones=drones,
        source=source,
        lines=lines,
    )


SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"
"""The scenarios shipped with the package: ``demo`` (the one ``make demo`` flies) and
``showcase`` (every scenario feature)."""


def builtin_scenarios() -> tuple[str, ...]:
    """Names of the shipped scenarios (``demo``, ``showcase``), sorted."""
    return tuple(sorted(p.stem for p in SCENARIOS_DIR.glob("*.toml")))


def builtin_scenario_path(name: str) -> Path | None:
    """Path of a scenario shipped in ``sitl_mock/scenarios`` (``demo``), else ``None``."""
    if not name.replace("_", "").replace("-", "").isalnum():
        return None
    p = SCENARIOS_DIR / f"{name}.toml"
    return p if p.is_file() else None


def resolve_scenario(path: str | Path) -> Path:
    """An existing file as given, else the shipped scenario of that name, else the path as given
    (whose loading then fails with "not found")."""
    p = Path(path)
    if p.exists():
        return p
    return builtin_scenario_path(str(path)) or p


def load_scenario(path: str | Path) -> Scenario:
    """Load a scenario file (or a built-in one by name, e.g. ``demo``).

    Raises :class:`ScenarioError` if it is missing or malformed.
    """
    p = resolve_scenario(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        names = ", ".join(builtin_scenarios())
        raise ScenarioError(f"{p}: scenario file not found (built-in scenarios: {names})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{p}: cannot read scenario file: {exc}") from None
    return loads_scenario(text, str(p))


# --- ground truth -----------------------------------------------------------------------------


class GroundTruth:
    """Records what really happened, per drone, in simulated seconds since the start."""

    def __init__(self, scenario: Scenario, profile: str) -> None:
        self.scenario = scenario
        self.profile = profile
        self.drones: dict[int, dict[str, Any]] = {}
        self._level_idx: dict[int, int] = {}
        self.changed = False

    def add_drone(self, sysid: int, payload_kg: float, start_node: int, battery_pct: float) -> None:
        """Register a drone at the start."""
        spec = self.scenario.drone(sysid)
        self.drones[sysid] = {
            "sysid": sysid,
            "payload_kg": payload_kg,
            "start_node": start_node,
            "initial_battery_pct": battery_pct,
            "soft_failures": [],
            "hard_failure_s": None,
            "battery_crossings": [],
            "charging": [],
            "link_loss": [[w.start_s, w.end_s] for w in spec.link_loss],
        }
        self._level_idx[sysid] = self._index(battery_pct)
        self.changed = True

    @staticmethod
    def _index(pct: float) -> int:
        """How many levels lie at or above ``pct``'s first strictly lower level."""
        return sum(1 for lv in BATTERY_LEVELS_PCT if pct <= lv)

    def soft_failure(self, sysid: int, t_s: float, multiplier: float, source: str) -> None:
        """A soft failure began."""
        self.drones[sysid]["soft_failures"].append(
            {"time_s": round(t_s, 3), "multiplier": multiplier, "source": source}
        )
        self.changed = True

    def hard_failure(self, sysid: int, t_s: float, cause: str) -> None:
        """The drone failed hard (battery empty, motor off)."""
        d = self.drones[sysid]
        if d["hard_failure_s"] is None:
            d["hard_failure_s"] = round(t_s, 3)
            d["hard_failure_cause"] = cause
            self.changed = True

    def battery(self, sysid: int, t_s: float, pct: float) -> None:
        """Battery level now; records downward level crossings."""
        idx = self._index(pct)
        old = self._level_idx[sysid]
        if idx > old:
            for lv in BATTERY_LEVELS_PCT[old:idx]:
                self.drones[sysid]["battery_crossings"].append(
                    {"level_pct": lv, "time_s": round(t_s, 3)}
                )
            self.changed = True
        self._level_idx[sysid] = idx

    def charging(self, sysid: int, event: dict[str, Any]) -> None:
        """A charging stop event (arrive, pad, leave)."""
        self.drones[sysid]["charging"].append(event)
        self.changed = True

    def to_dict(self) -> dict[str, Any]:
        """The JSON document."""
        return {
            "format": TRUTH_FORMAT,
            "scenario": self.scenario.source,
            "profile": self.profile,
            "seed": self.scenario.seed,
            "drones": [self.drones[k] for k in sorted(self.drones)],
        }

    def dumps(self) -> str:
        """Deterministic JSON text."""
        return json.dumps(self.to_dict(), indent=1, sort_keys=True) + "\n"
