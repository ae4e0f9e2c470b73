"""A text summary of ``OUT/detection.json`` (the figures docs/detection.md logs).

``python -m tools.experiments.detection_summary OUT/detection.json`` prints the pooled scores,
their spread over seeds and folds, the per-fault table, the no-failure alarms and what the
inner folds chose.

Examples
--------
>>> _f(None), _f(0.81234)
('n/a', '0.812')
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any


def _f(v: float | None, nd: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{nd}f}"


def _sp(d: dict[str, Any], nd: int = 2) -> str:
    if d["mean"] is None:
        return "n/a"
    return f"{d['mean']:.{nd}f} ± {d['sd']:.{nd}f} ({d['min']:.{nd}f}-{d['max']:.{nd}f})"


def _choice(cfg: dict[str, Any]) -> str:
    m = cfg.get("model")
    if m is None:
        return f"cusum k={cfg['k_z']} h={cfg['h_z_s']}"
    if m.get("kind") == "heads":
        hs = ", ".join(
            f"{n} c={h['allowance']} h={h['threshold']}"
            for n, h in zip(m["names"], m["heads"], strict=True)
        )
        return f"heads {m['feature_set']} W={m['label_window_s']} gate={m['gate']}: {hs}"
    if m.get("kind") == "range":
        return (
            f"range {m['feature_set']} m={m['margin']} lag={m['lag_s']} hold={m['hold_s']} "
            f"k={m['k']}"
        )
    gate = m.get("gate", False)
    return (
        f"{m['kind']} {m['feature_set']} W={m['label_window_s']} gate={gate} "
        f"c={m['allowance']} h={m['threshold']}"
    )


def summary(res: dict[str, Any]) -> str:
    """The summary text of one ``detection.json``."""
    o = res["overall"]
    lines = [
        f"family {res['protocol']['family']} cv {res['protocol']['cv']} seeds "
        f"{res['protocol']['seeds']}",
        f"pooled: P {_f(o['precision'])} R {_f(o['recall'])} delay mean {_f(o['delay_mean_s'], 2)}"
        f" p90 {_f(o['delay_p90_s'], 2)} max {_f(o['delay_max_s'], 2)} s (TP {o['tp']} FP "
        f"{o['fp']} FN {o['fn']} TN {o['tn']})",
    ]
    for name, key in (("seeds", "spread_over_seeds"), ("folds", "spread_over_folds")):
        s = res[key]
        lines.append(
            f"over {name}: P {_sp(s['precision'])}, R {_sp(s['recall'])}, delay "
            f"{_sp(s['delay_mean_s'], 1)} s, p90 {_sp(s['delay_p90_s'], 1)} s"
        )
    lines.append("per fault: fault | n | TP FP FN | P | R | delay mean / p90")
    for k, v in res["per_fault"].items():
        lines.append(
            f"  {k} | {v['n_flights']} | {v['tp']} {v['fp']} {v['fn']} | {_f(v['precision'], 2)}"
            f" | {_f(v['recall'], 2)} | {_f(v['delay_mean_s'], 1)} / {_f(v['delay_p90_s'], 1)}"
        )
    nf = [r for r in res["per_flight"] if r["onset_s"] is None]
    alarmed = Counter(r["flight"] for r in nf if r["alarm_s"] is not None)
    lines.append(
        f"no-failure scorings alarmed: {sum(alarmed.values())} of {len(nf)}; by flight: "
        + ", ".join(f"{k[8:27]} x{v}" for k, v in sorted(alarmed.items()))
    )
    early = [r for r in res["per_flight"] if r["onset_s"] is not None and r["alarm_s"] is not None]
    early = [r for r in early if r["alarm_s"] < r["onset_s"]]
    lines.append(
        f"failure flights alarmed before the onset: {len(early)} ("
        + ", ".join(sorted({r["fault"] for r in early}))
        + ")"
    )
    lines.append("chosen inside the folds:")
    for c, n in Counter(_choice(r["config"]) for r in res["folds"]).most_common():
        lines.append(f"  {n}x {c}")
    raw = res.get("raw_flight")
    if raw:
        lines.append(
            f"raw flight: delay raw {_f(raw['delay_raw_s'], 2)} s, processed "
            f"{_f(raw['delay_processed_s'], 2)} s ({_choice(raw['config'])})"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print :func:`summary` of each file given."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("files", nargs="+", help="detection.json files")
    a = p.parse_args(argv)
    for f in a.files:
        try:
            res = json.loads(Path(f).read_text())
        except (OSError, ValueError) as exc:
            print(f"{f}: {exc}", file=sys.stderr)
            return 2
        print(summary(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
