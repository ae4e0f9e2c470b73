"""Real ArduCopter SITL integration (``make sitl-test``): the pure parts of the harness.

* :mod:`tools.sitl.layout`: where each instance lives (``-I``, ports, home, run directory) and
  the ``arducopter`` command line;
* :mod:`tools.sitl.swarm_config`: the companions' swarm configuration for N instances;
* :mod:`tools.sitl.watch`: the independent watcher (bytes in, the flight's truth out);
* :mod:`tools.sitl.summary`: per-drone results, the failure reason, the table and the JSON;
* :mod:`tools.sitl.tap`: ``--tap``, what the companion sent and what the vehicle answered;
* :mod:`tools.sitl.timeline`: the probe's change-only timeline.

The processes, sockets and clocks live in :mod:`tools.sitl.procs` (the edges) and the commands
:mod:`tools.sitl_test` and :mod:`tools.sitl_probe`. What the real SITL does
is written down in ``docs/real_sitl.md``.
"""
