"""Network files are fully validated wherever they are loaded; the Python API builds networks."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from companion.config import ConfigError, loads_config
from companion.core.skyway import (
    NetworkFileError,
    SkywayError,
    default_network,
    dumps_network,
    load_network,
    loads_network,
    make_network,
)
from tools import skyway as skyway_tool
from tools._cli import dispatch
from tools.experiments.__main__ import SUBCOMMANDS as EXPERIMENTS


def _doc(**change: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "format": "skyway-network/1",
        "provenance": {},
        "nodes": [
            {"id": 0, "lat_deg": 60.17, "lon_deg": 24.94, "pads": 1},
            {"id": 1, "lat_deg": 60.18, "lon_deg": 24.94, "pads": 2},
            {"id": 2, "lat_deg": 60.19, "lon_deg": 24.94, "pads": 3},
        ],
        "segments": [[0, 1, 1112.0], [1, 2, 1112.0]],
    }
    doc.update(change)
    return doc


def _nodes(**node1: Any) -> list[dict[str, Any]]:
    nodes: list[dict[str, Any]] = _doc()["nodes"]
    nodes[1] = {**nodes[1], **node1}
    return nodes


BAD: list[tuple[dict[str, Any], str]] = [
    (_doc(nodes=_nodes(lat_deg=91.0)), "node 1 latitude 91.0 outside -90..90"),
    (_doc(nodes=_nodes(lat_deg=-90.5)), "latitude -90.5 outside"),
    (_doc(nodes=_nodes(lon_deg=180.5)), "node 1 longitude 180.5 outside -180..180"),
    (_doc(nodes=_nodes(pads=0)), "node 1 has 0 pads"),
    (_doc(nodes=_nodes(pads=-2)), "node 1 has -2 pads"),
    (_doc(nodes=_nodes(id=0)), "duplicate node id 0"),
    (_doc(segments=[[0, 1, 1112.0], [1, 0, 1112.0]]), "duplicate segment 1-0"),
    (_doc(segments=[[0, 1, 1112.0], [0, 1, 1200.0]]), "duplicate segment 0-1"),
    (_doc(segments=[[1, 1, 10.0]]), "segment 1-1 is a self-loop"),
    (_doc(segments=[[0, 7, 1000.0]]), "segment 0-7 names unknown node 7"),
    (_doc(segments=[[0, 1, 0.0]]), "segment 0-1 has bad length"),
    (_doc(segments=[[0, 1, 500.0]]), "segment 0-1 is 500.0 m, shorter than the 1112.0 m"),
    (_doc(nodes=[]), "no nodes"),
]


@pytest.mark.parametrize(("doc", "problem"), BAD)
def test_each_problem_is_one_line_naming_the_file(
    tmp_path: Path, doc: dict[str, Any], problem: str
) -> None:
    f = tmp_path / "mine.json"
    f.write_text(json.dumps(doc))
    with pytest.raises(NetworkFileError) as err:
        load_network(f)
    msg = str(err.value)
    assert msg.startswith(f"{f}: ") and problem in msg and "\n" not in msg
    assert isinstance(err.value, SkywayError)


def test_valid_file_and_length_tolerance(tmp_path: Path) -> None:
    # 1 % under the great circle is rounding, not an error; longer segments are allowed
    net = loads_network(json.dumps(_doc(segments=[[0, 1, 1102.0], [1, 2, 1500.0]])))
    assert len(net.segments) == 2


def test_default_network_passes_validation() -> None:
    assert len(loads_network(dumps_network(default_network())).nodes) == 208


def test_make_network_computes_lengths_and_round_trips() -> None:
    net = make_network(
        [(0, 60.17, 24.94, 2), (1, 60.18, 24.94), (2, 60.19, 24.95)], [(0, 1), (1, 2)]
    )
    assert net.segments[0][2] == pytest.approx(net.straight_line_m(0, 1), abs=0.1)
    assert net.node(1).pads == 1 and net.node(0).pads == 2
    again = loads_network(
        dumps_network(make_network([(0, 1.0, 2.0), (1, 1.01, 2.0)], [(0, 1)], name="x"))
    )
    assert again.name == "x"


@pytest.mark.parametrize(
    ("nodes", "segments", "problem"),
    [
        ([(0, 1.0, 2.0), (1, 1.0, 2.01)], [(0, 1), (1, 0)], "duplicate segment"),
        ([(0, 1.0, 2.0), (1, 1.0, 2.01)], [(0, 0)], "self-loop"),
        ([(0, 100.0, 2.0)], [], "latitude"),
        ([(0, 1.0, 2.0), (1, 1.0, 2.01)], [(0, 1, 5.0)], "shorter than"),
        ([(0, 1.0)], [], "is not"),
    ],
)
def test_make_network_rejects_bad_input(
    nodes: list[tuple[float, ...]], segments: list[tuple[float, ...]], problem: str
) -> None:
    with pytest.raises(NetworkFileError, match=problem):
        make_network(nodes, segments)


def _bad_file(tmp_path: Path) -> Path:
    f = tmp_path / "selfloop.json"
    f.write_text(json.dumps(_doc(segments=[[0, 1, 1112.0], [2, 2, 5.0]])))
    return f


def test_tools_give_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = _bad_file(tmp_path)
    assert skyway_tool.main(["info", "--network", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert "self-loop" in err and str(f) in err and "\n" not in err
    argv = ["composition", "--network", str(f), "--out", str(tmp_path / "o")]
    assert dispatch("python -m tools.experiments", "", EXPERIMENTS, argv) == 2
    err = capsys.readouterr().err.strip()
    assert "self-loop" in err and "\n" not in err and "Traceback" not in err


def test_companion_config_validates_the_network(tmp_path: Path) -> None:
    from tests.companion.test_config import GOOD

    f = _bad_file(tmp_path)
    text = GOOD.replace("id = 3", f'id = 3\nnetwork = "{f}"', 1)
    with pytest.raises(ConfigError) as err:
        loads_config(text, "bad.toml")
    msg = str(err.value)
    assert msg.startswith("bad.toml: swarm.network") and "self-loop" in msg and "\n" not in msg
