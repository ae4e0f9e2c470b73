"""The wheel holds everything a user runs: the tools, the example configs and the commands.

Builds the wheel from a copy of the sources (no network: ``--no-build-isolation`` uses the
setuptools already installed) and reads its file list and entry points.
"""

from __future__ import annotations

import configparser
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("companion", "groundlink", "sitl_mock", "tools")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> zipfile.ZipFile:
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, src / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(out), str(src)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    (whl,) = out.glob("failsentient_swarm-*.whl")
    return zipfile.ZipFile(whl)


@pytest.mark.slow
def test_wheel_holds_the_tools_and_the_data(wheel: zipfile.ZipFile) -> None:
    names = set(wheel.namelist())
    for path in (
        "tools/cli.py",
        "tools/skyway.py",
        "tools/demo.py",
        "tools/experiments/composition.py",
        "tools/experiments/__main__.py",
        "tools/bench/__main__.py",
        "companion/cli_common.py",
        "companion/data/examples/swarm.toml",
        "companion/data/examples/scenario.toml",
        "companion/configs/demo_swarm.toml",
        "companion/data/skyway_manhattan_208.json",
        "companion/data/predictor_default.npz",
        "companion/data/predictor_mock.npz",
        "sitl_mock/scenarios/demo.toml",
        "groundlink/py.typed",
    ):
        assert path in names, path
    assert not any(n.startswith("tests/") for n in names)


@pytest.mark.slow
def test_wheel_declares_every_command(wheel: zipfile.ZipFile) -> None:
    (ep_name,) = [n for n in wheel.namelist() if n.endswith(".dist-info/entry_points.txt")]
    ep = configparser.ConfigParser()
    ep.read_string(wheel.read(ep_name).decode())
    assert dict(ep["console_scripts"]) == {
        "companion": "companion.cli:main",
        "groundlink": "groundlink.cli:main",
        "sitl-mock": "sitl_mock.cli:main",
        "failsentient": "tools.cli:main",
    }
