"""Subprocess writer for the SIGKILL test: writes 1-s samples, prints each committed time."""

from __future__ import annotations

import sys

from companion.store.history import EnergySample, FlightHistory


def main() -> int:
    path, start, stop = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    names = ("airspeed_m_s", "accel_z_m_s2", "xtrack_m")
    dup = 0
    with FlightHistory.open(path, drone_id=4) as h:
        h.begin_flight("flight-2", 0.0)
        h.begin_segment(0, "N1", "N2", 0.0)
        for t in range(start, stop):
            with h.batch():  # features and energy of one second: one transaction
                new = h.add_features(float(t), [t * 0.5, -9.8, t * 0.01], names=names)
                h.add_energy(EnergySample(float(t), 100.0 - t * 0.01, 16.0, 12.0))
            dup += 0 if new else 1
            print(t, flush=True)
    print(f"dup {dup}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
