"""SITL: every simulated pursuer served as a MAVLink 2 vehicle (ArduPilot copter conventions, or PX4).

Modules, one job each:
- `wire`: the pymavlink dialect and per-link codecs.     - `modes`: flight modes, ArduPilot/PX4 custom modes.
- `setpoints`: SET_POSITION_TARGET_* -> world actions.    - `params`: the parameter set.
- `fence`: NFZs and PA as mission items; download.        - `streams`: per-link message intervals.
- `telemetry`: messages from a vehicle's state (NED).     - `geo`: the geodetic origin.
- `link`: one client connection.                          - `vehicle`: one autopilot's logic.
- `commands`: COMMAND_LONG / COMMAND_INT.                 - `clock`: real time (--speedup) and lockstep.
- `episode`: the world stepped with `sim.step.step`.      - `server`: sockets, the loop, episodes.
- `bench`: `swarm bench sitl`.
See docs/SITL.md for the protocol as served.
"""
