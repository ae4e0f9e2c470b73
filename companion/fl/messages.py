"""Payloads of the federated swarm's messages (pure): heartbeat, model, update, app.

The datagram envelope (authentication, counters, chunking) is :mod:`companion.fl.wire`; these
are the bytes inside one reassembled message, big-endian:

=========  =====================================================================================
message    payload
=========  =====================================================================================
HEARTBEAT  leader followed (u16, 0 = none), model round held, round worked on, round last
           submitted, highest round seen (u32 each)
MODEL      model round of the weights (u32), then the weights (:func:`wire.encode_weights`);
           RESULT carries the same layout with the aggregated round
UPDATE     sample count (u32), then the trained weights (the drone's failure forecast travels
           in its status message, not here)
APP        tag (u16), then the application's bytes (e.g. the plan, the status)
POLL       empty: "send your update of this round again"
=========  =====================================================================================

Malformed payloads raise ``struct.error`` or :class:`~companion.fl.wire.WireFormatError`; the
round machine counts and drops them.

Examples
--------
>>> hb = Heartbeat(leader=1, model_round=3, working_round=4, submitted_round=4, highest_round=4)
>>> Heartbeat.unpack(hb.pack()) == hb
True
>>> unpack_app(pack_app(2, b"plan"))
(2, b'plan')
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.fl.wire import decode_weights, encode_weights

Weights = list[npt.NDArray[np.float32]]

_HB = struct.Struct(">HIIII")
_MODEL = struct.Struct(">I")
_UPDATE = struct.Struct(">I")
_APP = struct.Struct(">H")


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """What a node tells every peer each ``heartbeat_interval_s`` (round numbers, 0 = none)."""

    leader: int
    model_round: int
    working_round: int
    submitted_round: int
    highest_round: int

    def pack(self) -> bytes:
        """The HEARTBEAT payload."""
        return _HB.pack(
            self.leader,
            self.model_round,
            self.working_round,
            self.submitted_round,
            self.highest_round,
        )

    @classmethod
    def unpack(cls, payload: bytes) -> Heartbeat:
        """Parse a HEARTBEAT payload (``struct.error`` if its length is wrong)."""
        return cls(*_HB.unpack(payload))


def pack_model(model_round: int, weights: Weights) -> bytes:
    """A MODEL / RESULT payload."""
    return _MODEL.pack(model_round) + encode_weights(weights)


def model_round_of(payload: bytes) -> int:
    """The model round of a MODEL / RESULT payload (without decoding the weights)."""
    (model_round,) = _MODEL.unpack_from(payload, 0)
    return int(model_round)


def model_weights(payload: bytes) -> Weights:
    """The weights of a MODEL / RESULT payload."""
    return decode_weights(payload[_MODEL.size :])


def pack_update(n_samples: int, weights: Weights) -> bytes:
    """An UPDATE payload."""
    return _UPDATE.pack(int(n_samples)) + encode_weights(weights)


def unpack_update(payload: bytes) -> tuple[int, Weights]:
    """``(n_samples, weights)`` of an UPDATE payload."""
    (n,) = _UPDATE.unpack_from(payload, 0)
    return int(n), decode_weights(payload[_UPDATE.size :])


def pack_app(tag: int, payload: bytes) -> bytes:
    """An APP payload (``tag`` 0..65535)."""
    return _APP.pack(tag) + payload


def unpack_app(payload: bytes) -> tuple[int, bytes]:
    """``(tag, application bytes)`` of an APP payload."""
    (tag,) = _APP.unpack_from(payload, 0)
    return int(tag), payload[_APP.size :]
