"""The chaos matrix's live-socket runs: real ``sitl-mock`` and ``companion run`` processes.

One run per fault class, orchestrated like ``tools/demo.py`` (its run configuration, old
history, ports shifted by a free ``--port-offset`` and ``Proc`` children), with the fault done
from outside as an attacker or an unlucky operator would: ``SIGKILL`` and restart of the
leader's companion or of ``sitl-mock``, a UDP sender claiming vehicle 3's sysid to companion 3's
port, a flood of garbage/truncated/bad-CRC datagrams into every companion's vehicle and peer
port, and companions configured with a signing key the mock does not have. The outcome comes
from the companions' reports (``tools.demo.build_report``).
"""

from __future__ import annotations

import os
import random
import signal
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tools._cli import ToolError
from tools.chaos.faults import MOCK_RESTART_AT_S, SIGN_KEY_HEX, WRONG_KEY_HEX, _heartbeat
from tools.chaos.run import Outcome
from tools.demo import (
    DEFAULT_CONFIG,
    DEFAULT_SCENARIO,
    Proc,
    _py,
    build_report,
    seed_history,
    write_run_config,
)
from tools.demo_ports import GCS_PORT, PEER_BASE, VEHICLE_BASE, choose_offset

LIVE_FAULTS = ("none", "leader-kill", "mock-restart", "spoof", "flood", "wrong-key")
"""The live runs (one per fault class)."""
SPEEDUP = 15.0
TIMEOUT_S = 170.0
"""Wall-time bound of one live run (the demo's ``--timeout``)."""
LIVE_OFFSET_MIN = 16_000
"""The first port offset tried (vehicles on 30540+)."""
FAULT_AT_WALL_S = 200.0 / SPEEDUP
"""Wall seconds after the companions' T0 line at which the fault starts (T+200 s)."""
MOCK_AT_WALL_S = MOCK_RESTART_AT_S / SPEEDUP
"""... the mock restart: mid-leg 1 (:data:`tools.chaos.faults.MOCK_RESTART_AT_S`)."""


def _offset(n: int) -> int:
    """A free port offset putting every port at 30000+ (clear of the demo's and the tests')."""
    for off in range(LIVE_OFFSET_MIN, LIVE_OFFSET_MIN + 10_000, 500):
        try:
            return choose_offset(n, off)
        except ToolError:
            continue
    raise ToolError("no free UDP port offset for the live chaos runs (30000+ all in use)")


def _companion_argv(cfg: Path, run: Path, i: int) -> list[str]:
    return [_py(), "-m", "companion.cli", "run", "--config", str(cfg), "--drone", str(i),
            "--run-dir", str(run), "--timeout", str(TIMEOUT_S)]  # fmt: skip


def _mock_argv(run: Path, n: int, offset: int, key: str | None) -> list[str]:
    argv = [
        _py(),
        "-m",
        "sitl_mock.cli",
        "--swarm",
        str(n),
        "--scenario",
        str(DEFAULT_SCENARIO.resolve()),
        "--speedup",
        str(SPEEDUP),
        "--base-port",
        str(VEHICLE_BASE + offset),
        "--gcs",
        f"udpout:127.0.0.1:{GCS_PORT + offset}",
        "--record",
        str(run / "tlogs"),
        "--duration",
        str((TIMEOUT_S + 60.0) * SPEEDUP),
    ]
    return argv + (["--sign-key", key] if key else [])  # fmt: skip


def _flood(ports: list[int], seconds: float) -> int:
    """Send garbage, truncated and bad-CRC datagrams to ``ports`` for ``seconds``; the count."""
    rng = random.Random(1)
    hb = _heartbeat(1)
    n = 0
    end = time.monotonic() + seconds
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        while time.monotonic() < end:
            for p in ports:
                for data in (rng.randbytes(rng.randint(1, 1400)), hb[: rng.randint(1, 10)],
                             hb[:-1] + bytes([hb[-1] ^ 0xFF])):  # fmt: skip
                    try:
                        s.sendto(data, ("127.0.0.1", p))
                        n += 1
                    except OSError:
                        pass
            time.sleep(0.0005)
    return n


def _spoof(port: int, sysid: int, seconds: float) -> int:
    """HEARTBEATs claiming ``sysid`` from a new address to ``port``; the count."""
    n = 0
    end = time.monotonic() + seconds
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        while time.monotonic() < end:
            s.sendto(_heartbeat(sysid), ("127.0.0.1", port))
            n += 1
            time.sleep(0.0005)
    return n


def run_live_one(fault: str, say: Callable[[str], None] | None = None) -> Outcome:
    """One live run under ``fault`` (one of :data:`LIVE_FAULTS`)."""
    import tempfile

    from companion.config import load_config

    tell = say or (lambda s: None)
    t_wall = time.monotonic()
    with tempfile.TemporaryDirectory(prefix=f"chaos-live-{fault}-") as tmp:
        run = Path(tmp)
        cfg = run / "swarm.toml"
        n = len(load_config(DEFAULT_CONFIG).drones)
        offset = _offset(n)
        write_run_config(DEFAULT_CONFIG, cfg, offset, run, DEFAULT_SCENARIO.resolve())
        mock_key = None
        if fault == "wrong-key":
            text = cfg.read_text().replace("[swarm]\n", f'[swarm]\nsign_key = "{WRONG_KEY_HEX}"\n')
            cfg.write_text(text)
            mock_key = SIGN_KEY_HEX
        seed_history(cfg, run, 4, lambda s: None)
        quiet: Callable[[str], None] = lambda s: None  # noqa: E731
        comps = {i: Proc(f"companion {i}", _companion_argv(cfg, run, i),
                         run / f"companion{i}.log", relay=False, echo=quiet)
                 for i in range(1, n + 1)}  # fmt: skip
        procs: list[Proc] = list(comps.values())
        injected = 0
        try:
            t_up = time.monotonic() + 90.0
            while not all(c.seen("companion up") for c in comps.values()):
                if time.monotonic() > t_up:
                    raise RuntimeError("the companions did not start within 90 s")
                time.sleep(0.2)
            mock = Proc("sitl-mock", _mock_argv(run, n, offset, mock_key),
                        run / "sitl_mock.log", relay=False, echo=quiet)  # fmt: skip
            procs.append(mock)
            tell(f"live {fault}: flying (port offset {offset})")
            t0_wall: float | None = None
            done_fault = fault in ("none", "wrong-key")
            deadline = time.monotonic() + TIMEOUT_S
            while any(c.p.poll() is None for c in comps.values()):
                if t0_wall is None and any(c.seen("mission clock starts") for c in comps.values()):
                    t0_wall = time.monotonic()
                at_wall = MOCK_AT_WALL_S if fault == "mock-restart" else FAULT_AT_WALL_S
                if (not done_fault and t0_wall is not None
                        and time.monotonic() - t0_wall >= at_wall):  # fmt: skip
                    done_fault = True
                    if fault == "leader-kill":
                        os.kill(comps[1].p.pid, signal.SIGKILL)
                        comps[1].p.wait()
                        time.sleep(5.0)
                        comps[1] = Proc("companion 1", _companion_argv(cfg, run, 1),
                                        run / "companion1.restart.log", relay=False,
                                        echo=quiet)  # fmt: skip
                        procs.append(comps[1])
                    elif fault == "mock-restart":
                        os.kill(mock.p.pid, signal.SIGKILL)
                        mock.p.wait()
                        time.sleep(5.0)
                        mock = Proc("sitl-mock", _mock_argv(run, n, offset, mock_key),
                                    run / "sitl_mock.restart.log", relay=False,
                                    echo=quiet)  # fmt: skip
                        procs.append(mock)
                    elif fault == "spoof":
                        injected += _spoof(VEHICLE_BASE + offset + 2, 3, 10.0)
                    elif fault == "flood":
                        ports = [VEHICLE_BASE + offset + i for i in range(n)]
                        ports += [PEER_BASE + offset + i for i in range(n)]
                        injected += _flood(ports, 10.0)
                if time.monotonic() > deadline:
                    break
                time.sleep(0.2)
        finally:
            for p in reversed(procs):
                p.stop()
        rep = build_report(run, n, {"speedup": SPEEDUP})
        logs = "\n".join(p.read_text(errors="replace") for p in sorted(run.glob("companion*.log")))
    return _outcome(fault, rep, logs, injected, time.monotonic() - t_wall)


def _outcome(fault: str, rep: dict[str, Any], logs: str, injected: int, wall: float) -> Outcome:
    drones = rep.get("drones") or []
    landed = [d for d in drones if d.get("delivered")]
    n = len(drones) or 5
    delivered = "yes" if drones and len(landed) == n else (
        f"partial {len(landed)}/{n}" if landed else "no")  # fmt: skip
    lines = logs.splitlines()
    warns = [ln for ln in lines if " WARNING " in ln or " ERROR " in ln]
    return Outcome(
        fault=f"live:{fault}",
        what=f"live sockets: {fault}",
        delivered=delivered,
        companions_done=bool(rep.get("success")),
        on_time=bool(rep.get("on_time")) and delivered == "yes",
        delivery_s=rep.get("delivery_s"),
        history_rows=0,
        feature_vectors=0,
        warnings=len(warns),
        alerts=len(warns),
        lines=len(lines),
        first_line=(warns[0] if warns else (lines[-1] if lines else ""))[-160:],
        rejected=0,
        injected=injected,
        wall_s=wall,
    )


def run_live(faults: str | None, say: Callable[[str], None] | None = None) -> list[Outcome]:
    """The live runs named in ``faults`` (comma-separated; default :data:`LIVE_FAULTS`)."""
    names = [x for x in (faults or ",".join(LIVE_FAULTS)).split(",") if x]
    bad = [x for x in names if x not in LIVE_FAULTS]
    if bad:
        raise ValueError(f"--live-faults: unknown {', '.join(bad)}; choose from "
                         f"{','.join(LIVE_FAULTS)}")  # fmt: skip
    return [run_live_one(x, say) for x in names]
