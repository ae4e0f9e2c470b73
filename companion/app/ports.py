"""What :class:`~companion.app.core.CompanionCore` needs from its edges: the narrow ports.

The vehicle link and the federated node are sans-IO objects run by an edge at the edge's time;
the core sees them through these protocols, so the asyncio edge (:mod:`companion.app.runtime`)
and the in-memory one (:mod:`companion.sim.swarm`) plug in alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy.typing as npt

from companion.config import SwarmConfig
from companion.fl.round import RoundConfig, RoundNode
from companion.link.codec import MavlinkEndpoint
from companion.link.commands import CommandSpec
from companion.link.setpoints import PositionTarget
from companion.store.history import FlightHistory

__all__ = ["PeerPort", "Store", "VehiclePort", "round_config"]


class VehiclePort(Protocol):
    """What the core sends to its own vehicle (:class:`companion.io.mavlink_udp.MavlinkLink`
    live; :class:`companion.sim.swarm.SimVehicleLink` in memory)."""

    @property
    def endpoint(self) -> MavlinkEndpoint:
        """The sans-IO endpoint (its link health and frame counts)."""
        ...

    def send_command(self, spec: CommandSpec, *, supersede: bool = False) -> int:
        """Send a COMMAND_LONG/INT (retried by the endpoint)."""
        ...

    def send_position_target(self, target: PositionTarget) -> None:
        """Send a SET_POSITION_TARGET_GLOBAL_INT to the vehicle (a message, not retried)."""
        ...

    def send_statustext(self, text: str, severity: int = 6) -> None:
        """Send a STATUSTEXT from the companion's component."""
        ...

    def send_message(self, msg: Any) -> None:
        """Send a pymavlink message object (PARAM_REQUEST_READ, PARAM_SET) to the vehicle."""
        ...

    def send_named_value_float(self, name: str, value: float) -> None:
        """Send a NAMED_VALUE_FLOAT from the companion's component."""
        ...


class PeerPort(Protocol):
    """What the core asks of its federated node (:class:`companion.io.peer_udp.PeerLink` live;
    :class:`companion.sim.swarm.SimPeer` in memory): the node's API at the edge's time."""

    @property
    def node(self) -> RoundNode:
        """The sans-IO round machine."""
        ...

    def start_round(self) -> int:
        """Leader: start a round now."""
        ...

    def submit_update(
        self, weights: Sequence[npt.ArrayLike], n_samples: int, *, round_no: int | None = None
    ) -> bool:
        """Answer the pending training request."""
        ...

    def broadcast_app(self, payload: bytes, tag: int = 0) -> None:
        """Send an application payload to every peer."""
        ...


Store = FlightHistory
"""The durable history the core writes to (``None``: keep nothing)."""


def round_config(cfg: SwarmConfig, drone_id: int, counter_start: int) -> RoundConfig:
    """The live round's settings for ``drone_id`` (``counter_start``: the replay counter's
    first value, microseconds of Unix time live so a restarted node is not taken for a
    replay)."""
    return RoundConfig(
        node_id=drone_id,
        peers=cfg.drone_ids,
        swarm_id=cfg.swarm_id,
        key=cfg.key,
        counter_start=counter_start,
        round_deadline_s=8.0,
        resend_interval_s=0.5,
        leader_timeout_s=2.5,
        peer_timeout_s=2.5,
        join_wait_s=1.5,
    )
