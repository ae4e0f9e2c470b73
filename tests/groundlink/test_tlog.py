"""The tlog reader returns exactly what pymavlink returns, and never crashes on bad bytes."""

from __future__ import annotations

import collections
import random
import struct
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavutil
from pymavlink.generator.mavcrc import x25crc_slow

from companion.mavlink.dialect import crc_mcrf4xx, decode_frame, mavlink2, message_name
from groundlink.synth import SwarmSpec, swarm_tlog
from groundlink.tlog import (
    StreamParser,
    TlogCounts,
    TlogError,
    encode_record,
    iter_tlog,
    read_tlog,
)

pytestmark = pytest.mark.usefixtures("mavutil_v2")


def pymavlink_counts(path: Path, *, streaming: bool = False) -> tuple[dict[str, int], list[str]]:
    """Message counts (BAD_DATA excluded) and the type sequence pymavlink's reader returns."""
    conn: Any = (
        mavutil.mavlogfile(str(path)) if streaming else mavutil.mavlink_connection(str(path))
    )
    counts: collections.Counter[str] = collections.Counter()
    order: list[str] = []
    while True:
        msg = conn.recv_match()
        if msg is None:
            break
        if msg.get_type() != "BAD_DATA":
            counts[msg.get_type()] += 1
            order.append(msg.get_type())
    conn.close()
    return dict(counts), order


def test_tlog_data_0_counts_equal_pymavlink(tlog_data_0: Path) -> None:
    frames, summary = read_tlog(tlog_data_0.read_bytes())
    assert summary.total == 1426
    assert len(summary.by_type) == 30
    assert summary.bad_bytes == 0
    assert summary.truncated_bytes == 0
    theirs, order = pymavlink_counts(tlog_data_0)
    assert dict(summary.by_type) == theirs
    assert [message_name(f.msgid) for f in frames] == order
    assert summary.duration_s == pytest.approx(11.5, abs=0.1)


def test_small_tlog_counts_equal_pymavlink(small_tlog: Path) -> None:
    _, summary = read_tlog(small_tlog.read_bytes())
    assert summary.total == 35912
    assert len(summary.by_type) == 46
    by_type = dict(summary.by_type)
    assert by_type["BATTERY_STATUS"] == 792
    assert by_type["SYS_STATUS"] == 528
    assert by_type["VFR_HUD"] == 3060
    assert by_type["ATTITUDE"] == 5245
    assert summary.bad_chunks == 4  # pymavlink reports 4 BAD_DATA pieces in this file
    assert summary.bad_bytes > 0
    theirs, _ = pymavlink_counts(small_tlog)
    assert by_type == theirs


def test_decode_frame_matches_pymavlink_decode(tlog_data_0: Path) -> None:
    frames, _ = read_tlog(tlog_data_0.read_bytes())
    mav = mavlink2.MAVLink(None)
    for f in frames:
        ours = decode_frame(f.raw)
        theirs = mav.decode(bytearray(f.raw))
        assert ours.to_dict() == theirs.to_dict()
        assert ours.get_srcSystem() == theirs.get_srcSystem()
        assert ours.get_seq() == theirs.get_seq()


@given(st.binary(max_size=300))
def test_crc_matches_pymavlink(data: bytes) -> None:
    assert crc_mcrf4xx(data) == x25crc_slow(data).crc


def test_mixed_v1_v2_counts_equal_pymavlink(tmp_path: Path) -> None:
    data = swarm_tlog(SwarmSpec(n_vehicles=4, duration_s=2.0, mavlink1_every=2))
    path = tmp_path / "mixed.tlog"
    path.write_bytes(data)
    _, summary = read_tlog(data)
    assert summary.v1_frames > 0 and summary.v2_frames > 0
    assert summary.bad_bytes == 0
    theirs, _ = pymavlink_counts(path)
    assert dict(summary.by_type) == theirs


def test_truncated_last_record_is_counted(tmp_path: Path) -> None:
    full = swarm_tlog(SwarmSpec(n_vehicles=2, duration_s=1.0))
    _, whole = read_tlog(full)
    cut = full[:-5]
    _, summary = read_tlog(cut)
    assert summary.total == whole.total - 1
    assert summary.truncated_bytes > 0
    assert summary.bad_bytes == len(cut) - sum(8 + len(f.raw) for f in read_tlog(cut)[0])
    path = tmp_path / "cut.tlog"
    path.write_bytes(cut)
    theirs, _ = pymavlink_counts(path, streaming=True)
    assert dict(summary.by_type) == theirs


def test_non_monotonic_timestamps_are_counted() -> None:
    frames, _ = read_tlog(swarm_tlog(SwarmSpec(n_vehicles=1, duration_s=1.0)))
    times = [f.timestamp_us for f in frames]
    times[5], times[6] = times[6] + 1000, times[5] - 1000
    data = b"".join(encode_record(t, f.raw) for t, f in zip(times, frames, strict=True))
    out, summary = read_tlog(data)
    assert summary.total == len(frames)
    assert summary.timestamp_backsteps >= 1
    assert [f.timestamp_us for f in out] == times


def test_encode_record_rejects_bad_timestamp() -> None:
    with pytest.raises(TlogError):
        encode_record(-1, b"\xfe")


def test_empty_and_garbage_inputs() -> None:
    assert read_tlog(b"")[1].total == 0
    _, summary = read_tlog(b"\x00" * 100)
    assert summary.total == 0
    assert summary.bad_bytes == 100


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=2000))
def test_random_bytes_never_crash_and_counts_are_consistent(data: bytes) -> None:
    counts = TlogCounts()
    frames = list(iter_tlog(data, counts))
    summary = counts.frozen()
    assert summary.total == len(frames) == sum(n for _, n in summary.by_type)
    assert 0 <= summary.bad_bytes <= len(data)
    frame_bytes = sum(len(f.raw) for f in frames)
    # every valid frame's bytes are good; each also owns at most one 8-byte timestamp
    assert len(data) - frame_bytes - 8 * len(frames) <= summary.bad_bytes
    assert summary.bad_bytes <= len(data) - frame_bytes
    assert 0 <= summary.truncated_bytes <= len(data)


_BASE = swarm_tlog(SwarmSpec(n_vehicles=3, duration_s=1.0, mavlink1_every=2))


@st.composite
def mutated_tlogs(draw: st.DrawFn) -> bytes:
    """A real tlog with random byte flips, deletions, insertions and a random cut."""
    data = bytearray(_BASE[: draw(st.integers(0, len(_BASE)))])
    rng = random.Random(draw(st.integers(0, 2**32 - 1)))
    for _ in range(draw(st.integers(0, 12))):
        if not data:
            break
        i = rng.randrange(len(data))
        op = rng.random()
        if op < 0.4:
            data[i] = rng.randrange(256)
        elif op < 0.7:
            del data[i : i + rng.randint(1, 30)]
        else:
            data[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 30)))
    return bytes(data)


@settings(max_examples=60, deadline=None)
@given(mutated_tlogs())
def test_mutated_tlogs_match_pymavlink_exactly(tmp_path_factory: Any, data: bytes) -> None:
    path = tmp_path_factory.mktemp("fuzz") / "m.tlog"
    path.write_bytes(data)
    frames, summary = read_tlog(data)
    theirs, order = pymavlink_counts(path, streaming=True)
    assert dict(summary.by_type) == theirs
    assert [message_name(f.msgid) for f in frames] == order
    frame_bytes = sum(len(f.raw) for f in frames)
    assert len(data) - frame_bytes - 8 * len(frames) <= summary.bad_bytes
    assert summary.bad_bytes <= len(data) - frame_bytes


def test_clean_log_has_exact_byte_accounting() -> None:
    frames, summary = read_tlog(_BASE)
    assert summary.bad_bytes == 0
    assert sum(8 + len(f.raw) for f in frames) == len(_BASE)


def test_stream_parser_handles_split_chunks_and_garbage() -> None:
    frames, _ = read_tlog(_BASE)
    stream = b"".join(f.raw for f in frames[:50])
    stream = b"\x01\x02garbage" + stream
    parser = StreamParser()
    out = []
    for i in range(0, len(stream), 7):
        out.extend(parser.feed(stream[i : i + 7], 0))
    assert [f.raw for f in out] == [f.raw for f in frames[:50]]
    assert parser.bad_bytes == 9
    corrupt = bytearray(frames[0].raw)
    corrupt[-1] ^= 0xFF
    assert StreamParser().feed(bytes(corrupt) + frames[1].raw, 0)[0].raw == frames[1].raw


def test_record_struct_is_big_endian_microseconds() -> None:
    rec = encode_record(1_600_000_000_123_456, b"\xfe\x00")
    assert struct.unpack(">Q", rec[:8])[0] == 1_600_000_000_123_456


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=600), st.lists(st.integers(1, 64), min_size=1, max_size=20))
def test_stream_parser_accounts_for_every_byte(noise: bytes, cuts: list[int]) -> None:
    frames, _ = read_tlog(_BASE)
    stream = noise + b"".join(f.raw for f in frames[:20]) + noise[: len(noise) // 2]
    parser = StreamParser()
    got = []
    pos = 0
    i = 0
    while pos < len(stream):
        step = cuts[i % len(cuts)]
        got.extend(parser.feed(stream[pos : pos + step], 0))
        pos += step
        i += 1
    assert parser.frames == len(got)
    assert parser.bad_bytes + sum(len(f.raw) for f in got) + parser.pending_bytes == len(stream)


_IDS = sorted(mavlink2.mavlink_map)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(_IDS), st.binary(max_size=255), st.booleans(), st.integers(0, 255))
def test_decode_frame_equals_pymavlink_for_any_valid_frame(
    msgid: int, payload: bytes, v1: bool, seq: int
) -> None:
    extra = mavlink2.mavlink_map[msgid].crc_extra
    if v1 and msgid < 256:
        header = bytes([0xFE, len(payload), seq, 7, 1, msgid])
    else:
        header = bytes([0xFD, len(payload), 0, 0, seq, 7, 1]) + msgid.to_bytes(3, "little")
    crc = crc_mcrf4xx(header[1:] + payload + bytes([extra]))
    frame = header + payload + crc.to_bytes(2, "little")
    ours = decode_frame(frame)
    theirs = mavlink2.MAVLink(None).decode(bytearray(frame))
    assert repr(sorted(ours.to_dict().items())) == repr(sorted(theirs.to_dict().items()))
    assert StreamParser().feed(frame, 0)[0].raw == frame


def test_ids_of_other_dialects_are_checked_like_mavutil(tmp_path: Path) -> None:
    # Regression (found by the fuzz test): a v2 ATTITUDE frame whose id byte became 223. The id
    # is not in ``ardupilotmega`` but is in ``all``, mavutil's default dialect, which rejects
    # the frame's CRC; we must count it exactly as pymavlink does.
    frames, _ = read_tlog(_BASE)
    v2 = next(f for f in frames if f.raw[0] == 0xFD and f.msgid == 30)
    bad = bytearray(v2.raw)
    bad[7] = 223
    data = _BASE + encode_record(1_600_000_000_000_000, bytes(bad))
    path = tmp_path / "other-dialect.tlog"
    path.write_bytes(data)
    ours, summary = read_tlog(data)
    theirs, order = pymavlink_counts(path, streaming=True)
    assert dict(summary.by_type) == theirs
    assert [message_name(f.msgid) for f in ours] == order
