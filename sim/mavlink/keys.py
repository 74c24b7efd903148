"""The size of a MAVLink 2 signing key (bytes): apart from `sim.mavlink.signing` so that the command line can check
key files without importing pymavlink (building `swarm`'s parser stays light)."""

KEY_BYTES = 32
