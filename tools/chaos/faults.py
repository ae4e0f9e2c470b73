"""The chaos matrix's faults: what each does to a :class:`~companion.sim.faults.ChaosSwarm`.

Each fault is a :class:`Fault` whose ``step(sw, t_s)`` is called after every simulation step
with ``t_s`` the mission clock (vehicle seconds since the plan's T0, ``None`` before it). Times
of companion-side faults (stopped 20 s, link lost 5 s) are in companion seconds, as a
``SIGSTOP`` of a live companion beside ``sitl-mock --speedup 15`` would be (20 companion s =
300 vehicle s at speed-up 15).
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass, field

from companion.mavlink.dialect import mavlink2
from companion.sim.faults import ChaosSwarm

MID_LEG_S = 200.0
"""Mission-clock time of the mid-leg faults (leg 1 runs T+0 to ~T+450 s in the demo)."""
MOCK_RESTART_AT_S = 75.0
"""Mission-clock time of the mock restart: mid-leg 1 (0-18-118 is flown T+0 to ~T+150 s; at
T+200 s, the time of the other mid-leg faults, the swarm already charges at node 118)."""
RESTART_AFTER_S = 5.0
"""Companion seconds between a kill and the restart."""
FLOOD_S = 10.0
"""Companion seconds of the datagram flood."""
FLOOD_PER_STEP = 3
"""Datagrams of each kind per drone per step during the flood (peer and vehicle)."""
SPOOF_S = 10.0
"""Companion seconds the spoofer sends."""
SIGN_KEY_HEX = "11" * 32
"""The vehicles' signing key in the signing faults."""
WRONG_KEY_HEX = "22" * 32
"""The companions' (wrong) key in the wrong-key fault."""


@dataclass
class Fault:
    """One row of the matrix: its name, what it does and its per-step action."""

    name: str
    what: str
    act: Callable[[Fault, ChaosSwarm, float | None], None] = lambda f, sw, t: None
    peer_loss: float = 0.0
    peer_dup: float = 0.0
    peer_jitter_s: float = 0.0
    vehicle_key_hex: str | None = None
    """The vehicles sign with this key (the companions get ``companion_key_hex``)."""
    companion_key_hex: str | None = None
    at_s: float = MID_LEG_S
    """Mission-clock onset of the faults that use it (the mock restart)."""
    state: dict[str, float | int | bool] = field(default_factory=dict)
    onset_sim_s: float | None = None
    """When the fault began (simulated s), set by ``act``."""
    pending: bool = False
    """More to do (a restart or a resume): the run does not end before it."""

    def step(self, sw: ChaosSwarm, t_s: float | None) -> None:
        """Apply the fault after one step."""
        self.act(self, sw, t_s)

    def begin(self, sw: ChaosSwarm) -> bool:
        """Mark the onset once; ``True`` the first time."""
        if self.onset_sim_s is not None:
            return False
        self.onset_sim_s = sw.sim_s
        return True


def _leader(sw: ChaosSwarm) -> int:
    return next((d for d in sorted(sw.drones) if sw.is_leader(d)), min(sw.drones))


def _follower(sw: ChaosSwarm) -> int:
    return max(d for d in sw.drones if not sw.is_leader(d))


def _kill_restart(pick: Callable[[ChaosSwarm], int]) -> Callable[..., None]:
    def act(f: Fault, sw: ChaosSwarm, t: float | None) -> None:
        if t is None or t < MID_LEG_S:
            return
        if f.begin(sw):
            f.state["drone"] = pick(sw)
            f.state["until"] = sw.mono_s + RESTART_AFTER_S
            f.pending = True
            sw.kill(int(f.state["drone"]))
        elif f.pending and sw.mono_s >= f.state["until"]:
            sw.restart(int(f.state["drone"]))
            f.pending = False

    return act


def _stop_follower(f: Fault, sw: ChaosSwarm, t: float | None) -> None:
    if t is None or t < MID_LEG_S:
        return
    if f.begin(sw):
        f.state["drone"] = _follower(sw)
        f.state["until"] = sw.mono_s + 20.0
        f.pending = True
        sw.stop(int(f.state["drone"]))
    elif f.pending and sw.mono_s >= f.state["until"]:
        sw.resume(int(f.state["drone"]))
        f.pending = False


def _reboot_on_pad(f: Fault, sw: ChaosSwarm, t: float | None) -> None:
    # Every companion has heard its vehicle and none has a plan yet: drone 2 on the pad.
    if f.onset_sim_s is None and t is None and sw.sim_s >= 20.0:
        f.begin(sw)
        f.state["drone"] = 2
        sw.reboot_vehicle(2)


def _mock_restarted(f: Fault, sw: ChaosSwarm, t: float | None) -> None:
    if t is None or t < f.at_s:
        return
    if f.begin(sw):
        gap = RESTART_AFTER_S * sw.speedup
        for d in sw.drones:  # through the step that swaps the vehicles: the old ones are dead
            sw.vehicle_outage(d, sw.sim_s, sw.sim_s + gap + sw.step_s)
        f.state["until"] = sw.sim_s + gap
        f.pending = True
    elif f.pending and sw.sim_s >= f.state["until"]:
        for d in sw.drones:
            sw.fresh_vehicle(d)
        f.pending = False


def _link_lost(f: Fault, sw: ChaosSwarm, t: float | None) -> None:
    if t is not None and t >= MID_LEG_S and f.begin(sw):
        f.state["drone"] = 2
        sw.vehicle_outage(2, sw.sim_s, sw.sim_s + 5.0 * sw.speedup)


def _frame(sysid: int, make: Callable[[mavlink2.MAVLink], bytes]) -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return make(mav)


def _heartbeat(sysid: int, armed: bool = False) -> bytes:
    base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    return _frame(
        sysid,
        lambda m: m.heartbeat_encode(
            mavlink2.MAV_TYPE_QUADROTOR,
            mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
            base,
            0,
            mavlink2.MAV_STATE_STANDBY,
        ).pack(m),
    )


def _position(sysid: int, boot_ms: int) -> bytes:
    return _frame(
        sysid,
        lambda m: m.global_position_int_encode(boot_ms, 0, 0, 0, 0, 0, 0, 0, 0).pack(m),
    )


def _flood(f: Fault, sw: ChaosSwarm, t: float | None) -> None:
    if t is None or t < 100.0:
        return
    if f.begin(sw):
        f.state["until"] = sw.mono_s + FLOOD_S
        f.pending = True
    if not f.pending:
        return
    if sw.mono_s >= f.state["until"]:
        f.pending = False
        return
    rng = random.Random(int(sw.sim_s * 1000))
    recent = list(sw.tap.recent)
    for d in sw.drones:
        for _ in range(FLOOD_PER_STEP):
            sw.inject_peer(d, rng.randbytes(rng.randint(1, 1400)))
            if recent:
                _, real = rng.choice(recent)
                sw.inject_peer(d, real[: rng.randint(1, max(1, len(real) - 1))])
                sw.inject_peer(d, real[:-1] + bytes([real[-1] ^ 0xFF]))  # wrong HMAC
                sw.inject_peer(d, real)  # replayed
            sw.inject_vehicle(d, rng.randbytes(rng.randint(1, 280)))
            hb = _heartbeat(d)
            sw.inject_vehicle(d, hb[: rng.randint(1, len(hb) - 1)])
            sw.inject_vehicle(d, hb[:-1] + bytes([hb[-1] ^ 0xFF]))  # bad CRC


def _spoof(f: Fault, sw: ChaosSwarm, t: float | None) -> None:
    if t is None or t < MID_LEG_S:
        return
    if f.begin(sw):
        f.state["drone"] = 3
        f.state["until"] = sw.mono_s + SPOOF_S
        f.pending = True
    if f.pending:
        if sw.mono_s >= f.state["until"]:
            f.pending = False
            return
        sw.inject_vehicle(3, _heartbeat(3))
        sw.inject_vehicle(3, _position(3, int(sw.sim_s * 1000)))


def _set_keys(key: str | None) -> Callable[..., None]:
    def act(f: Fault, sw: ChaosSwarm, t: float | None) -> None:
        if f.begin(sw):
            for d in sw.drones:
                sw.set_link_key(d, key)

    return act


def matrix() -> list[Fault]:
    """Every fault of the matrix, fault-free first (fresh objects: they keep state)."""
    return [
        Fault("none", "fault-free"),
        Fault(
            "leader-kill",
            f"leader's companion killed at T+{MID_LEG_S:.0f} s, restarted {RESTART_AFTER_S:.0f}"
            " companion s later",
            _kill_restart(_leader),
        ),
        Fault(
            "follower-kill",
            f"highest-id follower killed at T+{MID_LEG_S:.0f} s, restarted "
            f"{RESTART_AFTER_S:.0f} companion s later",
            _kill_restart(_follower),
        ),
        Fault(
            "follower-stop",
            f"highest-id follower stopped (silent, state kept) 20 companion s at T+{MID_LEG_S:.0f}",
            _stop_follower,
        ),
        Fault(
            "vehicle-reboot-pad",
            "drone 2's autopilot reboots on the pad (sim 20 s)",
            _reboot_on_pad,
        ),
        Fault(
            "mock-restart",
            f"sitl-mock killed at T+{MOCK_RESTART_AT_S:.0f} s (mid-leg 1): 5 companion s silent, "
            "then fresh vehicles at the start nodes (time_boot_ms from 0)",
            _mock_restarted,
            at_s=MOCK_RESTART_AT_S,
        ),
        Fault(
            "mock-restart-node",
            f"sitl-mock killed at T+{MID_LEG_S:.0f} s (the swarm charging at node 118): 5 "
            "companion s silent, then fresh vehicles at the start nodes",
            _mock_restarted,
        ),
        Fault(
            "link-lost",
            f"drone 2's vehicle link down 5 companion s at T+{MID_LEG_S:.0f}",
            _link_lost,
        ),
        Fault(
            "peer-loss",
            "30 % peer loss, 10 % duplication, 50 ms jitter (reordering), whole run",
            peer_loss=0.3,
            peer_dup=0.1,
            peer_jitter_s=0.05,
        ),
        Fault(
            "flood",
            f"garbage, truncated, wrong-HMAC, replayed peer datagrams and garbage, truncated, "
            f"bad-CRC vehicle frames, {FLOOD_PER_STEP}/kind/drone/step for {FLOOD_S:.0f} "
            "companion s from T+100",
            _flood,
        ),
        Fault(
            "spoof",
            f"HEARTBEAT (disarmed) + GLOBAL_POSITION_INT (0,0) claiming sysid 3 into drone 3's "
            f"link each step for {SPOOF_S:.0f} companion s (no addresses in memory)",
            _spoof,
        ),
        Fault(
            "wrong-key",
            "vehicles sign with one key, companions with another",
            _set_keys(WRONG_KEY_HEX),
            vehicle_key_hex=SIGN_KEY_HEX,
        ),
        Fault(
            "no-key",
            "vehicles sign, companions have no key",
            _set_keys(None),
            vehicle_key_hex=SIGN_KEY_HEX,
        ),
    ]


NAMES = [f.name for f in matrix()]
"""The fault names (``--faults``)."""
