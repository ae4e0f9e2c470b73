"""Typed decoders: one rule for unknown values, per the MAVLink spec."""

from __future__ import annotations

import pytest

from companion.mavlink import decode
from companion.mavlink.dialect import mavlink2 as m
from companion.mavlink.modes import MAV_AUTOPILOT_ARDUPILOTMEGA

U16 = decode.UINT16_MAX


def _sys(mv: int, ca: int, pct: int) -> object:
    return m.MAVLink_sys_status_message(7, 7, 5, 500, mv, ca, pct, 0, 0, 0, 0, 0, 0)


def test_sys_status_known_values_and_charging() -> None:
    st = decode.sys_status(_sys(12600, 1234, 77))
    assert st.battery == decode.Battery(12.6, 12.34, 77.0)
    assert st.battery.power_w == pytest.approx(12.6 * 12.34)
    assert st.unhealthy_sensors == 2 and st.load_pct == 50.0
    charging = decode.sys_status(_sys(12600, -250, 77)).battery
    assert charging.current_a == -2.5 and charging.power_w == pytest.approx(-31.5)


@pytest.mark.parametrize(
    ("mv", "ca", "pct", "expected"),
    [(U16, 100, 50, decode.Battery(None, 1.0, 50.0)),
     (0, 100, 50, decode.Battery(None, 1.0, 50.0)),
     (11000, -1, 50, decode.Battery(11.0, None, 50.0)),
     (11000, -2, 50, decode.Battery(11.0, -0.02, 50.0)),
     (11000, 0, -1, decode.Battery(11.0, 0.0, None))],
)  # fmt: skip
def test_sys_status_unknowns(mv: int, ca: int, pct: int, expected: decode.Battery) -> None:
    b = decode.sys_status(_sys(mv, ca, pct)).battery
    assert b == expected
    assert (b.power_w is None) == (expected.voltage_v is None or expected.current_a is None)


def test_battery_status_cells_and_unknowns() -> None:
    msg = m.MAVLink_battery_status_message(
        id=0, battery_function=0, type=0, temperature=2500,
        voltages=[4000, 4000, 4100] + [U16] * 7, current_battery=-1, current_consumed=-1,
        energy_consumed=-1, battery_remaining=-1, time_remaining=0, charge_state=2,
        voltages_ext=[4200, 0, 0, 0], mode=0, fault_bitmask=0,
    )  # fmt: skip
    bs = decode.battery_status(msg)
    assert bs.cell_voltages_v == (4.0, 4.0, 4.1, 4.2)
    assert bs.battery.voltage_v == pytest.approx(16.3)
    assert bs.battery.current_a is None and bs.battery.remaining_pct is None
    assert bs.consumed_mah is None and bs.consumed_hj is None and bs.charge_state == 2
    none = m.MAVLink_battery_status_message(1, 0, 0, 0, [U16] * 10, -300, 5, 6, 40)
    nb = decode.battery_status(none)
    assert nb.battery_id == 1 and nb.battery.voltage_v is None and nb.cell_voltages_v == ()
    assert (
        nb.battery.current_a == -3.0 and nb.consumed_mah == 5.0 and nb.battery.remaining_pct == 40
    )


def test_gps_raw_unknowns() -> None:
    known = decode.gps_raw(
        m.MAVLink_gps_raw_int_message(
            0, 3, -353632621, 1491652374, 584000, 120, 180, 1250, 9000, 12
        )
    )
    assert (known.fix_type, known.satellites, known.eph_m, known.epv_m) == (3, 12, 1.2, 1.8)
    assert known.lat_deg == pytest.approx(-35.3632621) and known.alt_m == 584.0
    assert known.ground_speed_m_s == 12.5 and known.course_deg == 90.0
    unknown = decode.gps_raw(m.MAVLink_gps_raw_int_message(0, 0, 0, 0, 0, U16, U16, U16, U16, 255))
    assert (unknown.satellites, unknown.eph_m, unknown.epv_m) == (None, None, None)
    assert unknown.ground_speed_m_s is None and unknown.course_deg is None


def test_position_hud_attitude() -> None:
    pos = decode.global_position(
        m.MAVLink_global_position_int_message(5000, 10, 20, 30000, 12000, 100, -200, 50, U16)
    )
    assert pos.heading_deg is None and pos.relative_alt_m == 12.0 and pos.has_position
    assert (pos.vel_n_m_s, pos.vel_e_m_s, pos.vel_d_m_s) == (1.0, -2.0, 0.5)
    assert not decode.global_position(
        m.MAVLink_global_position_int_message(0, 0, 0, 0, 0, 0, 0, 0, 9000)
    ).has_position
    hud = decode.vfr_hud(m.MAVLink_vfr_hud_message(11.0, 10.0, 90, 55, 30.0, -0.5))
    assert (hud.airspeed_m_s, hud.groundspeed_m_s, hud.throttle_pct, hud.climb_m_s) == (
        11.0,
        10.0,
        55.0,
        -0.5,
    )
    att = decode.attitude(m.MAVLink_attitude_message(7, 0.1, 0.2, 0.3, 0.01, 0.02, 0.03))
    assert att.yaw_rad == pytest.approx(0.3) and att.yaw_rate_rad_s == pytest.approx(0.03)


def test_heartbeat_ekf_extended() -> None:
    hb = decode.heartbeat(
        m.MAVLink_heartbeat_message(2, MAV_AUTOPILOT_ARDUPILOTMEGA, 128 | 1, 4, 4, 3)
    )
    assert hb.armed and hb.mode == "GUIDED" and hb.mav_type == 2 and hb.system_status == 4
    ekf = decode.ekf_status(m.MAVLink_ekf_status_report_message(0x1F, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6))
    assert ekf.flags == 0x1F and ekf.compass_variance == pytest.approx(0.4)
    ext = decode.extended_sys_state(m.MAVLink_extended_sys_state_message(0, 2))
    assert ext.landed_state == 2 and ext.vtol_state == 0
