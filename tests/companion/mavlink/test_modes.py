"""The one flight-mode table: decode and encode agree, and the mock's modes come from it."""

from __future__ import annotations

import pytest

from companion.mavlink import modes as m
from sitl_mock import modes as mock_modes

CUSTOM = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
AP = m.MAV_AUTOPILOT_ARDUPILOTMEGA
QUAD, FIXED_WING, ROVER, SUB, TRACKER = 2, 1, 10, 12, 5


@pytest.mark.parametrize(
    ("mav_type", "table"),
    [(QUAD, m.COPTER_MODES), (FIXED_WING, m.PLANE_MODES), (ROVER, m.ROVER_MODES),
     (SUB, m.SUB_MODES), (TRACKER, m.TRACKER_MODES)],
)  # fmt: skip
def test_ardupilot_round_trip(mav_type: int, table: dict[int, str]) -> None:
    for number, name in table.items():
        assert m.mode_name(AP, mav_type, CUSTOM, number) == name
        assert m.custom_mode_of(AP, mav_type, name.lower()) == number


def test_vehicle_class_selects_the_table() -> None:
    assert m.mode_name(AP, QUAD, CUSTOM, 10) == "CUSTOM(10)"
    assert m.mode_name(AP, FIXED_WING, CUSTOM, 10) == "AUTO"
    assert m.mode_name(AP, ROVER, CUSTOM, 4) == "HOLD"


def test_px4_round_trip() -> None:
    for main, name in m.PX4_MAIN_MODES.items():
        if main == 4:
            for sub, sub_name in m.PX4_AUTO_SUB_MODES.items():
                code = m.custom_mode_of(m.MAV_AUTOPILOT_PX4, QUAD, f"AUTO.{sub_name}")
                assert code == m.px4_custom_mode(4, sub)
                assert m.mode_name(m.MAV_AUTOPILOT_PX4, QUAD, CUSTOM, code) == f"AUTO.{sub_name}"
        else:
            code = m.custom_mode_of(m.MAV_AUTOPILOT_PX4, QUAD, name)
            assert m.mode_name(m.MAV_AUTOPILOT_PX4, QUAD, CUSTOM, code) == name


@pytest.mark.parametrize(
    ("autopilot", "name"),
    [(AP, "NOPE"), (m.MAV_AUTOPILOT_PX4, "AUTO.NOPE"), (m.MAV_AUTOPILOT_PX4, "POSCTL.X"),
     (m.MAV_AUTOPILOT_INVALID, "GUIDED")],
)  # fmt: skip
def test_unknown_names_raise(autopilot: int, name: str) -> None:
    with pytest.raises(KeyError):
        m.custom_mode_of(autopilot, QUAD, name)


def test_base_and_unknown_modes() -> None:
    assert m.mode_name(AP, QUAD, 0x50, 4) == "BASE(0x50)"
    assert m.mode_name(m.MAV_AUTOPILOT_PX4, QUAD, CUSTOM, m.px4_custom_mode(99)) == (
        f"CUSTOM({m.px4_custom_mode(99)})"
    )


def test_mock_modes_are_named_by_the_shared_table() -> None:
    for number, (name, _) in mock_modes.AP_MODES.items():
        assert m.COPTER_MODES[number] == name
    for number, (name, _) in mock_modes.PX4_MODES.items():
        assert m.mode_name(m.MAV_AUTOPILOT_PX4, QUAD, CUSTOM, number) == name
