"""Raw-rate samples: the same channel mapping as the 1-s vectors, per message / per row."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest

from companion.features.samples import CH_IDX, MessageSampler, unfill
from companion.features.window import FeatureWindow

DATA = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "alfa"


def _att(t: float, roll: float = 0.0) -> NS:
    return NS(get_type=lambda: "ATTITUDE", roll=roll, pitch=0.0, yaw=0.0,
              rollspeed=0.1 * t, pitchspeed=0.2, yawspeed=-0.3)  # fmt: skip


def test_per_message_samples_average_to_the_1s_vector() -> None:
    s = MessageSampler()
    w = FeatureWindow(origin_s=0.0)
    vals = []
    out = []
    for i in range(10):
        t = 0.1 * i
        smp = s.sample(_att(t), t)
        assert smp is not None
        vals.append(smp.get("ang_vel_x_rad_s"))
        out += w.add(_att(t), t)
    out += w.flush()
    assert out[0].get("ang_vel_x_rad_s") == pytest.approx(float(np.mean(vals)))


def test_bad_messages_are_dropped_and_counted() -> None:
    s = MessageSampler()
    assert s.sample(NS(get_type=lambda: "HEARTBEAT"), 1.0) is None
    assert s.sample(_att(1.0), math.nan) is None
    assert s.sample(NS(get_type=lambda: "ATTITUDE"), 1.0) is None  # fields missing
    nan_att = NS(get_type=lambda: "ATTITUDE", roll=0.0, pitch=0.0, yaw=0.0,
                 rollspeed=math.nan, pitchspeed=0.0, yawspeed=0.0)  # fmt: skip
    got = s.sample(nan_att, 2.0)
    assert got is not None and math.isnan(got.get("ang_vel_x_rad_s"))
    assert s.stats.ignored_type == 1 and s.stats.bad_time == 1 and s.stats.dropped_values == 2


def test_attitude_residual_needs_a_recent_attitude() -> None:
    s = MessageSampler()
    nav = NS(get_type=lambda: "NAV_CONTROLLER_OUTPUT", nav_roll=10.0, nav_pitch=2.0,
             alt_error=0.0, aspd_error=0.0, xtrack_error=0.0, wp_dist=1)  # fmt: skip
    assert math.isnan(s.sample(nav, 0.0).get("roll_error_deg"))  # type: ignore[union-attr]
    s.sample(_att(0.0, roll=math.radians(4.0)), 0.0)
    got = s.sample(nav, 0.1)
    assert got is not None and got.get("roll_error_deg") == pytest.approx(6.0)
    stale = s.sample(nav, 5.0)
    assert stale is not None and math.isnan(stale.get("roll_error_deg"))


def test_unfill_keeps_only_changes() -> None:
    x = np.array([[1.0, 5.0], [1.0, 6.0], [2.0, 6.0]])
    out = unfill(x)
    assert np.isnan(out[1, 0]) and np.isnan(out[2, 1]) and out[2, 0] == 2.0


@pytest.mark.skipif(not (DATA / "raw_one_flight").is_dir(), reason="shared ALFA data absent")
def test_raw_topics_carry_their_own_rates_and_residuals() -> None:
    from companion.features.alfa import load_raw_flight

    f = load_raw_flight(DATA / "raw_one_flight")
    assert f.samples is not None and f.onset_s is not None
    assert 15.0 < f.samples.rate_hz("roll_error_deg") < 25.0  # nav_info at ~20 Hz
    assert 1.0 < f.samples.rate_hz("ang_vel_x_rad_s") < 5.0  # imu/data logged at ~2.5 Hz
    assert np.nanmax(np.abs(f.samples.x[:, CH_IDX["roll_error_deg"]])) > 1.0
