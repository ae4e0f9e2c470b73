"""Predictor.feature_distance_z: distance of telemetry from the training distribution."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.features.standardise import Standardiser
from companion.features.vectors import IDX, N_FEATURES, FeatureVector
from companion.mavlink.names import OOD_WARN_Z
from companion.predict.predictor import Predictor, PredictorError, load_default_predictor


def _predictor() -> Predictor:
    rng = np.random.default_rng(0)
    x = np.full((500, N_FEATURES), np.nan)
    x[:, IDX["vel_n_m_s"]] = rng.normal(10.0, 2.0, 500)
    x[:, IDX["alt_error_m"]] = rng.normal(0.0, 1.0, 500)
    return Predictor("mlp", Standardiser.fit(x), np.zeros(2), np.ones(2))


def _vec(t: float, **values: float) -> FeatureVector:
    row = [math.nan] * N_FEATURES
    for name, v in values.items():
        row[IDX[name]] = v
    return FeatureVector(t, tuple(row), 1)


def test_distance_is_rms_z_over_measured_features_only() -> None:
    p = _predictor()
    mean_n = float(p.standardiser.mean[IDX["vel_n_m_s"]])
    std_n = float(p.standardiser.std[IDX["vel_n_m_s"]])
    # 3 standard deviations on one feature; the other is missing; an unobserved one is ignored
    far = _vec(1.0, vel_n_m_s=mean_n + 3 * std_n, pressure_pa=1.0e9)
    assert p.feature_distance_z([far]) == pytest.approx(3.0, rel=1e-9)
    mean_alt = float(p.standardiser.mean[IDX["alt_error_m"]])
    at_mean = _vec(2.0, vel_n_m_s=mean_n, alt_error_m=mean_alt)
    # window of both: sqrt((9 + 0 + 0) / 3 measured values)
    assert p.feature_distance_z([far, at_mean]) == pytest.approx(math.sqrt(3.0), rel=1e-9)


def test_distance_without_any_known_feature_is_infinite_and_empty_window_raises() -> None:
    p = _predictor()
    assert p.feature_distance_z([_vec(1.0, pressure_pa=101325.0)]) == math.inf
    with pytest.raises(PredictorError):
        p.feature_distance_z([])


def test_shipped_model_training_like_telemetry_is_in_domain() -> None:
    model = load_default_predictor()
    std = model.standardiser
    row = [float(m) if o else math.nan for m, o in zip(std.mean, std.observed, strict=True)]
    assert model.feature_distance_z([FeatureVector(1.0, tuple(row), 1)]) < 1e-9
    row[IDX["lin_acc_y_m_s2"]] = float(std.mean[IDX["lin_acc_y_m_s2"]]) + 40 * float(
        std.std[IDX["lin_acc_y_m_s2"]]
    )
    assert model.feature_distance_z([FeatureVector(1.0, tuple(row), 1)]) > OOD_WARN_Z
