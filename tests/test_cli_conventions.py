"""Every command a user runs: ``--version``, one ``-v``/``-q`` convention, one log format.

Table-driven: each row is a command's ``main`` and an invocation that parses and then ends
quickly (a user error is fine: what matters is that the flags are accepted and set the levels).
"""

from __future__ import annotations

import importlib
import logging
import re
from collections.abc import Callable
from pathlib import Path

import pytest

from companion.cli_common import package_version
from companion.config_example import example_path

EXAMPLE = str(example_path("swarm.toml"))
NO_TLOG = "/nonexistent/none.tlog"

Main = Callable[..., int]


def _main(module: str) -> Main:
    fn: Main = importlib.import_module(module).main
    return fn


# (prog printed by --version, module, argv before the flags, argv after the flags)
COMMANDS: list[tuple[str, str, list[str], list[str]]] = [
    ("companion", "companion.cli", [], ["check", "--config", EXAMPLE]),
    ("companion check", "companion.cli", ["check"], ["--config", EXAMPLE]),
    ("companion run", "companion.cli", ["run"], ["--config", "/nonexistent.toml", "--drone", "1"]),
    ("companion init-config", "companion.cli", ["init-config"], ["--drones", "0"]),
    ("groundlink", "groundlink.cli", [], ["replay", NO_TLOG]),
    ("groundlink replay", "groundlink.cli", ["replay"], [NO_TLOG]),
    ("groundlink monitor", "groundlink.cli", ["monitor"], ["--listen", "udpout:127.0.0.1:9"]),
    ("groundlink record", "groundlink.cli", ["record"], ["--listen", "bad", "--out", "x.tlog"]),
    ("sitl-mock", "sitl_mock.cli", [], ["--swarm", "0"]),
    ("failsentient", "tools.cli", [], ["energy", "curve", "--profile", "nope", "--out", "x"]),
    ("failsentient energy", "tools.cli", ["energy"], ["curve", "--profile", "nope", "--out", "x"]),
    ("failsentient skyway", "tools.cli", ["skyway"], ["route", "--from", "0", "--to", "0"]),
    ("failsentient demo", "tools.cli", ["demo"], ["--speedup", "0"]),
    ("failsentient swarm-demo", "tools.cli", ["swarm-demo"], ["--speedup", "0"]),
    ("failsentient chaos", "tools.cli", ["chaos"], ["--jobs", "0"]),
    ("failsentient train", "tools.cli", ["train"], ["--data", "/nonexistent", "--out", "x"]),
    ("failsentient history", "tools.cli", ["history"], ["show", "--out", "/nonexistent"]),
    ("failsentient bench", "tools.cli", ["bench"], ["replay", NO_TLOG]),
    ("failsentient experiments", "tools.cli", ["experiments"],
     ["prediction", "--train", "/nonexistent"]),
    ("python -m tools.skyway", "tools.skyway", [], ["route", "--from", "0", "--to", "0"]),
    ("python -m tools.energy", "tools.energy", [], ["curve", "--profile", "nope", "--out", "x"]),
    ("python -m tools.train", "tools.train", [], ["--data", "/nonexistent", "--out", "x"]),
    ("python -m tools.history", "tools.history", [], ["show", "--out", "/nonexistent"]),
    ("python -m tools.demo", "tools.demo", [], ["--speedup", "0"]),
    ("python -m tools.swarm_demo", "tools.swarm_demo", [], ["--speedup", "0"]),
    ("python -m tools.chaos", "tools.chaos.__main__", [], ["--jobs", "0"]),
    ("python -m tools.chaos soak", "tools.chaos.__main__", ["soak"], ["--runs", "0"]),
    ("python -m tools.sitl_test", "tools.sitl_test", [], ["--drones", "0"]),
    ("python -m tools.sitl_probe", "tools.sitl_probe", [], ["boot", "--port", "1"]),
    ("python -m tools.experiments", "tools.experiments.__main__", [],
     ["prediction", "--train", "/nonexistent"]),
    ("python -m tools.experiments composition", "tools.experiments.__main__", ["composition"],
     ["--requests", "0"]),
    ("python -m tools.experiments fleet", "tools.experiments.__main__", ["fleet"],
     ["--arrivals", "poisson:0"]),
    ("python -m tools.experiments detection", "tools.experiments.__main__", ["detection"],
     ["--data", "/nonexistent"]),
    ("python -m tools.bench", "tools.bench.__main__", [], ["replay", NO_TLOG]),
    ("python -m tools.bench mock", "tools.bench.__main__", ["mock"], ["--sizes", "0"]),
]  # fmt: skip
IDS = [row[0] for row in COMMANDS]


@pytest.mark.parametrize(("prog", "module", "before", "after"), COMMANDS, ids=IDS)
def test_version_prints_the_package_version(
    prog: str, module: str, before: list[str], after: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        _main(module)([*before, "--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"{prog} {package_version()}\n"


@pytest.mark.parametrize(("prog", "module", "before", "after"), COMMANDS, ids=IDS)
@pytest.mark.parametrize(
    ("flags", "level"), [([], logging.INFO), (["-q"], logging.WARNING), (["-v"], logging.DEBUG)]
)
def test_v_and_q_set_one_convention(
    prog: str,
    module: str,
    before: list[str],
    after: list[str],
    flags: list[str],
    level: int,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    code = _main(module)([*before, *flags, *after])
    err = capsys.readouterr().err
    assert "usage:" not in err and "unrecognized" not in err, err
    assert "Traceback" not in err
    assert code in (0, 2)
    if code == 2:  # the user error of the invocation: one line, prefixed by the command
        lines = err.strip().splitlines()
        assert len(lines) == 1 and re.match(r"^[\w. -]+: error: ", lines[0]), err
        assert re.match(rf"^{prog.split()[0]}[ :]", lines[0]), err  # named for what the user typed
    for name in ("companion", "groundlink", "sitl_mock", "tools"):
        assert logging.getLogger(name).level == level


def test_flags_before_a_sub_command_are_kept(capsys: pytest.CaptureFixture[str]) -> None:
    from companion.cli import build_parser

    args = build_parser().parse_args(["-v", "check", "--config", "x"])
    assert args.verbose == 1 and not args.quiet
    args = build_parser().parse_args(["check", "-q", "--config", "x"])
    assert args.quiet
    with pytest.raises(SystemExit):
        build_parser().parse_args(["check", "-q", "-v", "--config", "x"])
    assert "not allowed with" in capsys.readouterr().err
