"""The shared command-line conventions: log format (UTC timestamps), levels, error lines."""

from __future__ import annotations

import logging
import re
import time

import pytest

from companion.cli_common import (
    error_line,
    log_message,
    output,
    progress_enabled,
    reset_logging,
    setup_logging,
)

LINE = re.compile(r"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d)\.\d{3}Z INFO companion\.d3: link up$")


def test_log_lines_carry_a_utc_timestamp(capsys: pytest.CaptureFixture[str]) -> None:
    setup_logging(0)
    before = time.gmtime()
    logging.getLogger("companion.d3").info("link up")
    line = capsys.readouterr().err.strip()
    m = LINE.match(line)
    assert m, line
    stamp = time.strptime(m.group(1), "%Y-%m-%d %H:%M:%S")
    assert abs(time.mktime(stamp) - time.mktime(before)) < 5  # UTC, not local time
    assert log_message(line) == "link up"


def test_levels_and_progress_follow_the_verbosity(capsys: pytest.CaptureFixture[str]) -> None:
    ours, theirs = logging.getLogger("sitl_mock.vehicle"), logging.getLogger("asyncio")
    setup_logging(-1)
    ours.info("hidden")
    ours.warning("shown")
    assert not progress_enabled()
    setup_logging(1)
    ours.debug("debug shown")
    theirs.debug("library debug hidden")
    assert progress_enabled()
    setup_logging(2)
    theirs.debug("library debug shown")
    err = capsys.readouterr().err
    assert "hidden" not in err
    assert "shown" in err and "debug shown" in err and "library debug shown" in err


def test_setup_twice_installs_one_handler(capsys: pytest.CaptureFixture[str]) -> None:
    setup_logging(0)
    setup_logging(0)
    logging.getLogger("tools").info("once")
    assert capsys.readouterr().err.count("once") == 1


def test_errors_are_one_line_and_output_goes_to_stdout(capsys: pytest.CaptureFixture[str]) -> None:
    error_line("companion", "bad\nvalue")
    output("table row")
    cap = capsys.readouterr()
    assert cap.err == "companion: error: bad value\n"
    assert cap.out == "table row\n"


def test_a_closed_pipe_ends_quietly(capsys: pytest.CaptureFixture[str]) -> None:
    from companion.cli_errors import run_reporting_errors
    from tools._cli import run_guarded

    def boom() -> int:
        raise BrokenPipeError(32, "Broken pipe")

    assert run_guarded(boom, "tool") == 141
    assert run_reporting_errors("companion", boom, ()) == 141
    assert capsys.readouterr().err == ""


def test_reset_undoes_the_setup(capsys: pytest.CaptureFixture[str]) -> None:
    setup_logging(-1)
    reset_logging()
    assert progress_enabled()
    logging.getLogger("companion").info("not configured: dropped")
    assert capsys.readouterr().err == ""
