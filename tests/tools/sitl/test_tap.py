"""The command tap: what the companion sent, in which mode, and what the vehicle answered."""

from __future__ import annotations

import math

from companion.mavlink.dialect import mavlink2 as M
from tools.sitl.tap import MAX_COMMANDS, CommandTap

GCS = M.MAVLink(None, srcSystem=1, srcComponent=191)
AP = M.MAVLink(None, srcSystem=1, srcComponent=1)
NAN = math.nan


def _hb(mode: int) -> bytes:
    return bytes(AP.heartbeat_encode(2, 3, 0x51, mode, 3).pack(AP))


def _long(cmd: int, *p: float) -> bytes:
    params = [*p, *([0.0] * (7 - len(p)))]
    return bytes(GCS.command_long_encode(1, 1, cmd, 0, *params).pack(GCS))


def _ack(cmd: int, result: int) -> bytes:
    return bytes(AP.command_ack_encode(cmd, result).pack(AP))


def test_the_companions_takeoff_on_main_is_named_with_its_nan_params_and_no_ack() -> None:
    tap = CommandTap()
    tap.from_vehicle(_hb(0), 0.0)
    tap.from_companion(_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 105, 250000), 0.2)
    tap.from_vehicle(_ack(M.MAV_CMD_SET_MESSAGE_INTERVAL, 4), 0.21)
    tap.from_companion(_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1), 3.1)
    tap.from_vehicle(_ack(M.MAV_CMD_COMPONENT_ARM_DISARM, 0), 3.15)
    tap.from_companion(_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 30), 3.2)
    assert tap.findings() == [
        "COMPONENT_ARM_DISARM in STABILIZE: ACCEPTED x1",
        "NAV_TAKEOFF in STABILIZE with NaN in p4,p5,p6: no ACK x1",
    ]
    takeoff = tap.commands()[-1]
    assert takeoff.nan_params == (4, 5, 6) and takeoff.result is None and takeoff.mode == 0


def test_answers_are_counted_per_mode_and_an_ack_answers_the_latest_command() -> None:
    tap = CommandTap()
    tap.from_vehicle(_hb(4), 0.0)
    for t in (1.0, 2.0, 3.0):
        tap.from_companion(_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1), t)
        tap.from_vehicle(_ack(M.MAV_CMD_COMPONENT_ARM_DISARM, 4 if t < 3 else 0), t + 0.05)
    tap.from_companion(_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 30), 3.2)
    tap.from_vehicle(_ack(M.MAV_CMD_NAV_TAKEOFF, 0), 3.25)
    assert tap.findings() == [
        "COMPONENT_ARM_DISARM in GUIDED: FAILED x2, ACCEPTED x1",
        "NAV_TAKEOFF in GUIDED: ACCEPTED x1",
    ]


def test_command_int_and_position_targets_are_recorded() -> None:
    tap = CommandTap()
    tap.from_vehicle(_hb(4), 0.0)
    frame = GCS.command_int_encode(1, 1, 6, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, 0,
                                   407609890, -739733090, 30.0)  # fmt: skip
    tap.from_companion(bytes(frame.pack(GCS)), 1.0)
    tap.from_vehicle(_ack(M.MAV_CMD_DO_REPOSITION, 3), 1.05)
    spt = GCS.set_position_target_global_int_encode(0, 1, 1, 6, 0x0DF8, 407609890, -739733090,
                                                    30.0, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    tap.from_companion(bytes(spt.pack(GCS)), 1.1)
    assert tap.findings() == [
        "DO_REPOSITION in GUIDED: UNSUPPORTED x1",
        "SET_POSITION_TARGET_GLOBAL_INT in GUIDED: sent (no ACK defined) x1",
    ]
    assert tap.commands()[1].params[1:3] == (40.760989, -73.973309)


def test_garbage_is_dropped_and_the_record_is_bounded() -> None:
    tap = CommandTap()
    tap.from_companion(b"\x00junk Init ArduCopter\n", 0.0)
    assert tap.commands() == ()
    arm = _long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    tap.from_companion(arm * (MAX_COMMANDS + 5), 1.0)
    assert len(tap.commands()) == MAX_COMMANDS and tap.dropped == 5
    assert tap.findings() == [f"COMPONENT_ARM_DISARM in ?: no ACK x{MAX_COMMANDS}"]
