"""Plan and status messages between companions (pure).

They travel as application payloads of the authenticated federated datagrams
(:meth:`companion.fl.round.RoundNode.broadcast_app`, message type ``APP``) with a tag:
``TAG_STATUS`` (every companion, periodically) and ``TAG_PLAN`` (the leader, periodically, the
whole mission so far so that a new leader can take over). The body is compact JSON; a malformed
body raises :class:`ProtocolError` (the edge counts and drops it). Fields are added with
defaults and read with ``get``, so a body from an older companion decodes (an unknown field is
ignored, a missing one takes its default).

The drone's :class:`~companion.core.forecast.FailureForecast` rides in every status
(``forecast``, an object with the forecast's fields); the leader composes from the followers'
latest statuses. A leg records the forecasts it was composed with as ``forecasts``: per drone
``(ttf_s, multiplier)`` with ``ttf_s`` counted from the leg's composition (``None``: no
failure predicted).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

from companion.core.compose import Decision, Leg, MissionState, SpeedPhase
from companion.core.energy_fit import EnergyFit, fit_from_dict
from companion.core.envelope import Envelope, envelope_from_dict
from companion.core.forecast import FailureForecast
from companion.core.model import DeliveryWindow, Request
from companion.strict_json import finite

TAG_STATUS = 1
TAG_PLAN = 2


class ProtocolError(ValueError):
    """A plan or status body that cannot be decoded."""


@dataclass(frozen=True)
class Status:
    """What one companion reports about its drone.

    ``legs_done``: legs of the current plan this drone has completed (landed at their end);
    ``ready``: landed at its node and charged (or at the destination); ``failure``: a soft
    failure confirmed from energy ``(onset vehicle s, multiplier)``; ``forecast``: the
    predictor's latest forecast for this drone, as made (not gated or aged: the leader does
    both, once, when it composes); ``not_ready``: while the vehicle is not ready to depart
    (:mod:`companion.app.readiness`), the one-line reason (``""`` otherwise); ``stopped``: the
    reason this companion stopped the mission (a readiness timeout, a replaced vehicle), for
    the leader to abort the plan; ``at_node``: the network node the drone stands at (within
    30 m, on the ground, no leg being flown; ``None`` otherwise); ``changes``: how many vehicle
    changes (reboot, other autopilot, disarmed in flight) this companion saw, for the leader
    to re-compose the rest of the delivery from the drones' actual state
    (:mod:`companion.app.recompose`);
    ``envelope``: what bounds this drone's flight, read from its
    vehicle (:mod:`companion.app.vehicle_limits`), ``None`` until known (and from companions
    older than it: the body's ``envelope`` object is optional, its unknown fields ignored), for
    the leader to plan at the slowest member;
    ``flown_m_s``: the speed this drone was measured to fly when
    it could not hold its plan (:mod:`companion.app.plan_hold`; ``None``: it held), for the
    leader to re-plan with;
    ``energy_fit``: this drone's power correction learned from its measured consumption
    (:mod:`companion.app.energy_learning`; ``None`` from companions older than it), for the
    leader to plan the swarm's energy with.
    """

    drone_id: int
    legs_done: int
    phase: str
    battery_pct: float
    ready: bool
    vehicle_s: float
    failure: tuple[float, float] | None = None
    forecast: FailureForecast | None = None
    hard_failed: bool = False
    link_up: bool = True
    landed_at_s: float | None = None
    charging: bool = False
    not_ready: str = ""
    stopped: str = ""
    at_node: int | None = None
    changes: int = 0
    envelope: Envelope | None = None
    flown_m_s: float | None = None
    energy_fit: EnergyFit | None = None


@dataclass(frozen=True)
class PlannedLeg:
    """One leg as broadcast: what every drone flies, and why.

    ``takeoff_s``: for the leg to the destination, the mission time of the composer's take-off
    (its state's time plus ``wait_before_s``); the pilots hold the take-off until then (so a
    swarm ready earlier than the plan assumed does not arrive before the window opens);
    ``None`` for the other legs (their wait counts from when the drone starts the leg).
    """

    index: int
    path: tuple[int, ...]
    phases: tuple[tuple[float, float], ...]  # (duration s, speed m/s)
    wait_before_s: float
    decision: str
    reason: str
    expected_arrival_s: float
    forecasts: tuple[tuple[float, float] | None, ...] = ()
    corrections: tuple[str, ...] = ()
    planned_route: tuple[int, ...] = ()
    takeoff_s: float | None = None

    @classmethod
    def from_leg(
        cls,
        index: int,
        leg: Leg,
        forecasts: tuple[tuple[float, float] | None, ...] = (),
        corrections: tuple[str, ...] = (),
        takeoff_s: float | None = None,
    ) -> PlannedLeg:
        """From a composer's :class:`Leg` and the ``(ttf_s, multiplier)`` it was composed with."""
        return cls(
            index,
            leg.path,
            tuple((p.duration_s, p.speed_m_s) for p in leg.phases),
            leg.wait_before_s,
            leg.decision.value,
            leg.reason,
            leg.expected_arrival_s,
            forecasts,
            corrections,
            leg.planned_route,
            takeoff_s,
        )

    @property
    def speed_phases(self) -> tuple[SpeedPhase, ...]:
        """The phases as :class:`SpeedPhase` objects."""
        return tuple(SpeedPhase(d, v) for d, v in self.phases)

    @property
    def decision_enum(self) -> Decision:
        """The decision as the composer's enum."""
        return Decision(self.decision)


@dataclass(frozen=True)
class Plan:
    """The mission as the leader sees it: every leg so far and the state to continue from.

    ``state_*`` is the :class:`MissionState` the next leg is composed from (mission seconds);
    ``t0_vehicle_s`` the vehicle time at which leg 0 was issued (mission time 0); ``done`` once
    every drone not lost has landed at the destination; ``lost``: the drones the leader
    declared lost (companion silent past ``swarm.peer_lost_s``, :mod:`companion.app.completion`):
    the others fly on without them and a done plan with lost drones is a *partial* delivery.
    """

    leader: int
    legs: tuple[PlannedLeg, ...]
    state_node: int
    state_time_s: float
    state_battery_pct: tuple[float, ...]
    state_visited: tuple[int, ...]
    state_planned_route: tuple[int, ...]
    t0_vehicle_s: float | None
    done: bool = False
    note: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    lost: tuple[int, ...] = ()

    def state(self, request: Request) -> MissionState:
        """The mission state the plan carries."""
        return MissionState(
            request,
            self.state_node,
            self.state_time_s,
            self.state_battery_pct,
            self.state_visited,
            self.state_planned_route,
        )

    @property
    def current(self) -> PlannedLeg | None:
        """The last leg issued."""
        return self.legs[-1] if self.legs else None


def encode_status(s: Status) -> bytes:
    """Status -> bytes."""
    return json.dumps(finite(asdict(s)), separators=(",", ":")).encode()


def encode_plan(p: Plan) -> bytes:
    """Plan -> bytes."""
    return json.dumps(finite(asdict(p)), separators=(",", ":")).encode()


def _pair(v: Any) -> tuple[float, float] | None:
    if v is None:
        return None
    a, b = v
    return (float(a), float(b))


def _speed(v: Any) -> float | None:
    """A positive finite speed, or ``None``."""
    if v is None:
        return None
    x = float(v)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"flown speed must be > 0, got {v!r}")
    return x


def _forecast_pair(v: Any) -> tuple[float, float] | None:
    """A leg's ``(ttf_s, multiplier)``, checked like a :class:`FailureForecast`."""
    p = _pair(v)
    if p is not None:
        FailureForecast(0, p[0], p[1], 0.0)  # ValueError if out of range
    return p


def _forecast(v: Any, drone_id: int) -> FailureForecast | None:
    if v is None:
        return None
    f = FailureForecast(
        int(v["drone_id"]), float(v["ttf_s"]), float(v["multiplier"]), float(v["made_at_vehicle_s"])
    )
    if f.drone_id != drone_id:
        raise ValueError(f"forecast for drone {f.drone_id} in the status of drone {drone_id}")
    return f


def decode_status(data: bytes) -> Status:
    """Bytes -> Status (:class:`ProtocolError` if malformed)."""
    try:
        d = json.loads(data)
        drone_id = int(d["drone_id"])
        return Status(
            drone_id,
            int(d["legs_done"]),
            str(d["phase"]),
            float(d["battery_pct"]),
            bool(d["ready"]),
            float(d["vehicle_s"]),
            _pair(d.get("failure")),
            _forecast(d.get("forecast"), drone_id),
            bool(d.get("hard_failed", False)),
            bool(d.get("link_up", True)),
            None if d.get("landed_at_s") is None else float(d["landed_at_s"]),
            bool(d.get("charging", False)),
            str(d.get("not_ready", "")),
            str(d.get("stopped", "")),
            None if d.get("at_node") is None else int(d["at_node"]),
            int(d.get("changes", 0)),
            None if d.get("envelope") is None else envelope_from_dict(d["envelope"]),
            _speed(d.get("flown_m_s")),
            None if d.get("energy_fit") is None else fit_from_dict(d["energy_fit"]),
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise ProtocolError(f"bad status: {exc}") from None


def _leg(d: dict[str, Any]) -> PlannedLeg:
    return PlannedLeg(
        int(d["index"]),
        tuple(int(x) for x in d["path"]),
        tuple((float(a), float(b)) for a, b in d["phases"]),
        float(d["wait_before_s"]),
        str(Decision(d["decision"]).value),
        str(d["reason"]),
        float(d["expected_arrival_s"]),
        tuple(_forecast_pair(x) for x in d.get("forecasts", ())),
        tuple(str(x) for x in d.get("corrections", ())),
        tuple(int(x) for x in d.get("planned_route", ())),
        None if d.get("takeoff_s") is None else float(d["takeoff_s"]),
    )


def decode_plan(data: bytes) -> Plan:
    """Bytes -> Plan (:class:`ProtocolError` if malformed)."""
    try:
        d = json.loads(data)
        return Plan(
            int(d["leader"]),
            tuple(_leg(x) for x in d["legs"]),
            int(d["state_node"]),
            float(d["state_time_s"]),
            tuple(float(x) for x in d["state_battery_pct"]),
            tuple(int(x) for x in d["state_visited"]),
            tuple(int(x) for x in d["state_planned_route"]),
            None if d.get("t0_vehicle_s") is None else float(d["t0_vehicle_s"]),
            bool(d.get("done", False)),
            str(d.get("note", "")),
            dict(d.get("extra", {})),
            tuple(sorted(int(x) for x in d.get("lost", ()))),
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise ProtocolError(f"bad plan: {exc}") from None


def request_to_dict(r: Request) -> dict[str, Any]:
    """A request as plain data (for the report)."""
    return {
        "request_id": r.request_id,
        "source_node": r.source_node,
        "destination_node": r.destination_node,
        "packages_kg": list(r.packages_kg),
        "window": [r.window.start_s, r.window.end_s],
    }


def request_from_dict(d: dict[str, Any]) -> Request:
    """Inverse of :func:`request_to_dict`."""
    return Request(
        int(d["request_id"]),
        int(d["source_node"]),
        int(d["destination_node"]),
        tuple(float(x) for x in d["packages_kg"]),
        DeliveryWindow(float(d["window"][0]), float(d["window"][1])),
    )
