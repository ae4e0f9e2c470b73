"""iter_tlog_file streams the file in chunks: the same messages and counts as the whole bytes."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from companion.features import mavlink_sources as ms
from companion.mavlink.dialect import mavlink2 as M
from groundlink.tlog import encode_record
from tools.bench import replay as bench


def _tlog(path: Path) -> bytes:
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    out = b""
    for i in range(300):
        if i % 3 == 0:
            frame = mav.heartbeat_encode(2, 3, 0, 0, 4).pack(mav)
        else:
            frame = mav.attitude_encode(i * 100, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0).pack(mav)
        out += encode_record(1_700_000_000_000_000 + i * 100_000, frame)
        if i % 50 == 7:
            out += b"\x00garbage\xfe\x09junk"  # bad pieces between records
    path.write_bytes(out)
    return out


def _no_whole_reads(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(self: Path) -> bytes:
        raise AssertionError(f"{self} read whole")

    monkeypatch.setattr(Path, "read_bytes", refuse)


@pytest.mark.parametrize("chunk", [1, 7, 4096, 1 << 20])
def test_file_is_streamed_with_the_same_results(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, chunk: int
) -> None:
    data = _tlog(tmp_path / "t.tlog")
    whole_st = ms.DecodeStats()
    whole = [(m.get_type(), t) for m, t in ms.iter_tlog(data, whole_st)]
    monkeypatch.setattr(ms, "CHUNK_BYTES", chunk)
    _no_whole_reads(monkeypatch)
    st = ms.DecodeStats()
    streamed = [(m.get_type(), t) for m, t in ms.iter_tlog_file(tmp_path / "t.tlog", st)]
    assert streamed == whole and len(whole) > 250  # garbage costs a few records, as pymavlink
    assert st == whole_st and st.bad > 0


def test_the_replay_bench_streams_the_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "t.tlog"
    data = _tlog(path)
    _no_whole_reads(monkeypatch)
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    assert bench.run(parser.parse_args([str(path), "--repeat", "1", "--vehicles", "0"])) == 0
    out = capsys.readouterr().out
    assert f"({len(data)} bytes, {len(list(ms.iter_tlog(data)))} messages" in out
    assert "groundlink replay --rate max (core)" in out
