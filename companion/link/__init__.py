"""MAVLink link to the vehicle: sans-IO codec, link health, command sender, endpoint strings.

See ``docs/companion-protocols.md`` for how the pieces fit together.
"""
