"""bridge: fly a policy through MAVLink. Telemetry -> world snapshot -> the task's own `sim.observe` / policy ->
setpoints, one link per vehicle (floor 2: imports `sim` (with the MAVLink contract `sim.mavlink`) and `logs` only).

Modules, one job each:
- `wire`: the bridge's ids on `sim.mavlink`'s codec.     - `link`: one connection string -> frames in and out.
- `autopilot`: ArduPilot / PX4 identity and modes.       - `vehicle`: one vehicle's state from its messages.
- `enemy`: the enemy's track (ADSB_VEHICLE, float track). - `mission`: fence (NFZs) and rally (PA) download.
- `placement`: each vehicle in the battlefield frame.     - `signing`: the bridge's signed codec.
- `snapshot`: a `sim.world.World` from telemetry.         - `setpoints`: actions -> SET_POSITION_TARGET_LOCAL_NED.
- `swarm_link`: every link, the pump, commands and waits. - `setup`: handshake, streams, field, checks.
- `flight`: arming and mode sequences, hold.             - `control`: the control loop and link health.
- `session`: the whole run (`Bridge.fly`).               - `bench`: `swarm bench bridge`.
"""
