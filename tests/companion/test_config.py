"""The swarm configuration: the shipped demo config loads; every invalid key gives a one-line
error naming the file and the key; the ``companion`` CLI reports them without a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.cli import main
from companion.config import ConfigError, load_config, loads_config

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "companion" / "configs" / "demo_swarm.toml"

GOOD = """
[swarm]
id = 3
key = "00112233445566778899aabbccddeeff"
composer = "greedy"
gcs = "udpout:127.0.0.1:14550"
[request]
source = 0
destination = 2
window_start_s = 10
window_end_s = 100
[[drone]]
id = 2
payload_kg = 0.4
vehicle = "udpin:127.0.0.1:14541"
peer = "127.0.0.1:15541"
[[drone]]
id = 1
payload_kg = 0.5
vehicle = "tcp:127.0.0.1:5760"
peer = "127.0.0.1:15540"
"""


def test_demo_config_loads() -> None:
    cfg = load_config(DEMO)
    assert cfg.drone_ids == (1, 2, 3, 4, 5)
    assert cfg.composer == "lookahead1" and cfg.predictor.endswith("predictor_mock.npz")
    assert Path(cfg.predictor).is_file() and cfg.predict_horizon_s == 150.0
    assert cfg.request.destination_node == 85
    assert sum(cfg.request.packages_kg) <= 2.5
    assert cfg.drone(3).vehicle == "udpin:127.0.0.1:14542"
    assert cfg.scenario is not None and cfg.scenario.is_file()


def test_good_config_sorted_by_id_and_packages_follow() -> None:
    cfg = loads_config(GOOD, "g.toml")
    assert cfg.drone_ids == (1, 2)
    assert cfg.request.packages_kg == (0.5, 0.4)
    assert cfg.drone(2).peer == ("127.0.0.1", 15541)
    assert cfg.gcs == "udpout:127.0.0.1:14550"
    assert cfg.ready_timeout_s == 120.0  # the default
    assert (
        loads_config(GOOD.replace("id = 3", "id = 3\nready_timeout_s = 30")).ready_timeout_s == 30
    )
    with pytest.raises(ConfigError, match="drone 9 is not in the file"):
        cfg.drone(9)


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('key = "00112233445566778899aabbccddeeff"', 'key = "zz"', "swarm.key"),
        ('key = "00112233445566778899aabbccddeeff"', 'key = "0011"', "swarm.key"),
        ('key = "00112233445566778899aabbccddeeff"', "", "swarm.key"),
        ('composer = "greedy"', 'composer = "magic"', "swarm.composer"),
        ('composer = "greedy"', 'predictor = "nope"', "swarm.predictor"),
        ('composer = "greedy"', 'predictor = "oracle"', "swarm.scenario"),
        ('composer = "greedy"', 'colour = "red"', "swarm.colour"),
        ('gcs = "udpout:127.0.0.1:14550"', 'gcs = "udpin:0.0.0.0:1"', "swarm.gcs"),
        ('gcs = "udpout:127.0.0.1:14550"', 'gcs = "udpout:h:0"', "swarm.gcs"),
        ("id = 3", "id = -1", "swarm.id"),
        ("id = 3", 'network = "missing.json"', "swarm.network"),
        ("destination = 2", "destination = 0", "request.destination"),
        ("destination = 2", "", "request.destination"),
        ("window_end_s = 100", "window_end_s = 5", "request.window_end_s"),
        ("window_start_s = 10", 'window_start_s = "soon"', "request.window_start_s"),
        ("id = 2", "id = 1", "drone[2].id"),
        ("id = 2", "id = 0", "drone[1].id"),
        ('vehicle = "udpin:127.0.0.1:14541"', 'vehicle = "carrier-pigeon"', "drone[1].vehicle"),
        ('peer = "127.0.0.1:15541"', 'peer = "nowhere"', "drone[1].peer"),
        ('peer = "127.0.0.1:15541"', 'peer = "127.0.0.1:15540"', "drone.peer"),
        ("payload_kg = 0.4", "payload_kg = -1", "drone[1].payload_kg"),
        ("payload_kg = 0.4", "mass = 3", "drone[1].mass"),
        ('composer = "greedy"', "ready_timeout_s = 0", "swarm.ready_timeout_s"),
        ('composer = "greedy"', 'ready_timeout_s = "long"', "swarm.ready_timeout_s"),
    ],
)
def test_invalid_values_name_the_key(old: str, new: str, key: str) -> None:
    assert old in GOOD
    text = GOOD.replace(old, new, 1)
    with pytest.raises(ConfigError) as err:
        loads_config(text, "bad.toml")
    msg = str(err.value)
    assert msg.startswith(f"bad.toml: {key}"), msg
    assert "\n" not in msg


def test_not_toml_and_no_drones() -> None:
    with pytest.raises(ConfigError, match="not valid TOML"):
        loads_config("[swarm\n", "x.toml")
    with pytest.raises(ConfigError, match=r"x.toml: drone: at least one"):
        loads_config(GOOD.split("[[drone]]")[0], "x.toml")
    with pytest.raises(ConfigError, match="unknown section"):
        loads_config(GOOD + "\n[extra]\na = 1\n", "x.toml")


def test_cli_check_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "--config", str(DEMO)]) == 0
    assert "ok: 5 drones" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text(GOOD.replace('composer = "greedy"', 'composer = "magic"'))
    assert main(["run", "--config", str(bad), "--drone", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("companion: error: ") and "swarm.composer" in err
    assert len(err.splitlines()) == 1
    good = tmp_path / "good.toml"
    good.write_text(GOOD)
    assert main(["run", "--config", str(good), "--drone", "7"]) == 2
    assert "drone 7 is not in the file" in capsys.readouterr().err
    assert main(["run", "--config", str(good), "--drone", "1", "--composer", "x"]) == 2
    assert "--composer" in capsys.readouterr().err
    assert main(["run", "--config", str(good), "--drone", "1", "--sign-key", "abc"]) == 2
    assert "--sign-key" in capsys.readouterr().err
    assert main(["check", "--config", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    with pytest.raises(SystemExit) as ex:
        main(["--help"])
    assert ex.value.code == 0
    with pytest.raises(SystemExit) as ex:
        main(["run", "--help"])
    assert ex.value.code == 0
