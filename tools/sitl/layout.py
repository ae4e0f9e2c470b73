"""Where each ArduCopter SITL instance lives, and its command line (pure).

ArduPilot SITL instance ``-I i`` serves SERIAL0 on TCP ``5760 + 10 i`` (it waits there for a
client before the simulation starts) and SERIAL1 on ``5762 + 10 i``, and writes ``eeprom.bin``,
``logs/`` and ``terrain/`` in its working directory, so every instance gets its own directory.
Sources: ArduPilot Dev docs, "UARTs and the Console" (SITL: SERIAL0 ``tcp:localhost:5760:wait``,
SERIAL1 ``tcp:localhost:5762``, SERIAL2 ``tcp:localhost:5763``) and the binary's ``--help``
(``-I``: "adds 10*instance to all port numbers"); seen on the real binary: docs/real_sitl.md.

Examples
--------
>>> a, b = plan_instances(2, Home(40.0, -73.0, 10.0), Path("/tmp/run"))
>>> (a.index, a.tcp_port, a.watch_port, b.tcp_port, b.watch_port)
(0, 5760, 5762, 5770, 5772)
>>> round(b.home.lon_deg - a.home.lon_deg, 7) > 0, b.home.lat_deg == a.home.lat_deg
(True, True)
>>> arducopter_argv(Path("/x/arducopter"), b, Path("/x/copter.parm"), 5)[1:6]
['--model', '+', '--speedup', '5', '--home']
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "BASE_TCP_PORT",
    "EARTH_RADIUS_M",
    "PORT_STRIDE",
    "Home",
    "Instance",
    "arducopter_argv",
    "instance_defaults",
    "offset_deg",
    "plan_instances",
]

BASE_TCP_PORT = 5760
"""SERIAL0 of instance 0 (``--serial0 tcp:0``)."""
WATCH_PORT_OFFSET = 2
"""SERIAL1 is on ``5762 + 10 i``: a second MAVLink port, used by the independent watcher."""
PORT_STRIDE = 10
"""Every port of instance ``i`` is offset by ``10 i``."""
EARTH_RADIUS_M = 6_371_008.8
"""Mean Earth radius (the same great-circle model as :mod:`companion.core.skyway`)."""


@dataclass(frozen=True)
class Home:
    """A SITL home: ``--home lat,lon,alt,heading``."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float = 10.0
    heading_deg: float = 0.0

    def arg(self) -> str:
        """The ``--home`` argument text."""
        return f"{self.lat_deg:.7f},{self.lon_deg:.7f},{self.alt_amsl_m:g},{self.heading_deg:g}"


@dataclass(frozen=True)
class Instance:
    """One SITL instance: its ``-I`` index, ports, home, working directory and drone."""

    index: int
    home: Home
    workdir: Path
    drone: int = 1
    """The drone (companion) flying it: its id is also the instance's system id."""

    @property
    def tcp_port(self) -> int:
        """SERIAL0, the companion's link."""
        return BASE_TCP_PORT + PORT_STRIDE * self.index

    @property
    def watch_port(self) -> int:
        """SERIAL1, the watcher's link."""
        return BASE_TCP_PORT + WATCH_PORT_OFFSET + PORT_STRIDE * self.index

    @property
    def sysid(self) -> int:
        """The system id given to this instance (``SYSID_THISMAV``): its drone's id."""
        return self.drone

    @property
    def vehicle(self) -> str:
        """The companion's connection string for this instance."""
        return f"tcp:127.0.0.1:{self.tcp_port}"


def offset_deg(lat_deg: float, east_m: float, north_m: float) -> tuple[float, float]:
    """``(dlat_deg, dlon_deg)`` of a small east/north offset at latitude ``lat_deg``."""
    dlat = math.degrees(north_m / EARTH_RADIUS_M)
    dlon = math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat_deg))))
    return dlat, dlon


def plan_instances(
    n: int, pad: Home, run_dir: Path, spacing_m: float = 3.0, first: int = 0
) -> tuple[Instance, ...]:
    """``n`` instances ``-I first..first+n-1`` (drones 1..n), homes ``spacing_m`` apart
    eastwards from ``pad``.

    Parameters
    ----------
    n
        Number of instances (1..40 from -I0: ports 5760..6152).
    pad
        Instance 0's home (the source node's pad).
    run_dir
        Instance ``-I k`` runs in ``run_dir / f"sitl{k}"``.
    spacing_m
        East offset between neighbouring homes, so the simulated copters do not start on one spot.
    first
        The first ``-I`` (ports from ``5760 + 10 first``), to keep clear of another SITL.
    """
    if n < 1 or first < 0 or first + n > 40:
        raise ValueError(f"instances must be within -I0..39, got {n} from -I{first}")
    out = []
    for i in range(n):
        dlat, dlon = offset_deg(pad.lat_deg, i * spacing_m, 0.0)
        home = Home(pad.lat_deg + dlat, pad.lon_deg + dlon, pad.alt_amsl_m, pad.heading_deg)
        k = first + i
        out.append(Instance(k, home, run_dir / f"sitl{k}", drone=i + 1))
    return tuple(out)


def arducopter_argv(
    binary: Path, inst: Instance, defaults: Path | None, speedup: float
) -> list[str]:
    """The command line the issue prescribes: ``--model + --speedup S --home ... -w -I i``.

    ``-w`` wipes the instance's eeprom (parameters back to defaults); ``--defaults`` loads the
    autotest ``copter.parm`` (calibrated sensors, no RC failsafe), as ``sim_vehicle.py`` does.
    """
    argv = [str(binary), "--model", "+", "--speedup", f"{speedup:g}", "--home", inst.home.arg()]
    argv.append("-w")
    if defaults is not None:
        argv += ["--defaults", str(defaults)]
    argv.append(f"-I{inst.index}")
    return argv


def instance_defaults(base_text: str | None, sysid: int) -> str:
    """This instance's defaults file: ``base_text`` (e.g. ``copter.parm``) + ``SYSID_THISMAV``.

    Every SITL boots with SYSID_THISMAV = 1 and this 4.0 build has no ``--sysid`` option; a
    companion expects its drone id as the vehicle's system id, so each instance gets its own
    defaults file with the id appended (the autotest copter.parm does not set it).

    >>> instance_defaults("FRAME_CLASS 1\\n", 3)
    'FRAME_CLASS 1\\nSYSID_THISMAV 3\\n'
    >>> instance_defaults(None, 1)
    'SYSID_THISMAV 1\\n'
    """
    if not 1 <= sysid <= 255:
        raise ValueError(f"system id must be 1..255, got {sysid}")
    head = (base_text or "").rstrip("\n")
    return (head + "\n" if head else "") + f"SYSID_THISMAV {sysid}\n"
