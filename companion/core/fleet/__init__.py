"""Many swarms on one skyway network sharing the nodes' pads (issue 16, ``docs/fleet.md``).

:mod:`~companion.core.fleet.reservations` is the pure pad-reservation table,
:mod:`~companion.core.fleet.pads` books a swarm's charging in it and gives the composers their
node times, :mod:`~companion.core.fleet.sim` is the event-driven day over all swarms.
"""
