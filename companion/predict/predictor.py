"""The predictor the companion calls: train on (old, new) history, predict from the latest window.

Interface (units: seconds)
--------------------------
``Predictor.create(kind, train_history, seed=0)``
    A new model whose z-score statistics and target scaling are fitted on ``train_history``
    (training data only). ``kind``: ``"linear"`` (the paper's linear regression) or ``"mlp"``
    (the better model: a small MLP with weight decay that also sees the elapsed time
    ``t_s`` of each vector, i.e. seconds since the feature window's origin, which the companion
    sets at take-off) or ``"prior"`` (issue 15: a table on elapsed time alone, ``hidden`` = its
    number of bins, filled by ``tools.experiments.nested.ship``; the MLP's inputs).
``History.from_vectors(vectors, now_s=..., onset_s=None, ended=False)``
    The current flight so far (new history) or a stored flight (old history) as labelled
    history; without a detected failure its time to failure is a lower bound (censored).
``predictor.train(old, new=None, weight=1.0, epochs=..., epoch_offset=0) -> TrainResult``
    Weighted continual training: the rows of ``new`` count ``weight`` times (a sample weight,
    exactly equivalent to the paper's repetition; ``duplicate=True`` repeats rows instead).
``predictor.feature_distance_z(window) -> float``
    RMS z-score of the window's measured features against the training statistics (how far
    the telemetry is from the training data; see ``companion.mavlink.names.OOD_WARN_Z``).
``predictor.predict(window) -> Prediction``
    ``window``: the latest :class:`~companion.features.vectors.FeatureVector` objects of the
    current flight, oldest first; the prediction is for the last one ("now").
    ``Prediction.ttf_s``: predicted time to failure from the last vector's time, seconds, >= 0;
    ``Prediction.uptime_s``: predicted time the drone keeps flying after the failure, seconds,
    >= 0. The severity/composition side reads these two numbers.
``get_weights() -> list[np.ndarray]`` / ``set_weights(list)``
    Plain float64 arrays (federated averaging); shapes are checked.
``save(path)`` / ``Predictor.load(path)``
    One ``.npz`` with the weights, the standardiser, the target scaling and a JSON header.
``load_default_predictor()``
    The shipped model ``companion/data/predictor_default.npz`` (see its ``.md``).
"""

from __future__ import annotations

import json
import math
import time
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from torch import nn

from companion.features.labels import LABEL_EXACT, LABEL_UNKNOWN, flight_labels
from companion.features.standardise import Standardiser, moments, stack
from companion.features.vectors import N_FEATURES, FeatureVector, Flight
from companion.predict import model as mdl
from companion.predict.intervals import IntervalError, IntervalModel

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

ELAPSED_SCALE_S = 100.0
"""The MLP's elapsed-time input is ``t_s / ELAPSED_SCALE_S``."""

MLP_HIDDEN = 8
"""Hidden units of the better model (chosen by 4-fold cross-validation on ALFA, see docs)."""

MLP_WEIGHT_DECAY = 0.1
"""AdamW weight decay of the better model (the paper's linear regression has none)."""

FORMAT_VERSION = 1
DEFAULT_MODEL_PATH = Path(__file__).resolve().parent.parent / "data" / "predictor_default.npz"


class PredictorError(ValueError):
    """Bad predictor input: empty window, wrong weight shapes, unreadable model file, ..."""


@dataclass(frozen=True)
class Prediction:
    """Predicted time to failure and uptime after failure, both in seconds (>= 0)."""

    ttf_s: float
    uptime_s: float


@dataclass(frozen=True, eq=False)
class History:
    """Labelled 1-s vectors of one or more flights (a drone's old or new history).

    ``segment`` separates flights (window features never cross a segment boundary); labels are
    in seconds with kinds ``LABEL_EXACT`` / ``LABEL_LOWER`` / ``LABEL_UNKNOWN``.
    """

    x: FloatArray
    t_s: FloatArray
    segment: IntArray
    y: FloatArray
    kind: IntArray

    @property
    def n(self) -> int:
        """Number of vectors."""
        return int(self.x.shape[0])

    @classmethod
    def empty(cls) -> History:
        """A history with no rows."""
        return cls(
            np.zeros((0, N_FEATURES)),
            np.zeros(0),
            np.zeros(0, dtype=np.int64),
            np.zeros((0, 2)),
            np.zeros((0, 2), dtype=np.int64),
        )

    @classmethod
    def from_flight(
        cls, flight: Flight, reveal_s: float | None = None, segment: int = 0
    ) -> History:
        """The vectors of ``flight`` up to ``reveal_s`` (all by default), labelled with what is
        known at ``reveal_s`` (see :func:`companion.features.labels.flight_labels`)."""
        lab = flight_labels(flight, reveal_s)
        keep = np.ones(flight.t_s.size, dtype=bool) if reveal_s is None else flight.t_s <= reveal_s
        return cls(
            flight.x[keep],
            flight.t_s[keep],
            np.full(int(keep.sum()), segment, dtype=np.int64),
            np.stack([lab.ttf_s, lab.uptime_s], axis=1)[keep],
            np.stack([lab.ttf_kind, lab.uptime_kind], axis=1)[keep],
        )

    @classmethod
    def from_flights(cls, flights: Sequence[Flight]) -> History:
        """Whole flights, one segment each."""
        return concat([cls.from_flight(f, segment=i) for i, f in enumerate(flights)])

    @classmethod
    def from_vectors(
        cls,
        vectors: Sequence[FeatureVector],
        *,
        now_s: float,
        onset_s: float | None = None,
        ended: bool = False,
    ) -> History:
        """A live or stored flight as labelled history (what the companion trains on).

        Parameters
        ----------
        vectors : the flight's vectors so far (``t_s`` since take-off), oldest first.
        now_s : current time on the same clock (the flight's end if ``ended``).
        onset_s : failure onset if one has been detected, else ``None``.
        ended : ``True`` for a finished flight (then uptime after an onset is exact).

        Labels follow :func:`companion.features.labels.flight_labels` with ``reveal_s =
        now_s``: no failure yet -> time to failure ``>= now_s - t`` (lower bound), uptime
        unknown; a detected onset -> exact time to failure, uptime a lower bound until ``ended``.
        """
        t, x = stack(vectors)
        end = float(now_s) if ended else math.inf
        flight = Flight("current", "", t, x, end, onset_s)
        return cls.from_flight(flight, reveal_s=float(now_s))

    @classmethod
    def unlabelled(cls, vectors: Sequence[FeatureVector]) -> History:
        """Vectors without labels (for prediction)."""
        t, x = stack(vectors)
        n = t.size
        return cls(
            x,
            t,
            np.zeros(n, dtype=np.int64),
            np.zeros((n, 2)),
            np.full((n, 2), LABEL_UNKNOWN, dtype=np.int64),
        )

    def repeat(self, times: int) -> History:
        """Every row repeated ``times`` times (the paper's weighting, for tests)."""
        return History(
            np.repeat(self.x, times, axis=0),
            np.repeat(self.t_s, times),
            np.repeat(self.segment, times),
            np.repeat(self.y, times, axis=0),
            np.repeat(self.kind, times, axis=0),
        )


def concat(parts: Sequence[History]) -> History:
    """Concatenate histories, renumbering segments so they stay distinct."""
    parts = [p for p in parts if p.n]
    if not parts:
        return History.empty()
    segs = []
    base = 0
    for p in parts:
        _, inv = np.unique(p.segment, return_inverse=True)
        segs.append(inv.astype(np.int64) + base)
        base += int(inv.max()) + 1
    return History(
        np.concatenate([p.x for p in parts]),
        np.concatenate([p.t_s for p in parts]),
        np.concatenate(segs),
        np.concatenate([p.y for p in parts]),
        np.concatenate([p.kind for p in parts]),
    )


@dataclass(frozen=True)
class TrainResult:
    """One training call: loss curve (global epoch, loss), effective samples, CPU seconds."""

    curve: list[tuple[int, float]]
    n_samples: float
    cpu_s: float


class Predictor:
    """A trained (or trainable) failure predictor; see the module docstring for the interface."""

    def __init__(
        self,
        kind: str,
        standardiser: Standardiser,
        target_mean: FloatArray,
        target_std: FloatArray,
        *,
        hidden: int = MLP_HIDDEN,
        seed: int = 0,
    ) -> None:
        if kind not in ("linear", "mlp", "prior"):
            raise PredictorError(f"unknown predictor kind {kind!r} (linear, mlp or prior)")
        self.kind = kind
        self.standardiser = standardiser
        self.target_mean = np.asarray(target_mean, dtype=np.float64).reshape(2)
        self.target_std = np.asarray(target_std, dtype=np.float64).reshape(2)
        self.hidden = hidden
        self.seed = seed
        self.module: nn.Module = mdl.build_module(kind, self.n_inputs, hidden, seed)
        self.epochs_trained = 0
        self.intervals: IntervalModel | None = None
        """Calibrated intervals (:mod:`companion.predict.intervals`); None when not fitted."""

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def create(
        cls, kind: str, train: History, *, hidden: int = MLP_HIDDEN, seed: int = 0
    ) -> Predictor:
        """A new predictor with statistics fitted on ``train`` (training data only)."""
        return cls.from_moments(kind, [history_moments(train)], hidden=hidden, seed=seed)

    @classmethod
    def from_moments(
        cls,
        kind: str,
        parts: Sequence[tuple[FloatArray, ...]],
        *,
        hidden: int = MLP_HIDDEN,
        seed: int = 0,
    ) -> Predictor:
        """A new predictor from summed :func:`history_moments` of several clients (federated)."""
        tot = [np.sum([p[i] for p in parts], axis=0) for i in range(6)]
        std = Standardiser.from_moments(tot[0], tot[1], tot[2])
        n, s, s2 = tot[3], tot[4], tot[5]
        mean = np.where(n > 0, s / np.maximum(n, 1.0), 0.0)
        var = np.where(n > 1, (s2 - n * mean**2) / np.maximum(n - 1.0, 1.0), 1.0)
        tstd = np.where(np.sqrt(np.maximum(var, 0.0)) > 1e-9, np.sqrt(np.maximum(var, 0.0)), 1.0)
        return cls(kind, std, mean, tstd, hidden=hidden, seed=seed)

    @property
    def n_inputs(self) -> int:
        """Model input width."""
        return 2 * N_FEATURES if self.kind == "linear" else 2 * N_FEATURES + 1

    # -- features -----------------------------------------------------------------------------
    def inputs(self, h: History) -> FloatArray:
        """Model inputs of every row of ``h``: z-scores (missing -> 0) and the presence mask;
        the MLP also gets the elapsed time ``t_s / ELAPSED_SCALE_S``."""
        z, mask = self.standardiser.transform(h.x)
        if self.kind == "linear":
            return np.hstack([z, mask])
        return np.hstack([z, mask, (h.t_s / ELAPSED_SCALE_S)[:, None]])

    def _targets(self, h: History) -> FloatArray:
        out: FloatArray = (h.y - self.target_mean) / self.target_std
        return out

    # -- training -----------------------------------------------------------------------------
    def train(
        self,
        old: History,
        new: History | None = None,
        weight: float = 1.0,
        *,
        epochs: int = 100,
        epoch_offset: int | None = None,
        duplicate: bool = False,
        record_every: int = 50,
    ) -> TrainResult:
        """Train on ``old`` plus ``new`` counted ``weight`` times.

        Parameters
        ----------
        old, new : History
            Old history (previous flights) and new history (the current flight so far).
        weight : float
            How many times each new row counts (>= 0). A sample weight, unless ``duplicate``.
        epochs : int
            Full-batch epochs this call.
        epoch_offset : int, optional
            Global epoch at which this call starts (learning-rate schedule); default: the epochs
            this predictor has already trained.
        duplicate : bool
            Repeat the new rows ``int(weight)`` times instead of weighting them.
        """
        if weight < 0 or not np.isfinite(weight):
            raise PredictorError(f"weight must be a finite number >= 0, got {weight}")
        start = time.process_time()
        new_h = new if new is not None else History.empty()
        if duplicate:
            if float(weight) != int(weight):
                raise PredictorError("duplicate=True needs an integer weight")
            parts = [old, new_h.repeat(int(weight))]
            weights = [np.ones(old.n), np.ones(new_h.n * int(weight))]
        else:
            parts = [old, new_h]
            weights = [np.ones(old.n), np.full(new_h.n, float(weight))]
        x = np.vstack([self.inputs(p) for p in parts])
        y = np.vstack([self._targets(p) for p in parts])
        k = np.vstack([p.kind for p in parts])
        w = np.concatenate(weights)
        offset = self.epochs_trained if epoch_offset is None else epoch_offset
        res = mdl.fit(
            self.module,
            x,
            y,
            k,
            w,
            epochs=epochs,
            epoch_offset=offset,
            record_every=record_every,
            weight_decay=MLP_WEIGHT_DECAY if self.kind == "mlp" else 0.0,
        )
        self.epochs_trained = offset + res.epochs
        return TrainResult(res.curve, float(w.sum()), time.process_time() - start)

    # -- prediction ---------------------------------------------------------------------------
    def predict_history(self, h: History) -> FloatArray:
        """Predictions (n, 2) in seconds (time to failure, uptime), clipped at 0."""
        if h.n == 0:
            return np.zeros((0, 2))
        scaled = mdl.forward_numpy(self.module, self.inputs(h))
        out: FloatArray = np.maximum(scaled * self.target_std + self.target_mean, 0.0)
        return out

    def predict(self, window: Sequence[FeatureVector]) -> Prediction:
        """Prediction for the last vector of ``window`` (oldest first)."""
        if not window:
            raise PredictorError("predict needs at least one feature vector")
        h = History.unlabelled(list(window)[-1:])
        row = self.predict_history(h)[-1]
        return Prediction(float(row[0]), float(row[1]))

    def feature_distance_z(self, window: Sequence[FeatureVector]) -> float:
        """Distance of ``window`` from the training distribution, in training standard deviations.

        The root mean square of the z-scores (this predictor's stored standardiser) over every
        *measured* value of the window: features present in a vector and observed in training;
        missing values and features the model never saw do not count. Around 1 for telemetry like
        the training data; above :data:`companion.mavlink.names.OOD_WARN_Z` the prediction is
        outside the model's domain. ``inf`` when none of the model's features is measured.

        Raises
        ------
        PredictorError
            ``window`` is empty.
        """
        if not window:
            raise PredictorError("feature_distance_z needs at least one feature vector")
        _, x = stack(list(window))
        z, mask = self.standardiser.transform(x)
        n = float(mask.sum())
        if n == 0:
            return math.inf
        return float(np.sqrt(float((z * z * mask).sum()) / n))

    # -- weights ------------------------------------------------------------------------------
    def get_weights(self) -> list[FloatArray]:
        """Model parameters as plain arrays (for federated averaging)."""
        return mdl.get_weights(self.module)

    def set_weights(self, weights: Sequence[FloatArray]) -> None:
        """Load parameters (as from :meth:`get_weights`); raises ``PredictorError`` on mismatch."""
        try:
            mdl.set_weights(self.module, weights)
        except ValueError as exc:
            raise PredictorError(str(exc)) from exc

    def clone(self) -> Predictor:
        """An independent copy (same statistics and weights)."""
        other = Predictor(
            self.kind,
            self.standardiser,
            self.target_mean,
            self.target_std,
            hidden=self.hidden,
            seed=self.seed,
        )
        other.set_weights(self.get_weights())
        other.epochs_trained = self.epochs_trained
        other.intervals = self.intervals
        return other

    # -- persistence --------------------------------------------------------------------------
    def save(
        self,
        path: str | Path,
        provenance: dict[str, Any] | None = None,
        intervals: IntervalModel | None = None,
    ) -> None:
        """Write one ``.npz`` (weights, standardiser, target scaling, JSON header).

        ``intervals`` (default: :attr:`intervals`) go into the header as ``"intervals"``; a file
        without them is written exactly as before.
        """
        header: dict[str, Any] = {
            "format": FORMAT_VERSION,
            "kind": self.kind,
            "hidden": self.hidden,
            "seed": self.seed,
            "epochs_trained": self.epochs_trained,
            "n_features": N_FEATURES,
            "provenance": provenance or {},
        }
        iv = intervals if intervals is not None else self.intervals
        if iv is not None:
            header["intervals"] = iv.to_dict()
        arrays: dict[str, Any] = {f"w{i}": w for i, w in enumerate(self.get_weights())}
        arrays.update(self.standardiser.to_arrays())
        arrays["target_mean"] = self.target_mean
        arrays["target_std"] = self.target_std
        arrays["header"] = np.frombuffer(json.dumps(header, sort_keys=True).encode(), np.uint8)
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> Predictor:
        """Read a file written by :meth:`save`; ``PredictorError`` names the file and problem."""
        try:
            with open(path, "rb") as fh:
                magic = fh.read(4)
            if magic != b"PK\x03\x04":  # every .npz is a zip archive
                raise PredictorError(f"{path}: not a predictor file (not an .npz archive)")
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except PredictorError:
            raise
        except OSError as exc:
            raise PredictorError(f"{path}: cannot read: {exc.strerror or exc}") from None
        except (ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
            raise PredictorError(f"{path}: not a predictor file ({exc})") from None
        try:
            header = json.loads(bytes(arrays["header"].astype(np.uint8)).decode())
            if header.get("format") != FORMAT_VERSION:
                raise PredictorError(f"{path}: unsupported format {header.get('format')}")
            std = Standardiser.from_arrays(arrays)
            pred = cls(
                str(header["kind"]),
                std,
                arrays["target_mean"],
                arrays["target_std"],
                hidden=int(header["hidden"]),
                seed=int(header["seed"]),
            )
            n_w = len([k for k in arrays if k.startswith("w") and k[1:].isdigit()])
            pred.set_weights([arrays[f"w{i}"] for i in range(n_w)])
            pred.epochs_trained = int(header.get("epochs_trained", 0))
            if "intervals" in header:
                pred.intervals = IntervalModel.from_dict(header["intervals"])
        except IntervalError as exc:
            raise PredictorError(f"{path}: corrupt intervals ({exc})") from None
        except (KeyError, ValueError, TypeError, IndexError, AttributeError, RuntimeError) as exc:
            if isinstance(exc, PredictorError):
                raise
            raise PredictorError(f"{path}: corrupt predictor file ({exc})") from None
        return pred


def history_moments(h: History) -> tuple[FloatArray, ...]:
    """Sufficient statistics of a history for the standardiser and the target scaling:
    feature (count, sum, sum of squares) and exact-label (count, sum, sum of squares)."""
    c, s, s2 = moments(h.x)
    exact = h.kind == LABEL_EXACT
    yv = np.where(exact, h.y, 0.0)
    return c, s, s2, exact.sum(axis=0).astype(np.float64), yv.sum(axis=0), (yv * yv).sum(axis=0)


class MeanBaseline:
    """Predicts the training mean of the exact labels (the baseline the models must beat)."""

    def __init__(self, train: History) -> None:
        exact = train.kind == LABEL_EXACT
        cnt = np.maximum(exact.sum(axis=0), 1)
        self.mean = np.where(exact, train.y, 0.0).sum(axis=0) / cnt

    def predict_history(self, h: History) -> FloatArray:
        """The training mean for every row."""
        return np.tile(self.mean, (h.n, 1))


def evaluate(model: Predictor | MeanBaseline, h: History) -> dict[str, float]:
    """MAE in seconds on the exact labels of ``h`` and the mean hinge violation on lower bounds.

    Returns ``ttf_mae_s``, ``uptime_mae_s``, ``n_ttf``, ``n_uptime`` (rows with exact labels)
    and ``ttf_censored_violation_s`` (mean of ``max(0, bound - prediction)`` over censored rows).
    """
    return evaluate_predictions(model.predict_history(h), h)


def evaluate_predictions(pred: FloatArray, h: History) -> dict[str, float]:
    """:func:`evaluate` for precomputed predictions ``pred`` (n, 2) of the rows of ``h``."""
    out: dict[str, float] = {}
    for j, name in enumerate(("ttf", "uptime")):
        exact = h.kind[:, j] == LABEL_EXACT
        err = np.abs(pred[exact, j] - h.y[exact, j])
        out[f"{name}_mae_s"] = float(err.mean()) if err.size else float("nan")
        out[f"n_{name}"] = float(exact.sum())
    lower = h.kind[:, 0] == 1
    viol = np.maximum(h.y[lower, 0] - pred[lower, 0], 0.0)
    out["ttf_censored_violation_s"] = float(viol.mean()) if viol.size else 0.0
    return out


def load_default_predictor(path: str | Path | None = None) -> Predictor:
    """The shipped default predictor (``companion/data/predictor_default.npz``).

    Raises
    ------
    PredictorError
        The file is missing or unreadable (rebuild: ``python -m tools.train --out FILE``).
    """
    p = Path(path) if path is not None else DEFAULT_MODEL_PATH
    if not p.is_file():
        raise PredictorError(
            f"{p}: default predictor not found "
            "(rebuild: python -m tools.train --data ../shared/data/alfa/processed --out FILE)"
        )
    return Predictor.load(p)
