"""A commented swarm configuration and mock scenario to start from (``companion init-config``).

:func:`render_swarm_config` writes every key :mod:`companion.config` knows, each with a comment,
for N drones on loopback with the usual ports (vehicle *i* → companion on UDP 14540+*i*−1,
federated peers on 15540+*i*−1, ground station on 14550). The result is accepted by
``companion check``; ``companion/data/examples/swarm.toml`` is its 5-drone rendering.
:func:`render_scenario` writes the matching ``sitl-mock`` scenario (same drones and payloads, one
soft failure); ``companion/data/examples/scenario.toml`` is its 5-drone rendering.

Examples
--------
>>> from companion.config import loads_config
>>> cfg = loads_config(render_swarm_config(3, "00" * 16), "x.toml")
>>> cfg.drone_ids, cfg.drone(3).vehicle, cfg.drone(3).peer
((1, 2, 3), 'udpin:127.0.0.1:14542', ('127.0.0.1', 15542))
"""

from __future__ import annotations

import secrets
from importlib import resources
from pathlib import Path

__all__ = [
    "EXAMPLE_KEY_HEX",
    "MAX_DRONES",
    "example_path",
    "new_key_hex",
    "render_scenario",
    "render_swarm_config",
]

MAX_DRONES = 255
EXAMPLE_KEY_HEX = "0123456789abcdef0123456789abcdef"
"""The placeholder key of the shipped example (``init-config`` draws a fresh one)."""

VEHICLE_BASE_PORT = 14540
PEER_BASE_PORT = 15540

_HEADER = """\
# Swarm configuration for `companion run --config THIS_FILE --drone ID` (one companion per
# drone, all reading the same file). Check it with `companion check --config THIS_FILE`.
# Written by `companion init-config`; every key is described in docs/companion.md.
# Relative paths are relative to this file.

[swarm]
id = 1                         # swarm id (0..4294967295), in every federated datagram
key = "{key}"   # shared secret of the federated rounds (HMAC-SHA256), hex, >= 16 bytes;
                               # keep it private: anyone with it can join the rounds
network = "default"            # skyway network: "default" (the shipped 208-node Manhattan
                               # network) or a network JSON (python -m tools.skyway build)
profile = "paper"              # energy profile: "paper" or "phantom3"
composer = "lookahead1"        # baseline, greedy, heuristic, lookaheadK, exhaustive, optimal
{predictor_line}# "model" (the shipped ALFA-trained predictor, for real
                               # vehicles), "mock" (the shipped model trained on sitl-mock
                               # flights), a .npz predictor file, or "oracle" (reads the
                               # failures from `scenario`: tests only)
predict_horizon_s = 150        # act on a model prediction only if its time to failure is
                               # <= this many seconds (0 = never act on the model)
risk_q = "off"                 # "off": plan on the point forecasts; 0 < Q < 1: plan on the
                               # Q-quantile of the calibrated intervals (docs/calibration.md)
# scenario = "scenario.toml"   # a sitl-mock scenario; required with predictor = "oracle"
gcs = "udpout:127.0.0.1:14550" # ground station to send status to (udpout:HOST:PORT or "none")
# sign_key = "..."             # MAVLink 2 signing key of the vehicle links, 64 hex digits
cruise_alt_m = 30              # cruise altitude above the pads, m (2..500)
energy_epsilon = 0.2           # a failure is confirmed when consumption >= (1 + this) x model
history_dir = "history"        # where each drone keeps its SQLite flight history
telemetry_hz = 2               # telemetry rate asked of the vehicle, Hz (0.1..50)
ready_timeout_s = 120          # longest wait for the vehicle to be ready to depart (GPS, EKF,
                               # sensors), s from its first heartbeat (1..3600); then the
                               # mission stops with the drone's reason
peer_lost_s = 180              # a drone whose companion is silent this long (s, 10..86400)
                               # is lost: the others go on, the delivery is partial; before
                               # that the swarm waits for it
envelope = "vehicle"           # plan within each vehicle's own limits, read from its autopilot
                               # (WPNAV_SPEED..., MPC_XY_VEL_MAX...); "config": the profile alone
vehicle_limits = "read"        # "set": raise the vehicle's speed limit to the profile's top
                               # speed (within the parameter's documented maximum) first

# The delivery: from node `source` to node `destination` of the network, delivered inside
# [window_start_s, window_end_s] seconds after take-off. Each drone carries one package.
[request]
id = 1
source = 0
destination = 85
window_start_s = 420
window_end_s = 720
"""

_DRONE = """
[[drone]]
{id_line:<31}# MAVLink system id of the vehicle (1..255), unique
payload_kg = 0.5               # the package this drone carries, kg
vehicle = "udpin:127.0.0.1:{vport}"  # how to reach the autopilot: udpin:H:P, udpout:H:P, tcp:H:P
peer = "127.0.0.1:{pport}"           # this companion's federated UDP address (HOST:PORT)
"""


_SCENARIO_HEADER = """\
# A sitl-mock scenario to start from: `sitl-mock --swarm {n} --scenario THIS_FILE`. It matches the
# swarm configuration written with it (`companion init-config`): {n} drone(s) at node 0 of the
# default skyway network with 0.5 kg each; drone {failing} develops a soft failure. Every key is
# optional except each drone's `id`; docs/sitl_mock.md lists them all. Times are simulated
# seconds from the mock's start.
format = "sitl-mock-scenario/1"

[swarm]
seed = 1                  # noise seed: same seed, same flight
profile = "paper"         # energy profile: "paper" or "phantom3" (match swarm.profile)
start_node = 0            # node where every drone starts unless it says otherwise
wind_north_m_s = 0.0      # steady wind, m/s
wind_east_m_s = 0.0
"""

_SCENARIO_DRONE = """
[[drone]]
{id_line:<26}# system id; one table per vehicle of `--swarm N`
payload_kg = 0.5          # must match the drone's payload_kg in the swarm configuration
"""

_SCENARIO_FAILURE = """\
[drone.soft_failure]      # from at_s on the drone consumes `multiplier` x the model's energy
at_s = 260.0
multiplier = 1.8          # 1..20
precursor_s = 240.0       # the wear precursor shows in the IMU this long before (0 = none)
imu_noise_scale = 3.0     # the ALFA-like telemetry signature after the onset
airspeed_error_m_s = 1.5
xtrack_error_m = 4.0
"""

_SCENARIO_MORE = """\
# battery_pct = 95.0      # state of charge at the start, % (100)
# [[drone.link_loss]]     # nothing in or out of this vehicle between start_s and end_s
# start_s = 120.0
# end_s = 140.0
"""


def render_scenario(drones: int) -> str:
    """The commented ``sitl-mock`` scenario for ``drones`` drones (ids 1..N, 0.5 kg each).

    Drone 3 (or the last one, with fewer drones) has a soft failure; the first drone shows the
    other keys, commented out.

    Raises
    ------
    ValueError
        If ``drones`` is not in 1..255.
    """
    if not 1 <= drones <= MAX_DRONES:
        raise ValueError(f"--drones must be 1..{MAX_DRONES}, got {drones}")
    failing = min(3, drones)
    parts = [_SCENARIO_HEADER.format(n=drones, failing=failing)]
    for i in range(1, drones + 1):
        parts.append(_SCENARIO_DRONE.format(id_line=f"id = {i}"))
        if i == 1:
            parts.append(_SCENARIO_MORE)
        if i == failing:
            parts.append(_SCENARIO_FAILURE)
    return "".join(parts)


def new_key_hex() -> str:
    """A fresh random swarm key (16 bytes, 32 hex digits)."""
    return secrets.token_hex(16)


def render_swarm_config(drones: int, key_hex: str, predictor: str = "model") -> str:
    """The commented configuration text for ``drones`` drones (ids 1..N) with this swarm key
    (``predictor``: ``model`` for real vehicles, ``mock`` to fly ``sitl-mock``).

    Raises
    ------
    ValueError
        If ``drones`` is not in 1..255.
    """
    if not 1 <= drones <= MAX_DRONES:
        raise ValueError(f"--drones must be 1..{MAX_DRONES}, got {drones}")
    parts = [_HEADER.format(key=key_hex, predictor_line=f'predictor = "{predictor}"'.ljust(31))]
    for i in range(1, drones + 1):
        parts.append(
            _DRONE.format(
                id_line=f"id = {i}", vport=VEHICLE_BASE_PORT + i - 1, pport=PEER_BASE_PORT + i - 1
            )
        )
    return "".join(parts)


def example_path(name: str) -> Path:
    """Path of a shipped example (``swarm.toml``, ``scenario.toml``) in ``companion/data``."""
    return Path(str(resources.files("companion.data").joinpath("examples", name)))
