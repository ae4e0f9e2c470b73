"""ARM back-off after refusals."""

from __future__ import annotations

import pytest

from companion.app.arm_retry import ArmBackoff
from companion.link import commands as cmds


def test_waits_grow_1_2_4_8_and_stay_at_8() -> None:
    b = ArmBackoff()
    waits = [b.refused(cmds.RESULT_DENIED, float(i)).retry_in_s for i in range(6)]
    assert waits == [1.0, 2.0, 4.0, 8.0, 8.0, 8.0]
    assert b.waiting(12.0) and b.may_send(13.0)
    assert b.last is not None and b.last.attempt == 6 and b.last.at_s == 5.0


def test_arming_resets_the_streak_not_the_count() -> None:
    b = ArmBackoff()
    b.refused(cmds.RESULT_TEMPORARILY_REJECTED, 0.0)
    b.refused(cmds.RESULT_TEMPORARILY_REJECTED, 1.0)
    b.armed()
    assert b.may_send(1.1) and b.streak == 0 and b.refusals == 2
    assert b.refused(cmds.RESULT_FAILED, 50.0).retry_in_s == 1.0
    assert b.last is not None and b.last.result_name == "FAILED"


def test_bad_delays_are_refused() -> None:
    with pytest.raises(ValueError, match="positive"):
        ArmBackoff(())
    with pytest.raises(ValueError, match="positive"):
        ArmBackoff((1.0, 0.0))
