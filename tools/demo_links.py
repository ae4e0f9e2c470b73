"""The demo's link choices: which drone flies over a pty serial link, which autopilot the mock
imitates, and the line of the report that says which link each drone used.

``--serial-drone N``: the mock exposes vehicle N on a new pseudo-terminal with a symlink in the
run folder (``sitl-mock --serial N=pty:RUN/droneN.pty``) and drone N's companion configuration
says ``vehicle = "serial:RUN/droneN.pty:921600"`` (the baud a flight controller's companion UART
runs at; a pty ignores it). The companion starts before the mock, so it waits for the device to
appear (the vehicle link re-opens a missing serial device every second), as a companion
computer booting before its flight controller does.
"""

from __future__ import annotations

import re
from pathlib import Path

from tools._cli import ToolError

__all__ = ["SERIAL_BAUD", "describe_links", "mock_link_args", "pty_link", "use_serial"]

SERIAL_BAUD = 921600
"""The companion UART's baud in the demo (ArduPilot's and PX4's usual companion-link rate)."""

_DRONE = re.compile(r"(?ms)^\[\[drone\]\]\s*$(?P<body>.*?)(?=^\[|\Z)")


def pty_link(run_dir: Path, drone: int) -> Path:
    """The symlink the mock makes to drone ``drone``'s pty."""
    return run_dir / f"drone{drone}.pty"


def use_serial(config: Path, drone: int, link: Path) -> str:
    """Rewrite ``config`` so drone ``drone`` uses ``serial:LINK:921600``; returns that string.

    Raises
    ------
    ToolError
        The configuration has no ``[[drone]]`` with that id and a ``vehicle`` line.
    """
    text = config.read_text(encoding="utf-8")
    where = f"serial:{link}:{SERIAL_BAUD}"
    for m in _DRONE.finditer(text):
        body = m["body"]
        if not re.search(rf"(?m)^id\s*=\s*{drone}\s*(#.*)?$", body):
            continue
        new, n = re.subn(r'(?m)^vehicle\s*=\s*"[^"]*"', f'vehicle = "{where}"', body)
        if n != 1:
            break
        config.write_text(text[: m.start("body")] + new + text[m.end("body") :], encoding="utf-8")
        return where
    raise ToolError(f"--serial-drone {drone}: no [[drone]] id = {drone} with a vehicle in {config}")


def mock_link_args(serial_drone: int | None, link: Path | None, autopilot: str) -> list[str]:
    """``sitl-mock`` arguments for the autopilot flavour and the pty serial link, if any."""
    args = ["--autopilot", autopilot]
    if serial_drone is not None and link is not None:
        args += ["--serial", f"{serial_drone}=pty:{link}"]
    return args


def describe_links(vehicles: dict[int, str]) -> str:
    """``drone 1 udpin:127.0.0.1:14540 (UDP), drone 2 serial:... (pty serial)`` for the report.

    Examples
    --------
    >>> describe_links({1: "udpin:127.0.0.1:14540", 2: "serial:/r/drone2.pty:921600"})
    'drone 1 UDP udpin:127.0.0.1:14540; drone 2 serial serial:/r/drone2.pty:921600'
    """
    kinds = {"udpin": "UDP", "udpout": "UDP", "tcp": "TCP", "serial": "serial"}
    parts = []
    for drone, where in sorted(vehicles.items()):
        scheme = where.split(":", 1)[0] if ":" in where else "serial"
        parts.append(f"drone {drone} {kinds.get(scheme, scheme)} {where}")
    return "; ".join(parts)
