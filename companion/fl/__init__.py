"""Federated learning between companions: wire format, round state machine, aggregation."""
