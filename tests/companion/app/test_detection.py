"""The live detection watch and its [detect] configuration table."""

from __future__ import annotations

from types import SimpleNamespace as NS

import pytest

from companion.app.detection import (
    CRUISE_SETTLE_S,
    DetectionWatch,
    DetectSettings,
    hurry_energy_watch,
    steady_cruise,
)
from companion.config import ConfigError, loads_config
from companion.detect.core import DetectorConfig
from companion.detect.shipped import SHIPPED_DETECTOR

BASE = """
[swarm]
key = "00112233445566778899aabbccddeeff"
[request]
destination = 2
window_start_s = 10
window_end_s = 100
[[drone]]
id = 1
vehicle = "udpin:127.0.0.1:14540"
peer = "127.0.0.1:15540"
"""


def _nav(aspd_cm_s: float) -> NS:
    return NS(get_type=lambda: "NAV_CONTROLLER_OUTPUT", nav_roll=0.0, nav_pitch=0.0,
              alt_error=0.0, aspd_error=aspd_cm_s, xtrack_error=0.0, wp_dist=10)  # fmt: skip


def test_default_is_on_with_the_shipped_detector() -> None:
    cfg = loads_config(BASE, "x.toml")
    assert cfg.detect.enabled and cfg.detect.detector == SHIPPED_DETECTOR


def test_detect_table_overrides_settings() -> None:
    text = BASE + '[detect]\nenabled = false\nh_z_s = 9\nchannels = ["aspd_error_m_s"]\n'
    d = loads_config(text, "x.toml").detect
    assert not d.enabled and d.detector.h_z_s == 9.0
    assert d.detector.channels == ("aspd_error_m_s",)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("enabled = 1", "x.toml: detect.enabled: must be true or false, got 1"),
        ("h_z_s = -1", "x.toml: detect.h_z_s: must be in [0.1, 1000], got -1"),
        ('channels = ["nope"]', "x.toml: detect.channels: must be a non-empty list"),
        ("channels = []", "x.toml: detect.channels: must be a non-empty list"),
        ("bogus = 2", "x.toml: detect.bogus: unknown key"),
    ],
)
def test_bad_detect_keys_give_one_line_errors(body: str, message: str) -> None:
    with pytest.raises(ConfigError) as exc:
        loads_config(BASE + "[detect]\n" + body + "\n", "x.toml")
    assert str(exc.value).startswith(message) and "\n" not in str(exc.value)


def _watch(enabled: bool = True) -> DetectionWatch:
    cfg = DetectorConfig(channels=("aspd_error_m_s",), warmup_s=5.0, k_z=2.0, h_z_s=1.0)
    return DetectionWatch(DetectSettings(enabled, cfg))


def test_only_settled_cruise_is_fed_and_a_step_is_detected() -> None:
    w = _watch()
    assert w.on_message(_nav(500.0), 0.0, cruising=False) is None  # ground/climb: not fed
    for i in range(60):
        w.on_message(_nav(10.0 * (-1) ** i), 1.0 + 0.5 * i, cruising=True)
    assert w.fed == 60 - int(CRUISE_SETTLE_S / 0.5)
    d = w.on_message(_nav(500.0), 31.0, cruising=True)
    assert d is not None and w.detection is d
    f = w.forecast(1, NS(multiplier=1.6), 1.2)  # type: ignore[arg-type]
    assert f is not None and f.ttf_s == 0.0 and f.multiplier == 1.6 and f.made_at_vehicle_s == 31.0
    assert w.report()["detection"]["channels"] == ["aspd_error_m_s"]


def test_disabled_watch_never_fires() -> None:
    w = _watch(enabled=False)
    for i in range(60):
        assert w.on_message(_nav(10.0 * (-1) ** i * (100 if i > 40 else 1)), 0.5 * i,
                            cruising=True) is None  # fmt: skip
    assert w.forecast(1, None, 1.2) is None


def test_energy_watch_is_hurried_and_steady_cruise_gate() -> None:
    watch = NS(confirm_samples=4)
    hurry_energy_watch(watch)
    assert watch.confirm_samples == 2
    assert not steady_cruise(False, NS(climb_m_s=0.0, groundspeed_m_s=10.0), NS(commanded_m_s=10))
    assert not steady_cruise(True, NS(climb_m_s=1.0, groundspeed_m_s=10.0), NS(commanded_m_s=10))


def test_a_detect_table_with_channels_configures_the_cusum_and_drops_the_shipped_model() -> None:
    from companion.detect.shipped import SHIPPED_CUSUM

    assert SHIPPED_DETECTOR.model is not None  # round 3: the supervised model ships
    text = BASE + '[detect]\nchannels = ["aspd_error_m_s"]\nh_z_s = 40\n'
    d = loads_config(text, "x.toml").detect.detector
    assert d.model is None and d.channels == ("aspd_error_m_s",) and d.h_z_s == 40.0
    assert (d.k_z, d.tau_s, d.warmup_s) == (SHIPPED_CUSUM.k_z, SHIPPED_CUSUM.tau_s, 25.0)
    assert dict(d.hints)["aspd_error_m_s"] == "engine"  # round 1's hints come with it
    kept = loads_config(BASE + "[detect]\nenabled = true\n", "x.toml").detect.detector
    assert kept.model == SHIPPED_DETECTOR.model


def _heartbeat(mav_type: int) -> NS:
    return NS(get_type=lambda: "HEARTBEAT", type=mav_type, autopilot=3)


def test_the_learnt_model_runs_only_on_a_fixed_wing() -> None:
    assert SHIPPED_DETECTOR.model is not None
    quad = DetectionWatch()
    assert quad.detector.cfg.model is None  # no HEARTBEAT yet: the per-flight CUSUM
    quad.on_message(_heartbeat(2), 1.0, cruising=False)  # MAV_TYPE_QUADROTOR
    assert quad.detector.cfg.model is None and quad.report()["detector"] == "cusum"
    plane = DetectionWatch()
    plane.on_message(_heartbeat(1), 1.0, cruising=False)  # MAV_TYPE_FIXED_WING
    assert plane.detector.cfg is SHIPPED_DETECTOR and plane.report()["detector"] == "model"


def test_the_airframe_choice_is_final_once_a_sample_is_fed() -> None:
    w = DetectionWatch(
        DetectSettings(detector=DetectorConfig(channels=("aspd_error_m_s",), warmup_s=5.0))
    )
    w.on_message(_heartbeat(2), 0.0, cruising=True)
    for i in range(40):
        w.on_message(_nav(10.0), 0.5 * i, cruising=True)
    fed = w.detector
    assert w.fed > 0
    w.on_message(_heartbeat(1), 21.0, cruising=True)
    assert w.detector is fed and w.mav_type == 2
