"""The precursor of a scenario soft failure: motor/bearing wear that grows before the onset.

Pure functions of the scenario's :class:`~sitl_mock.scenario.SoftFailureSpec` and simulated time,
so the signature is deterministic (its noise comes from the vehicle's seeded generator).

Model
-----
The wear level ``r(t)`` rises linearly from 0 at ``at_s - precursor_s`` to 1 at the onset
``at_s`` and stays at 1 afterwards (the worn motor does not heal). While the motors run (in the
air), a worn rotor shakes the airframe:

* the accelerometer shows a *rectified* vibration offset (vibration rectification error: the
  mean of a clipped/asymmetric vibration is not zero) of ``a = r * precursor_vibration_m_s2``,
  ``(0.2, -1.0, 0.5) * a`` along the body x, y, z axes (mostly sideways, along the worn motor's
  arm; HIGHRES_IMU x/y/zacc, so the 1-s means of the feature pipeline's ``lin_acc_*`` move);
* accelerometer and gyro noise grow by a factor ``1 + 0.4 r``;
* the motor current shows a zero-mean ripple of up to ``3 %`` (SYS_STATUS / BATTERY_STATUS
  current; the battery's energy is not touched).

Consumption is *not* changed before the onset: the energy model only changes at ``at_s``.

Examples
--------
>>> from sitl_mock.scenario import SoftFailureSpec
>>> s = SoftFailureSpec(at_s=300.0, multiplier=1.8, precursor_s=240.0)
>>> wear_level(s, 60.0), wear_level(s, 180.0), wear_level(s, 400.0)
(0.0, 0.5, 1.0)
>>> [round(v, 3) for v in vibration_offset_m_s2(s, 180.0)]
[0.08, -0.4, 0.2]
"""

from __future__ import annotations

from sitl_mock.scenario import SoftFailureSpec

NOISE_GROWTH = 0.4
"""Accelerometer/gyro noise factor at full wear is ``1 + NOISE_GROWTH``."""
CURRENT_RIPPLE = 0.03
"""Standard deviation of the motor-current ripple at full wear (fraction of the current)."""
_AXES = (0.2, -1.0, 0.5)


def wear_level(spec: SoftFailureSpec | None, t_s: float) -> float:
    """Wear level in [0, 1] at simulated time ``t_s`` (0 without a precursor)."""
    if spec is None or spec.precursor_s <= 0.0:
        return 0.0
    start = spec.at_s - spec.precursor_s
    if t_s <= start:
        return 0.0
    if t_s >= spec.at_s:
        return 1.0
    return (t_s - start) / spec.precursor_s


def vibration_offset_m_s2(spec: SoftFailureSpec | None, t_s: float) -> tuple[float, float, float]:
    """Rectified vibration offset of the body-frame accelerometer (x, y, z) in m/s²."""
    if spec is None:
        return (0.0, 0.0, 0.0)
    a = wear_level(spec, t_s) * spec.precursor_vibration_m_s2
    return (_AXES[0] * a, _AXES[1] * a, _AXES[2] * a)


def noise_factor(spec: SoftFailureSpec | None, t_s: float) -> float:
    """Factor on the accelerometer/gyro noise from the wear (1 when healthy)."""
    if spec is None or spec.precursor_vibration_m_s2 <= 0.0:
        return 1.0
    return 1.0 + NOISE_GROWTH * wear_level(spec, t_s)


def current_ripple(spec: SoftFailureSpec | None, t_s: float) -> float:
    """Standard deviation of the relative motor-current ripple (0 when healthy)."""
    if spec is None or spec.precursor_vibration_m_s2 <= 0.0:
        return 0.0
    return CURRENT_RIPPLE * wear_level(spec, t_s)
