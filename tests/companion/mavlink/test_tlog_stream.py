"""The chunked tlog reader returns what the one-chunk reader does, at any chunk boundary."""

from __future__ import annotations

import random
import struct
from pathlib import Path

import pytest

from companion.mavlink.dialect import message_name
from companion.mavlink.framing import frame_header as header
from companion.mavlink.tlog_stream import TlogReadStats, iter_tlog_chunks
from groundlink.synth import SwarmSpec, swarm_tlog

_BASE = swarm_tlog(SwarmSpec(n_vehicles=2, duration_s=1.0, mavlink1_every=3))


def _read(data: bytes, chunk: int) -> tuple[list[tuple[int, bytes]], tuple[int, int, int, int]]:
    st = TlogReadStats()
    pieces = [data[i : i + chunk] for i in range(0, len(data), chunk)]
    out = list(iter_tlog_chunks(pieces, st))
    return out, (st.good_bytes, st.bad_chunks, st.truncated_bytes, st.bytes_read)


def _records(data: bytes, k: int) -> bytes:
    """The first ``k`` whole records of ``data`` (a clean tlog)."""
    frames, _ = _read(data, len(data))
    return b"".join(struct.pack(">Q", ts) + f for ts, f in frames[:k])


def test_a_record_split_at_every_offset_reads_the_same() -> None:
    two = _records(_BASE, 2)
    whole = _read(two, len(two))
    assert len(whole[0]) == 2
    for cut in range(1, len(two)):
        st = TlogReadStats()
        out = list(iter_tlog_chunks([two[:cut], b"", two[cut:]], st))
        assert (out, (st.good_bytes, st.bad_chunks, st.truncated_bytes, st.bytes_read)) == whole


@pytest.mark.parametrize("chunk", [1, 2, 7, 16, 17, 255, 4096])
def test_any_chunk_size_reads_the_same(chunk: int) -> None:
    assert _read(_BASE, chunk) == _read(_BASE, len(_BASE))


@pytest.mark.parametrize(
    "garbage",
    [b"\x00" * 1000, b"\xfd" * 40, b"\xfe\x00" * 50, bytes(random.Random(3).randbytes(3000))],
)
@pytest.mark.parametrize("chunk", [5, 64, 1 << 20])
def test_garbage_between_records_is_skipped_and_counted(garbage: bytes, chunk: int) -> None:
    clean = _records(_BASE, 40)
    data = clean[: len(clean) // 2] + garbage + clean[len(clean) // 2 :] + garbage
    out, (good, bad_chunks, _, read) = _read(data, chunk)
    ref_out, (ref_good, ref_bad, _, _) = _read(data, len(data))
    assert (out, good, bad_chunks) == (ref_out, ref_good, ref_bad)
    assert read == len(data)
    assert bad_chunks >= 1 and good <= len(clean)
    assert len(out) >= 30  # frames on both sides of the garbage survive


def test_zeros_and_random_bytes_yield_nothing_valid() -> None:
    zeros = b"\x00" * 100_000
    out, (good, bad_chunks, _, read) = _read(zeros, 4096)
    assert out == [] and good == 0 and read == len(zeros)
    assert bad_chunks == len(zeros) // 16  # pymavlink: one BAD_DATA per timestamp + 8 bytes


def test_the_reader_holds_at_most_one_chunk_and_one_record() -> None:
    chunk = 4096
    data = _BASE * 4 + b"\x00" * 50_000 + _BASE
    st = TlogReadStats()
    pieces = (data[i : i + chunk] for i in range(0, len(data), chunk))
    sum(1 for _ in iter_tlog_chunks(pieces, st))
    assert st.bytes_read == len(data)
    assert 0 < st.window_bytes_max <= chunk + 8 + 280  # + one timestamp and one largest frame


@pytest.mark.usefixtures("mavutil_v2")
@pytest.mark.parametrize("garbage", [b"\x00" * 3000, random.Random(5).randbytes(5000)])
def test_garbage_shortcuts_count_like_pymavlink(garbage: bytes, tmp_path: Path) -> None:
    from pymavlink import mavutil

    clean = _records(_BASE, 30)
    data = garbage + clean[:700] + garbage + clean[700:] + garbage
    path = tmp_path / "g.tlog"
    path.write_bytes(data)
    conn = mavutil.mavlogfile(str(path))
    theirs: list[str] = []
    while (msg := conn.recv_match()) is not None:
        theirs.append(msg.get_type())
    conn.close()
    out, (_, bad_chunks, _, _) = _read(data, 256)
    assert [message_name(header(f)[0]) for _, f in out] == [t for t in theirs if t != "BAD_DATA"]
    assert bad_chunks == theirs.count("BAD_DATA")
