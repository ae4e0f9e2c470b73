"""``tools.skyway`` and ``tools.energy`` command lines, including their one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from companion.core.energy import PAPER_PROFILE, kmh_to_m_s, min_energy_speed_m_s
from companion.core.skyway import dumps_network, load_network, make_network, offset_deg
from companion.paths import data_dir
from tools import energy, skyway

needs_data = pytest.mark.skipif(not (data_dir() / "skyway").is_dir(), reason="no ../shared/data")


@needs_data
def test_build_is_deterministic_and_matches_default(tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert skyway.main(["build", "--out", str(a)]) == 0
    assert skyway.main(["build", "--out", str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()
    committed = Path(skyway.__file__).parent.parent / "companion/data/skyway_manhattan_208.json"
    assert a.read_bytes() == committed.read_bytes()


def test_info_reports_stop_share(capsys: pytest.CaptureFixture[str]) -> None:
    assert skyway.main(["info", "--requests", "300"]) == 0
    out = capsys.readouterr().out
    assert "nodes          208" in out
    line = next(x for x in out.splitlines() if "recharge stop" in x)
    share = float(line.split("stop")[1].split("%")[0])
    assert share >= 50.0
    assert "unservable                         0.0 % (0 requests" in out
    assert "beyond range   0 segments (drone range 3639 m at 1.5 kg" in out


def test_info_reports_unservable_and_warns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    net = make_network([(0, 60.0, 24.0), (1, 60.0, 24.05), (2, 60.0, 24.13)], [(0, 1), (1, 2)])
    f = tmp_path / "chain.json"
    f.write_text(dumps_network(net))
    assert skyway.main(["info", "--network", str(f), "--requests", "100"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("  unservable"))
    assert 0.0 < float(line.split()[1]) < 100.0
    assert "beyond range   1 segments" in out
    assert any("beyond the drone's" in r.getMessage() for r in caplog.records)


def _grid_osm(path: Path, n: int = 25, block_m: float = 120.0) -> None:
    lat0, lon0 = 60.16, 24.93
    lines = ['<?xml version="1.0"?>', '<osm version="0.6">']
    for i in range(n):
        for j in range(n):
            la, lo = offset_deg(lat0, lon0, i * block_m, j * block_m)
            lines.append(f'<node id="{1 + i * n + j}" lat="{la:.7f}" lon="{lo:.7f}"/>')
    wid = 1
    for i in range(n):
        for refs in ([1 + i * n + j for j in range(n)], [1 + j * n + i for j in range(n)]):
            lines.append(f'<way id="{wid}">' + "".join(f'<nd ref="{r}"/>' for r in refs))
            lines.append('<tag k="highway" v="residential"/></way>')
            wid += 1
    lines.append("</osm>")
    path.write_text("\n".join(lines))


def test_build_from_osm_adapts_the_band_and_names_the_network(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    osm = tmp_path / "smalltown.osm"
    _grid_osm(osm)  # 2.9 x 2.9 km
    out = tmp_path / "net.json"
    argv = ["build", "--street-graph", str(osm), "--nodes", "50", "--min-spacing-m", "200"]
    assert skyway.main([*argv, "--name", "Small town", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "adapted: mean detour" in printed
    net = load_network(out)
    assert len(net.nodes) == 50 and net.name == "Small town"
    assert net.provenance["files"] == "smalltown.osm"
    assert (
        "--street-graph smalltown.osm --nodes 50 --seed 208 --min-spacing-m 200"
        in (net.provenance["tool"])
    )
    assert net.provenance["params"]["min_segment_m"] < 1500.0 and net.provenance["band_rule"]


def test_build_fixed_band_warns(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    osm = tmp_path / "smalltown.osm"
    _grid_osm(osm)
    out = tmp_path / "net.json"
    argv = ["build", "--street-graph", str(osm), "--nodes", "50", "--min-spacing-m", "200"]
    assert skyway.main([*argv, "--band", "fixed", "--out", str(out)]) == 0
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any("detour" in w for w in warnings)
    assert all("\n" not in w for w in warnings)
    assert load_network(out).provenance["params"]["min_segment_m"] == 1500.0


def test_build_from_csv_with_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    nodes, edges = tmp_path / "nodes.csv", tmp_path / "edges.csv"
    rows, links = ["id,lat,lon"], ["from,to"]
    for i in range(12):
        for j in range(12):
            la, lo = offset_deg(40.0, -3.7, i * 400.0, j * 400.0)
            rows.append(f"n{i}_{j},{la:.7f},{lo:.7f}")
            if i:
                links.append(f"n{i - 1}_{j},n{i}_{j}")
            if j:
                links.append(f"n{i}_{j - 1},n{i}_{j}")
    nodes.write_text("\n".join(rows) + "\n")
    edges.write_text("\n".join(links) + "\n")
    out = tmp_path / "net.json"
    argv = ["build", "--street-graph", str(nodes), "--edges", str(edges), "--nodes", "30"]
    argv += ["--min-segment-km", "0.5", "--max-segment-km", "2", "--neighbours", "3"]
    argv += ["--max-pads", "2", "--seed", "9", "--out", str(out)]
    assert skyway.main(argv) == 0
    net = load_network(out)
    assert len(net.nodes) == 30 and all(1 <= n.pads <= 2 for n in net.nodes)
    assert max(s[2] for s in net.segments) <= 2000.0
    assert net.provenance["params"]["neighbours"] == 3
    assert skyway.main([*argv[:-1], str(tmp_path / "again.json")]) == 0
    assert (tmp_path / "again.json").read_bytes() == out.read_bytes()


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--street-graph", "nodes.csv"], "needs --edges"),
        (["--edges", "e.csv"], "--edges needs --street-graph"),
        (["--street-graph", "missing.osm.pbf"], "not found"),
        (["--min-segment-km", "4", "--max-segment-km", "3"], "segment band"),
        (["--neighbours", "0"], "neighbours"),
        (["--nodes", "1"], "at least 2 nodes"),
        (["--payload-kg", "-1"], "--payload-kg"),
    ],
)
def test_build_errors_are_one_line(
    extra: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert skyway.main(["build", *extra, "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["info", "--network", "/nonexistent/net.json"], "not found"),
        (["route", "--from", "0", "--to", "9999"], "9999"),
        (["route", "--from", "0", "--to", "5", "--packages", "2.6"], "outside"),
        (["route", "--from", "0", "--to", "5", "--packages", "1,1,1"], "over"),
    ],
)
def test_one_line_errors(argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert skyway.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err


def test_malformed_network_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{oops")
    assert skyway.main(["info", "--network", str(bad)]) == 2
    assert "not JSON" in capsys.readouterr().err


def test_energy_curve(tmp_path: Path) -> None:
    png, js = tmp_path / "c.png", tmp_path / "c.json"
    assert energy.main(["curve", "--profile", "paper", "--out", str(png), "--json", str(js)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(js.read_text())
    assert set(doc["payloads"]) == {"0", "0.5", "1", "1.5", "2", "2.5"}
    assert doc["speed_kmh"][0] == 20.0 and doc["speed_kmh"][-1] == 120.0
    ref = doc["payloads"]["0.5"]["min_energy_speed_kmh"]
    assert ref == pytest.approx(70.0, abs=0.1)
    expected = min_energy_speed_m_s(PAPER_PROFILE, 2.5, kmh_to_m_s(20), kmh_to_m_s(120)) * 3.6
    assert doc["payloads"]["2.5"]["min_energy_speed_kmh"] == pytest.approx(expected, abs=0.01)


def test_energy_bad_profile(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert energy.main(["curve", "--profile", "nope", "--out", str(tmp_path / "x.png")]) == 2
    assert "unknown drone profile" in capsys.readouterr().err


@needs_data
def test_quanzhou_fixed_band_is_degenerate_and_auto_fixes_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    fixed, auto = tmp_path / "fixed.json", tmp_path / "auto.json"
    assert (
        skyway.main(["build", "--source", "quanzhou", "--band", "fixed", "--out", str(fixed)]) == 0
    )
    warned = " | ".join(r.getMessage() for r in caplog.records)
    assert "disconnected parts joined by links longer" in warned and "cannot be served" in warned
    caplog.clear()
    capsys.readouterr()
    assert skyway.main(["build", "--source", "quanzhou", "--out", str(auto)]) == 0
    out = capsys.readouterr().out
    assert "adapted: uniform sample had" in out
    net = load_network(auto)
    assert max(s[2] for s in net.segments) <= 3500.0
    assert net.provenance["params"]["sampling"] == "connected"
    line = next(x for x in out.splitlines() if x.startswith("unservable") and "of 1700" in x)
    assert int(line.split()[1]) < 0.02 * 1700
