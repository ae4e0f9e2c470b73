"""The ArduPilot flow against a mock made as strict as ArduCopter 4.0 by scripted answers.

Until the strict mock lands, the mock's command table is patched to answer as the real SITL
did (/tmp/sitl_facts.md, the issue): ARM FAILED for the first 30 s of vehicle time ("PreArm:
Need 3D Fix"), NAV_TAKEOFF FAILED outside GUIDED, NaN in a COMMAND_LONG param DENIED, and
DO_REPOSITION UNSUPPORTED. The companion must still deliver, steering by
SET_POSITION_TARGET_GLOBAL_INT.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import pytest

from companion.config import loads_config
from companion.sim.swarm import InMemorySwarm
from sitl_mock import commands as mock_cmds
from sitl_mock.commands import Cmd, Result
from sitl_mock.common import M
from sitl_mock.modes import Behaviour
from sitl_mock.scenario import load_scenario
from sitl_mock.vehicle import Vehicle
from tests.companion._app_harness import swarm_toml
from tests.companion.sim.test_swarm_flows import SCENARIO_2

Handler = Callable[[Vehicle, Cmd], Result]
PREARM_S = 30.0
"""ARM refused this long after boot (the mission starts at about 17 s of vehicle time)."""


def _strict(table: dict[int, Handler], refusals: list[tuple[int, float]]) -> dict[int, Handler]:
    def no_nan(h: Handler) -> Handler:
        def run(v: Vehicle, cmd: Cmd) -> Result:
            if cmd.frame is None and any(math.isnan(p) for p in cmd.params):
                return M.MAV_RESULT_DENIED, None
            return h(v, cmd)

        return run

    arm, takeoff = table[M.MAV_CMD_COMPONENT_ARM_DISARM], table[M.MAV_CMD_NAV_TAKEOFF]

    def prearm(v: Vehicle, cmd: Cmd) -> Result:
        if cmd.params[0] == 1.0 and v._t < PREARM_S:
            refusals.append((v.sysid, v._t))
            return M.MAV_RESULT_FAILED, None
        return arm(v, cmd)

    def guided_only(v: Vehicle, cmd: Cmd) -> Result:
        if v.behaviour is not Behaviour.GUIDED:
            return M.MAV_RESULT_FAILED, None
        return takeoff(v, cmd)

    out = {k: no_nan(h) for k, h in table.items()}
    out[M.MAV_CMD_COMPONENT_ARM_DISARM] = no_nan(prearm)
    out[M.MAV_CMD_NAV_TAKEOFF] = no_nan(guided_only)
    out[M.MAV_CMD_DO_REPOSITION] = lambda v, cmd: (M.MAV_RESULT_UNSUPPORTED, None)
    return out


def test_ardupilot_flow_delivers_against_arducopter_4_0_answers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    refusals: list[tuple[int, float]] = []
    monkeypatch.setattr(mock_cmds, "COMMANDS", _strict(mock_cmds.COMMANDS, refusals))
    cfg_text = swarm_toml(2, (0.3, 0.4), 2, (30.0, 400.0), history_dir=tmp_path / "h",
                          predictor="model")  # fmt: skip
    sc = tmp_path / "scenario.toml"
    sc.write_text(SCENARIO_2)
    sw = InMemorySwarm(loads_config(cfg_text, "t.toml", tmp_path), load_scenario(sc), speedup=10.0)
    sw.run(3000.0)
    sw.close()
    plan = sw.core(1).plan
    assert plan.done, sw.lines[-20:]
    for d in (1, 2):
        core = sw.core(d)
        flow = core.pilot.flow
        assert flow.name == "ardupilot" and flow.streams_setpoints  # fell back, remembered
        assert sw.vehicles[d].stats.malformed == 0
        assert core.legs_done == len(plan.legs)
    assert refusals  # ARM was refused before it was accepted
    assert any("REPOSITION UNSUPPORTED: the ardupilot flow falls back" in ln for ln in sw.lines)
    assert any("ARM FAILED (refusal 1), retry in 1 s" in ln for ln in sw.lines)
