"""What a companion keeps across a restart, and when it writes it (sans-IO).

A companion killed and started again (leader or follower) must rejoin with its report intact.
The flight history (SQLite) already keeps the telemetry, features, energy and labels; what
:meth:`companion.app.core.CompanionCore.report` builds from the companion's memory would be
lost. :class:`Persister` keeps it in the drone's state file (:class:`StateStore`, live
:class:`companion.store.state.StateFile` beside the history, written atomically) and reloads
it at start:

* the federated rounds this node led (completed and failed), so the report's "federated
  rounds: N" counts the rounds before a restart too;
* the plan as this companion last had it, the legs it completed (``legs_done``) and the leg
  times (take-off, landing, battery; a leg resumed after a restart keeps its first take-off and
  records ``resumed_vehicle_s``), the round already run at the current node;
* the prediction log (the forecasts each composed leg used, as leader), the last prediction
  and forecast, a soft failure confirmed from energy (so that the status, and the leader's
  decisions, do not forget it);
* readiness and vehicle changes (waits, reasons, refusals, reboots), the drones found lost
  and rejoined (:mod:`companion.app.completion`), the counters;
* ``starts``: how many times this companion started for this flight.

When: at once when anything but the counters and the latest prediction changed (compared as
JSON, every tick), and every :data:`PERSIST_EVERY_S` while only those moved (they change with
every second of telemetry; an fsync per change would load the loop). A write that fails is said once
and retried at the next change; it never stops the companion.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, fields
from typing import TYPE_CHECKING, Any, Protocol

from companion.app.protocol import ProtocolError, decode_plan, encode_plan
from companion.app.records import Counters, RoundRecord
from companion.app.vehicle import Confirmation
from companion.core.forecast import FailureForecast
from companion.store.state import StateFileError

if TYPE_CHECKING:
    from companion.app.core import CompanionCore

__all__ = ["PERSIST_EVERY_S", "Persister", "StateStore", "note_leg_start"]

log = logging.getLogger("companion")

PERSIST_EVERY_S = 5.0
"""Longest time (monotonic s) counters and the latest prediction stay unsaved."""
_VOLATILE = ("counters", "last_prediction", "forecast")
"""What changes with every telemetry second: saved at most every :data:`PERSIST_EVERY_S`."""


class StateStore(Protocol):
    """Where the state goes (:class:`companion.store.state.StateFile` live)."""

    def load(self) -> dict[str, Any] | None:
        """The stored state of the current flight, ``None`` if none."""
        ...

    def save(self, state: dict[str, Any]) -> None:
        """Replace the stored state (atomically)."""
        ...


def note_leg_start(leg_times: list[dict[str, Any]], index: int, vehicle_s: float) -> None:
    """Record the take-off of leg ``index``: a new entry, or, for the leg a restart (or a
    vehicle change) interrupted, ``resumed_vehicle_s`` on its entry (its first take-off kept)."""
    last = leg_times[-1] if leg_times else None
    if last is not None and last.get("leg") == index and "landed_vehicle_s" not in last:
        last.setdefault("resumed_vehicle_s", []).append(vehicle_s)
        return
    leg_times.append({"leg": index, "start_vehicle_s": vehicle_s})


def _record(d: dict[str, Any]) -> RoundRecord:
    return RoundRecord(
        int(d["round_no"]),
        int(d["node"]),
        bool(d["ok"]),
        tuple(int(x) for x in d["participants"]),
        tuple(int(x) for x in d["stragglers"]),
        float(d["duration_s"]),
        str(d.get("reason", "")),
    )


class Persister:
    """Saves a core's durable part to ``store`` and restores it (see the module notes)."""

    def __init__(self, store: StateStore, *, every_s: float = PERSIST_EVERY_S) -> None:
        self.store = store
        self.every_s = every_s
        self._last_key = ""
        self._last_counters = ""
        self._last_save_s = -1e9
        self._failed = False
        self.saves = 0
        """States written by this process."""

    # ------------------------------------------------------------------ what is kept
    @staticmethod
    def snapshot(core: CompanionCore) -> dict[str, Any]:
        """The core's durable part, as plain data (counters under ``"counters"``)."""
        vw = core.vwatch
        c = core.watch.confirmed
        return {
            "starts": core.starts,
            "plan": json.loads(encode_plan(core.plan)),
            "legs_done": core.legs_done,
            "leg_times": core.leg_times,
            "rounds": [asdict(r) for r in core.rounds],
            "round_done_for": core.round_done_for,
            "prediction_log": core.prediction_log,
            "last_prediction": core.last_prediction,
            "forecast": None if core.forecast is None else asdict(core.forecast),
            "confirmed": None if c is None else asdict(c),
            "readiness": {
                "changes": vw.changes,
                "reasons": vw.reasons,
                "refused": vw.refused,
                "waits": [list(w) for w in vw.gate.waited_s],
            },
            "peers": core.peers.log,
            "counters": {
                k: v for k, v in asdict(core.counters).items() if k != "feature_latency_s"
            },
        }

    def restore(self, core: CompanionCore) -> str | None:
        """Load the stored state into ``core`` (a fresh one); a one-line summary, or ``None``
        without a stored state. Raises what the store raises for a bad file."""
        st = self.store.load()
        if st is None:
            return None
        try:
            self._apply(core, st)
        except (KeyError, TypeError, ValueError, ProtocolError) as exc:
            where = getattr(self.store, "path", f"the state of drone {core.drone_id}")
            raise StateFileError(f"{where}: bad field: {exc!r}") from None
        self._last_key = ""
        ok = sum(1 for r in core.rounds if r.ok)
        return (
            f"drone {core.drone_id}: restored its state (start {core.starts}): "
            f"{len(core.rounds)} federated rounds ({ok} completed), {core.legs_done} legs "
            f"done, {len(core.prediction_log)} predictions logged"
        )

    @staticmethod
    def _apply(core: CompanionCore, st: dict[str, Any]) -> None:
        core.starts = int(st.get("starts", 0)) + 1
        plan = decode_plan(json.dumps(st["plan"]).encode())
        if len(plan.legs) >= len(core.plan.legs):
            core.plan = plan
            core.peers.adopt(plan.lost)
        core.legs_done = int(st.get("legs_done", 0))
        core.leg_times = [dict(x) for x in st.get("leg_times", [])]
        core.rounds = [_record(r) for r in st.get("rounds", [])] + core.rounds
        rd = st.get("round_done_for")
        core.round_done_for = None if rd is None else int(rd)
        core.prediction_log = [dict(x) for x in st.get("prediction_log", [])]
        lp = st.get("last_prediction")
        if lp is not None:
            core.last_prediction = (float(lp[0]), float(lp[1]), float(lp[2]))
        f = st.get("forecast")
        if f is not None:
            core.forecast = FailureForecast(
                int(f["drone_id"]),
                float(f["ttf_s"]),
                float(f["multiplier"]),
                float(f["made_at_vehicle_s"]),
            )
        c = st.get("confirmed")
        if c is not None and core.watch.confirmed is None:
            core.watch.confirmed = Confirmation(
                float(c["onset_vehicle_s"]), float(c["multiplier"]), int(c["samples"])
            )
        r = st.get("readiness", {})
        vw = core.vwatch
        vw.changes[:0] = [dict(x) for x in r.get("changes", [])]
        vw.reasons[:0] = [dict(x) for x in r.get("reasons", [])]
        vw.refused[:0] = [dict(x) for x in r.get("refused", [])]
        vw.gate.waited_s[:0] = [(str(w), float(t)) for w, t in r.get("waits", [])]
        core.peers.log[:0] = [dict(x) for x in st.get("peers", [])]
        counts = st.get("counters", {})
        names = {f.name for f in fields(Counters)} - {"feature_latency_s"}
        for k, v in counts.items():
            if k in names:
                setattr(core.counters, k, getattr(core.counters, k) + int(v))

    # ------------------------------------------------------------------ when
    def maybe_save(self, core: CompanionCore, mono_s: float) -> bool:
        """Save if anything changed (counters: at most every ``every_s``); True if saved."""
        snap = self.snapshot(core)
        volatile = {k: snap.pop(k) for k in _VOLATILE}
        counters = json.dumps(volatile, sort_keys=True, default=str)
        key = json.dumps(snap, sort_keys=True, default=str)
        changed = key != self._last_key
        if not changed and (
            counters == self._last_counters or mono_s - self._last_save_s < self.every_s
        ):
            return False
        snap.update(volatile)
        try:
            self.store.save(snap)
        except (OSError, ValueError) as exc:
            if not self._failed:
                core.say(f"drone {core.drone_id}: state not saved: {exc}")
            self._failed = True
            return False
        self._failed = False
        self.saves += 1
        self._last_key, self._last_counters, self._last_save_s = key, counters, mono_s
        return True
