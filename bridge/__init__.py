"""bridge: fly a policy through MAVLink. Telemetry -> world snapshot -> the task's own `sim.observe` / policy ->
setpoints, one link per vehicle (floor 2: imports `sim` and `logs` only).

Modules, one job each:
- `wire`: the pymavlink dialect and codecs.              - `link`: one connection string -> frames in and out.
- `autopilot`: ArduPilot / PX4 identity, modes, masks.   - `vehicle`: one vehicle's state from its messages.
- `enemy`: the enemy's track (ADSB_VEHICLE, float track). - `mission`: fence (NFZs) and rally (PA) download.
- `snapshot`: a `sim.world.World` from telemetry.         - `setpoints`: actions -> SET_POSITION_TARGET_LOCAL_NED.
- `swarm_link`: every link, the pump, commands and waits. - `setup`: handshake, streams, field, checks.
- `flight`: arming and mode sequences, hold.             - `control`: the control loop and link health.
- `session`: the whole run (`Bridge.fly`).               - `bench`: `swarm bench bridge`.
"""
