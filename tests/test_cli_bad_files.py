"""Bad files and taken ports in sitl-mock, groundlink and tools.skyway: one line, exit 2."""

from __future__ import annotations

import os
import socket
from collections.abc import Callable
from pathlib import Path

import pytest

from groundlink.cli import main as groundlink_main
from sitl_mock.cli import main as mock_main
from tools.skyway import main as skyway_main

Main = Callable[[list[str]], int]
PORT = 31700  # this file's ports: 31700..31709


def _one_line(capsys: pytest.CaptureFixture[str], main: Main, argv: list[str]) -> str:
    assert main(argv) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if " INFO " not in ln]
    assert len(err) == 1 and ": error: " in err[0] and "Traceback" not in err[0], err
    return err[0]


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    (tmp_path / "bad.json").write_text('{"nodes": [1, 2', encoding="utf-8")
    (tmp_path / "random.bin").write_bytes(b"\xff\xfe" + os.urandom(4000))
    (tmp_path / "afile").write_text("x", encoding="utf-8")
    return {p.name: p for p in tmp_path.iterdir()}


@pytest.mark.parametrize(
    ("main", "argv"),
    [
        (skyway_main, ["info", "--network"]),
        (skyway_main, ["route", "--from", "0", "--to", "1", "--network"]),
        (mock_main, ["--duration", "1", "--network"]),
    ],
)
@pytest.mark.parametrize(("name", "words"), [("bad.json", "not JSON"), ("random.bin", "UTF-8")])
def test_bad_network_file(
    capsys: pytest.CaptureFixture[str],
    files: dict[str, Path],
    main: Main,
    argv: list[str],
    name: str,
    words: str,
) -> None:
    line = _one_line(capsys, main, [*argv, str(files[name])])
    assert str(files[name]) in line and words in line


def test_mock_scenario_of_random_bytes(
    capsys: pytest.CaptureFixture[str], files: dict[str, Path]
) -> None:
    line = _one_line(capsys, mock_main, ["--duration", "1", "--scenario", str(files["random.bin"])])
    assert str(files["random.bin"]) in line


@pytest.mark.parametrize("flag", ["--record", "--truth"])
def test_mock_output_under_a_file(
    capsys: pytest.CaptureFixture[str], files: dict[str, Path], flag: str
) -> None:
    target = files["afile"] if flag == "--record" else files["afile"] / "truth.json"
    line = _one_line(capsys, mock_main, ["--duration", "1", flag, str(target)])
    assert line.endswith(f"{flag}: {files['afile']} exists and is not a directory")


def test_mock_bind_address_not_here(capsys: pytest.CaptureFixture[str]) -> None:
    line = _one_line(capsys, mock_main, ["--duration", "1", "--bind", "192.0.2.7"])
    assert line.endswith("--bind 192.0.2.7 is not an address of this machine")


@pytest.mark.parametrize("command", ["record", "monitor"])
def test_groundlink_listen_port_in_use(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, command: str
) -> None:
    listen = f"udpin:127.0.0.1:{PORT}"
    argv = [command, "--listen", listen, "--duration", "1"]
    argv += ["--out", str(tmp_path / "x.tlog")] if command == "record" else ["--plain"]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", PORT))
        line = _one_line(capsys, groundlink_main, argv)
    assert f"--listen {listen} is already in use" in line


def test_groundlink_record_out_under_a_file(
    capsys: pytest.CaptureFixture[str], files: dict[str, Path]
) -> None:
    out = files["afile"] / "x.tlog"
    argv = ["record", "--listen", f"udpin:127.0.0.1:{PORT + 1}", "--out", str(out)]
    line = _one_line(capsys, groundlink_main, [*argv, "--duration", "1"])
    assert line.endswith(f"--out: {files['afile']} exists and is not a directory")
