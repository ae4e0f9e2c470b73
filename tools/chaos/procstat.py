"""A process's resident memory and CPU time from ``/proc`` (Linux; psutil is not needed).

``/proc/PID/status`` ``VmRSS`` is in kB; ``/proc/PID/stat`` fields 14 and 15 (``utime``,
``stime``) are in clock ticks (``os.sysconf("SC_CLK_TCK")``), see proc(5).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Sample", "children", "least_squares_slope", "sample"]

_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True, slots=True)
class Sample:
    """One reading of a process."""

    rss_mb: float
    cpu_s: float


def sample(pid: int) -> Sample | None:
    """Read ``pid``'s RSS (MB) and user + system CPU (s); ``None`` if it is gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None
    rss_kb = 0
    for line in status.splitlines():
        if line.startswith("VmRSS:"):
            rss_kb = int(line.split()[1])
            break
    fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) "; field 3 is fields[0]
    cpu = (int(fields[11]) + int(fields[12])) * _TICK_S
    return Sample(rss_kb / 1024.0, cpu)


def children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (``/proc/PID/task/*/children``)."""
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*/children"):
            try:
                kids = [int(x) for x in task.read_text().split()]
            except (FileNotFoundError, ProcessLookupError, ValueError):
                continue
            out += kids
            todo += kids
    return out


def cmdline(pid: int) -> list[str]:
    """``pid``'s command line (empty if it is gone)."""
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except (FileNotFoundError, ProcessLookupError):
        return []
    return [x.decode(errors="replace") for x in raw.split(b"\0") if x]


def least_squares_slope(ys: list[float]) -> float:
    """The least-squares slope of ``ys`` against 0, 1, 2, ... (0 for fewer than 2 points)."""
    n = len(ys)
    if n < 2:
        return 0.0
    mx = (n - 1) / 2.0
    my = sum(ys) / n
    num = sum((i - mx) * (y - my) for i, y in enumerate(ys))
    den = sum((i - mx) ** 2 for i in range(n))
    return num / den
