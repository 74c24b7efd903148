"""swarm: a MAVLink-compatible control stack for UAV swarms (the command line and run orchestration)."""

__version__ = "0.1.0"
