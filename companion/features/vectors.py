"""Feature vectors: the ordered feature names, one merged second, the 1-s range merge, a flight.

The vocabulary every other feature module shares (pure, no I/O): :data:`FEATURES` (units in the
names; index ``i`` of every vector is ``FEATURES[i]``), :class:`FeatureVector` (one 1-second
vector: ``t_s`` the end of the window, ``values`` with ``NaN`` = not measured that second,
``n_samples``), :func:`merge_seconds` (the paper's range merge: the mean of each feature's finite
samples per second) and :class:`Flight` (a flight as vectors plus its failure onset).

Examples
--------
>>> t_end, means, counts = merge_seconds(np.array([0.2, 0.7, 1.5]), np.array([[1.0], [3.0], [5.0]]))
>>> t_end.tolist(), means.ravel().tolist(), counts.tolist()
([1.0, 2.0], [2.0, 5.0], [2, 1])

Feature sources (MAVLink message.field -> feature; frames and units converted as stated)
---------------------------------------------------------------------------------------
======================  ===============================================  =====================
feature               MAVLink                                          ALFA (mavros topic)
======================  ===============================================  =====================
vel_{n,e,d}_m_s       LOCAL_POSITION_NED vx, vy, vz (NED)              local_position/velocity
                                                                       twist.linear (ENU ->
                                                                       NED: n=y, e=x, d=-z)
ang_vel_{x,y,z}_rad_s ATTITUDE rollspeed/pitchspeed/yawspeed (FRD)     imu/data angular_vel.
                                                                       (FLU -> FRD: x,-y,-z)
lin_acc_{x,y,z}_m_s2  HIGHRES_IMU x/y/zacc (m/s²); else SCALED_IMU,    imu/data linear_acc.
                      RAW_IMU*, SCALED_IMU2, SCALED_IMU3 x/y/zacc      (FLU -> FRD)
                      (mG x 9.80665e-3) (FRD)
mag_{x,y,z}_gauss     HIGHRES_IMU x/y/zmag (gauss); else SCALED_IMU*,  imu/mag magnetic_field
                      RAW_IMU* x/y/zmag (mgauss / 1000) (FRD)          (/1e6: the mavros of
                                                                       ALFA scales mgauss by
                                                                       1000; FLU -> FRD)
pressure_pa           SCALED_PRESSURE press_abs (hPa x 100)            imu/atm_pressure
temperature_c         SCALED_PRESSURE temperature (cdegC / 100)        imu/temperature
alt_error_m           NAV_CONTROLLER_OUTPUT alt_error                  nav_info/errors
aspd_error_m_s        NAV_CONTROLLER_OUTPUT aspd_error x 0.01          nav_info/errors x 0.01
                      (ArduPlane sends cm/s; ``aspd_error_scale``)
xtrack_error_m        NAV_CONTROLLER_OUTPUT xtrack_error               nav_info/errors
wp_dist_m             NAV_CONTROLLER_OUTPUT wp_dist (the distance      nav_info/errors
                      between the ideal and the current location)      wp_dist
battery_voltage_v     SYS_STATUS voltage_battery (mV; 0/65535 =        battery voltage
                      unknown)                                         (0.0 = unknown)
battery_current_a     SYS_STATUS current_battery (cA; -1 = unknown,    battery current
                      negative = charging)
battery_remaining_pct SYS_STATUS battery_remaining (-1 = unknown)      battery percentage
energy_consumed_j     BATTERY_STATUS energy_consumed (hJ x 100)        (none)
======================  ===============================================  =====================

``RAW_IMU*``: ArduPilot fills RAW_IMU with scaled values (mG, mrad/s, mgauss), which is what ALFA's
autopilot did; PX4 sends raw ADC counts, so pass ``raw_imu_scaled=False`` for PX4 vehicles.
When several IMU messages arrive in one second the most preferred source in the order above wins
(checked on ALFA: RAW_IMU reproduces mavros imu/mag exactly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from companion.features.samples import SampleSeries

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

FEATURES: tuple[str, ...] = (
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "ang_vel_x_rad_s",
    "ang_vel_y_rad_s",
    "ang_vel_z_rad_s",
    "lin_acc_x_m_s2",
    "lin_acc_y_m_s2",
    "lin_acc_z_m_s2",
    "mag_x_gauss",
    "mag_y_gauss",
    "mag_z_gauss",
    "pressure_pa",
    "temperature_c",
    "alt_error_m",
    "aspd_error_m_s",
    "xtrack_error_m",
    "wp_dist_m",
    "battery_voltage_v",
    "battery_current_a",
    "battery_remaining_pct",
    "energy_consumed_j",
)
"""Feature names in vector order; the first 18 are the paper's, the last four battery/energy."""

N_FEATURES = len(FEATURES)
IDX: dict[str, int] = {name: i for i, name in enumerate(FEATURES)}

WINDOW_S = 1.0
"""Length of the range-merge window (the paper's 1 second)."""

ASPD_ERROR_SCALE = 0.01
"""ArduPlane reports NAV_CONTROLLER_OUTPUT.aspd_error (and mavros nav_info/errors) in cm/s."""

G_M_S2 = 9.80665


class FeatureError(ValueError):
    """A data file cannot be turned into features (the message names the file and the problem)."""


class FlightsIndexError(FeatureError):
    """A flights folder has no usable ``flights.csv``."""


# --------------------------------------------------------------------------------------------
# Vectors and the 1-s range merge
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FeatureVector:
    """One merged second of telemetry.

    Attributes
    ----------
    t_s : float
        End of the 1-s window, seconds since the origin (flight start or first message).
    values : tuple of float
        ``len(FEATURES)`` values in ``FEATURES`` order; ``NaN`` where the source had no sample.
    n_samples : int
        Number of rows/messages merged into this vector.
    """

    t_s: float
    values: tuple[float, ...]
    n_samples: int

    def array(self) -> FloatArray:
        """The values as a float64 array (``NaN`` = missing)."""
        return np.asarray(self.values, dtype=np.float64)

    def get(self, name: str) -> float:
        """The value of feature ``name`` (``NaN`` if missing)."""
        return self.values[IDX[name]]

    def present(self) -> tuple[bool, ...]:
        """Which features were measured in this second."""
        return tuple(not math.isnan(v) for v in self.values)


def merge_seconds(
    t_s: FloatArray, samples: FloatArray, window_s: float = WINDOW_S
) -> tuple[FloatArray, FloatArray, IntArray]:
    """The paper's range merge: the mean of each feature's finite samples per 1-s window.

    Parameters
    ----------
    t_s : array (n,)
        Sample times in seconds since the origin (need not be sorted; negative times dropped).
    samples : array (n, F)
        Sample values, ``NaN`` where a sample does not carry that feature.

    Returns
    -------
    (t_end_s, means, counts)
        Window end times (k + 1) * window_s for each non-empty window k (ascending), the per-window
        means (``NaN`` where the window had no finite sample of that feature) and the number of
        samples in each window.
    """
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(samples, dtype=np.float64)
    ok = np.isfinite(t) & (t >= 0)
    t, x = t[ok], x[ok]
    if t.size == 0:
        return np.zeros(0), np.zeros((0, x.shape[1])), np.zeros(0, dtype=np.int64)
    k = np.floor(t / window_s).astype(np.int64)
    uniq, inv = np.unique(k, return_inverse=True)
    finite = np.isfinite(x)
    sums = np.zeros((uniq.size, x.shape[1]))
    cnts = np.zeros((uniq.size, x.shape[1]))
    np.add.at(sums, inv, np.where(finite, x, 0.0))
    np.add.at(cnts, inv, finite.astype(np.float64))
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(cnts > 0, sums / np.maximum(cnts, 1.0), np.nan)
    counts = np.bincount(inv, minlength=uniq.size).astype(np.int64)
    return (uniq + 1).astype(np.float64) * window_s, means, counts


# --------------------------------------------------------------------------------------------
# Flights and labels
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Flight:
    """One flight as 1-s feature vectors plus what is known about its failure.

    Attributes
    ----------
    name, fault : str
        Flight name (file stem) and fault type (``flights.csv`` folder, e.g. ``engine``).
    t_s : array (n,)
        Window end times, seconds since the flight start.
    x : array (n, F)
        Feature values (``NaN`` = missing).
    duration_s : float
        Flight duration (end of the last sample).
    onset_s : float or None
        Failure onset in seconds since the start, ``None`` for a flight without a failure.
    start_utc : str
        Start time (sorts flights chronologically).
    aircraft : str
        Which airframe flew it (``""``: the same one as every other flight, as in ALFA); the
        WCFL simulation never puts two aircraft's flights in one mission.
    samples : SampleSeries or None
        The same telemetry at the sources' own rates (:mod:`companion.features.samples`), for
        the online fault detector; ``None`` when the loader had no per-sample data.
    """

    name: str
    fault: str
    t_s: FloatArray
    x: FloatArray
    duration_s: float
    onset_s: float | None
    start_utc: str = ""
    aircraft: str = ""
    samples: SampleSeries | None = field(default=None, repr=False)

    def vectors(self) -> list[FeatureVector]:
        """The flight as :class:`FeatureVector` objects."""
        return [
            FeatureVector(float(t), tuple(float(v) for v in row), 1)
            for t, row in zip(self.t_s, self.x, strict=True)
        ]
