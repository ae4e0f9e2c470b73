"""The per-drone companion's decisions, sans-IO: :class:`CompanionCore`.

One core per drone holds every decision of its companion: the vehicle view, the feature
window and the predictor, the pilot, the energy watch, the plan/status exchange with the peers,
the leader's composition (:class:`~companion.app.mission.MissionLeader`), the federated-round
triggers, the ground-station status and the report. It reads no clock and opens no socket:

* vehicle-link events go in through :meth:`CompanionCore.on_link` (the events of the sans-IO
  :class:`~companion.link.codec.MavlinkEndpoint`); commands, STATUSTEXT and NAMED_VALUE_FLOAT
  for the vehicle go out through the narrow :class:`VehiclePort` (``send_command``, ...);
* peer events go in through :meth:`CompanionCore.on_round` (the events of the sans-IO
  :class:`~companion.fl.round.RoundNode`); rounds, updates and app messages go out through
  :class:`PeerPort`;
* :meth:`CompanionCore.tick` takes the one monotonic clock (``mono_s``); the mission's clock is
  the vehicle's (``time_boot_ms`` in telemetry), so a sped-up vehicle speeds the mission up;
* ground-station frames (MAVLink bytes from component 191) collect in ``gcs_out`` for the edge
  to send; training requests collect in ``train_requests`` (the edge runs :meth:`train` where
  it likes, a worker thread live, in line in the in-memory harness, then :meth:`submit`);
* the durable history is a narrow store (:class:`Store`, :class:`FlightHistory` live): the core
  calls it with the records to keep; ``None`` keeps nothing.

The asyncio edge is :mod:`companion.app.runtime`; the in-memory edge is
:mod:`companion.sim.swarm`.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from companion.app.autopilot import AutopilotIdentity
from companion.app.completion import PeerLost, PeerWatch, delivery_outcome, leg_progress
from companion.app.core_envelope import EnvelopeMixin
from companion.app.core_recompose import RecomposeMixin
from companion.app.core_vehicle import VehicleWatchMixin
from companion.app.detection import DetectionWatch, act_on_detection, steady_cruise
from companion.app.energy_learning import EnergyLearningMixin
from companion.app.ground import leg_severities, mission_progress
from companion.app.learning import (
    HEALTHY_TTF_S,
    FlightLabel,
    cruise_window,
    forecast_latest,
    labelled,
    predict_latest,
)
from companion.app.mission import MissionLeader
from companion.app.old_history import old_history
from companion.app.persist import Persister, StateStore, note_leg_start
from companion.app.pilot import Stage
from companion.app.plan_hold import PlanHold, replan_within
from companion.app.plan_watch import PlanNotHeld
from companion.app.ports import PeerPort, Store, VehiclePort, round_config
from companion.app.protocol import (
    TAG_PLAN,
    TAG_STATUS,
    Plan,
    ProtocolError,
    Status,
    decode_plan,
    decode_status,
    encode_plan,
    encode_status,
    request_to_dict,
)
from companion.app.recompose import change_counts
from companion.app.records import Counters, RoundRecord
from companion.app.risk import risk_spread
from companion.app.vehicle import EnergyWatch, VehicleView
from companion.config import ConfigError, SwarmConfig
from companion.core.compose import Composer, make_composer
from companion.core.compose.wording import mission_clock, short_decision
from companion.core.energy import PROFILES
from companion.core.forecast import FailureForecast
from companion.core.severity import (
    consumption_pct_per_s,
    uptime_after_onset_s,
)
from companion.core.skyway import SkywayNetwork, network_or_default
from companion.features.labels import LABEL_LOWER
from companion.features.standardise import stack
from companion.features.vectors import FEATURES, FeatureVector
from companion.features.window import FeatureWindow
from companion.fl.round import (
    AppMessage,
    GlobalModelUpdated,
    LeaderChanged,
    RoundCompleted,
    RoundEvent,
    RoundFailed,
    TrainRequested,
)
from companion.link.codec import LinkEvent, MessageReceived
from companion.link.commands import CommandFailed, CommandSpec
from companion.link.health import LinkEstablished, LinkLost, LinkRecovered
from companion.link.notices import SigningProblem, VehicleSpoofed
from companion.link.setpoints import PositionTarget
from companion.mavlink import names as gcs_names
from companion.mavlink.dialect import mavlink2
from companion.mavlink.names import Event
from companion.predict.predictor import (
    History,
    Predictor,
    PredictorError,
    load_default_predictor,
)
from companion.store.history import EnergySample

__all__ = [
    "TICK_S",
    "CompanionCore",
    "Counters",
    "PeerPort",
    "RoundRecord",
    "Store",
    "VehiclePort",
    "old_history",
    "round_config",
]

log = logging.getLogger("companion")

TICK_S = 0.1
"""The decision tick the edges call :meth:`CompanionCore.tick` at (monotonic s)."""
STATUS_EVERY_S = 0.4
PLAN_EVERY_S = 0.4
GCS_EVERY_S = 1.0
ROUND_WAIT_S = 10.0
PEER_STALE_S = 4.0
LINGER_S = 2.5
TRAIN_EPOCHS = 10
NEW_HISTORY_WEIGHT = 2.0


def _mav_gcs(drone_id: int) -> Any:
    return mavlink2.MAVLink(None, srcSystem=drone_id, srcComponent=191)


class CompanionCore(VehicleWatchMixin, RecomposeMixin, EnvelopeMixin, EnergyLearningMixin):
    """Every decision of one drone's companion, sans-IO (see the module's notes).

    Parameters
    ----------
    cfg : SwarmConfig
        The swarm configuration.
    drone_id : int
        Which drone this is.
    composer : str, optional
        Overrides ``cfg.composer``.
    say : callable
        Progress lines (logged by default).
    predictor : Predictor, optional
        The model (default: the one ``cfg.predictor`` names).
    """

    def __init__(
        self,
        cfg: SwarmConfig,
        drone_id: int,
        *,
        composer: str | None = None,
        say: Callable[[str], None] | None = None,
        predictor: Predictor | None = None,
    ) -> None:
        self.cfg = cfg
        self.drone_id = drone_id
        self.me = cfg.drone(drone_id)
        self.index = cfg.index_of(drone_id)
        self.say = say or (lambda s: log.info("%s", s))
        self.profile = PROFILES[cfg.profile]
        self.net: SkywayNetwork = network_or_default(
            None if cfg.network == "default" else Path(cfg.network)
        )
        self.composer_name = composer or cfg.composer
        self.composer: Composer = make_composer(self.composer_name, self.net, self.profile)
        truth: list[tuple[float, float] | None] = []
        if cfg.predictor == "oracle":
            from sitl_mock.scenario import load_scenario

            assert cfg.scenario is not None
            sc = load_scenario(cfg.scenario)
            for d in cfg.drone_ids:
                sf = sc.drone(d).soft_failure
                truth.append(None if sf is None else (sf.at_s, sf.multiplier))
        if predictor is None:
            path = None if cfg.predictor in ("model", "oracle") else cfg.predictor
            try:
                predictor = load_default_predictor(path)
            except PredictorError as exc:
                raise ConfigError(f"swarm.predictor: {exc}") from None
        self.predictor: Predictor = predictor
        spread, spread_from = risk_spread(cfg, predictor)
        self.mission = MissionLeader(
            self.net,
            self.profile,
            self.composer,
            cfg.request,
            cfg.drone_ids,
            oracle=cfg.predictor == "oracle",
            truth_vehicle=truth,
            horizon_s=cfg.predict_horizon_s,
            risk_q=cfg.risk_q,
            spread=spread,
        )
        if spread is not None:
            self.say(f"drone {drone_id}: plans on the {cfg.risk_q:g}-quantile of {spread_from}")
        self.view = VehicleView()
        self.autopilot = AutopilotIdentity()
        """Who the autopilot is (HEARTBEAT, AUTOPILOT_VERSION): the pilot's flow follows it."""
        self.pilot = self._new_pilot()
        self.watch = EnergyWatch(self.profile, self.me.payload_kg, cfg.energy_epsilon)
        self.detect = DetectionWatch(cfg.detect)
        """Online fault detection on the live telemetry (:mod:`companion.app.detection`)."""
        self.window: FeatureWindow | None = None
        self.vectors: list[FeatureVector] = []
        self.last_prediction: tuple[float, float, float] | None = None
        """The model's raw output: (time to failure, full-battery uptime, vehicle s made at)."""
        self.forecast: FailureForecast | None = None
        """This drone's forecast from ``last_prediction``, sent in every status."""
        self.last_ood_z: float | None = None
        """RMS z-score of the last prediction's window against the model's training data."""
        self.plan: Plan = self.mission.initial_plan(0)
        self.statuses: dict[int, Status] = {}
        self.status_mono: dict[int, float] = {}
        """Per drone the monotonic time its last status arrived."""
        self.prediction_log: list[dict[str, Any]] = []
        """Per composed leg (as the leader): the drones' forecasts it had (for the report)."""
        self.legs_done = 0
        self.leg_times: list[dict[str, Any]] = []
        self.rounds: list[RoundRecord] = []
        self.counters = Counters()
        self.link: VehiclePort | None = None
        self.peer: PeerPort | None = None
        self.history: Store | None = None
        self.old: History = History.empty()
        self.gcs_out: list[bytes] = []
        """Ground-station frames (MAVLink from component 191) for the edge to send."""
        self.gcs_enabled = cfg.gcs is not None
        self.train_requests: list[TrainRequested] = []
        """Training asked for by the round, for the edge to run (:meth:`train`, :meth:`submit`)."""
        self.done_mono: float | None = None
        """When the mission was complete for this drone (monotonic s), else ``None``."""
        self.mono_s = 0.0
        """The monotonic time of the latest :meth:`tick` (or peer event)."""
        self._round_for: int | None = None
        self._round_started_mono: float | None = None
        self.round_done_for: int | None = None
        self._gcs_mav = _mav_gcs(drone_id)
        self._last_status = self._last_plan = self._last_gcs = -1e9
        self.flight_id = f"req{cfg.request.request_id}-d{drone_id}"
        self._compose_error = ""
        self._charged_for: int | None = None
        self._gcs_predicted = False  # the ground station was told of a predicted failure
        self._gcs_hard = False  # ... of a hard failure
        self._hopped_for: int | None = None
        self.peers = PeerWatch(
            cfg.drone_ids, drone_id, lost_after_s=cfg.peer_lost_s, stale_after_s=PEER_STALE_S
        )
        """Which drones are silent and which lost (:mod:`companion.app.completion`)."""
        self.starts = 1
        """How many times this companion started for this flight (restored state + 1)."""
        self.persister: Persister | None = None
        self.plan_hold = PlanHold(self.net)
        """Whether the vehicle holds its plan (:mod:`companion.app.plan_hold`)."""
        self._init_vehicle_watch()
        self._init_recompose()
        self._init_energy()
        self._init_envelope()

    def attach_state(self, store: StateStore) -> None:
        """Keep the durable part of this companion in ``store`` and restore what it holds
        (:mod:`companion.app.persist`); call once, before the first tick."""
        self.persister = Persister(store)
        line = self.persister.restore(self)
        if line is not None:
            self.say(line)

    # ================================================================== vehicle link
    def on_link(self, ev: LinkEvent | CommandFailed) -> None:
        """One event of the vehicle link (telemetry, link lost/recovered, a failed command)."""
        if isinstance(ev, MessageReceived):
            self.counters.telemetry += 1
            if ev.compid == 1:
                self._watch_message(ev)
            self._envelope_message(ev)
            used = self.view.on_message(ev.message, ev.compid, ev.at_s)
            self.autopilot.on_message(ev.message, ev.compid)
            self._take_view_changes(ev.at_s)
            if ev.compid == 1:  # all the autopilot's telemetry (the window ignores the rest)
                self._features(ev.message)
                if self.view.vehicle_s is not None:
                    steady = steady_cruise(self.pilot.stage is Stage.CRUISE, self.view, self.pilot)
                    d = self.detect.on_message(ev.message, self.view.vehicle_s, cruising=steady)
                    if d is not None:
                        act_on_detection(self, d)
            if used is None:
                return
            if used == "SYS_STATUS":
                self._energy_sample()
        elif isinstance(ev, LinkLost):
            self.counters.link_lost += 1
            self.say(
                f"drone {self.drone_id}: vehicle link lost at {self._clock(self.view.vehicle_s)}"
            )
        elif isinstance(ev, LinkRecovered):
            self.counters.link_recovered += 1
            gap = ev.gap
            self.say(f"drone {self.drone_id}: vehicle link back after {gap.duration_s:.1f} s")
            if self.history is not None:
                with contextlib.suppress(ValueError):
                    self.history.add_link_gap(gap.start_s, gap.end_s)
            self.pilot.command_failed()  # re-send the current command
            self.autopilot.link_up()
            self._envelope_link_up()
            self._telemetry_requested(ev.at_s, recovered=True)
        elif isinstance(ev, LinkEstablished):
            self.say(f"drone {self.drone_id}: vehicle link up")
            self.autopilot.link_up()
            self._envelope_link_up()
            self._telemetry_requested(ev.at_s)
        elif isinstance(ev, VehicleSpoofed | SigningProblem):
            self._link_notice(ev)
        elif isinstance(ev, CommandFailed):
            self.counters.commands_failed += 1
            log.info("drone %d: %s", self.drone_id, ev.message)
            self._send(self.autopilot.command_failed(ev.spec, ev.result))
            if not self._stream_refused(ev):
                seen = len(self.pilot.log)
                self.pilot.command_failed(ev.spec, ev.result, ev.at_s)
                for line in self.pilot.log[seen:]:  # ARM refusals, flow fallbacks
                    self.say(f"drone {self.drone_id}: {line}")

    def _features(self, msg: Any) -> None:
        if self.window is None or self.view.vehicle_s is None:
            return
        out = self.window.add(msg, self.view.vehicle_s)
        if not out:
            return
        for v in out:
            self.counters.features += 1
            self.vectors.append(v)
            if self.history is not None:
                self.history.add_features(v.t_s, v.values, names=FEATURES)
        self._predict(self.predictor)

    def _predict(self, model: Predictor) -> tuple[float, float, float] | None:
        """``model``'s prediction from the latest cruise vectors: (time to failure from the
        newest one, uptime, that vector's vehicle time); kept as ``last_prediction`` and, as
        this drone's :class:`FailureForecast`, as ``forecast``."""
        origin = self.window.origin_s if self.window is not None else None
        try:
            p = predict_latest(model, self.vectors)
        except ValueError:
            return None
        if p is None or origin is None:
            return None
        self.last_prediction = (p.ttf_s, p.uptime_s, origin + p.t_s)
        self.forecast = forecast_latest(p, self.drone_id, origin, self.profile, self.me.payload_kg)
        self.forecast = self.detected_forecast() or self.forecast  # a detection: failing now
        with contextlib.suppress(ValueError):  # distance from the training data, same window
            self.last_ood_z = model.feature_distance_z(cruise_window(self.vectors))
        return self.last_prediction

    def _energy_sample(self) -> None:
        v = self.view
        self._learn_energy()  # the power curve (companion.app.energy_learning)
        if v.vehicle_s is None or v.power_w is None:
            return
        self.counters.energy_samples += 1
        if self.history is not None and self.window is not None:
            self.history.add_energy(
                EnergySample(
                    v.vehicle_s,
                    v.battery_pct if v.battery_pct is not None else float("nan"),
                    power_w=v.power_w,
                    speed_m_s=v.groundspeed_m_s,
                    payload_kg=self.me.payload_kg,
                )
            )
        if self.pilot.stage is Stage.CRUISE and abs(v.climb_m_s) < 0.3:
            c = self.watch.sample(
                v.vehicle_s, v.power_w, v.groundspeed_m_s, self.pilot.commanded_m_s
            )
            if c is not None:
                since = self._clock_short(c.onset_vehicle_s)
                text = (
                    f"D{self.drone_id} soft failure confirmed: energy x{c.multiplier:.2f} {since}"
                )
                self.say(
                    f"drone {self.drone_id}: soft failure confirmed from energy: it consumes "
                    f"x{c.multiplier:.2f} what the energy model predicts, since "
                    f"{self._clock(c.onset_vehicle_s)}"
                )
                self._statustext(text, mavlink2.MAV_SEVERITY_WARNING)
                self._gcs_event(Event.SOFT_FAILURE_CONFIRMED)
                if self.history is not None:
                    origin = self.window.origin_s if self.window is not None else None
                    at = c.onset_vehicle_s - (origin or 0.0)
                    self.history.set_label(at, "soft_failure", c.multiplier)

    # ================================================================== peers
    def on_round(self, ev: RoundEvent, mono_s: float) -> None:
        """One event of the federated node at monotonic time ``mono_s``."""
        self.mono_s = max(self.mono_s, mono_s)
        if isinstance(ev, AppMessage):
            self._on_app(ev)
        elif isinstance(ev, TrainRequested):
            self.train_requests.append(ev)
        elif isinstance(ev, GlobalModelUpdated):
            with contextlib.suppress(ValueError):
                self.predictor.set_weights([w.astype(np.float64) for w in ev.weights])
        elif isinstance(ev, RoundCompleted):
            r = ev.result  # its predictions are not read: forecasts travel in the statuses
            now_v = self.view.vehicle_s or 0.0
            self.rounds.append(
                RoundRecord(
                    r.round_no,
                    self._node_now(),
                    True,
                    r.participants,
                    r.stragglers,
                    r.duration_s,
                )
            )
            self.round_done_for = self._round_for
            self.say(
                f"drone {self.drone_id}: federated round {r.round_no} at node "
                f"{self._node_now()} ({self._clock(now_v)}): {len(r.participants)} updates, "
                f"{len(r.stragglers)} stragglers, {r.duration_s:.2f} s wall"
            )
        elif isinstance(ev, RoundFailed):
            self.rounds.append(
                RoundRecord(
                    ev.round_no,
                    self._node_now(),
                    False,
                    ev.arrived,
                    ev.stragglers,
                    0.0,
                    ev.reason,
                )
            )
            self.round_done_for = self._round_for
            self.say(f"drone {self.drone_id}: federated round {ev.round_no} failed: {ev.reason}")
        elif isinstance(ev, LeaderChanged):
            self.counters.leader_changes += 1
            who = "me" if ev.is_self else f"drone {ev.new_leader}"
            self.say(f"drone {self.drone_id}: leader is {who} ({ev.reason})")
            self._round_for = None

    def _clock(self, vehicle_s: float | None) -> str:
        """A vehicle time on the mission clock (``T+472 s``), labelled; before the mission
        clock starts (no leg composed yet), on the vehicle clock (``vehicle clock 8.4 s``)."""
        if vehicle_s is None:
            return "T+? s"
        t0 = self.plan.t0_vehicle_s
        if t0 is None:
            return f"vehicle clock {vehicle_s:.1f} s"
        return mission_clock(vehicle_s - t0)

    def _clock_short(self, vehicle_s: float) -> str:
        """:meth:`_clock` in a STATUSTEXT's few characters: ``T+472s`` or ``boot+8s``."""
        t0 = self.plan.t0_vehicle_s
        return f"boot+{vehicle_s:.0f}s" if t0 is None else f"T+{vehicle_s - t0:.0f}s"

    def _node_now(self) -> int:
        """The node the swarm is at (or flying to)."""
        cur = self.plan.current
        return self.plan.state_node if cur is None else cur.path[-1]

    def warm_up(self) -> None:
        """One tiny training step so the first federated round is not slowed by torch's
        first-call set-up (CPU work: the edge may run it in a worker thread)."""
        model = self.predictor.clone()
        n = 4
        h = History(
            np.zeros((n, len(FEATURES))),
            np.arange(n, dtype=np.float64),
            np.zeros(n, dtype=np.int64),
            np.zeros((n, 2)),
            np.full((n, 2), LABEL_LOWER, dtype=np.int64),
        )
        with contextlib.suppress(ValueError):
            model.train(History.empty(), h, 1.0, epochs=1)

    def train(self, ev: TrainRequested) -> Callable[[], Predictor]:
        """The training ``ev`` asks for, as a call: the global model trained on the old
        history and this flight's (CPU work, no shared state touched: the edge may run it in a
        worker thread); hand its result to :meth:`submit`."""
        h = self._labelled_history() if len(self.vectors) >= 2 else None
        old = self.old
        base = self.predictor.clone()

        def run() -> Predictor:
            model = base
            with contextlib.suppress(ValueError):
                model.set_weights([w.astype(np.float64) for w in ev.weights])
            if old.n or (h is not None and h.n):  # at the source: old history only
                with contextlib.suppress(ValueError):
                    model.train(old, h, NEW_HISTORY_WEIGHT, epochs=TRAIN_EPOCHS)
            return model

        return run

    def submit(self, ev: TrainRequested, model: Predictor) -> None:
        """Predict with the trained ``model`` (the forecast goes to the leader in the next
        status) and answer the round with its weights."""
        weights = [w.astype(np.float32) for w in model.get_weights()]
        if self.peer is None:
            return
        self._predict(model)
        try:
            self.peer.submit_update(weights, max(1, len(self.vectors)), round_no=ev.round_no)
        except RuntimeError as exc:  # the round moved on meanwhile
            log.info("drone %d: update not submitted: %s", self.drone_id, exc)

    def _labelled_history(self) -> History:
        """This flight's cruise vectors labelled with what is known now (:func:`labelled`): the
        time to the confirmed failure (exact) and the uptime of a full battery with its measured
        multiplier, else a lower bound (the drone has not failed so far)."""
        t, x = stack(self.vectors)
        c = self.watch.confirmed
        lab = FlightLabel(float(t[-1]))
        if c is not None and self.window is not None and self.window.origin_s is not None:
            lab = FlightLabel(float(t[-1]), c.onset_vehicle_s - self.window.origin_s, c.multiplier)
        ids = ("new",) * t.size
        return labelled(x, t, ids, {"new": lab}, self.profile, self.me.payload_kg)

    def _on_app(self, ev: AppMessage) -> None:
        try:
            if ev.tag == TAG_STATUS:
                s = decode_status(ev.payload)
                if s.drone_id != ev.sender:
                    raise ProtocolError("status for another drone")
                self.statuses[s.drone_id] = s
                self.status_mono[s.drone_id] = self.mono_s
            elif ev.tag == TAG_PLAN:
                self._adopt_plan(decode_plan(ev.payload))
            else:
                raise ProtocolError(f"unknown tag {ev.tag}")
        except ProtocolError as exc:
            self.counters.bad_peer_messages += 1
            log.info("drone %d: dropped peer message: %s", self.drone_id, exc)

    def _adopt_plan(self, p: Plan) -> None:
        mine = self.plan
        newer = len(p.legs) > len(mine.legs) or (
            len(p.legs) == len(mine.legs) and p.done and not mine.done
        )
        same = len(p.legs) == len(mine.legs) and p.done == mine.done
        if newer or (same and (p.state_node != mine.state_node or p.lost != mine.lost)):
            self.plan = p
            self.peers.adopt(p.lost)

    # ================================================================== the tick
    def tick(self, mono_s: float) -> None:
        """Take every decision due at monotonic time ``mono_s`` (call at about 10 Hz)."""
        wall = mono_s
        self.mono_s = max(self.mono_s, mono_s)
        node = self.peer.node if self.peer is not None else None
        self._watch_vehicle(node is not None and node.is_leader)
        self._self_status()
        if node is not None and node.is_leader and self.view.vehicle_s is not None:
            self._lead(wall)
        self._clear_pad()
        if self.link is not None:
            self._send(self.autopilot.requests())
        self._envelope_tick()
        self._fly(wall)
        if wall - self._last_status >= STATUS_EVERY_S:
            self._last_status = wall
            self._broadcast(TAG_STATUS, encode_status(self.statuses[self.drone_id]))
        if node is not None and node.is_leader and wall - self._last_plan >= PLAN_EVERY_S:
            self._last_plan = wall
            if self.plan.legs or self.plan.done:
                self._broadcast(TAG_PLAN, encode_plan(self.plan))
        if wall - self._last_gcs >= GCS_EVERY_S:
            self._last_gcs = wall
            self._gcs_status()
        stop = self.vwatch.stopped
        if (self.plan.done or stop) and self.done_mono is None and not self.pilot.busy:
            self.done_mono = wall
            what = "mission complete" if stop is None else "mission stopped"
            if stop is None and self.plan.lost:
                what = f"mission complete, delivery partial (lost: {list(self.plan.lost)})"
            self.say(f"drone {self.drone_id}: {what} ({self._clock(self.view.vehicle_s)})")
        if self.persister is not None:
            self.persister.maybe_save(self, wall)

    def _self_status(self) -> None:
        v = self.view
        ready = False
        if v.has_position and v.on_ground and not self.pilot.busy:
            at_dest = self.plan.current is not None and (
                self.plan.current.path[-1] == self.cfg.request.destination_node
            )
            full = v.battery_pct is not None and v.battery_pct >= 99.0 and not v.charging
            if full:
                self._charged_for = self.legs_done  # latched: a pad hop does not undo it
            ready = at_dest or self._charged_for == self.legs_done
        blocked = self._vehicle_ready_blocks()
        ready = ready and not blocked and self.vwatch.stopped is None and self.envelope_ready
        c = self.watch.confirmed
        self.statuses[self.drone_id] = Status(
            self.drone_id,
            self.legs_done,
            self.pilot.stage.value,
            v.battery_pct if v.battery_pct is not None else -1.0,
            ready,
            v.vehicle_s if v.vehicle_s is not None else -1.0,
            None if c is None else (c.onset_vehicle_s, c.multiplier),
            self.forecast,
            v.emergency,
            self.link is not None and self.link.endpoint.health.up,
            self.pilot.landed_vehicle_s,
            v.charging,
            self.vwatch.last.reason if blocked else self.envelope_wait,
            self.vwatch.stopped or "",
            None if self.pilot.busy else self._at_node(),
            self._change_count(),
            self.vlimits.envelope,
            flown_m_s=self.plan_hold.flown_m_s,
            energy_fit=self.energy_status(),
        )
        self.status_mono[self.drone_id] = self.mono_s

    def _clear_pad(self) -> None:
        """Charged and another drone at this node waits for a pad: hop off ours (once)."""
        k = self.legs_done
        if (
            self._charged_for != k
            or self._hopped_for == k
            or self.pilot.busy
            or self.pilot.leg is None
            or not self.view.on_ground
            or self.plan.done
        ):
            return
        live = set(self._live())
        waiting = [
            s.drone_id
            for s in self.statuses.values()
            if s.drone_id != self.drone_id
            and s.drone_id in live
            and s.legs_done == k
            and s.phase in ("landed", "idle")
            and not s.ready
            and not s.charging
            and 0.0 <= s.battery_pct < 99.0
        ]
        if waiting:
            self._hopped_for = k
            self.pilot.start_hop()
            self.say(
                f"drone {self.drone_id}: charged at {self._clock(self.view.vehicle_s)}; clearing"
                f" the pad for drone {waiting[0]}"
            )

    def _live(self) -> list[int]:
        now = self.mono_s
        return [d for d in self.cfg.drone_ids if now - self.status_mono.get(d, -1e9) < PEER_STALE_S]

    def _lead(self, wall: float) -> None:
        plan = self.plan
        if plan.done:
            return
        at_dest = plan.current is not None and (
            plan.current.path[-1] == self.cfg.request.destination_node
        )
        k = len(plan.legs)
        self._watch_peers(at_dest)
        plan = self.plan
        v_now = self.view.vehicle_s
        self._plan_within()  # the swarm's envelope bounds a re-composition too
        if v_now is not None and self._lead_after_change(v_now):
            return  # a vehicle change: re-composed from the drones' actual state, or waited for
        plan = self.plan
        fresh = self._live()
        progress = leg_progress(
            plan, self.statuses, fresh, plan.lost, self.cfg.drone_ids, at_destination=at_dest
        )
        if not progress.landed:  # every drone not lost must have landed: silent ones are waited for
            return
        # federated round at this node while the swarm charges (not at the destination)
        at_dest = plan.current is not None and (
            plan.current.path[-1] == self.cfg.request.destination_node
        )
        if self.round_done_for != k and not at_dest:
            assert self.peer is not None
            if self._round_for != k:
                try:
                    self.peer.start_round()
                    self._round_for = k
                    self._round_started_mono = wall
                except RuntimeError as exc:
                    log.info("drone %d: round not started: %s", self.drone_id, exc)
                    return
            started = self._round_started_mono or wall
            if wall - started < ROUND_WAIT_S:
                return
            self.round_done_for = k  # give up waiting; keep the last global model
        if not progress.ready:
            return
        v_now = self.view.vehicle_s
        assert v_now is not None
        return self._compose_next(plan, v_now)

    def _compose_next(self, plan: Plan, v_now: float) -> None:
        """The leader composes the next leg from the plan's state (or marks the mission done)."""
        self._plan_within()
        line = replan_within(
            self.mission,
            self.statuses,
            self.composer_name,
            self.net,
            self.mission.profile,
            planned_within=self.planned_envelope,
        )
        if line is not None:
            self.say(f"drone {self.drone_id} (leader): {line}")
        try:
            nxt = self.mission.next_plan(plan, self.drone_id, self.statuses, v_now)
        except ValueError as exc:
            if str(exc) != self._compose_error:
                self._compose_error = str(exc)
                self.say(f"drone {self.drone_id}: composition failed: {exc}")
                self._statustext(f"D{self.drone_id} no plan: {exc}"[:50])
                self._gcs_event(Event.NO_PLAN)
            return
        self._compose_error = ""
        nxt = replace(nxt, extra={**nxt.extra, "changes": change_counts(self.statuses)})
        if len(nxt.legs) > len(plan.legs):
            self.prediction_log.append(
                {
                    "leg": len(plan.legs),
                    "node": nxt.legs[-1].path[0],
                    "vehicle_s": v_now,
                    "model": self._forecasts_seen(),
                    "expected_battery_pct": list(self.mission.expected_battery_pct),
                    "energy_fit": self.planned_fit_dict(),
                }
            )
        first = plan.t0_vehicle_s is None and nxt.t0_vehicle_s is not None
        self.plan = nxt
        self._last_plan = -1e9
        if first and nxt.t0_vehicle_s is not None:
            w = self.cfg.request.window
            self.say(
                f"drone {self.drone_id} (leader): mission clock starts: T+0 s = vehicle clock "
                f"{nxt.t0_vehicle_s:.1f} s (time since boot); the delivery window is "
                f"T+{w.start_s:.0f}-{w.end_s:.0f} s"
            )
        if nxt.done:
            self._announce_done(nxt, v_now)
            return
        leg = nxt.legs[-1]
        route = "-".join(map(str, leg.path))
        self.say(
            f"drone {self.drone_id} (leader): leg {leg.index + 1} {route}, composed at "
            f"{self._clock(v_now)}: {leg.reason}"
        )
        for note in leg.corrections:
            self.say(f"drone {self.drone_id} (leader): correction: {note}")
        self._statustext(short_decision(self.drone_id, leg.index + 1, leg.path, leg.reason))

    def _watch_peers(self, at_dest: bool) -> None:
        """The leader: declare silent drones lost (or found again) and keep it in the plan."""
        k = len(self.plan.legs)
        settled = [
            d for d, st in self.statuses.items() if at_dest and st.legs_done >= k
        ]  # landed at the destination: delivered, never lost
        for ev in self.peers.update(self.status_mono, self.mono_s, settled=settled):
            d = ev.drone_id
            at = self._clock(self.view.vehicle_s)
            if isinstance(ev, PeerLost):
                self.say(
                    f"drone {self.drone_id} (leader): drone {d} lost: its companion silent for "
                    f"{ev.silent_s:.0f} s (swarm.peer_lost_s {self.cfg.peer_lost_s:g} s) at {at};"
                    f" the swarm goes on without it, its packages undelivered"
                )
                self._statustext(f"D{self.drone_id}: drone {d} lost ({ev.silent_s:.0f}s silent)",
                                 mavlink2.MAV_SEVERITY_WARNING)  # fmt: skip
                self._gcs_int(gcs_names.KEY_LOST, d)
                self._gcs_event(Event.DRONE_LOST)
            else:
                self.say(
                    f"drone {self.drone_id} (leader): drone {d} rejoined after {ev.silent_s:.0f}"
                    f" s of silence at {at}; waited for again"
                )
                self._statustext(f"D{self.drone_id}: drone {d} rejoined")
                self._gcs_int(gcs_names.KEY_REJOINED, d)
                self._gcs_event(Event.DRONE_REJOINED)
        lost = tuple(sorted(self.peers.lost))
        if lost != self.plan.lost:
            self.plan = replace(self.plan, lost=lost)
            self._last_plan = -1e9

    def _announce_done(self, plan: Plan, v_now: float) -> None:
        """The leader: the mission is over: complete, or partial with drones lost."""
        downs = [
            s.landed_at_s
            for d, s in self.statuses.items()
            if s.landed_at_s is not None and d not in plan.lost
        ]
        at = self._clock_short(max(downs) if downs else v_now)
        last = f" (the last drone down at {self._clock(max(downs))})" if downs else ""
        if not plan.lost:
            self._statustext(f"D{self.drone_id} delivery complete at node {plan.state_node} {at}")
            self._gcs_event(Event.DELIVERY_COMPLETE)
            self.say(f"drone {self.drone_id} (leader): swarm landed at the destination{last}")
            return
        names = ", ".join(map(str, plan.lost))
        kg = sum(self.cfg.drone(d).payload_kg for d in plan.lost)
        self._statustext(f"D{self.drone_id} delivery partial: lost {names} {at}"[:50],
                         mavlink2.MAV_SEVERITY_WARNING)  # fmt: skip
        self._gcs_event(Event.DELIVERY_PARTIAL)
        self.say(
            f"drone {self.drone_id} (leader): delivery partial: the drones not lost landed at "
            f"the destination{last}; lost: drone(s) {names}, {kg:g} kg undelivered"
        )

    def _fly(self, wall: float) -> None:
        v = self.view
        if v.vehicle_s is None or not v.has_position:
            return
        leg = self.plan.current
        if leg is not None and self.legs_done < leg.index:
            # restarted mid-mission: the earlier legs were flown before the restart; or the
            # leader re-composed after a vehicle change interrupted a leg
            why = "re-composed" if self._abandoned is not None else "resuming at"
            self.say(f"drone {self.drone_id}: {why} leg {leg.index + 1} of the plan")
            self.legs_done = leg.index
            if self._abandoned is not None or self._resume_wait_s is not None:
                self._resume_wait_s = None  # the interrupted leg is superseded
                self.vwatch.resume_needed = False
            self._abandoned = None
        if (
            leg is not None
            and leg.index == self.legs_done
            and not self.pilot.busy
            and (self.pilot.leg is None or self.pilot.leg.index != leg.index)
            and not self.vwatch.holding
            and self.vwatch.stopped is None
            and not self._hold_interrupted(leg)
        ):
            if self._resume_wait_s is not None:  # the leg a vehicle change interrupted
                leg = replace(leg, wait_before_s=self._resume_wait_s)
                self._resume_wait_s = None
                self.vwatch.resume_needed = False
                self.say(f"drone {self.drone_id}: resuming leg {leg.index + 1} after the change")
            leg = self._takeoff_hold(leg, v.vehicle_s)  # to the destination: the plan's time
            if self.window is None:
                # origin: mission time 0 (in the plan), so a restarted companion keeps the
                # same time base in the history
                t0 = self.plan.t0_vehicle_s
                self.window = FeatureWindow(origin_s=t0 if t0 is not None else v.vehicle_s)
            self.pilot.start_leg(leg, v.vehicle_s, v)
            note_leg_start(self.leg_times, leg.index, v.vehicle_s)
            self._gcs_event(Event.LEG_STARTED)
            if self.history is not None:
                self.history.begin_segment(
                    leg.index, str(leg.path[0]), str(leg.path[-1]), v.vehicle_s
                )
            self.say(
                f"drone {self.drone_id}: flying leg {leg.index + 1} "
                f"{'-'.join(map(str, leg.path))} from {self._clock(v.vehicle_s)}"
            )
        if (
            self.pilot.leg is not None
            and self.pilot.stage is Stage.LANDED
            and self.legs_done == self.pilot.leg.index
        ):
            self.legs_done = self.pilot.leg.index + 1
            lv = self.pilot.landed_vehicle_s
            if self.leg_times:
                self.leg_times[-1]["landed_vehicle_s"] = lv
                self.leg_times[-1]["battery_pct"] = v.battery_pct
            if self.history is not None and lv is not None:
                self.history.end_segment(self.pilot.leg.index, lv)
            self._gcs_event(Event.LEG_DONE)
            self.say(
                f"drone {self.drone_id}: landed at node {self.pilot.leg.path[-1]} at "
                f"{self._clock(lv if lv is not None else v.vehicle_s)} "
                f"(battery {v.battery_pct:.0f} %)"
            )
        self._send(self.pilot.step(v, v.vehicle_s, wall))
        held = self.plan_hold.update(self.pilot, v)
        if held is not None:
            self._plan_not_held(held)

    def _plan_not_held(self, ev: PlanNotHeld) -> None:
        """The vehicle does not hold its plan: log, STATUSTEXT, ground event, leg record (the
        speed flown goes to the leader in the status)."""
        self.say(f"drone {self.drone_id}: {ev.line()} at {self._clock(ev.at_vehicle_s)}")
        self._statustext(ev.short(self.drone_id), mavlink2.MAV_SEVERITY_WARNING)
        self._gcs_event(Event.PLAN_NOT_HELD)
        if self.leg_times:
            self.leg_times[-1].setdefault("plan_not_held", []).append(asdict(ev))

    def _send(self, actions: Sequence[CommandSpec | PositionTarget]) -> None:
        """Send the pilot's (or the identity's) commands and setpoint messages."""
        if not actions:
            return
        assert self.link is not None
        for act in actions:
            if isinstance(act, PositionTarget):
                self.link.send_position_target(act)
            else:
                self.counters.commands_sent += 1
                self.link.send_command(act, supersede=True)

    # ================================================================== outputs
    def _broadcast(self, tag: int, payload: bytes) -> None:
        if self.peer is not None:
            self.peer.broadcast_app(payload, tag)

    def _send_gcs(self, msg: Any) -> None:
        if self.gcs_enabled:
            self.gcs_out.append(bytes(msg.pack(self._gcs_mav)))

    def _statustext(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        raw = text.encode()[:50]
        if self.link is not None:
            self.link.send_statustext(text[:50], severity)
        self._send_gcs(mavlink2.MAVLink_statustext_message(severity, raw))

    def _forecasts_seen(self) -> dict[str, list[float]]:
        """Per drone the forecast its status carries, ``[ttf_s, multiplier, made_at_vehicle_s]``
        (for the report; a forecast beyond the horizon, "no failure predicted", has the time to
        failure :data:`HEALTHY_TTF_S`)."""
        out: dict[str, list[float]] = {}
        for d, st in sorted(self.statuses.items()):
            f = st.forecast
            if f is None:
                continue
            ttf = f.ttf_s if f.gated(self.cfg.predict_horizon_s) is not None else HEALTHY_TTF_S
            out[str(d)] = [ttf, f.multiplier, f.made_at_vehicle_s]
        return out

    def severities(self) -> tuple[float, float]:
        """This drone's DLS and the swarm's SLS on the current leg at base speed, from the
        battery and forecasts the leg was composed with (0 if none)."""
        return leg_severities(self.plan, self.cfg, self.profile, self.drone_id)

    def acted_forecast(self) -> tuple[FailureForecast, float] | None:
        """This drone's forecast as the swarm acts upon it now, aged to now, with the uptime
        after its onset shown to the ground station: confirmed from energy (failing now, at the
        commanded speed on the battery left), else the forecast the current leg was composed
        with (aged from the leg's take-off; uptime from the battery it was composed with)."""
        now = self.view.vehicle_s or 0.0
        c = self.watch.confirmed
        det = self.detected_forecast() if c is None else None
        if c is not None or det is not None:
            k = c.multiplier if c is not None else det.multiplier if det is not None else 1.0
            v = self.pilot.commanded_m_s or self.profile.base_speed_m_s
            rate = consumption_pct_per_s(self.profile, v, self.me.payload_kg) * k
            left = self.view.battery_pct if self.view.battery_pct is not None else 100.0
            return FailureForecast(self.drone_id, 0.0, k, now), max(0.0, left) / rate
        leg = self.plan.current
        if leg is not None and self.index < len(leg.forecasts):
            p = leg.forecasts[self.index]
            start = self.pilot.leg_start_vehicle_s
            if p is not None and start is not None:
                battery = self.plan.state_battery_pct[self.index]
                up = uptime_after_onset_s(self.profile, self.me.payload_kg, battery, p[0], p[1])
                return FailureForecast(self.drone_id, p[0], p[1], start).aged(now), up
        return None

    def detected_forecast(self) -> FailureForecast | None:
        """ "Failing now" from the online detection (``None`` without one)."""
        return self.detect.forecast(self.drone_id, self.forecast, 1.0 + self.cfg.energy_epsilon)

    def _gcs_int(self, name: str, value: int) -> None:
        """A NAMED_VALUE_INT for the ground station."""
        boot = int((self.view.vehicle_s or 0.0) * 1000) & 0xFFFFFFFF
        self._send_gcs(mavlink2.MAVLink_named_value_int_message(boot, name.encode(), value))

    def _gcs_event(self, event: Event) -> None:
        """Tell the ground station ``event`` (NAMED_VALUE_INT ``EVENT``; programs read this,
        people read the STATUSTEXT sent beside it)."""
        boot = int((self.view.vehicle_s or 0.0) * 1000) & 0xFFFFFFFF
        self._send_gcs(
            mavlink2.MAVLink_named_value_int_message(
                boot, gcs_names.KEY_EVENT.encode(), int(event.value)
            )
        )

    def _mission_progress(self) -> dict[str, float]:
        return mission_progress(self.cfg.request, self.plan, self.view, self.pilot, self.net)

    def _gcs_events_from_state(self, acted: tuple[FailureForecast, float] | None) -> None:
        """Prediction and hard-failure events, sent when the state changes."""
        predicted = acted is not None and self.watch.confirmed is None
        if predicted and not self._gcs_predicted:
            self._gcs_event(Event.SOFT_FAILURE_PREDICTED)
        elif self._gcs_predicted and not predicted and self.watch.confirmed is None:
            self._gcs_event(Event.PREDICTION_WITHDRAWN)
        self._gcs_predicted = predicted
        hard = bool(self.view.emergency)
        if hard and not self._gcs_hard:
            self._gcs_event(Event.HARD_FAILURE)
        self._gcs_hard = hard

    def _gcs_status(self) -> None:
        boot = int((self.view.vehicle_s or 0.0) * 1000) & 0xFFFFFFFF
        values: dict[str, float] = {}
        acted = self.acted_forecast()
        if acted is not None:  # what the swarm acts upon (a confirmed or accepted forecast)
            values["TTF"], values["UPTIME"] = acted[0].ttf_s, acted[1]
        if self.last_prediction is not None:  # the federated model's raw output
            values["MTTF"] = self.last_prediction[0]
            values["MUPTIME"] = self.last_prediction[1]
        dls_v, sls_v = self.severities()
        values["DLS"] = dls_v
        values["SLS"] = sls_v
        values["SPEED_CMD"] = self.pilot.commanded_m_s or 0.0
        if self.last_ood_z is not None:  # inf (nothing the model knows measured) -> 999
            values[gcs_names.KEY_OOD] = min(self.last_ood_z, 999.0)
        values.update(self._mission_progress())
        own, live = self.energy_fit_planned_own, self.energy_fit  # companion.app.energy_learning
        if own.known:  # the learned power factor planned with, and the one learned so far
            values["PWR_K"] = own.hover_scale
        if live.known:
            values["PWR_K_NOW"] = live.hover_scale
        self._gcs_events_from_state(acted)
        self._send_gcs(
            mavlink2.MAVLink_heartbeat_message(
                mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3
            )
        )
        for name, value in values.items():
            if not math.isfinite(value):
                continue
            if self.link is not None:
                self.link.send_named_value_float(name, value)
            self._send_gcs(
                mavlink2.MAVLink_named_value_float_message(boot, name.encode(), float(value))
            )

    def report(self) -> dict[str, Any]:
        """This companion's part of the delivery report."""
        lat = sorted(self.counters.feature_latency_s)
        c = self.watch.confirmed
        node = self.peer.node if self.peer is not None else None
        link_stats: dict[str, Any] = {}
        if self.link is not None:
            link_stats = {
                "frames_in": self.link.endpoint.stats.frames_in,
                "bad_frames": self.link.endpoint.stats.bad_frames,
                "spoofed": self.link.endpoint.stats.spoofed,
                "bad_signature": self.link.endpoint.stats.bad_signature,
            }
        wire: dict[str, Any] = {}
        if node is not None:
            ws = node.wire.stats
            wire = {
                "datagrams_in": ws.datagrams_in,
                "rejected": ws.rejected,
                "forged": ws.forged,
                "replayed": ws.replayed,
                "stale_epoch": ws.stale_epoch,
                "epoch_bumps": ws.epoch_bumps,
            }
        return {
            "drone_id": self.drone_id,
            "composer": self.composer_name,
            "risk_q": self.cfg.risk_q,
            "predictor": self.cfg.predictor,
            "request": request_to_dict(self.cfg.request),
            "plan": json.loads(encode_plan(self.plan)),
            "is_leader": bool(node is not None and node.is_leader),
            "legs": self.leg_times,
            "legs_done": self.legs_done,
            "confirmed_failure": None if c is None else asdict(c),
            "detection": self.detect.report(),
            "last_prediction": self.last_prediction,
            "model_predictions_used": self.prediction_log,
            "rounds": [asdict(r) for r in self.rounds],
            "counters": {
                k: v for k, v in asdict(self.counters).items() if k != "feature_latency_s"
            },
            "feature_latency_ms": {
                "n": len(lat),
                "p50": 1e3 * lat[len(lat) // 2] if lat else None,
                "p99": 1e3 * lat[min(len(lat) - 1, int(len(lat) * 0.99))] if lat else None,
            },
            "link": link_stats,
            "wire": wire,
            "energy_ratio_last": self.watch.last_ratio,
            "readiness": self.vwatch.report(),
            "abort": self.plan.extra.get("abort"),
            "delivery": delivery_outcome(self.plan),
            "lost": list(self.plan.lost),
            "peers": self.peers.log,
            "starts": self.starts,
            "state_saves": None if self.persister is None else self.persister.saves,
            **self.envelope_report(),
            **self.energy_report(),
            "plan_watch": {**self.plan_hold.report(), "speed_cap_m_s": self.mission.speed_cap_m_s},
        }

    def finished(self, mono_s: float) -> bool:
        """Mission complete for this drone and the last statuses had time to go out."""
        return self.done_mono is not None and mono_s - self.done_mono > LINGER_S
