"""The demo skips a port block another swarm's vehicle is sending to (loopback sender)."""

from __future__ import annotations

import socket
import threading

import pytest

from tools._cli import ToolError
from tools.demo_ports import VEHICLE_BASE, block_ports, choose_offset, probe_ports

BASE = 31000 - VEHICLE_BASE  # offsets in the 30000+ range, clear of the demo's own


def _sender(port: int, stop: threading.Event) -> threading.Thread:
    def run() -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            while not stop.is_set():
                s.sendto(b"\xfd\x09", ("127.0.0.1", port))  # a vehicle keeps sending
                stop.wait(0.02)
        finally:
            s.close()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def test_a_block_receiving_datagrams_is_skipped_and_said() -> None:
    off_a, off_b = BASE, BASE + 200
    stop = threading.Event()
    t = _sender(block_ports(2, off_a)[1], stop)  # drone 2's vehicle port of block A
    notes: list[str] = []
    try:
        got = choose_offset(2, None, say=notes.append, offsets=(off_a, off_b))
    finally:
        stop.set()
        t.join(timeout=2.0)
    assert got == off_b
    assert len(notes) == 1 and f"port offset {off_a} skipped" in notes[0]
    assert (
        f"UDP port {VEHICLE_BASE + off_a + 1} is receiving datagrams (from 127.0.0.1:" in notes[0]
    )


def test_a_silent_block_is_used() -> None:
    notes: list[str] = []
    assert choose_offset(1, None, say=notes.append, offsets=(BASE + 400,)) == BASE + 400
    assert notes == []


def test_a_forced_offset_that_is_being_sent_to_is_an_error() -> None:
    stop = threading.Event()
    t = _sender(VEHICLE_BASE + BASE + 600, stop)
    try:
        with pytest.raises(ToolError, match="receiving datagrams"):
            choose_offset(1, BASE + 600)
    finally:
        stop.set()
        t.join(timeout=2.0)


def test_probe_reports_a_taken_port() -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    try:
        taken, heard = probe_ports([port], 0.05)
    finally:
        s.close()
    assert taken == [port] and heard == {}
