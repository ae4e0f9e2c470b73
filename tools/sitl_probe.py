"""``python -m tools.sitl_probe``: what a real ArduCopter SITL answers, as a timeline.

Starts one throwaway ``arducopter`` (``--arducopter``; instance ``-I5`` by default, so TCP 5810,
in a temporary directory, home at skyway node 0) or talks to one already running (``--port``),
then runs a scenario as a ground station would (system 255) and prints every change the
autopilot reports (:class:`tools.sitl.timeline.Timeline`) on the wall and vehicle clocks:

* ``boot``: ask for telemetry, DO_SET_MODE GUIDED, ARM every 0.5 s until accepted, disarm;
* ``flight``: ``boot``, then NAV_TAKEOFF 30 m, DO_REPOSITION, SET_POSITION_TARGET_GLOBAL_INT to
  node 18, DO_CHANGE_SPEED 20 m/s after 500 m, NAV_LAND over the pad; prints speeds and errors;
* ``reboot``: MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, reconnect, the vehicle clock after it;
* ``nan``: ARM, then NAV_TAKEOFF with NaN in params 4-6 (this crashes ArduCopter 4.0 SITL).

The facts it shows are written down in docs/real_sitl.md.
"""

from __future__ import annotations

import argparse
import math
import select
import signal
import socket
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from companion.cli_common import add_common_options, setup_logging
from companion.core.skyway import default_network
from companion.mavlink.dialect import MESSAGE_TYPES, decode_frame, mavlink2
from companion.mavlink.framing import Framer
from tools._cli import ToolError, run_guarded
from tools.sitl.layout import Home, Instance, arducopter_argv
from tools.sitl.procs import Child
from tools.sitl.summary import distance_m
from tools.sitl.timeline import Timeline, result_name
from tools.sitl_test import GROUND_AMSL_M, READY_LINE

PROG = "python -m tools.sitl_probe"
M = mavlink2
STREAMS = {1: 2.0, 24: 2.0, 193: 2.0, 245: 2.0, 33: 5.0, 147: 1.0}
"""SYS_STATUS, GPS_RAW_INT, EKF_STATUS_REPORT, EXTENDED_SYS_STATE, GLOBAL_POSITION_INT,
BATTERY_STATUS: message id -> Hz (vehicle time)."""
POSITION_ONLY = 0x0DF8
"""SET_POSITION_TARGET type_mask ignoring velocity, acceleration, yaw and yaw rate."""


class ProbeLink:
    """A blocking ground-station link over TCP (pymavlink's generated codec)."""

    def __init__(self, port: int, echo: Callable[[str], None]) -> None:
        self.port = port
        self.echo = echo
        self.mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        self.t0 = time.monotonic()
        self.timeline = Timeline()
        self.state: dict[str, Any] = {"armed": False, "rel_m": 0.0, "gs_m_s": 0.0}
        self._hb_s = -1.0
        self._connect()

    def _connect(self) -> None:
        self.sock = socket.create_connection(("127.0.0.1", self.port), timeout=5.0)
        self.sock.setblocking(False)
        self.framer = Framer()

    def t(self) -> float:
        """Wall seconds since the probe started."""
        return time.monotonic() - self.t0

    def say(self, text: str) -> None:
        """One timeline line on both clocks."""
        boot = self.timeline.boot_s
        self.echo(
            f"{self.t():7.2f} s wall | {'-' if boot is None else f'{boot:6.1f}'} s boot | {text}"
        )

    def send(self, msg: Any) -> None:
        """Send one message."""
        self.sock.sendall(bytes(msg.pack(self.mav)))

    def pump(self, duration_s: float) -> None:
        """Read (and heartbeat at 1 Hz) for ``duration_s``; EOFError when the SITL closed."""
        end = time.monotonic() + duration_s
        while (now := time.monotonic()) < end:
            if self.t() - self._hb_s >= 1.0:
                self._hb_s = self.t()
                self.send(self.mav.heartbeat_encode(6, 8, 0, 0, 4))  # GCS, INVALID, ACTIVE
            ready, _, _ = select.select([self.sock], [], [], min(0.05, end - now))
            if not ready:
                continue
            data = self.sock.recv(65536)
            if not data:
                raise EOFError(f"the SITL closed TCP {self.port}")
            for frame in self.framer.feed(data):
                if frame.msgid in MESSAGE_TYPES and frame.compid == 1:
                    self._on(decode_frame(frame.raw))

    def _on(self, msg: Any) -> None:
        for line in self.timeline.on(msg, self.t()):
            self.say(line)
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.autopilot != M.MAV_AUTOPILOT_INVALID:
            self.state["armed"] = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            self.state["mode"] = msg.custom_mode
        elif kind == "GLOBAL_POSITION_INT":
            self.state["pos"] = (msg.lat / 1e7, msg.lon / 1e7)
            self.state["rel_m"] = msg.relative_alt / 1000.0
            self.state["gs_m_s"] = math.hypot(msg.vx, msg.vy) / 100.0
        elif kind == "EXTENDED_SYS_STATE":
            self.state["landed"] = msg.landed_state
        elif kind == "COMMAND_ACK":
            self.state.setdefault("acks", []).append((msg.command, msg.result))

    def until(self, pred: Callable[[], bool], timeout_s: float) -> bool:
        """Pump until ``pred()`` or ``timeout_s``."""
        end = time.monotonic() + timeout_s
        while not pred():  # pred is evaluated once per round (it may send a command)
            if time.monotonic() >= end:
                return False
            self.pump(0.05)
        return True

    def command(self, cmd: int, *params: float, timeout_s: float = 2.0) -> int | None:
        """COMMAND_LONG (missing params are 0); the ACK's result or ``None``."""
        p = [*params, *([0.0] * (7 - len(params)))]
        self.state["acks"] = []
        self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p))
        got: list[int] = []

        def acked() -> bool:
            got.extend(r for c, r in self.state["acks"] if c == cmd)
            return bool(got)

        return got[0] if self.until(acked, timeout_s) else None

    def streams(self) -> None:
        """SET_MESSAGE_INTERVAL for :data:`STREAMS` (twice: the first can be lost at boot)."""
        for _ in range(2):
            for msgid, hz in STREAMS.items():
                self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 1e6 / hz, timeout_s=0.5)
            self.pump(0.5)

    def reconnect(self, timeout_s: float) -> None:
        """Connect again (a rebooted SITL listens again)."""
        self.sock.close()
        end = time.monotonic() + timeout_s
        while True:
            try:
                self._connect()
                return
            except OSError:
                if time.monotonic() > end:
                    raise
                time.sleep(0.2)


def boot(link: ProbeLink) -> None:
    """Telemetry, GUIDED, ARM every 0.5 s until accepted, then disarm."""
    link.pump(0.6)
    link.streams()
    link.command(M.MAV_CMD_DO_SET_MODE, 1, 4)
    t_arm = link.t()
    while link.t() < t_arm + 40:
        if link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED:
            link.say(f"ARM accepted in GUIDED after {link.t():.2f} s wall")
            break
        link.pump(0.5)
    link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)


def flight(link: ProbeLink) -> None:
    """Boot, take off, go to node 18 (DO_REPOSITION, then SET_POSITION_TARGET), land."""
    net = default_network()
    pad = (net.node(18).lat_deg, net.node(18).lon_deg)
    boot(link)
    link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    t = link.t()
    result = link.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 30)
    link.say(f"NAV_TAKEOFF (0 in p1..p6, 30 m) -> {result_name(-1 if result is None else result)}")
    link.until(lambda: link.state["rel_m"] > 29.5, 60)
    link.say(f"at {link.state['rel_m']:.1f} m after {link.t() - t:.1f} s wall")
    link.send(link.mav.command_int_encode(1, 1, 6, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, 0,
                                          int(pad[0] * 1e7), int(pad[1] * 1e7), 30.0))  # fmt: skip
    link.pump(1.0)
    lat, lon = int(pad[0] * 1e7), int(pad[1] * 1e7)
    zeros = [0.0] * 8
    link.send(link.mav.set_position_target_global_int_encode(
        0, 1, 1, 6, POSITION_ONLY, lat, lon, 30.0, *zeros))  # fmt: skip
    t_go, changed = link.t(), False

    def to_pad() -> float:
        lat_deg, lon_deg = link.state["pos"]
        return distance_m(lat_deg, lon_deg, pad[0], pad[1])

    start = to_pad()
    while link.t() < t_go + 300:
        link.pump(1.0)
        d = to_pad()
        link.say(f"{d:7.1f} m to pad, ground speed {link.state['gs_m_s']:5.2f} m/s")
        if not changed and start - d > 500:
            changed = True
            link.say(f"DO_CHANGE_SPEED 20 -> {link.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 20, -1)}")
        if d < 1.0 and link.state["gs_m_s"] < 0.3:
            break
    link.say(f"over the pad after {link.t() - t_go:.1f} s wall ({start:.0f} m)")
    link.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, pad[0], pad[1], 0)
    t_land = link.t()
    link.until(lambda: link.state.get("landed") == M.MAV_LANDED_STATE_ON_GROUND, 120)
    err = to_pad()
    link.say(f"landed {err:.2f} m from the pad, {link.t() - t_land:.1f} s wall after NAV_LAND")
    link.until(lambda: not link.state["armed"], 30)
    link.say(f"disarmed {link.t() - t_land:.1f} s wall after NAV_LAND")


def reboot(link: ProbeLink) -> None:
    """Reboot; reconnect; the vehicle clock after it."""
    link.pump(0.6)
    link.streams()
    link.pump(2.0)
    before = link.timeline.boot_s
    link.send(link.mav.command_long_encode(1, 1, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0,
                                           1, 0, 0, 0, 0, 0, 0))  # fmt: skip
    try:
        link.pump(3.0)
    except EOFError as exc:
        link.say(f"{exc} after the reboot command (vehicle clock was {before} s)")
    link.reconnect(20.0)
    link.pump(0.6)
    link.streams()
    link.say(f"reconnected: vehicle clock {link.timeline.boot_s} s (was {before} s)")


def nan(link: ProbeLink) -> None:
    """ARM, then NAV_TAKEOFF with NaN in params 4-6."""
    link.pump(0.6)
    link.until(lambda: link.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0, 20)
    link.say("NAV_TAKEOFF p4..p6 = NaN")
    try:
        result = link.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 30)
        link.pump(2.0)
        link.say(f"still connected; ACK {result}")
    except (EOFError, ConnectionResetError) as exc:
        link.say(f"connection lost: {exc}")


SCENARIOS: dict[str, Callable[[ProbeLink], None]] = {
    "boot": boot, "flight": flight, "reboot": reboot, "nan": nan,
}  # fmt: skip


def _run(args: argparse.Namespace) -> int:
    echo: Callable[[str], None] = lambda text: print(text, flush=True)  # noqa: E731
    child: Child | None = None
    tmp: tempfile.TemporaryDirectory[str] | None = None
    signal.signal(signal.SIGTERM, lambda s, f: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        if args.arducopter is not None:
            tmp = tempfile.TemporaryDirectory(prefix="sitl-probe-")
            node = default_network().node(0)
            inst = Instance(args.instance, Home(node.lat_deg, node.lon_deg, GROUND_AMSL_M),
                            Path(tmp.name), drone=1)  # fmt: skip
            argv = arducopter_argv(args.arducopter, inst, args.defaults, args.speedup)
            child = Child("sitl", argv, inst.workdir, inst.workdir / "sitl.log")
            end = time.monotonic() + 20
            while not any(READY_LINE in ln for ln in child.lines()):
                if not child.alive() or time.monotonic() > end:
                    raise ToolError(f"SITL did not start: {(child.lines() or ['?'])[-1]}")
                time.sleep(0.1)
            port = inst.tcp_port
        else:
            port = args.port
        echo(f"# {args.scenario} on tcp:127.0.0.1:{port}")
        SCENARIOS[args.scenario](ProbeLink(port, echo))
    finally:
        if child is not None:
            child.stop(signal.SIGTERM, 2.0)
            crash = [ln for ln in child.lines() if "ERROR" in ln or "exception" in ln]
            if crash:
                echo(f"# SITL printed: {crash[-1]}")
        if tmp is not None:
            tmp.cleanup()
    return 0


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0].strip("`"))
    p.add_argument("scenario", choices=list(SCENARIOS), help="what to probe")
    p.add_argument("--arducopter", type=Path, help="start this SITL binary (else use --port)")
    p.add_argument("--defaults", type=Path, help="SITL defaults file (copter.parm)")
    p.add_argument("--instance", type=int, default=5, help="-I for the started SITL (5)")
    p.add_argument("--speedup", type=float, default=5.0, help="SITL --speedup (5)")
    p.add_argument("--port", type=int, default=5760, help="TCP port of a running SITL (5760)")
    add_common_options(p)
    return p


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    args = build_parser(prog).parse_args(argv)
    setup_logging(args)
    return run_guarded(lambda: _run(args), prog)


if __name__ == "__main__":
    sys.exit(main())
