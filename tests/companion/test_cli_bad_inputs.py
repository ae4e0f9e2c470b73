"""Every bad file or flag of ``companion run`` / ``check``: one line naming it, exit 2."""

from __future__ import annotations

import os
import re
import socket
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from companion.cli import main
from companion.config_example import new_key_hex, render_swarm_config
from companion.store.history import FlightHistory

PORT = 31540  # this file's ports: 31540.. (vehicle), 31640.. (peer)


def _config(tmp: Path, **top: str) -> Path:
    text = render_swarm_config(3, new_key_hex(), "mock")
    text = re.sub(r"1454(\d)", r"3154\1", text)
    text = re.sub(r"1554(\d)", r"3164\1", text)
    for key, value in top.items():
        text = re.sub(rf"^{key} = \S+", f'{key} = "{value}"', text, count=1, flags=re.M)
    path = tmp / "swarm.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _one_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if " INFO " not in ln]
    assert len(err) == 1 and err[0].startswith("companion: error: "), err
    assert "Traceback" not in err[0]
    return err[0]


def _run(cfg: Path) -> list[str]:
    return ["run", "--config", str(cfg), "--drone", "1", "--timeout", "5"]


@pytest.fixture
def garbage(tmp_path: Path) -> Iterator[Path]:
    path = tmp_path / "garbage.bin"
    path.write_bytes(os.urandom(4096))
    yield path


@pytest.mark.parametrize("command", ["check", "run"])
def test_garbage_network_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    (tmp_path / "net.json").write_text('{"nodes": [1, 2', encoding="utf-8")
    cfg = _config(tmp_path, network="net.json")
    argv = ["check", "--config", str(cfg)] if command == "check" else _run(cfg)
    line = _one_line(capsys, argv)
    assert "swarm.network" in line and "net.json" in line and "not JSON" in line


@pytest.mark.parametrize("command", ["check", "run"])
def test_garbage_predictor_npz(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, garbage: Path
) -> None:
    garbage.rename(tmp_path / "p.npz")
    cfg = _config(tmp_path, predictor="p.npz")
    argv = ["check", "--config", str(cfg)] if command == "check" else _run(cfg)
    line = _one_line(capsys, argv)
    assert "swarm.predictor" in line and "p.npz" in line and "not an .npz archive" in line


def test_zip_that_is_not_a_predictor(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with zipfile.ZipFile(tmp_path / "p.npz", "w") as z:
        z.writestr("header.npy", b"garbage" * 10)
    line = _one_line(capsys, ["check", "--config", str(_config(tmp_path, predictor="p.npz"))])
    assert "swarm.predictor" in line and "predictor file" in line


@pytest.mark.parametrize("command", ["check", "run"])
def test_random_bytes_config(
    capsys: pytest.CaptureFixture[str], command: str, garbage: Path
) -> None:
    argv = ["check", "--config", str(garbage)] if command == "check" else _run(garbage)
    line = _one_line(capsys, argv)
    assert str(garbage) in line and "not a TOML text file" in line


def test_random_history_database(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = _config(tmp_path)
    db = tmp_path / "history" / "drone1.sqlite"
    db.parent.mkdir()
    db.write_bytes(os.urandom(9000))
    line = _one_line(capsys, _run(cfg))
    assert str(db) in line and "not a usable history database" in line and "mv " in line


def test_history_of_another_swarm(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = _config(tmp_path)
    db = tmp_path / "history" / "drone1.sqlite"
    FlightHistory.open(db, 1, swarm_id=4242).close()
    line = _one_line(capsys, _run(cfg))
    assert f"{db} is the history of swarm 4242" in line and "configuration's swarm is" in line


def test_history_dir_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "afile").write_text("x", encoding="utf-8")
    line = _one_line(capsys, _run(_config(tmp_path, history_dir="afile")))
    assert "swarm.history_dir" in line and "exists and is not a directory" in line


@pytest.mark.parametrize(
    ("port", "key"), [(PORT, "drone[1].vehicle"), (PORT + 100, "drone[1].peer")]
)
def test_port_in_use_names_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], port: int, key: str
) -> None:
    cfg = _config(tmp_path)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))
        line = _one_line(capsys, _run(cfg))
    assert f"{key} " in line and f"127.0.0.1:{port} is already in use" in line


def test_existing_file_names_the_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "swarm.toml"
    out.write_text("keep", encoding="utf-8")
    line = _one_line(capsys, ["init-config", "--out", str(out)])
    assert str(out) in line and "--force" in line and out.read_text(encoding="utf-8") == "keep"
