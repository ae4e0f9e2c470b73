"""Names the companion and the ground link share: one module, so the two cannot disagree.

The companion (component 191) reports its state to the ground station as MAVLink
NAMED_VALUE_FLOAT values (name ≤ 10 characters) and its events as NAMED_VALUE_INT ``EVENT``
with a code from :class:`Event` (the human sentence goes alongside as STATUSTEXT, which no
program should parse). Units are in the names' documentation and in :data:`UNITS`.

>>> KEY_TTF, UNITS[KEY_TTF]
('TTF', 's')
>>> Event.SOFT_FAILURE_CONFIRMED.value
2
>>> Event(2).label
'soft failure confirmed'
"""

from __future__ import annotations

from enum import IntEnum
from typing import Final

COMPANION_COMPID: Final = 191
"""MAV_COMP_ID_ONBOARD_COMPUTER: the companion's component id."""

# --- NAMED_VALUE_FLOAT keys -------------------------------------------------------------------
KEY_TTF: Final = "TTF"
"""Time to soft failure the swarm acts upon, seconds from now (0 = failing now)."""
KEY_UPTIME: Final = "UPTIME"
"""Uptime after the failure the swarm acts upon, seconds."""
KEY_MODEL_TTF: Final = "MTTF"
"""The federated model's raw time-to-failure output, seconds (before gating)."""
KEY_MODEL_UPTIME: Final = "MUPTIME"
"""The federated model's raw uptime output, seconds."""
KEY_DLS: Final = "DLS"
"""Drone-level severity of this drone on the current leg, 0..1."""
KEY_SLS: Final = "SLS"
"""Swarm-level severity on the current leg, 0..1."""
KEY_SPEED_CMD: Final = "SPEED_CMD"
"""Commanded cruise speed, m/s."""
KEY_OOD: Final = "OOD"
"""Distance of the current telemetry from the predictor's training data (RMS z-score over the
measured features); above :data:`OOD_WARN_Z` the prediction is outside the model's domain."""
KEY_LEG: Final = "LEG"
"""Current leg number, 1-based (0 before departure)."""
KEY_LEGS: Final = "LEGS"
"""Number of legs in the current plan."""
KEY_NEXT_NODE: Final = "NEXT_NODE"
"""Skyway node id the current leg ends at."""
KEY_NODE_DIST: Final = "NODE_DIST"
"""Straight-line distance to the next node, metres."""
KEY_MISSION_S: Final = "MISSION_S"
"""Mission clock: seconds since the request's time 0 (the delivery window is on this clock)."""
KEY_ETA_S: Final = "ETA_S"
"""Planned arrival at the destination on the mission clock, seconds."""
KEY_WINDOW_START_S: Final = "WIN_ST"
"""Delivery window start on the mission clock, seconds."""
KEY_WINDOW_END_S: Final = "WIN_ET"
"""Delivery window end on the mission clock, seconds."""

UNITS: Final[dict[str, str]] = {
    KEY_TTF: "s",
    KEY_UPTIME: "s",
    KEY_MODEL_TTF: "s",
    KEY_MODEL_UPTIME: "s",
    KEY_DLS: "",
    KEY_SLS: "",
    KEY_SPEED_CMD: "m/s",
    KEY_OOD: "z",
    KEY_LEG: "",
    KEY_LEGS: "",
    KEY_NEXT_NODE: "",
    KEY_NODE_DIST: "m",
    KEY_MISSION_S: "s",
    KEY_ETA_S: "s",
    KEY_WINDOW_START_S: "s",
    KEY_WINDOW_END_S: "s",
}

OOD_WARN_Z: Final = 4.0
"""RMS z-score above which telemetry is called outside the training distribution.

Measured with ``python -m tools.bench ood`` (docs/groundlink.md): held-out real ALFA flights
never exceed 3.19 (0.2 % of windows above 3); the mock domain's in-flight windows exceed 3 in
2.2 % (speed changes) and 4 in 0.5 %; the live demo's companions report 2.6-3.2 on the pads;
a real out-of-domain tlog (tlog_data_0) is at 8.3. 4 keeps a margin above all in-domain data."""

# --- NAMED_VALUE_INT event codes ---------------------------------------------------------------
KEY_EVENT: Final = "EVENT"
KEY_LOST: Final = "LOST"
"""NAMED_VALUE_INT from the leader's companion: the id of the drone declared lost (sent with
``EVENT`` = :attr:`Event.DRONE_LOST`)."""
KEY_REJOINED: Final = "REJOINED"
"""NAMED_VALUE_INT: the id of a lost drone heard again (with :attr:`Event.DRONE_REJOINED`)."""


class Event(IntEnum):
    """Companion events, sent as NAMED_VALUE_INT ``EVENT`` = code."""

    SOFT_FAILURE_PREDICTED = 1
    SOFT_FAILURE_CONFIRMED = 2
    HARD_FAILURE = 3
    PREDICTION_WITHDRAWN = 4
    LEG_STARTED = 5
    LEG_DONE = 6
    DELIVERY_COMPLETE = 7
    NO_PLAN = 8
    OUT_OF_DOMAIN = 9
    NOT_READY = 10
    """The vehicle is not ready to depart (the reason goes alongside as STATUSTEXT)."""
    VEHICLE_READY = 11
    VEHICLE_REBOOTED = 12
    """The autopilot restarted (``time_boot_ms`` went backwards) or was disarmed in flight."""
    VEHICLE_REPLACED = 13
    """Another autopilot (type or system id) answers on the vehicle link."""
    MISSION_ABORTED = 14
    """The mission stopped with a reason (a readiness timeout, a replaced vehicle)."""
    VEHICLE_SPOOFED = 15
    """Frames claiming the vehicle's system id arrive from another address (dropped)."""
    SIGNING_MISMATCH = 16
    """A MAVLink 2 signing mistake on the vehicle link (wrong key, a key on one side only)."""
    # 20-22: reliability under faults (issue 13, lost drones)
    DRONE_LOST = 20
    """The leader declared a drone lost: its companion silent past ``swarm.peer_lost_s`` (the
    drone's id goes alongside as NAMED_VALUE_INT :data:`KEY_LOST`)."""
    DRONE_REJOINED = 21
    """A lost drone's companion is heard again (its id as NAMED_VALUE_INT :data:`KEY_REJOINED`)."""
    DELIVERY_PARTIAL = 22
    """The mission ended with drones lost: the others landed at the destination, the lost
    drones' packages are undelivered (:mod:`companion.app.completion`)."""
    FAULT_DETECTED = 23
    """The online detector (:mod:`companion.app.detection`) raised its alarm: the drone's time
    to failure is 0 from now on and the energy watch looks for the confirmation."""
    PLAN_NOT_HELD = 24
    """The vehicle does not hold its plan: achieved ground speed, climb or projected leg time
    beyond the tolerance (:mod:`companion.app.plan_watch`; commanded vs achieved goes alongside
    as STATUSTEXT); the leader re-plans the rest with the speed flown."""
    REPLANNED = 25
    """After a vehicle change the leader re-composed the rest of the delivery from the drones'
    actual state (:mod:`companion.app.recompose`)."""

    @property
    def label(self) -> str:
        """The event in words, for logs and the ground view."""
        return self.name.lower().replace("_", " ")


# --- appended by the monitor (issue 14) -------------------------------------------------------
KEY_LEG_ETA_S: Final = "LEG_ETA"
"""Planned arrival at the current leg's end node on the mission clock, seconds."""
UNITS[KEY_LEG_ETA_S] = "s"
