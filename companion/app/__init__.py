"""The per-drone companion application: wiring of the link, features, history, federated
rounds, composition and vehicle control (see ``docs/companion.md``)."""
