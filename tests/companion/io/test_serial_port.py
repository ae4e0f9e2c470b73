"""Opening serial devices (one-line errors) and the channel's bounded, whole-frame writes."""

from __future__ import annotations

import asyncio
import contextlib
import errno
import os
import tty
from pathlib import Path

import pytest
import serial

from companion.io.serial_port import SerialChannel, SerialPortError, describe_error, open_serial


@pytest.mark.parametrize(
    ("code", "words"),
    [
        (errno.ENOENT, "not found (is it plugged in?"),
        (errno.EACCES, "add your user to the dialout group"),
        (errno.EBUSY, "is busy: another program"),
        (errno.EAGAIN, "is busy: another program"),
        (errno.ENOTTY, "is not a serial device"),
        (errno.EIO, "serial device /dev/ttyX: boom"),
    ],
)
def test_errors_name_the_cure_in_one_line(code: int, words: str) -> None:
    err = describe_error("/dev/ttyX", code, "boom")
    assert words in str(err) and "\n" not in str(err)
    assert err.strerror == str(err)  # what the command lines print for an OSError
    assert err.not_found == (code == errno.ENOENT)


def test_open_missing_device(tmp_path: Path) -> None:
    with pytest.raises(SerialPortError, match="not found") as info:
        open_serial(str(tmp_path / "ttyUSB9"), 57600)
    assert info.value.not_found


def test_open_a_file_that_is_not_a_tty(tmp_path: Path) -> None:
    f = tmp_path / "plain"
    f.write_bytes(b"")
    with pytest.raises(SerialPortError, match="is not a serial device"):
        open_serial(str(f), 57600)


def test_permission_denied_names_dialout(monkeypatch: pytest.MonkeyPatch) -> None:
    def denied(self: serial.Serial) -> None:
        raise serial.SerialException(errno.EACCES, "could not open port: Permission denied")

    monkeypatch.setattr(serial.Serial, "open", denied)
    with pytest.raises(SerialPortError, match="dialout group"):
        open_serial("/dev/ttyAMA0", 921600)


async def test_writes_are_bounded_and_whole_frames(tmp_path: Path) -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    loop = asyncio.get_running_loop()
    lost: list[str] = []
    port = open_serial(os.ttyname(slave), 921600)
    ch = SerialChannel.from_port(loop, port, lambda d: None, lost.append, max_buffer_bytes=1000)
    try:
        frame = bytes([0xFD]) + bytes(99)
        dropped = 0
        for _ in range(2000):  # nobody reads the master: the pty fills, then our buffer
            dropped += ch.write_frames([frame])
        assert dropped > 0 and ch.dropped_frames == dropped
        assert ch.buffered_bytes <= 1000
        assert (ch.buffered_bytes + ch.bytes_out) % len(frame) == 0  # no frame was cut
        assert ch.write_stalls >= 1
        # the reader catches up: everything queued goes out, in whole frames
        got = bytearray()
        for _ in range(500):
            with contextlib.suppress(BlockingIOError):
                got += os.read(master, 65536)
            if ch.buffered_bytes == 0 and ch.bytes_out == len(got):
                break
            await asyncio.sleep(0.005)
        assert ch.buffered_bytes == 0
        assert len(got) == ch.bytes_out and len(got) % len(frame) == 0
        assert not lost
    finally:
        ch.close()
        os.close(master)
        os.close(slave)
    assert ch.is_closing()


async def test_master_closed_is_reported_once() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    loop = asyncio.get_running_loop()
    lost: list[str] = []
    got: list[bytes] = []
    port = open_serial(os.ttyname(slave), 57600)
    os.close(slave)  # only the channel holds the slave now
    ch = SerialChannel.from_port(loop, port, got.append, lost.append)
    os.write(master, b"\xfdhello")
    for _ in range(200):
        if got:
            break
        await asyncio.sleep(0.005)
    assert b"".join(got) == b"\xfdhello"
    os.close(master)
    for _ in range(200):
        if lost:
            break
        await asyncio.sleep(0.005)
    assert len(lost) == 1 and ("read error" in lost[0] or "end of file" in lost[0])
    assert ch.is_closing()
    assert ch.write_frames([b"x"]) == 1
