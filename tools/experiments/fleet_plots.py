"""The fleet experiment's figures (PNG, matplotlib's Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from companion.core.skyway import SkywayNetwork

COLOURS = {"fcfs": "#ee7733", "reserve": "#0077bb"}
BARS = (
    ("on_time", "on time", "#228833"),
    ("early", "early", "#66ccee"),
    ("late", "late", "#ccbb44"),
    ("failed", "failed", "#ee6677"),
    ("rejected", "rejected", "#bbbbbb"),
)


def write_fleet_figures(
    days: Sequence[dict[str, Any]], net: SkywayNetwork, exp: Any, out: Path
) -> list[Path]:
    """``fleet_outcomes.png``, ``pad_wait.png``, ``pad_utilisation.png``, ``throughput.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    policies = list(dict.fromkeys(d["policy"] for d in days))
    seeds = sorted({d["seed"] for d in days})
    where = (
        f"{exp.swarms} swarms, {exp.n_requests} orders, {exp.approach}, "
        f"{len(net.nodes)} nodes, {len(seeds)} seed(s)"
    )
    if "reserve" in policies:
        ahead = exp.reserve_stops
        booked = "every planned stop" if ahead is None else f"{ahead} stop(s)"
        where += f"; reserve books {booked} ahead"
    paths = [
        _outcomes(plt, days, policies, where, out),
        _waits(plt, days, policies, where, out),
        _utilisation(plt, days, policies, net, where, out),
        _throughput(plt, days, policies, seeds[0], where, out),
    ]
    return paths


def _mine(days: Sequence[dict[str, Any]], policy: str) -> list[dict[str, Any]]:
    return [d for d in days if d["policy"] == policy]


def _outcomes(
    plt: Any, days: Sequence[dict[str, Any]], policies: list[str], where: str, out: Path
) -> Path:
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    bottom = [0.0] * len(policies)
    for key, label, colour in BARS:
        vals = []
        for p in policies:
            mine = _mine(days, p)
            vals.append(sum(d["summary"][key] for d in mine) / len(mine))
        ax.bar(range(len(policies)), vals, bottom=bottom, color=colour, label=label, width=0.5)
        bottom = [b + v for b, v in zip(bottom, vals, strict=True)]
    for i, p in enumerate(policies):
        mine = _mine(days, p)
        on = sum(d["summary"]["on_time"] for d in mine) / len(mine)
        ax.text(i, bottom[i], f"on time {on:.0f}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(policies)), policies)
    ax.set_ylabel("orders (mean over seeds)")
    ax.set_ylim(0, max(bottom, default=1.0) * 1.1)
    ax.set_title(f"Orders against their windows\n({where})", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    path = out / "fleet_outcomes.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _waits(
    plt: Any, days: Sequence[dict[str, Any]], policies: list[str], where: str, out: Path
) -> Path:
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    for p in policies:
        waits = sorted(w for d in _mine(days, p) for r in d["rows"] for w in r["stop_waits_s"])
        if not waits:
            continue
        n = len(waits)
        zero = sum(1 for w in waits if w <= 0.5) / n
        ax.step(
            [max(w, 0.1) for w in waits],
            [(i + 1) / n for i in range(n)],
            where="post",
            color=COLOURS.get(p),
            label=f"{p}: {100 * zero:.0f} % of {n} stops wait < 0.5 s",
        )
    ax.set_xscale("log")
    ax.set_xlabel("waiting for other swarms' pads at a stop (s, log; < 0.1 s drawn at 0.1)")
    ax.set_ylabel("share of stops")
    ax.set_title(f"Waiting at pads per stop (cumulative)\n({where})", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "pad_wait.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _utilisation(
    plt: Any,
    days: Sequence[dict[str, Any]],
    policies: list[str],
    net: SkywayNetwork,
    where: str,
    out: Path,
) -> Path:
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11.0, 4.4))
    mean_u: dict[str, dict[int, float]] = {}
    for p in policies:
        mine = _mine(days, p)
        u = {n.node_id: 0.0 for n in net.nodes}
        for d in mine:
            for k, v in d["utilisation"].items():
                u[int(k)] += 100.0 * v / len(mine)
        mean_u[p] = u
        a1.plot(sorted(u.values(), reverse=True), color=COLOURS.get(p), label=p)
    a1.set_xlabel("nodes, busiest first")
    a1.set_ylabel("pad utilisation over the day (%)")
    a1.set_title("Pad utilisation per node", fontsize=9)
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    shown = policies[-1]
    u = mean_u[shown]
    xs = [n.lon_deg for n in net.nodes]
    ys = [n.lat_deg for n in net.nodes]
    for a, b, _ in net.segments:
        na, nb = net.node(a), net.node(b)
        a2.plot([na.lon_deg, nb.lon_deg], [na.lat_deg, nb.lat_deg], color="#dddddd", lw=0.5)
    sc = a2.scatter(
        xs,
        ys,
        c=[u[n.node_id] for n in net.nodes],
        s=[12 + 10 * n.pads for n in net.nodes],
        cmap="viridis",
        edgecolors="k",
        linewidths=0.3,
    )
    fig.colorbar(sc, ax=a2, label=f"utilisation ({shown}, %)")
    a2.set_title(f"Where the pads are busy ({shown}; dot size: pads)", fontsize=9)
    a2.set_xlabel("longitude")
    a2.set_ylabel("latitude")
    fig.suptitle(where, fontsize=9)
    fig.tight_layout()
    path = out / "pad_utilisation.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _throughput(
    plt: Any,
    days: Sequence[dict[str, Any]],
    policies: list[str],
    seed: int,
    where: str,
    out: Path,
) -> Path:
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    first = next(d for d in days if d["seed"] == seed)
    arrivals = sorted(r["order_s"] / 3600.0 for r in first["rows"])
    ax.step(arrivals, range(1, len(arrivals) + 1), where="post", color="#999999", label="orders")
    for p in policies:
        d = next(d for d in days if d["policy"] == p and d["seed"] == seed)
        ok = sorted(
            r["delivery_s"] / 3600.0
            for r in d["rows"]
            if r["delivery_s"] is not None and r["outcome"] in ("on_time", "early", "late")
        )
        ax.step(
            ok, range(1, len(ok) + 1), where="post", color=COLOURS.get(p), label=f"{p}: delivered"
        )
        ontime = sorted(r["delivery_s"] / 3600.0 for r in d["rows"] if r["outcome"] == "on_time")
        ax.step(
            ontime,
            range(1, len(ontime) + 1),
            where="post",
            color=COLOURS.get(p),
            ls="--",
            label=f"{p}: on time",
        )
    ax.set_xlabel("hour of the day")
    ax.set_ylabel("cumulative count")
    ax.set_title(f"Throughput over the day (seed {seed})\n({where})", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "throughput.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
