"""``python -m tools.history wcfl``: WCFL vs NCFL on mock fleets (a failure with a precursor),
with the fair protocol of :mod:`companion.predict.wcfl` (scored rows predicted before revealed)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from companion.predict.wcfl import (
    WcflConfig,
    mission_plan,
    missions,
    pretrain,
    reveal_times,
    simulate_wcfl,
)
from sitl_mock.mock_fleet import mock_fleet
from tools.history import main

CFG = WcflConfig(drones=2, nodes=3, pretrain_rounds=2, node_rounds=1, local_epochs=10)


def test_mock_fleet_gives_each_drone_its_own_old_and_current_flights() -> None:
    old, cur = mock_fleet(2, 2, 1, seed=3, duration_s=90.0, jobs=1)
    assert [f.fault for f in old] == ["drone001"] * 2 + ["drone002"] * 2
    assert {f.fault for f in cur} == {"drone001", "drone002"}
    assert [[f.fault for f in m] for m in missions(cur, 2)] == [["drone001", "drone002"]]
    assert all(f.onset_s is not None for f in old[::2])  # every drone has failed once
    assert all(np.isfinite(f.t_s).all() and f.t_s.size > 50 for f in old + cur)
    assert [f.aircraft for f in old] == [f.fault for f in old]


def test_legs_missions_are_each_drones_own_current_flights() -> None:
    _, cur = mock_fleet(2, 1, 2, seed=3, duration_s=90.0, jobs=1)
    plan = mission_plan(cur, 2, 3, "legs")
    assert [[[leg.flight.aircraft for leg in m] for m in b] for b in plan] == [
        [["drone001"] * 2, ["drone002"] * 2]
    ]


def test_wcfl_mock_never_sees_the_unrevealed_rest_of_a_current_flight() -> None:
    """Changing a mock current flight after node 2 (features and a future onset) changes no
    prediction made before node 2, for any drone."""
    old, cur = mock_fleet(2, 1, 1, seed=4, duration_s=90.0, jobs=1)
    cur = sorted(cur, key=lambda f: f.name)
    pre = pretrain(old, CFG, None)
    f = cur[0]
    later = f.t_s > reveal_times(f, CFG.nodes)[2]
    t_later = f.t_s[later]
    f = dataclasses.replace(f, onset_s=float(t_later[1]))
    changed = dataclasses.replace(
        f, x=np.where(later[:, None], np.nan_to_num(f.x) + 5.0, f.x), onset_s=float(t_later[-2])
    )
    a = simulate_wcfl(pre, [f, *cur[1:]], weight=2.0, cfg=CFG)
    b = simulate_wcfl(pre, [changed, *cur[1:]], weight=2.0, cfg=CFG)
    n = f.t_s.size
    np.testing.assert_array_equal(a.predictions[:n][~later], b.predictions[:n][~later])
    np.testing.assert_array_equal(a.predictions[n:], b.predictions[n:])
    assert not np.array_equal(a.predictions[:n][later], b.predictions[:n][later])


def test_cli_writes_ncfl_control_and_weights(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "wcfl"
    argv = ["wcfl", "--drones", "2", "--flights", "1", "--current", "1", "--duration", "90"]
    argv += ["--weights", "2", "--seeds", "0", "--pretrain-rounds", "2", "--node-rounds", "1"]
    argv += ["--local-epochs", "10", "--jobs", "1", "--out", str(out)]
    assert main(argv) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["source"] == "mock"
    for key in ("ncfl", "w0", "w2"):
        assert {"ttf_mae_s", "ttf_mae_std_s", "uptime_mae_s", "ttf_mae_s_per_seed"} <= set(res[key])
    assert res["w2"]["weight"] == 2.0 and "ttf_gain_over_ncfl_pct" in res["w2"]
    assert 0 < res["scoring"]["scored_rows_per_seed"][0] < res["scoring"]["all_rows_per_seed"][0]
    assert "w2: TTF MAE" in capsys.readouterr().out


def test_cli_legs_protocol_with_the_mlp(tmp_path: Path) -> None:
    out = tmp_path / "legs"
    argv = ["wcfl", "--drones", "2", "--flights", "1", "--current", "2", "--duration", "90"]
    argv += ["--weights", "2", "--seeds", "0", "--pretrain-rounds", "2", "--node-rounds", "1"]
    argv += ["--local-epochs", "10", "--jobs", "1", "--protocol", "legs", "--model", "mlp"]
    assert main([*argv, "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    assert res["config"]["protocol"] == "legs" and res["config"]["model"] == "mlp"
    # each drone's second current flight is scored, whole; the first is not
    assert res["scoring"]["scored_rows_per_seed"][0] < res["scoring"]["all_rows_per_seed"][0]
    assert res["scoring"]["scored_rows_per_seed"][0] > 0


def test_cli_rejects_bad_options(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["wcfl", "--drones", "0", "--out", str(tmp_path)]) != 0
    assert main(["wcfl", "--protocol", "legs", "--current", "1", "--out", str(tmp_path)]) != 0
    assert main(["wcfl", "--weights", "x", "--out", str(tmp_path)]) != 0
    assert "Traceback" not in capsys.readouterr().err
