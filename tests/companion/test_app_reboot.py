"""Reboot and replacement detection (companion.app.reboot) and the continuous vehicle clock."""

from __future__ import annotations

from companion.app.reboot import (
    BootClock,
    ChangeKind,
    IdentityWatch,
    disarmed_in_flight,
)
from companion.app.vehicle import VehicleView
from companion.mavlink.dialect import mavlink2 as M
from tests.companion import mavmsgs as mm


def test_time_boot_ms_going_back_is_a_reboot_and_vehicle_time_stays_continuous() -> None:
    c = BootClock()
    for ms in (100_000, 100_500, 101_000):
        assert c.on_boot_ms(ms) is None
    ch = c.on_boot_ms(1_200)
    assert ch is not None and ch.kind is ChangeKind.REBOOTED
    assert ch.vehicle_s == 101.0
    assert c.vehicle_s == 101.0 + 1.2  # no monotonic times: the new boot's uptime is counted
    c.on_boot_ms(3_200)
    assert c.vehicle_s == 103.0 + 1.2
    assert c.reboots == 1


def test_small_backward_steps_are_not_a_reboot() -> None:
    c = BootClock()
    c.on_boot_ms(50_000)
    assert c.on_boot_ms(49_200) is None  # reordered / sampled a little earlier
    assert c.vehicle_s == 50.0


def test_the_32_bit_wrap_is_not_a_reboot() -> None:
    c = BootClock()
    c.on_boot_ms(2**32 - 500)
    assert c.on_boot_ms(400) is None
    assert c.vehicle_s is not None and abs(c.vehicle_s - (2**32 + 400) / 1000.0) < 1e-6


def test_vehicle_view_keeps_its_clock_across_a_reboot_and_queues_the_change() -> None:
    v = VehicleView()
    v.on_message(mm.attitude(600_000), 1)
    v.on_message(mm.attitude(2_000), 1)
    assert v.vehicle_s == 602.0
    assert [c.kind for c in v.changes] == [ChangeKind.REBOOTED]
    v.on_message(mm.attitude(12_000), 1)
    assert v.vehicle_s == 612.0


def test_identity_change_of_autopilot_or_system_id() -> None:
    w = IdentityWatch()
    assert w.on_heartbeat(2, M.MAV_AUTOPILOT_ARDUPILOTMEGA, M.MAV_TYPE_QUADROTOR) is None
    assert w.on_heartbeat(2, M.MAV_AUTOPILOT_ARDUPILOTMEGA, M.MAV_TYPE_QUADROTOR) is None
    ch = w.on_heartbeat(2, M.MAV_AUTOPILOT_PX4, M.MAV_TYPE_QUADROTOR)
    assert ch is not None and ch.kind is ChangeKind.AUTOPILOT_CHANGED and ch.replaced
    ch = w.on_heartbeat(7, M.MAV_AUTOPILOT_PX4, M.MAV_TYPE_QUADROTOR)
    assert ch is not None and ch.kind is ChangeKind.SYSID_CHANGED


def test_frames_of_another_system_while_ours_is_silent_mean_a_replacement_once() -> None:
    w = IdentityWatch()
    w.on_heartbeat(2, M.MAV_AUTOPILOT_ARDUPILOTMEGA, M.MAV_TYPE_QUADROTOR)
    assert w.on_foreign_frames(0, link_up=True) is None
    assert w.on_foreign_frames(5, link_up=False) is None  # the outage begins
    assert w.on_foreign_frames(10, link_up=False) is None
    ch = w.on_foreign_frames(30, link_up=False)
    assert ch is not None and ch.kind is ChangeKind.SYSID_CHANGED
    assert w.on_foreign_frames(90, link_up=False) is None  # once


def test_on_a_shared_link_other_systems_do_not_mean_a_replacement() -> None:
    w = IdentityWatch()
    w.on_heartbeat(2, M.MAV_AUTOPILOT_ARDUPILOTMEGA, M.MAV_TYPE_QUADROTOR)
    w.on_foreign_frames(100, link_up=True)
    w.on_foreign_frames(180, link_up=True)  # a router hub: other drones heard all along
    assert w.shared
    w.on_foreign_frames(180, link_up=False)
    assert w.on_foreign_frames(500, link_up=False) is None


def test_disarmed_in_flight() -> None:
    assert disarmed_in_flight(True, False, armed=False, on_ground=True, pad_dist_m=500.0)
    assert disarmed_in_flight(False, True, armed=False, on_ground=True, pad_dist_m=200.0)
    assert not disarmed_in_flight(False, True, armed=False, on_ground=True, pad_dist_m=2.0)
    assert not disarmed_in_flight(True, False, armed=True, on_ground=False, pad_dist_m=500.0)
    assert not disarmed_in_flight(False, False, armed=False, on_ground=True, pad_dist_m=500.0)


def test_the_outage_is_counted_at_the_measured_rate_of_a_sped_up_vehicle() -> None:
    c = BootClock()
    for i in range(11):  # 15 vehicle s per monotonic s (sitl-mock --speedup 15)
        assert c.on_boot_ms(200_000 + 1_500 * i, mono_s=100.0 + 0.1 * i) is None
    assert c.rate is not None and abs(c.rate - 15.0) < 1e-9
    before = c.vehicle_s
    assert before is not None
    ch = c.on_boot_ms(100, mono_s=106.0)  # the last sample at mono 101.0: down 5 mono s
    assert ch is not None and ch.kind is ChangeKind.REBOOTED and ch.vehicle_s == before
    assert abs(c.last_outage_s - 75.0) < 1e-6
    assert c.vehicle_s is not None and abs(c.vehicle_s - (before + 75.0)) < 1e-6
    c.on_boot_ms(1_600, mono_s=106.1)
    assert abs(c.vehicle_s - (before + 76.5)) < 1e-6  # continuous, at the new boot's pace


def test_real_hardware_rate_one_and_the_new_boot_s_own_uptime_is_a_lower_bound() -> None:
    c = BootClock()
    for i in range(4):
        c.on_boot_ms(50_000 + 1_000 * i, mono_s=10.0 + i)
    assert c.rate == 1.0
    c.on_boot_ms(8_000, mono_s=15.0)  # 2 s of silence, but the new boot is up 8 s already
    assert c.last_outage_s == 8.0
    assert c.vehicle_s == 53.0 + 8.0


def test_without_monotonic_times_the_rate_is_one() -> None:
    c = BootClock()
    c.on_boot_ms(100_000)
    c.on_boot_ms(3_000)
    assert c.rate is None and c.vehicle_s == 100.0 + 3.0


def test_small_steps_and_wrap_with_monotonic_times_keep_their_behaviour() -> None:
    c = BootClock()
    c.on_boot_ms(50_000, mono_s=1.0)
    assert c.on_boot_ms(49_200, mono_s=1.1) is None
    assert c.vehicle_s == 50.0 and c.reboots == 0
    w = BootClock()
    w.on_boot_ms(2**32 - 500, mono_s=1.0)
    assert w.on_boot_ms(400, mono_s=2.0) is None and w.reboots == 0
    assert w.vehicle_s is not None and abs(w.vehicle_s - (2**32 + 400) / 1000.0) < 1e-6


def test_vehicle_view_counts_the_outage_from_the_receive_times() -> None:
    v = VehicleView()
    v.on_message(mm.attitude(600_000), 1, 10.0)
    v.on_message(mm.attitude(630_000), 1, 12.0)
    v.on_message(mm.attitude(2_000), 1, 14.0)  # 2 mono s down at 15 x: 30 vehicle s
    assert v.vehicle_s is not None and abs(v.vehicle_s - 660.0) < 1e-6
    assert [c.kind for c in v.changes] == [ChangeKind.REBOOTED]
