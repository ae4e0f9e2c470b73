"""The swarm configuration for N companions flying N real SITL instances (pure: text out).

Starts from the demo's swarm file (``companion/configs/demo_swarm.toml``: swarm key, network,
profile, composer, cruise altitude, payloads) and keeps only what a real vehicle needs: no
scenario (that is the mock's), the shipped ``model`` predictor instead of the mock-domain one,
no ground station, the history inside the run directory, one ``tcp:`` vehicle per instance
and a one-leg request. The result is checked by :func:`companion.config.loads_config` before
it is returned, so a harness never starts processes with a file the companions would refuse.

Examples
--------
>>> from pathlib import Path
>>> from tools.sitl.layout import Home, plan_instances
>>> inst = plan_instances(2, Home(40.746922, -73.97122), Path("/tmp/r"))
>>> text = swarm_config_toml(DEMO_SWARM.read_text(), inst, [31001, 31002], Path("/tmp/r/h"),
...                          LegRequest(0, 18, 0.0, 900.0))
>>> from companion.config import loads_config
>>> cfg = loads_config(text, "sitl.toml")
>>> [d.vehicle for d in cfg.drones], cfg.scenario, cfg.gcs
(['tcp:127.0.0.1:5760', 'tcp:127.0.0.1:5770'], None, None)
>>> cfg.request.destination_node, cfg.request.window.end_s
(18, 900.0)
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tools.sitl.layout import Instance

__all__ = ["DEMO_SWARM", "KEPT_SWARM_KEYS", "LegRequest", "dumps_toml", "swarm_config_toml"]

DEMO_SWARM = Path(__file__).resolve().parents[2] / "companion" / "configs" / "demo_swarm.toml"
"""The template: the live demo's swarm file."""

KEPT_SWARM_KEYS = (
    "id",
    "key",
    "network",
    "profile",
    "composer",
    "predict_horizon_s",
    "cruise_alt_m",
    "energy_epsilon",
    "telemetry_hz",
)
"""``[swarm]`` keys taken over from the template; ``scenario`` and the mock-domain predictor are
dropped, ``gcs`` becomes ``none`` and ``history_dir`` the run's own directory."""


@dataclass(frozen=True)
class LegRequest:
    """The one-leg delivery request: source and destination node, window in mission seconds."""

    source: int
    destination: int
    window_start_s: float
    window_end_s: float
    request_id: int = 1
    """The request's id (the companions' flight id is ``req<ID>-d<drone>``: a new id is a new
    flight in the history, the earlier ones its old history)."""


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML value must be finite, got {v!r}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string (JSON escapes are valid TOML escapes)
    raise TypeError(f"unsupported TOML value {v!r}")


def dumps_toml(tables: dict[str, dict[str, Any]], arrays: dict[str, list[dict[str, Any]]]) -> str:
    """Flat TOML: ``[name]`` tables of scalars, then ``[[name]]`` arrays of tables.

    >>> print(dumps_toml({"a": {"x": 1, "s": "q\\""}}, {"d": [{"id": 2}]}), end="")
    [a]
    x = 1
    s = "q\\""
    <BLANKLINE>
    [[d]]
    id = 2
    """
    out: list[str] = []
    for name, t in tables.items():
        out.append(f"[{name}]")
        out += [f"{k} = {_value(v)}" for k, v in t.items()]
        out.append("")
    for name, items in arrays.items():
        for t in items:
            out.append(f"[[{name}]]")
            out += [f"{k} = {_value(v)}" for k, v in t.items()]
            out.append("")
    return "\n".join(out).rstrip("\n") + "\n"


def swarm_config_toml(
    template_text: str,
    instances: Sequence[Instance],
    peer_ports: Sequence[int],
    history_dir: Path,
    request: LegRequest,
    vehicles: Sequence[str] | None = None,
) -> str:
    """The swarm TOML for one companion per instance.

    Parameters
    ----------
    template_text
        A swarm file to start from (normally :data:`DEMO_SWARM`'s text).
    instances
        The SITL instances; drone ``inst.drone`` flies ``inst`` over ``tcp:127.0.0.1:5760+10I``.
    peer_ports
        One free loopback UDP port per drone for the federated peers.
    history_dir
        The companions' history directory (absolute: inside the run directory).
    request
        The one-leg request.
    vehicles
        Connection strings replacing the instances' own (``--tap`` puts a relay in between).

    Raises
    ------
    ValueError
        Mismatched lengths, or a result :func:`companion.config.loads_config` refuses.
    """
    from companion.config import ConfigError, loads_config

    if len(peer_ports) != len(instances):
        raise ValueError(f"{len(instances)} instances but {len(peer_ports)} peer ports")
    links = list(vehicles) if vehicles is not None else [inst.vehicle for inst in instances]
    if len(links) != len(instances):
        raise ValueError(f"{len(instances)} instances but {len(links)} vehicle links")
    data = tomllib.loads(template_text)
    sw = data.get("swarm", {})
    swarm = {k: sw[k] for k in KEPT_SWARM_KEYS if k in sw}
    swarm["predictor"] = "model"
    swarm["gcs"] = "none"
    swarm["history_dir"] = str(history_dir)
    payloads = [float(d.get("payload_kg", 0.5)) for d in data.get("drone", [])] or [0.5]
    drones = [
        {
            "id": inst.drone,
            "payload_kg": payloads[i % len(payloads)],
            "vehicle": links[i],
            "peer": f"127.0.0.1:{port}",
        }
        for i, (inst, port) in enumerate(zip(instances, peer_ports, strict=True))
    ]
    req = {
        "id": request.request_id,
        "source": request.source,
        "destination": request.destination,
        "window_start_s": float(request.window_start_s),
        "window_end_s": float(request.window_end_s),
    }
    text = dumps_toml({"swarm": swarm, "request": req}, {"drone": drones})
    try:
        loads_config(text, "sitl swarm", history_dir.parent)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    return text
