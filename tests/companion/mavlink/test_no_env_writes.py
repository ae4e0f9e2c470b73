"""Importing any module of the packages leaves the environment as it was (no MAVLINK20 writes)."""

from __future__ import annotations

import subprocess
import sys

_SCRIPT = """
import importlib, os, pkgutil, sys
before = dict(os.environ)
names = []
for pkg in ("companion", "groundlink", "sitl_mock", "tools"):
    mod = importlib.import_module(pkg)
    names += [m.name for m in pkgutil.walk_packages(mod.__path__, pkg + ".")]
for name in names:
    if name.endswith("__main__"):
        continue
    importlib.import_module(name)
    if dict(os.environ) != before:
        print(name)
        sys.exit(1)
print(len(names))
"""


def test_importing_every_module_writes_no_environment() -> None:
    env = {"PATH": "/usr/bin:/bin", "HOME": "/tmp"}  # no MAVLINK20 to begin with
    done = subprocess.run(
        [sys.executable, "-c", _SCRIPT], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, f"{done.stdout.strip()} writes the environment at import"
    assert int(done.stdout.strip()) > 50
