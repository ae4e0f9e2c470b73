"""``swarm.envelope`` and ``swarm.vehicle_limits``: defaults, and one-line errors."""

from __future__ import annotations

import pytest

from companion.config import ConfigError, loads_config
from tests.companion.test_config import GOOD


def _with(lines: str) -> str:
    return GOOD.replace("id = 3\n", f"id = 3\n{lines}\n", 1)


def test_defaults_read_the_vehicle() -> None:
    cfg = loads_config(GOOD, "g.toml")
    assert (cfg.envelope, cfg.vehicle_limits) == ("vehicle", "read")
    cfg = loads_config(_with('envelope = "config"'), "g.toml")
    assert cfg.envelope == "config"
    assert loads_config(_with('vehicle_limits = "set"'), "g.toml").vehicle_limits == "set"


@pytest.mark.parametrize(
    ("lines", "message"),
    [
        ('envelope = "autopilot"', 'g.toml: swarm.envelope: must be "vehicle" or "config"'),
        ("envelope = 3", "g.toml: swarm.envelope: must be a string, got 3"),
        ('vehicle_limits = "raise"', 'g.toml: swarm.vehicle_limits: must be "read" or "set"'),
        (
            'envelope = "config"\nvehicle_limits = "set"',
            'g.toml: swarm.vehicle_limits: "set" needs swarm.envelope = "vehicle"',
        ),
    ],
)
def test_bad_values_are_one_line_errors(lines: str, message: str) -> None:
    with pytest.raises(ConfigError) as exc:
        loads_config(_with(lines), "g.toml")
    assert str(exc.value).startswith(message) and "\n" not in str(exc.value)
