"""The swarm configuration file (TOML) every companion of a swarm reads.

One file describes the whole swarm: the vehicles' connection strings, the peers' UDP addresses,
the swarm key, the skyway network, the predictor, the composer and the delivery request. Each
companion picks its own drone with ``--drone ID``. Any problem gives a :class:`ConfigError`
whose message is one line naming the file and the key (``swarm.toml: drone[2].peer: ...``).

Example (``companion/configs/demo_swarm.toml`` is a complete one)::

    [swarm]
    id = 7
    key = "00112233445566778899aabbccddeeff"      # hex, >= 16 bytes (HMAC-SHA256)
    network = "default"                           # or a skyway network JSON path
    composer = "lookahead1"
    predictor = "model"                           # "model", "mock", "oracle" or a .npz path
    gcs = "udpout:127.0.0.1:14550"
    ready_timeout_s = 120                         # longest wait for the vehicle to be ready
    peer_lost_s = 180                             # a companion silent this long is lost
    envelope = "vehicle"                          # plan within its parameters, or "config"
    vehicle_limits = "read"                       # "set": raise the speed limit to the plan's
    risk_q = "off"                                # or 0 < Q < 1: plan on the Q-quantile

    [detect]                                      # online fault detection (optional table)
    enabled = true                                # default true; shipped settings otherwise

    [request]
    source = 0
    destination = 85
    window_start_s = 450
    window_end_s = 700

    [[drone]]
    id = 1
    payload_kg = 0.5
    vehicle = "udpin:127.0.0.1:14540"
    peer = "127.0.0.1:15540"

Examples
--------
>>> cfg = loads_config('''
... [swarm]
... key = "00112233445566778899aabbccddeeff"
... [request]
... destination = 2
... window_start_s = 10
... window_end_s = 100
... [[drone]]
... id = 1
... vehicle = "udpin:127.0.0.1:14540"
... peer = "127.0.0.1:15540"
... ''', "x.toml")
>>> cfg.drone(1).peer
('127.0.0.1', 15540)
>>> loads_config('[swarm]\\nkey = 5', "x.toml")
Traceback (most recent call last):
...
companion.config.ConfigError: x.toml: swarm.key: must be a hex string, got 5
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from companion.app.detection import DetectSettings
from companion.core.compose import make_composer
from companion.core.energy import PROFILES
from companion.core.flight_phases import DEFAULT_PHASES
from companion.core.model import DeliveryWindow, Request
from companion.detect.core import RLS_PAIRS
from companion.features.samples import CHANNELS
from companion.mavlink.connection import EndpointError, parse_endpoint

__all__ = ["ConfigError", "DroneConfig", "SwarmConfig", "load_config", "loads_config"]

PREDICTORS = ("model", "oracle")
MOCK_PREDICTOR = Path(__file__).resolve().parent / "data" / "predictor_mock.npz"
"""``predictor = "mock"``: the shipped mock-domain initial model (``tools.history train``)."""


class ConfigError(ValueError):
    """An invalid configuration; the message is one line naming the file and the key."""


@dataclass(frozen=True)
class DroneConfig:
    """One drone of the swarm."""

    drone_id: int
    payload_kg: float
    vehicle: str
    peer: tuple[str, int]


@dataclass(frozen=True)
class SwarmConfig:
    """The whole swarm (see the module docstring for the keys)."""

    source: str
    swarm_id: int
    key: bytes
    network: str
    profile: str
    composer: str
    predictor: str
    predict_horizon_s: float
    scenario: Path | None
    gcs: str | None
    sign_key_hex: str | None
    cruise_alt_m: float
    energy_epsilon: float
    history_dir: Path
    request: Request
    drones: tuple[DroneConfig, ...]
    telemetry_hz: float
    ready_timeout_s: float = 120.0
    """Longest wait for the vehicle's readiness (monotonic s from its first heartbeat, or from
    a detected reboot); on timeout the mission stops (:mod:`companion.app.departure`)."""
    detect: DetectSettings = field(default_factory=DetectSettings)
    """The ``[detect]`` table: online fault detection on/off and its settings
    (:mod:`companion.app.detection`; keys ``enabled``, ``channels``, ``warmup_s``, ``tau_s``,
    ``k_z``, ``h_z_s``; the rest of the shipped settings stay)."""
    peer_lost_s: float = 180.0
    """Silence (monotonic s without a status) after which a drone's companion is lost: the
    others go on without it and the delivery is partial (:mod:`companion.app.completion`);
    before that, the swarm waits for it."""
    envelope: str = "vehicle"
    """Where each drone's envelope comes from: ``"vehicle"`` (its autopilot's parameters, read on
    link-up, :mod:`companion.app.vehicle_limits`) or ``"config"`` (the ``profile`` alone)."""
    vehicle_limits: str = "read"
    """``"read"``: plan within the vehicle's speed limit; ``"set"``: raise it (WPNAV_SPEED /
    MPC_XY_VEL_MAX) to the profile's top speed within its documented maximum, read back."""
    risk_q: float | None = None
    """``None`` (``"off"``, the default): the leader plans on the point forecasts; a number in
    (0, 1): on the ``risk_q``-quantile of the calibrated spread (``RiskComposer``)."""
    intervals: Path | None = None
    """The spread's interval model JSON (``None``: the model file's own intervals if it has
    them, else the shipped ``companion/data/intervals_default.json``)."""

    def drone(self, drone_id: int) -> DroneConfig:
        """The drone with this id; :class:`ConfigError` if it is not in the file."""
        for d in self.drones:
            if d.drone_id == drone_id:
                return d
        ids = ", ".join(str(d.drone_id) for d in self.drones)
        raise ConfigError(f"{self.source}: drone {drone_id} is not in the file (drones: {ids})")

    @property
    def drone_ids(self) -> tuple[int, ...]:
        """All drone ids, ascending (the order of the request's packages)."""
        return tuple(d.drone_id for d in self.drones)

    def index_of(self, drone_id: int) -> int:
        """Position of a drone in :attr:`drone_ids`."""
        return self.drone_ids.index(drone_id)


_SWARM_KEYS = {
    "id", "key", "network", "profile", "composer", "predictor", "predict_horizon_s", "scenario",
    "gcs", "sign_key", "cruise_alt_m", "energy_epsilon", "history_dir", "telemetry_hz",
    "ready_timeout_s", "peer_lost_s", "envelope", "vehicle_limits", "risk_q", "intervals",
}  # fmt: skip
_REQUEST_KEYS = {"id", "source", "destination", "window_start_s", "window_end_s"}
_DRONE_KEYS = {"id", "payload_kg", "vehicle", "peer"}
_DETECT_KEYS = {"enabled", "warmup_s", "tau_s", "k_z", "h_z_s", "channels"}


class _Reader:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str) -> ConfigError:
        return ConfigError(f"{self.source}: {key}: {problem}")

    def table(self, data: dict[str, Any], name: str, allowed: set[str]) -> dict[str, Any]:
        t = data.get(name, {})
        if not isinstance(t, dict):
            raise self.fail(name, "must be a table")
        for k in t:
            if k not in allowed:
                raise self.fail(f"{name}.{k}", f"unknown key (known: {', '.join(sorted(allowed))})")
        return t

    def num(
        self, t: dict[str, Any], key: str, name: str, default: float | None, lo: float, hi: float
    ) -> float:
        v = t.get(key, default)
        if v is None:
            raise self.fail(name, "missing")
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(name, f"must be a number, got {v!r}")
        if not lo <= float(v) <= hi:
            raise self.fail(name, f"must be in [{lo:g}, {hi:g}], got {v!r}")
        return float(v)

    def integer(
        self, t: dict[str, Any], key: str, name: str, default: int | None, lo: int, hi: int
    ) -> int:
        v = t.get(key, default)
        if v is None:
            raise self.fail(name, "missing")
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(name, f"must be an integer, got {v!r}")
        if not lo <= v <= hi:
            raise self.fail(name, f"must be in [{lo}, {hi}], got {v}")
        return v

    def text(self, t: dict[str, Any], key: str, name: str, default: str | None) -> str:
        v = t.get(key, default)
        if v is None:
            raise self.fail(name, "missing")
        if not isinstance(v, str):
            raise self.fail(name, f"must be a string, got {v!r}")
        return v


def _peer(r: _Reader, text: str, name: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise r.fail(name, f"must look like HOST:PORT, got {text!r}")
    return host, int(port)


def loads_config(text: str, source: str = "<config>", base_dir: Path | None = None) -> SwarmConfig:
    """Parse a configuration from TOML text (``base_dir`` resolves relative paths)."""
    r = _Reader(source)
    base = base_dir if base_dir is not None else Path.cwd()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    for k in data:
        if k not in ("swarm", "request", "drone", "detect"):
            raise r.fail(k, "unknown section (known: swarm, request, drone, detect)")
    sw = r.table(data, "swarm", _SWARM_KEYS)
    rq = r.table(data, "request", _REQUEST_KEYS)

    key_text = sw.get("key")
    if key_text is None:
        raise r.fail("swarm.key", "missing (hex string of at least 16 bytes)")
    if not isinstance(key_text, str):
        raise r.fail("swarm.key", f"must be a hex string, got {key_text!r}")
    try:
        key = bytes.fromhex(key_text)
    except ValueError:
        raise r.fail("swarm.key", "must be hexadecimal") from None
    if len(key) < 16:
        raise r.fail("swarm.key", f"must be at least 16 bytes (32 hex digits), got {len(key)}")
    swarm_id = r.integer(sw, "id", "swarm.id", 1, 0, 0xFFFFFFFF)
    network = r.text(sw, "network", "swarm.network", "default")
    if network != "default":
        p = Path(network)
        network = str(p if p.is_absolute() else base / p)
        if not Path(network).is_file():
            raise r.fail("swarm.network", f"no such file {network}")
        from companion.core.skyway import SkywayError, load_network

        try:
            load_network(network)  # fully validated: one line naming the file and the problem
        except SkywayError as exc:
            raise r.fail("swarm.network", str(exc)) from None
    profile = r.text(sw, "profile", "swarm.profile", "paper")
    if profile not in PROFILES:
        raise r.fail("swarm.profile", f"unknown profile {profile!r} (known: {', '.join(PROFILES)})")
    envelope = r.text(sw, "envelope", "swarm.envelope", "vehicle")
    if envelope not in ("vehicle", "config"):
        raise r.fail("swarm.envelope", f'must be "vehicle" or "config", got {envelope!r}')
    vehicle_limits = r.text(sw, "vehicle_limits", "swarm.vehicle_limits", "read")
    if vehicle_limits not in ("read", "set"):
        raise r.fail("swarm.vehicle_limits", f'must be "read" or "set", got {vehicle_limits!r}')
    if vehicle_limits == "set" and envelope != "vehicle":
        raise r.fail("swarm.vehicle_limits", '"set" needs swarm.envelope = "vehicle"')
    risk_q, intervals = _risk(r, sw, base)
    composer = r.text(sw, "composer", "swarm.composer", "lookahead1")
    check_composer(composer, lambda msg: r.fail("swarm.composer", msg))
    predictor = r.text(sw, "predictor", "swarm.predictor", "model")
    if predictor == "mock":
        predictor = str(MOCK_PREDICTOR)
    elif predictor not in PREDICTORS:
        p = Path(predictor)
        p = p if p.is_absolute() else base / p
        if p.suffix != ".npz" or not p.is_file():
            raise r.fail(
                "swarm.predictor", f"must be model, mock, oracle or a .npz file: {predictor!r}"
            )
        predictor = str(p)
    scenario: Path | None = None
    if "scenario" in sw:
        text = r.text(sw, "scenario", "swarm.scenario", None)
        sp = Path(text)
        scenario = sp if sp.is_absolute() else base / sp
        if not scenario.is_file() and sp.suffix == "" and len(sp.parts) == 1:
            from sitl_mock.scenario import builtin_scenario_path  # a shipped scenario's name

            scenario = builtin_scenario_path(text) or scenario
        if not scenario.is_file():
            raise r.fail("swarm.scenario", f"no such file {scenario}")
    if predictor == "oracle" and scenario is None:
        raise r.fail("swarm.scenario", "required with predictor = 'oracle'")
    gcs_text = r.text(sw, "gcs", "swarm.gcs", "none")
    gcs: str | None = None
    if gcs_text.lower() != "none":
        try:
            parse_endpoint(gcs_text)
        except EndpointError as exc:
            raise r.fail("swarm.gcs", str(exc)) from None
        if not gcs_text.startswith("udpout:"):
            raise r.fail("swarm.gcs", f"must be udpout:HOST:PORT or none, got {gcs_text!r}")
        gcs = gcs_text
    sign = sw.get("sign_key")
    if sign is not None and (not isinstance(sign, str) or len(sign) != 64 or not _is_hex(sign)):
        raise r.fail("swarm.sign_key", "must be 64 hex digits")
    hist = Path(r.text(sw, "history_dir", "swarm.history_dir", "history"))

    drones_raw = data.get("drone", [])
    if not isinstance(drones_raw, list) or not drones_raw:
        raise r.fail("drone", "at least one [[drone]] table is needed")
    drones: list[DroneConfig] = []
    seen: set[int] = set()
    for i, d in enumerate(drones_raw):
        name = f"drone[{i + 1}]"
        if not isinstance(d, dict):
            raise r.fail(name, "must be a table")
        for k in d:
            if k not in _DRONE_KEYS:
                raise r.fail(
                    f"{name}.{k}", f"unknown key (known: {', '.join(sorted(_DRONE_KEYS))})"
                )
        did = r.integer(d, "id", f"{name}.id", None, 1, 255)
        if did in seen:
            raise r.fail(f"{name}.id", f"duplicate drone id {did}")
        seen.add(did)
        payload = r.num(d, "payload_kg", f"{name}.payload_kg", 0.0, 0.0, 100.0)
        vehicle = r.text(d, "vehicle", f"{name}.vehicle", None)
        try:
            parse_endpoint(vehicle)
        except EndpointError as exc:
            raise r.fail(f"{name}.vehicle", str(exc)) from None
        peer = _peer(r, r.text(d, "peer", f"{name}.peer", None), f"{name}.peer")
        drones.append(DroneConfig(did, payload, vehicle, peer))
    drones.sort(key=lambda x: x.drone_id)
    ports = [d.peer for d in drones]
    if len(set(ports)) != len(ports):
        raise r.fail("drone.peer", "two drones share one peer address")

    src = r.integer(rq, "source", "request.source", 0, 0, 10**9)
    dst = r.integer(rq, "destination", "request.destination", None, 0, 10**9)
    if dst == src:
        raise r.fail("request.destination", "must differ from request.source")
    ws = r.num(rq, "window_start_s", "request.window_start_s", None, 0.0, 1e7)
    we = r.num(rq, "window_end_s", "request.window_end_s", None, 0.0, 1e7)
    if not we > ws:
        raise r.fail("request.window_end_s", f"must be after window_start_s ({ws:g}), got {we:g}")
    request = Request(
        r.integer(rq, "id", "request.id", 1, 0, 10**9),
        src,
        dst,
        tuple(d.payload_kg for d in drones),
        DeliveryWindow(ws, we),
    )
    return SwarmConfig(
        source=source,
        swarm_id=swarm_id,
        key=key,
        network=network,
        profile=profile,
        composer=composer,
        predictor=predictor,
        predict_horizon_s=r.num(sw, "predict_horizon_s", "swarm.predict_horizon_s", 0.0, 0.0, 1e6),
        scenario=scenario,
        gcs=gcs,
        sign_key_hex=sign,
        cruise_alt_m=r.num(
            sw, "cruise_alt_m", "swarm.cruise_alt_m", DEFAULT_PHASES.cruise_alt_m, 2.0, 500.0
        ),
        energy_epsilon=r.num(sw, "energy_epsilon", "swarm.energy_epsilon", 0.2, 0.01, 5.0),
        history_dir=hist if hist.is_absolute() else base / hist,
        request=request,
        drones=tuple(drones),
        telemetry_hz=r.num(sw, "telemetry_hz", "swarm.telemetry_hz", 2.0, 0.1, 50.0),
        ready_timeout_s=r.num(sw, "ready_timeout_s", "swarm.ready_timeout_s", 120.0, 1.0, 3600.0),
        peer_lost_s=r.num(sw, "peer_lost_s", "swarm.peer_lost_s", 180.0, 10.0, 86400.0),
        envelope=envelope,
        vehicle_limits=vehicle_limits,
        detect=_detect(r, r.table(data, "detect", _DETECT_KEYS)),
        risk_q=risk_q,
        intervals=intervals,
    )


def _risk(r: _Reader, sw: dict[str, Any], base: Path) -> tuple[float | None, Path | None]:
    """``swarm.risk_q`` ("off" or a number strictly between 0 and 1) and ``swarm.intervals``
    (an interval model JSON, loaded to check it)."""
    v = sw.get("risk_q", "off")
    q: float | None = None
    if v is False or (isinstance(v, str) and v.lower() == "off"):
        q = None
    elif isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 < float(v) < 1.0:
        raise r.fail(
            "swarm.risk_q", f'must be "off" or a number strictly between 0 and 1, got {v!r}'
        )
    else:
        q = float(v)
    if "intervals" not in sw:
        return q, None
    text = r.text(sw, "intervals", "swarm.intervals", None)
    p = Path(text)
    p = p if p.is_absolute() else base / p
    from companion.predict.intervals import IntervalError, load_intervals

    try:
        load_intervals(p)
    except IntervalError as exc:
        raise r.fail("swarm.intervals", str(exc)) from None
    return q, p


def _detect(r: _Reader, t: dict[str, Any]) -> DetectSettings:
    """The ``[detect]`` table over the shipped detector settings."""
    enabled = t.get("enabled", True)
    if not isinstance(enabled, bool):
        raise r.fail("detect.enabled", f"must be true or false, got {enabled!r}")
    base = DetectSettings().detector
    channels = t.get("channels", list(base.channels))
    known = set(CHANNELS) | set(RLS_PAIRS)
    if (
        not isinstance(channels, list)
        or not channels
        or not all(isinstance(c, str) and c in known for c in channels)
    ):
        raise r.fail(
            "detect.channels",
            f"must be a non-empty list of sample or rls:* channels, got {channels!r}",
        )
    if "channels" in t:  # a CUSUM table (e.g. the mock demo's): the ALFA-fit model is dropped
        from companion.detect.shipped import cusum_of

        base = cusum_of(base)
    return DetectSettings(
        enabled,
        replace(
            base,
            channels=tuple(channels),
            warmup_s=r.num(t, "warmup_s", "detect.warmup_s", base.warmup_s, 0.0, 600.0),
            tau_s=r.num(t, "tau_s", "detect.tau_s", base.tau_s, 1.0, 3600.0),
            k_z=r.num(t, "k_z", "detect.k_z", base.k_z, 0.1, 20.0),
            h_z_s=r.num(t, "h_z_s", "detect.h_z_s", base.h_z_s, 0.1, 1000.0),
        ),
    )


def _is_hex(text: str) -> bool:
    try:
        bytes.fromhex(text)
    except ValueError:
        return False
    return True


def check_composer(name: str, fail: Any) -> None:
    """Raise ``fail(message)`` unless ``name`` is a known composer."""
    from companion.core.skyway import default_network

    try:
        make_composer(name, default_network(), PROFILES["paper"])
    except ValueError as exc:
        raise fail(str(exc)) from None


def load_config(path: str | Path) -> SwarmConfig:
    """Read and validate a configuration file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{p}: not a TOML text file (byte 0x{exc.object[exc.start]:02x} at offset "
            f"{exc.start} is not UTF-8)"
        ) from None
    return loads_config(text, str(p), p.resolve().parent)
