"""The detector settings the companion ships: :func:`~companion.detect.offline.fit_detector` on
all 36 shared ALFA flights (no test flight: these are its training flights; the nested figures
of docs/detection.md are what to expect on flights it never saw).

Rebuilt by::

    python -m tools.experiments detection --data ../shared/data/alfa/processed --fit-all

(prints the ``DetectorConfig`` below). The live companion uses it unless the ``[detect]`` table
of the swarm configuration overrides a setting.
"""

from __future__ import annotations

from companion.detect.core import DetectorConfig

SHIPPED_DETECTOR = DetectorConfig(
    channels=(
        "rls:ang_vel_x_rad_s",
        "rls:ang_vel_y_rad_s",
        "rls:ang_vel_z_rad_s",
        "rls:aspd_error_m_s",
        "rls:roll_error_deg",
        "rls:pitch_error_deg",
        "roll_error_deg",
        "pitch_error_deg",
        "aspd_error_m_s",
        "alt_error_m",
        "xtrack_error_m",
    ),
    k_z=2.0,
    h_z_s=4.0,
    warmup_s=25.0,
    tau_s=120.0,
    z_cap=4.0,
    sigma_floor_frac=0.05,
    hints=(
        ("alt_error_m", "engine"),
        ("aspd_error_m_s", "engine"),
        ("pitch_error_deg", "elevator"),
        ("rls:ang_vel_z_rad_s", "rudder"),
        ("rls:pitch_error_deg", "engine"),
        ("roll_error_deg", "ailerons"),
    ),
    rls_tau_s=20.0,
)
"""fit_detector on the 36 ALFA processed flights (seed 0)."""
