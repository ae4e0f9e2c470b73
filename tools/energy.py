"""``python -m tools.energy curve``: energy per metre against speed, per payload, as PNG and JSON.

Example::

    python -m tools.energy curve --profile paper --out curve.png --json curve.json
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from companion import strict_json
from companion.cli_common import add_common_options, output
from companion.core.energy import (
    energy_per_metre_j_m,
    get_profile,
    kmh_to_m_s,
    m_s_to_kmh,
    min_energy_speed_m_s,
)
from tools._cli import ToolError, float_list, run_subcommand, tool_parser

log = logging.getLogger("tools.energy")


def _curve(args: argparse.Namespace) -> int:
    profile = get_profile(args.profile)
    if not 0.0 < args.min_kmh < args.max_kmh:
        raise ToolError(f"need 0 < --min-kmh < --max-kmh, got {args.min_kmh}, {args.max_kmh}")
    for p in args.payloads:
        if not 0.0 <= p <= profile.max_payload_kg:
            raise ToolError(f"payload {p} kg outside [0, {profile.max_payload_kg}] kg")
    speeds_kmh = np.linspace(args.min_kmh, args.max_kmh, args.points)
    doc: dict[str, object] = {
        "profile": profile.name,
        "speed_kmh": [round(float(s), 3) for s in speeds_kmh],
        "base_speed_kmh": round(m_s_to_kmh(profile.base_speed_m_s), 3),
        "payloads": {},
    }
    payload_docs: dict[str, object] = {}
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for p in args.payloads:
        epm = [energy_per_metre_j_m(profile, kmh_to_m_s(float(s)), p) for s in speeds_kmh]
        v_min = min_energy_speed_m_s(profile, p, kmh_to_m_s(args.min_kmh), kmh_to_m_s(args.max_kmh))
        e_min = energy_per_metre_j_m(profile, v_min, p)
        payload_docs[f"{p:g}"] = {
            "payload_kg": p,
            "min_energy_speed_kmh": round(m_s_to_kmh(v_min), 3),
            "min_energy_j_m": round(e_min, 4),
            "energy_j_m": [round(e, 4) for e in epm],
        }
        (line,) = ax.plot(speeds_kmh, epm, label=f"{p:g} kg")
        ax.plot([m_s_to_kmh(v_min)], [e_min], "o", color=line.get_color())
    doc["payloads"] = payload_docs
    ax.axvline(m_s_to_kmh(profile.base_speed_m_s), color="grey", ls="--", lw=1, label="base speed")
    ax.set_xlabel("airspeed (km/h)")
    ax.set_ylabel("energy per metre (J/m)")
    ax.set_title(f"Stolaroff multirotor model, profile '{profile.name}' (dots: minima)")
    ax.grid(alpha=0.3)
    ax.legend(title="payload")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    plt.close(fig)
    log.info("wrote %s", args.out)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(strict_json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        log.info("wrote %s", args.json)
    for key, d in payload_docs.items():
        assert isinstance(d, dict)
        output(
            f"  payload {key:>4} kg: minimum {d['min_energy_j_m']:.2f} J/m at "
            f"{d['min_energy_speed_kmh']:.1f} km/h"
        )
    return 0


PROG = "python -m tools.energy"


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The ``tools.energy`` argument parser."""
    parser, sub = tool_parser(prog, __doc__)
    c = sub.add_parser("curve", help="plot energy per metre against speed")
    c.add_argument("--profile", default="paper", help="drone profile: paper or phantom3")
    c.add_argument("--out", required=True, help="PNG file to write")
    c.add_argument("--json", default=None, help="JSON file with the curves and minima")
    c.add_argument("--min-kmh", type=float, default=20.0)
    c.add_argument("--max-kmh", type=float, default=120.0)
    c.add_argument("--points", type=int, default=101)
    c.add_argument(
        "--payloads",
        type=float_list,
        default=[0.0, 0.5, 1.0, 1.5, 2.0, 2.5],
        help="comma-separated payloads in kg (default 0,0.5,1,1.5,2,2.5)",
    )
    c.set_defaults(func=_curve)
    add_common_options(parser)
    return parser


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Entry point."""
    return run_subcommand(build_parser(prog), argv, prog)


if __name__ == "__main__":
    sys.exit(main())
