"""The demo's link flags: one drone on a pty serial link, the mock's autopilot flavour."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.config import load_config
from tools._cli import ToolError
from tools.demo import DEFAULT_CONFIG, DEFAULT_SCENARIO, build_parser, write_run_config
from tools.demo_links import describe_links, mock_link_args, pty_link, use_serial


def test_serial_drone_config_and_mock_arguments(tmp_path: Path) -> None:
    cfg = tmp_path / "swarm.toml"
    write_run_config(DEFAULT_CONFIG, cfg, 500, tmp_path, DEFAULT_SCENARIO)
    link = pty_link(tmp_path, 2)
    assert use_serial(cfg, 2, link) == f"serial:{link}:921600"
    drones = {d.drone_id: d.vehicle for d in load_config(cfg).drones}
    assert drones[2] == f"serial:{link}:921600"
    assert drones[1] == "udpin:127.0.0.1:15040" and drones[3] == "udpin:127.0.0.1:15042"
    assert mock_link_args(2, link, "px4") == ["--autopilot", "px4", "--serial", f"2=pty:{link}"]
    assert mock_link_args(None, None, "ardupilot") == ["--autopilot", "ardupilot"]
    line = describe_links(drones)
    assert f"drone 2 serial serial:{link}:921600" in line and "drone 1 UDP udpin:" in line
    with pytest.raises(ToolError, match="no \\[\\[drone\\]\\] id = 9"):
        use_serial(cfg, 9, link)


def test_flags_parse() -> None:
    args = build_parser().parse_args(["--serial-drone", "2", "--autopilot", "px4"])
    assert args.serial_drone == 2 and args.autopilot == "px4"
    assert build_parser().parse_args([]).autopilot == "ardupilot"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--autopilot", "inav"])
