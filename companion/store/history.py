"""Durable per-drone flight history in SQLite (WAL): features, energy, labels, link gaps.

API
---
``with FlightHistory.open(path, drone_id=3) as h:``

* ``h.begin_flight(flight_id, started_s)``: starts (or, after a restart, resumes) the current
  flight; every other flight in the file is *old history*.
* ``h.begin_segment(segment_id, from_node, to_node, start_s)``; ``h.end_segment(..)``.
* ``h.add_features(t_s, values, names=None, segment_id=None) -> bool``: one 1-s feature vector
  (``values`` is a ``{name: value}`` mapping or a float sequence with ``names``).
* ``h.add_energy(EnergySample(...)) -> bool``, ``h.add_link_gap(start_s, end_s) -> bool``,
  ``h.set_label(t_s, kind, value)`` (labels may be corrected later: upsert).
* ``h.batch()``: context manager grouping many inserts in one transaction.
* Reading: ``h.features("new" | "old" | "all" | flight_id) -> FeatureTable`` (numpy),
  ``h.energy(..)``, ``h.labels(..)``, ``h.link_gaps(..)``, ``h.flights()``, ``h.counts()``.

Idempotence: every row has a natural unique key (flight, time in ms [, kind]); inserts are
``INSERT OR IGNORE`` and return False for a row already stored, so a companion that restarts
and replays telemetry never duplicates a sample. Durability: WAL journal; a call returns after
its transaction committed (``synchronous=NORMAL`` survives a killed process; pass
``synchronous="FULL"`` to survive power loss too).
"""

from __future__ import annotations

import contextlib
import json
import math
import sqlite3
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Literal

import numpy as np
import numpy.typing as npt

__all__ = [
    "EnergySample",
    "FeatureTable",
    "FlightHistory",
    "FlightInfo",
    "HistoryError",
    "HistoryFileError",
    "LabelRow",
    "LinkGapRow",
]

SCHEMA_VERSION = 1
Which = Literal["new", "old", "all"] | str

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS flights (
    flight_id TEXT PRIMARY KEY,
    drone_id INTEGER NOT NULL,
    started_s REAL NOT NULL,
    ended_s REAL
);
CREATE TABLE IF NOT EXISTS segments (
    flight_id TEXT NOT NULL,
    segment_id INTEGER NOT NULL,
    from_node TEXT NOT NULL,
    to_node TEXT NOT NULL,
    start_ms INTEGER NOT NULL,
    end_ms INTEGER,
    PRIMARY KEY (flight_id, segment_id)
);
CREATE TABLE IF NOT EXISTS feature_schemas (
    schema_id INTEGER PRIMARY KEY,
    names TEXT NOT NULL UNIQUE
);
CREATE TABLE IF NOT EXISTS features (
    flight_id TEXT NOT NULL,
    t_ms INTEGER NOT NULL,
    segment_id INTEGER,
    schema_id INTEGER NOT NULL REFERENCES feature_schemas(schema_id),
    vector BLOB NOT NULL,
    PRIMARY KEY (flight_id, t_ms)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS energy (
    flight_id TEXT NOT NULL,
    t_ms INTEGER NOT NULL,
    segment_id INTEGER,
    battery_pct REAL NOT NULL,
    voltage_v REAL,
    current_a REAL,
    power_w REAL,
    energy_used_wh REAL,
    speed_m_s REAL,
    payload_kg REAL,
    PRIMARY KEY (flight_id, t_ms)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS labels (
    flight_id TEXT NOT NULL,
    t_ms INTEGER NOT NULL,
    kind TEXT NOT NULL,
    value REAL NOT NULL,
    PRIMARY KEY (flight_id, t_ms, kind)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS link_gaps (
    flight_id TEXT NOT NULL,
    start_ms INTEGER NOT NULL,
    end_ms INTEGER NOT NULL,
    PRIMARY KEY (flight_id, start_ms)
) WITHOUT ROWID;
"""


class HistoryError(RuntimeError):
    """The history file is unusable (wrong drone, swarm or schema, or no current flight)."""


class HistoryFileError(HistoryError, ValueError):
    """The history file cannot be used as it is: not SQLite, corrupted, or another swarm's.

    A ``ValueError`` too, so the command lines report it as one line (exit 2). The file is
    never deleted or overwritten; the message says how to recover.
    """


def _recover_hint(path: str) -> str:
    return (
        f"move it aside (mv {path} {path}.bad) to start a new history, or restore it from a backup"
    )


def _ms(t_s: float) -> int:
    if not math.isfinite(t_s):
        raise ValueError(f"time must be finite (got {t_s})")
    return round(t_s * 1000.0)


def _opt(x: float | None) -> float | None:
    return None if x is None else float(x)


@dataclass(frozen=True, slots=True)
class EnergySample:
    """One battery / energy sample (None where unknown)."""

    t_s: float
    battery_pct: float
    voltage_v: float | None = None
    current_a: float | None = None
    power_w: float | None = None
    energy_used_wh: float | None = None
    speed_m_s: float | None = None
    payload_kg: float | None = None
    segment_id: int | None = None


@dataclass(frozen=True, slots=True)
class LabelRow:
    """A label (e.g. ``kind="soft_failure"``, value 1.0) at a time of a flight."""

    flight_id: str
    t_s: float
    kind: str
    value: float


@dataclass(frozen=True, slots=True)
class LinkGapRow:
    """A recorded vehicle-link gap."""

    flight_id: str
    start_s: float
    end_s: float


@dataclass(frozen=True, slots=True)
class FlightInfo:
    """One flight of this drone."""

    flight_id: str
    drone_id: int
    started_s: float
    ended_s: float | None


@dataclass(frozen=True, slots=True)
class FeatureTable:
    """Feature vectors as arrays (rows sorted by flight, then time).

    Attributes
    ----------
    names : tuple[str, ...]
        Column names of ``x``.
    x : ndarray, shape (n, len(names))
    t_s : ndarray, shape (n,)
    segment_id : ndarray, shape (n,) (-1 where unknown)
    flight_id : tuple[str, ...]
        Flight of each row.
    is_new : ndarray of bool, shape (n,)
        True for rows of the current flight (new history).
    """

    names: tuple[str, ...]
    x: npt.NDArray[np.float64]
    t_s: npt.NDArray[np.float64]
    segment_id: npt.NDArray[np.int64]
    flight_id: tuple[str, ...]
    is_new: npt.NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def sample_weights(self, new_weight: float) -> npt.NDArray[np.float64]:
        """1 for old history, ``new_weight`` for new history (the paper's weight w)."""
        return np.where(self.is_new, float(new_weight), 1.0)


class FlightHistory:
    """One drone's flight history file.

    Parameters
    ----------
    path : str or Path
        SQLite file (created if missing) or ``":memory:"``.
    drone_id : int
        The drone this file belongs to; opening another drone's file raises
        :class:`HistoryError`.
    swarm_id : int, optional
        The swarm this file belongs to: stored on creation (and written into an older file
        that has none, a migration); a file of another swarm raises
        :class:`HistoryFileError` naming both. ``None``: not checked.
    synchronous : {"NORMAL", "FULL"}
        SQLite durability level in WAL mode.
    """

    def __init__(
        self,
        path: str | Path,
        drone_id: int,
        *,
        swarm_id: int | None = None,
        synchronous: Literal["NORMAL", "FULL"] = "NORMAL",
    ) -> None:
        if synchronous not in ("NORMAL", "FULL"):
            raise ValueError("synchronous must be NORMAL or FULL")
        self.path = str(path)
        self.drone_id = int(drone_id)
        self.swarm_id = swarm_id
        self._db = sqlite3.connect(self.path, timeout=10.0, isolation_level=None)
        try:
            self._setup(synchronous)
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise HistoryFileError(
                f"{self.path}: not a usable history database ({exc}); {_recover_hint(self.path)}"
            ) from None
        except BaseException:
            self._db.close()
            raise

    def _setup(self, synchronous: str) -> None:
        """Check the file (read-only first, so a damaged one is never written), then init."""
        rows = self._db.execute("PRAGMA quick_check").fetchall()
        if [tuple(r) for r in rows] != [("ok",)]:
            first = rows[0][0] if rows else "no answer"
            raise sqlite3.DatabaseError(f"integrity check failed: {first}")
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute(f"PRAGMA synchronous={synchronous}")
        self._db.execute("PRAGMA foreign_keys=ON")
        self._db.executescript(_SCHEMA)
        self._in_batch = 0
        self._schemas: dict[tuple[str, ...], int] = {}
        self._schema_names: dict[int, tuple[str, ...]] = {}
        self.current_flight: str | None = None
        self.current_segment: int | None = None
        self._init_meta()

    @classmethod
    def open(
        cls,
        path: str | Path,
        drone_id: int,
        *,
        swarm_id: int | None = None,
        synchronous: Literal["NORMAL", "FULL"] = "NORMAL",
    ) -> FlightHistory:
        """Open (creating parents and the file as needed).

        Raises
        ------
        HistoryFileError
            The file is not an SQLite database, fails ``PRAGMA quick_check``, or belongs to
            another swarm (one line naming the file and how to recover).
        HistoryError
            It belongs to another drone or has another schema version.
        """
        if str(path) != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        return cls(path, drone_id, swarm_id=swarm_id, synchronous=synchronous)

    def _init_meta(self) -> None:
        with self._tx():
            rows = dict(self._db.execute("SELECT key, value FROM meta").fetchall())
            if not rows:
                self._db.executemany(
                    "INSERT INTO meta(key, value) VALUES (?, ?)",
                    [("schema_version", str(SCHEMA_VERSION)), ("drone_id", str(self.drone_id))],
                )
                self._check_swarm({})
            else:
                if int(rows.get("schema_version", "0")) != SCHEMA_VERSION:
                    raise HistoryError(
                        f"{self.path}: schema version {rows.get('schema_version')} "
                        f"(expected {SCHEMA_VERSION})"
                    )
                if int(rows.get("drone_id", "-1")) != self.drone_id:
                    raise HistoryError(
                        f"{self.path} belongs to drone {rows.get('drone_id')}, not {self.drone_id}"
                    )
                self._check_swarm(rows)
        for sid, names in self._db.execute("SELECT schema_id, names FROM feature_schemas"):
            key = tuple(json.loads(names))
            self._schemas[key] = int(sid)
            self._schema_names[int(sid)] = key

    def _check_swarm(self, rows: Mapping[str, str]) -> None:
        """Refuse another swarm's file; record the swarm in a new or older file (migration)."""
        if self.swarm_id is None:
            return
        stored = rows.get("swarm_id")
        if stored is None:
            self._db.execute(
                "INSERT OR REPLACE INTO meta(key, value) VALUES ('swarm_id', ?)",
                (str(self.swarm_id),),
            )
        elif stored != str(self.swarm_id):
            raise HistoryFileError(
                f"{self.path} is the history of swarm {stored}, but this configuration's "
                f"swarm is {self.swarm_id} (same drone id {self.drone_id}); point "
                f"swarm.history_dir elsewhere, or {_recover_hint(self.path)}"
            )

    def meta(self, key: str) -> str | None:
        """A value of the metadata table (``schema_version``, ``drone_id``, ``swarm_id``, ...)."""
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else str(row[0])

    def set_meta(self, key: str, value: str) -> None:
        """Store a metadata value (committed before returning)."""
        with self._tx():
            self._db.execute("INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)", (key, value))

    # ------------------------------------------------------------------ transactions
    @contextlib.contextmanager
    def _tx(self) -> Iterator[None]:
        if self._in_batch:
            yield
            return
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    @contextlib.contextmanager
    def batch(self) -> Iterator[None]:
        """Group inserts into one transaction (committed when the block exits cleanly)."""
        with self._tx():
            self._in_batch += 1
            try:
                yield
            finally:
                self._in_batch -= 1

    def close(self) -> None:
        """Close the database (committed data is already durable)."""
        self._db.close()

    def __enter__(self) -> FlightHistory:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # ------------------------------------------------------------------ flights, segments
    def begin_flight(self, flight_id: str, started_s: float) -> bool:
        """Make ``flight_id`` the current flight; False if it already existed (a resume)."""
        if not flight_id:
            raise ValueError("flight_id must not be empty")
        with self._tx():
            cur = self._db.execute(
                "INSERT OR IGNORE INTO flights(flight_id, drone_id, started_s) VALUES (?, ?, ?)",
                (flight_id, self.drone_id, float(started_s)),
            )
        self.current_flight = flight_id
        row = self._db.execute(
            "SELECT MAX(segment_id) FROM segments WHERE flight_id = ?", (flight_id,)
        ).fetchone()
        self.current_segment = None if row[0] is None else int(row[0])
        return cur.rowcount == 1

    def end_flight(self, ended_s: float) -> None:
        """Record the end of the current flight."""
        fid = self._need_flight()
        with self._tx():
            self._db.execute(
                "UPDATE flights SET ended_s = ? WHERE flight_id = ?", (float(ended_s), fid)
            )

    def begin_segment(self, segment_id: int, from_node: str, to_node: str, start_s: float) -> bool:
        """Start segment ``segment_id`` (from one skyway node to the next) of the current flight."""
        fid = self._need_flight()
        with self._tx():
            cur = self._db.execute(
                "INSERT OR IGNORE INTO segments"
                "(flight_id, segment_id, from_node, to_node, start_ms) VALUES (?, ?, ?, ?, ?)",
                (fid, int(segment_id), str(from_node), str(to_node), _ms(start_s)),
            )
        self.current_segment = int(segment_id)
        return cur.rowcount == 1

    def end_segment(self, segment_id: int, end_s: float) -> None:
        """Record when a segment ended."""
        fid = self._need_flight()
        with self._tx():
            self._db.execute(
                "UPDATE segments SET end_ms = ? WHERE flight_id = ? AND segment_id = ?",
                (_ms(end_s), fid, int(segment_id)),
            )

    def _need_flight(self) -> str:
        if self.current_flight is None:
            raise HistoryError("no current flight: call begin_flight first")
        return self.current_flight

    def flights(self) -> list[FlightInfo]:
        """Every flight in the file, oldest first."""
        rows = self._db.execute(
            "SELECT flight_id, drone_id, started_s, ended_s FROM flights ORDER BY started_s"
        ).fetchall()
        return [
            FlightInfo(str(a), int(b), float(c), None if d is None else float(d))
            for a, b, c, d in rows
        ]

    # ------------------------------------------------------------------ writes
    def _schema_id(self, names: tuple[str, ...]) -> int:
        sid = self._schemas.get(names)
        if sid is not None:
            return sid
        text = json.dumps(list(names))
        with self._tx():
            self._db.execute("INSERT OR IGNORE INTO feature_schemas(names) VALUES (?)", (text,))
            (sid,) = self._db.execute(
                "SELECT schema_id FROM feature_schemas WHERE names = ?", (text,)
            ).fetchone()
        self._schemas[names] = int(sid)
        self._schema_names[int(sid)] = names
        return int(sid)

    def add_features(
        self,
        t_s: float,
        values: Mapping[str, float] | Sequence[float] | npt.NDArray[np.floating],
        *,
        names: Sequence[str] | None = None,
        segment_id: int | None = None,
    ) -> bool:
        """Store one feature vector of the current flight; False if ``t_s`` is already stored.

        Raises
        ------
        ValueError
            Names missing or not matching the number of values.
        """
        fid = self._need_flight()
        if isinstance(values, Mapping):
            key = tuple(str(k) for k in values)
            vec = np.asarray([float(values[k]) for k in values], dtype="<f8")
        else:
            if names is None:
                raise ValueError("a feature sequence needs names")
            key = tuple(str(n) for n in names)
            vec = np.asarray(values, dtype="<f8").reshape(-1)
        if len(key) != vec.size:
            raise ValueError(f"{vec.size} feature values for {len(key)} names")
        sid = self._schema_id(key)
        seg = self.current_segment if segment_id is None else segment_id
        with self._tx():
            cur = self._db.execute(
                "INSERT OR IGNORE INTO features(flight_id, t_ms, segment_id, schema_id, vector)"
                " VALUES (?, ?, ?, ?, ?)",
                (fid, _ms(t_s), seg, sid, vec.tobytes()),
            )
        return cur.rowcount == 1

    def add_energy(self, s: EnergySample) -> bool:
        """Store one energy sample of the current flight; False if already stored."""
        fid = self._need_flight()
        seg = self.current_segment if s.segment_id is None else s.segment_id
        with self._tx():
            cur = self._db.execute(
                "INSERT OR IGNORE INTO energy(flight_id, t_ms, segment_id, battery_pct, voltage_v,"
                " current_a, power_w, energy_used_wh, speed_m_s, payload_kg)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    fid,
                    _ms(s.t_s),
                    seg,
                    float(s.battery_pct),
                    _opt(s.voltage_v),
                    _opt(s.current_a),
                    _opt(s.power_w),
                    _opt(s.energy_used_wh),
                    _opt(s.speed_m_s),
                    _opt(s.payload_kg),
                ),
            )
        return cur.rowcount == 1

    def set_label(
        self, t_s: float, kind: str, value: float, *, flight_id: str | None = None
    ) -> None:
        """Set (or correct) a label of the current flight, or of ``flight_id``."""
        fid = flight_id or self._need_flight()
        with self._tx():
            self._db.execute(
                "INSERT INTO labels(flight_id, t_ms, kind, value) VALUES (?, ?, ?, ?)"
                " ON CONFLICT(flight_id, t_ms, kind) DO UPDATE SET value = excluded.value",
                (fid, _ms(t_s), str(kind), float(value)),
            )

    def add_link_gap(self, start_s: float, end_s: float) -> bool:
        """Record a vehicle-link gap of the current flight; False if already stored."""
        fid = self._need_flight()
        if end_s < start_s:
            raise ValueError("a link gap must end after it starts")
        with self._tx():
            cur = self._db.execute(
                "INSERT OR IGNORE INTO link_gaps(flight_id, start_ms, end_ms) VALUES (?, ?, ?)",
                (fid, _ms(start_s), _ms(end_s)),
            )
        return cur.rowcount == 1

    # ------------------------------------------------------------------ reads
    def _where(self, which: Which) -> tuple[str, tuple[str, ...]]:
        if which == "all":
            return "", ()
        if which in ("new", "old"):
            fid = self.current_flight
            if fid is None:
                return ("", ()) if which == "old" else (" WHERE 0", ())
            op = "=" if which == "new" else "<>"
            return f" WHERE flight_id {op} ?", (fid,)
        return " WHERE flight_id = ?", (str(which),)

    def features(self, which: Which = "all", names: Sequence[str] | None = None) -> FeatureTable:
        """Feature vectors of ``"new"`` (current flight), ``"old"``, ``"all"`` or one flight.

        Parameters
        ----------
        which : str
            Which history.
        names : sequence of str, optional
            Columns wanted (default: the first schema found). Rows stored with another schema
            are mapped by name; missing columns are NaN.
        """
        where, args = self._where(which)
        rows = self._db.execute(
            "SELECT flight_id, t_ms, segment_id, schema_id, vector FROM features"
            + where
            + " ORDER BY flight_id, t_ms",
            args,
        ).fetchall()
        if names is None:
            names = self._schema_names[int(rows[0][3])] if rows else ()
        cols = tuple(names)
        x = np.full((len(rows), len(cols)), np.nan)
        for i, (_, _, _, sid, blob) in enumerate(rows):
            row_names = self._schema_names[int(sid)]
            vec = np.frombuffer(blob, dtype="<f8")
            if row_names == cols:
                x[i] = vec
            else:
                index = {n: j for j, n in enumerate(row_names)}
                for j, n in enumerate(cols):
                    if n in index:
                        x[i, j] = vec[index[n]]
        cur = self.current_flight
        return FeatureTable(
            names=cols,
            x=x,
            t_s=np.asarray([r[1] / 1000.0 for r in rows], dtype=np.float64),
            segment_id=np.asarray([-1 if r[2] is None else r[2] for r in rows], dtype=np.int64),
            flight_id=tuple(str(r[0]) for r in rows),
            is_new=np.asarray([r[0] == cur for r in rows], dtype=bool),
        )

    def old_history(self, names: Sequence[str] | None = None) -> FeatureTable:
        """Features of earlier flights."""
        return self.features("old", names)

    def new_history(self, names: Sequence[str] | None = None) -> FeatureTable:
        """Features of the current flight."""
        return self.features("new", names)

    def energy(self, which: Which = "new") -> list[EnergySample]:
        """Energy samples, by time."""
        where, args = self._where(which)
        rows = self._db.execute(
            "SELECT t_ms, battery_pct, voltage_v, current_a, power_w, energy_used_wh, speed_m_s,"
            " payload_kg, segment_id FROM energy" + where + " ORDER BY flight_id, t_ms",
            args,
        ).fetchall()
        return [
            EnergySample(r[0] / 1000.0, r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8])
            for r in rows
        ]

    def labels(self, which: Which = "all", kind: str | None = None) -> list[LabelRow]:
        """Labels, by flight and time."""
        where, args = self._where(which)
        if kind is not None:
            where = (where + " AND" if where else " WHERE") + " kind = ?"
            args = (*args, kind)
        rows = self._db.execute(
            "SELECT flight_id, t_ms, kind, value FROM labels" + where + " ORDER BY flight_id, t_ms",
            args,
        ).fetchall()
        return [LabelRow(str(f), t / 1000.0, str(k), float(v)) for f, t, k, v in rows]

    def link_gaps(self, which: Which = "all") -> list[LinkGapRow]:
        """Recorded link gaps."""
        where, args = self._where(which)
        rows = self._db.execute(
            "SELECT flight_id, start_ms, end_ms FROM link_gaps"
            + where
            + " ORDER BY flight_id, start_ms",
            args,
        ).fetchall()
        return [LinkGapRow(str(f), a / 1000.0, b / 1000.0) for f, a, b in rows]

    def counts(self) -> dict[str, int]:
        """Row counts per table."""
        out: dict[str, int] = {}
        for table in ("flights", "segments", "features", "energy", "labels", "link_gaps"):
            (n,) = self._db.execute(f"SELECT COUNT(*) FROM {table}").fetchone()
            out[table] = int(n)
        return out

    def last_time_s(self, table: Literal["features", "energy"] = "features") -> float | None:
        """Latest stored time of the current flight (to resume after a restart)."""
        fid = self._need_flight()
        (t,) = self._db.execute(
            f"SELECT MAX(t_ms) FROM {table} WHERE flight_id = ?", (fid,)
        ).fetchone()
        return None if t is None else t / 1000.0
