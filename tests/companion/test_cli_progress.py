"""The shared progress display: plain lines off a terminal, nothing when disabled, rich on a tty."""

from __future__ import annotations

import io

import pytest

from companion.cli_progress import Progress, progress


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_plain_lines_are_rate_limited_and_carry_total_and_eta() -> None:
    out, clock = io.StringIO(), FakeClock()
    with progress(1000, "replay x.tlog", "frames", stream=out, every_s=5.0, clock=clock) as adv:
        for _ in range(10):
            clock.t += 1.0
            adv(100)
    lines = out.getvalue().splitlines()
    # one line once 5 s have passed, one at 10 s, and the final one is not repeated
    assert lines[0] == "replay x.tlog: 500/1000 frames (50%) elapsed 5 s, ETA 5 s"
    assert lines[-1] == "replay x.tlog: 1000/1000 frames (100%) elapsed 10 s"
    assert len(lines) == 2


def test_a_quick_job_prints_only_its_final_line_and_bytes_are_humanised() -> None:
    out, clock = io.StringIO(), FakeClock()
    with progress(3_000_000, "replay", "B", stream=out, clock=clock) as adv:
        adv(1_500_000)
        clock.t = 1.0
        adv(1_500_000)
    assert out.getvalue() == "replay: 3.0 MB/3.0 MB (100%) elapsed 1 s\n"


def test_disabled_draws_nothing_and_unknown_total_has_no_eta() -> None:
    out = io.StringIO()
    with progress(10, "quiet", enabled=False, stream=out) as adv:
        adv(10)
    assert out.getvalue() == ""
    clock = FakeClock()
    p = Progress(None, "scan", unit="files", stream=io.StringIO(), clock=clock)
    clock.t = 2.0
    p.update(7)
    assert p.eta_s() is None
    assert p.line() == "scan: 7 files elapsed 2 s"


def test_final_state_is_drawn_on_an_exception() -> None:
    out, clock = io.StringIO(), FakeClock()
    with (
        pytest.raises(RuntimeError),
        progress(4, "job", "requests", stream=out, clock=clock) as adv,
    ):
        adv(1)
        raise RuntimeError("boom")
    assert out.getvalue() == "job: 1/4 requests (25%) elapsed 0 s, ETA 0 s\n"


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_terminal_gets_a_rich_bar_with_total() -> None:
    out = Tty()
    with progress(50, "composition", "requests", stream=out) as adv:
        adv(50)
    text = out.getvalue()
    assert "composition" in text and "50/50" in text and "100%" in text
