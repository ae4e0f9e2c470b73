"""``companion init-config``: a commented configuration that ``companion check`` accepts."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.cli import main
from companion.config import load_config
from companion.config_example import (
    EXAMPLE_KEY_HEX,
    example_path,
    render_scenario,
    render_swarm_config,
)
from sitl_mock.scenario import load_scenario


def test_round_trip_through_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sub" / "swarm.toml"
    assert main(["init-config", "--out", str(out), "--drones", "3"]) == 0
    text = out.read_text(encoding="utf-8")
    assert sum(1 for ln in text.splitlines() if ln.lstrip().startswith("#")) >= 5
    assert main(["check", "--config", str(out)]) == 0
    assert f"{out}: ok: 3 drones" in capsys.readouterr().out
    cfg = load_config(out)
    assert cfg.drone_ids == (1, 2, 3)
    assert cfg.key.hex() != EXAMPLE_KEY_HEX  # a fresh key, not the example's
    assert cfg.predictor == "model"


def test_refuses_to_overwrite_without_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "swarm.toml"
    out.write_text("mine", encoding="utf-8")
    assert main(["init-config", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"companion: error: {out} exists (pass --force to overwrite it)"
    assert out.read_text(encoding="utf-8") == "mine"
    assert main(["init-config", "--out", str(out), "--force", "--drones", "2"]) == 0
    assert load_config(out).drone_ids == (1, 2)


@pytest.mark.parametrize("n", ["0", "256"])
def test_drone_count_is_checked(n: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["init-config", "--out", str(tmp_path / "s.toml"), "--drones", n]) == 2
    assert capsys.readouterr().err.startswith("companion: error: --drones must be 1..255")
    assert not (tmp_path / "s.toml").exists()


def test_with_a_matching_scenario(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, scen = tmp_path / "swarm.toml", tmp_path / "scenario.toml"
    assert main(["init-config", "--out", str(out), "--drones", "2", "--scenario", str(scen)]) == 0
    cfg, scenario = load_config(out), load_scenario(scen)
    assert sorted(scenario.drones) == [1, 2]
    assert scenario.drones[2].soft_failure is not None  # the last one, with fewer than 3
    assert cfg.predictor.endswith("predictor_mock.npz")  # flying the mock: the mock-domain model
    out.unlink()
    assert main(["init-config", "--out", str(out), "--scenario", str(scen)]) == 2
    assert f"{scen} exists" in capsys.readouterr().err
    assert not out.exists()  # nothing written when one of the files is refused
    assert cfg.drone_ids == (1, 2)


def test_stdout(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["init-config", "--out", "-", "--drones", "1"]) == 0
    assert "[[drone]]" in capsys.readouterr().out


def test_shipped_examples_are_valid_and_match() -> None:
    swarm = example_path("swarm.toml")
    assert swarm.read_text(encoding="utf-8") == render_swarm_config(5, EXAMPLE_KEY_HEX)
    assert example_path("scenario.toml").read_text(encoding="utf-8") == render_scenario(5)
    cfg = load_config(swarm)
    scenario = load_scenario(example_path("scenario.toml"))
    assert sorted(scenario.drones) == list(cfg.drone_ids)
    assert [scenario.drones[i].payload_kg for i in cfg.drone_ids] == [
        d.payload_kg for d in cfg.drones
    ]
