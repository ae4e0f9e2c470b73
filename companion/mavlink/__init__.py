"""The project's one MAVLink layer (pure: no sockets, no clocks, no environment writes).

* :mod:`~companion.mavlink.dialect`: the dialect (pymavlink's ``all``, MAVLink 2), message-id
  tables, CRC and fast frame decoding;
* :mod:`~companion.mavlink.framing`: bytes -> frames, recovering after bad bytes exactly as
  pymavlink's parser does (tlogs, datagrams, streams);
* :mod:`~companion.mavlink.connection`: the connection-string grammar (MAVProxy and MAVSDK forms);
* :mod:`~companion.mavlink.decode`: typed telemetry decoders with one rule for unknown values;
* :mod:`~companion.mavlink.modes`: the flight-mode table (ArduPilot, PX4);
* :mod:`~companion.mavlink.names`: names shared by the companion and the ground link.
"""
