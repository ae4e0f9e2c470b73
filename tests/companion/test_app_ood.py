"""The companion reports its prediction's distance from the training data to the ground."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from companion.app.core import CompanionCore
from companion.config import loads_config
from companion.mavlink.names import KEY_OOD
from tests.companion._app_harness import swarm_toml


def _companion(tmp_path: Path) -> CompanionCore:
    text = swarm_toml(
        2, (0.5, 0.5), 3, (0.0, 2000.0), predictor="model", history_dir=tmp_path / "h"
    )
    cfg = loads_config(text, base_dir=tmp_path)
    return CompanionCore(cfg, 1, say=lambda s: None)


@pytest.mark.parametrize(("z", "sent"), [(None, None), (1.25, 1.25), (math.inf, 999.0)])
def test_gcs_status_carries_the_ood_distance(
    tmp_path: Path, z: float | None, sent: float | None
) -> None:
    c = _companion(tmp_path)
    out: list[Any] = []
    c._send_gcs = out.append  # type: ignore[method-assign,assignment]
    c.last_ood_z = z
    c._gcs_status()
    values = {
        m.name.rstrip("\x00")
        if isinstance(m.name, str)
        else m.name.decode().rstrip("\x00"): m.value
        for m in out
        if m.get_type() == "NAMED_VALUE_FLOAT"
    }
    if sent is None:
        assert KEY_OOD not in values
    else:
        assert values[KEY_OOD] == pytest.approx(sent)
