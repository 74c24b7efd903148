"""The MAVLink contract (floor 1.5): what the SITL (`sim.sitl`) and the bridge (`bridge`) must agree on, written once.

Imports pymavlink and the standard library only; the pure game (the rest of `sim`) never imports it.
- `wire`: the dialect, the codec factory, text fields, bad / unknown frame checks, component ids.
- `modes`: ArduPilot Copter mode numbers and PX4's custom_mode encoding.
- `masks`: SET_POSITION_TARGET_* type masks.
- `params`: the SIM_* parameters and the scenario fields they report.
- `signing`: MAVLink 2 signing: epoch, timestamps, the signed codec and its policy for unsigned frames.
- `keys`: the signing key size (no pymavlink: the command line checks key files with it).

Import the submodules themselves (`from sim.mavlink.wire import ...`): this package imports nothing, so a light
caller (`swarm`'s parser) can use `keys` without loading pymavlink.
"""
