"""In-memory simulation of a whole swarm (companions, vehicles, network)."""
