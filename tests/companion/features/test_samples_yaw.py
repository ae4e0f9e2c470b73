"""Round 4's yaw-error channel: NAV_CONTROLLER_OUTPUT.nav_bearing - ATTITUDE.yaw, wrapped, and the
ALFA loaders' ``delta_yaw`` / raw ``nav_info/yaw`` (wrapped too); bad input dropped and counted."""

from __future__ import annotations

import gzip
import math
from pathlib import Path
from types import SimpleNamespace as NS
from typing import Any

import numpy as np
import pytest

from companion.features.alfa import load_processed_flight
from companion.features.samples import CH_IDX, MessageSampler, wrap_deg

DATA = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "alfa"


def _att(yaw_rad: Any) -> NS:
    return NS(get_type=lambda: "ATTITUDE", roll=0.0, pitch=0.0, yaw=yaw_rad,
              rollspeed=0.0, pitchspeed=0.0, yawspeed=0.0)  # fmt: skip


def _nav(**extra: Any) -> NS:
    return NS(get_type=lambda: "NAV_CONTROLLER_OUTPUT", nav_roll=0.0, nav_pitch=0.0,
              alt_error=0.0, aspd_error=0.0, xtrack_error=0.0, wp_dist=5, **extra)  # fmt: skip


def test_yaw_error_is_desired_heading_minus_attitude_yaw_wrapped() -> None:
    s = MessageSampler()
    s.sample(_att(math.radians(170.0)), 1.0)
    got = s.sample(_nav(nav_bearing=-170), 1.05)  # 20 deg to the right across +-180
    assert got is not None and got.get("yaw_error_deg") == pytest.approx(20.0)
    s.sample(_att(math.radians(-90.0)), 2.0)
    got = s.sample(_nav(nav_bearing=80), 2.05)
    assert got is not None and got.get("yaw_error_deg") == pytest.approx(170.0)
    assert -180.0 <= wrap_deg(540.0) < 180.0


def test_no_bearing_no_yaw_error_and_bad_values_are_dropped_and_counted() -> None:
    s = MessageSampler()
    s.sample(_att(0.1), 1.0)
    got = s.sample(_nav(), 1.05)  # no nav_bearing field: the other residuals as before
    assert got is not None and math.isnan(got.get("yaw_error_deg"))
    assert math.isfinite(got.get("roll_error_deg"))
    before = s.stats.dropped_values
    got = s.sample(_nav(nav_bearing="north"), 1.1)
    assert got is not None and math.isnan(got.get("yaw_error_deg"))
    assert s.stats.dropped_values == before + 1
    s.sample(_att(math.nan), 1.2)  # an attitude without a finite yaw: no yaw error either
    got = s.sample(_nav(nav_bearing=10), 1.25)
    assert got is not None and math.isnan(got.get("yaw_error_deg"))
    assert s.stats.dropped_values == before + 2
    got = s.sample(_nav(nav_bearing=10), 3.0)  # attitude too old: no attitude residual at all
    assert got is not None and math.isnan(got.get("yaw_error_deg"))


def test_processed_delta_yaw_is_wrapped(tmp_path: Path) -> None:
    header = "%time,field.aspd_error,delta_yaw,delta_roll"
    rows = [f"2018-07-18 19:56:{10 + 0.05 * i:06.3f},1.0,{v},2.0" for i, v in
            enumerate([350.0, 350.0, -344.0, 12.5, "", 12.5])]  # fmt: skip
    p = tmp_path / "f.csv.gz"
    with gzip.open(p, "wt") as fh:
        fh.write("\n".join([header, *rows]) + "\n")
    fl = load_processed_flight(p, fault="rudder", onset_s=0.1)
    assert fl.samples is not None
    col = fl.samples.x[:, CH_IDX["yaw_error_deg"]]
    assert col[0] == pytest.approx(-10.0) and np.isnan(col[1])  # forward-fill repeat undone
    assert col[2] == pytest.approx(16.0) and col[3] == 12.5 and np.isnan(col[4])
    assert np.nanmax(np.abs(col)) < 180.0


@pytest.mark.skipif(not (DATA / "raw_one_flight").is_dir(), reason="shared ALFA data absent")
def test_raw_nav_info_yaw_gives_the_yaw_error_at_its_own_rate() -> None:
    from companion.features.alfa import load_raw_flight

    f = load_raw_flight(DATA / "raw_one_flight")
    assert f.samples is not None
    col = f.samples.x[:, CH_IDX["yaw_error_deg"]]
    assert 10.0 < f.samples.rate_hz("yaw_error_deg") < 30.0  # nav_info at ~20 Hz
    assert np.nanmax(np.abs(col)) <= 180.0 and np.nanmax(np.abs(col)) > 1.0
