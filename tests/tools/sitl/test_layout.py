"""Instance layout and the arducopter command line."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from tools.sitl.layout import Home, arducopter_argv, instance_defaults, plan_instances
from tools.sitl.summary import distance_m

PAD = Home(40.746922, -73.97122, 10.0)


def test_ports_follow_the_sitl_instance_convention(tmp_path: Path) -> None:
    inst = plan_instances(3, PAD, tmp_path)
    assert [i.tcp_port for i in inst] == [5760, 5770, 5780]
    assert [i.watch_port for i in inst] == [5762, 5772, 5782]
    assert [i.vehicle for i in inst] == [f"tcp:127.0.0.1:{p}" for p in (5760, 5770, 5780)]


def test_every_instance_has_its_own_directory_and_a_nearby_distinct_home(tmp_path: Path) -> None:
    inst = plan_instances(3, PAD, tmp_path, spacing_m=3.0)
    assert len({i.workdir for i in inst}) == 3
    assert all(i.workdir.parent == tmp_path for i in inst)
    assert inst[0].home == PAD
    gaps = [
        distance_m(a.home.lat_deg, a.home.lon_deg, b.home.lat_deg, b.home.lon_deg)
        for a, b in itertools.pairwise(inst)
    ]
    assert gaps == pytest.approx([3.0, 3.0], abs=0.01)


@pytest.mark.parametrize(("n", "first"), [(0, 0), (41, 0), (3, 38), (1, -1)])
def test_instances_stay_within_the_sitl_range(n: int, first: int, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"-I0\.\.39"):
        plan_instances(n, PAD, tmp_path, first=first)


def test_a_first_instance_moves_the_ports_but_not_the_drone_ids(tmp_path: Path) -> None:
    inst = plan_instances(2, PAD, tmp_path, first=17)
    assert [(i.index, i.drone, i.sysid, i.tcp_port) for i in inst] == [
        (17, 1, 1, 5930),
        (18, 2, 2, 5940),
    ]
    assert [i.workdir.name for i in inst] == ["sitl17", "sitl18"]


def test_argv_is_the_documented_start_command(tmp_path: Path) -> None:
    inst = plan_instances(2, PAD, tmp_path)[1]
    argv = arducopter_argv(Path("/bin/ac"), inst, Path("/p/copter.parm"), 5.0)
    assert argv[0] == "/bin/ac"
    assert argv[argv.index("--model") + 1] == "+"
    assert argv[argv.index("--speedup") + 1] == "5"
    assert argv[argv.index("--home") + 1] == inst.home.arg()
    assert argv[argv.index("--defaults") + 1] == "/p/copter.parm"
    assert "-w" in argv and argv[-1] == "-I1"
    assert "--defaults" not in arducopter_argv(Path("/bin/ac"), inst, None, 5.0)


def test_home_argument_is_lat_lon_alt_heading() -> None:
    assert Home(40.5, -73.25, 10.0, 90.0).arg() == "40.5000000,-73.2500000,10,90"


def test_each_instance_gets_its_drone_id_as_system_id(tmp_path: Path) -> None:
    inst = plan_instances(3, PAD, tmp_path)
    assert [i.sysid for i in inst] == [1, 2, 3]
    text = instance_defaults("FRAME_CLASS     1\nSYSID_THISMAV 9\n", inst[2].sysid)
    assert text.splitlines()[-1] == "SYSID_THISMAV 3"  # appended after the base
    assert text.startswith("FRAME_CLASS     1\n")
    with pytest.raises(ValueError, match=r"1\.\.255"):
        instance_defaults(None, 0)
