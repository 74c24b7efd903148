"""Telemetry messages built from a vehicle's state: what a client sees of the world.

Frames on the wire: NED (x north, y east, z down; yaw clockwise from north), latitude/longitude in degrees * 1e7
around the `Origin`, altitude the flight altitude above it. The vehicle's state is ENU (the world) and is
converted here with `sim.frames` only. Times are simulated: time_boot_ms = simulated ms since the SITL started,
SYSTEM_TIME's unix time = the wall clock at start plus simulated time.
"""

from __future__ import annotations

import math

from sim import frames
from sim.sitl.geo import DEG_E7
from sim.sitl.modes import base_mode_of, custom_mode_of
from sim.sitl.wire import mavlink

M = mavlink
ADSB_FLAGS = (M.ADSB_FLAGS_VALID_COORDS | M.ADSB_FLAGS_VALID_ALTITUDE | M.ADSB_FLAGS_VALID_HEADING
              | M.ADSB_FLAGS_VALID_VELOCITY | M.ADSB_FLAGS_VALID_CALLSIGN | M.ADSB_FLAGS_SIMULATED)
CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
SENSORS = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG
           | M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_GEOFENCE)


def _ms(now_us: int) -> int:
    return (now_us // 1000) & 0xFFFFFFFF


def _cdeg(yaw_ned_rad: float) -> int:
    """Yaw (rad, NED) -> heading in centidegrees 0..35999."""
    return int(round(math.degrees(yaw_ned_rad) * 100)) % 36000


def motion_ned(v) -> tuple[float, float, float, float]:
    """(v_north, v_east m/s, yaw rad NED, yaw rate rad/s NED) of a vehicle (zero velocity on the ground); what the
    air model reports where the SITL has one (`sim.sitl.air`: latency, noise, wind)."""
    r = v.reported
    if r is not None:
        vel_enu, heading, rate_enu = (r.vel_enu_m_s if v.in_air else (0.0, 0.0)), r.heading_enu_rad, \
            r.heading_rate_enu_rad_s
    else:
        k = v.kin
        speed = k.speed_m_s if v.in_air else 0.0
        vel_enu, heading, rate_enu = frames.velocity_enu(speed, k.heading_enu_rad), k.heading_enu_rad, \
            k.heading_rate_enu_rad_s
    vel_ned = frames.enu_to_ned(vel_enu)
    yaw = float(frames.heading_enu_to_yaw_ned(heading))
    rate = float(frames.rate_enu_to_ned(rate_enu)) if v.in_air else 0.0
    return float(vel_ned[0]), float(vel_ned[1]), yaw, rate


def position_enu(v):
    """The vehicle's position as telemetry shows it (ENU m)."""
    return v.reported.pos_enu_m if v.reported is not None else v.kin.pos_enu_m


def enemy_track(v) -> tuple[tuple[float, float], float, float]:
    """(position ENU m, ground speed m/s, course rad ENU) of the enemy as telemetry shows it."""
    r = v.reported_enemy
    if r is None:
        e = v.enemy
        return e.pos_enu_m, e.speed_m_s, e.heading_enu_rad
    course = math.atan2(r.vel_enu_m_s[1], r.vel_enu_m_s[0]) if r.speed_m_s > 0 else r.heading_enu_rad
    return r.pos_enu_m, r.speed_m_s, course


def altitude_m(v) -> float:
    """Height above the origin (m): the flight altitude when in the air, 0 on the ground."""
    return v.alt_m if v.in_air else 0.0


def heartbeat(v):
    if v.lost:
        status = M.MAV_STATE_FLIGHT_TERMINATION
    else:
        status = M.MAV_STATE_ACTIVE if v.armed else M.MAV_STATE_STANDBY
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, v.flavor.mav_autopilot, base_mode_of(v.mode, v.armed),
                                       custom_mode_of(v.flavor, v.mode), status, 3)


def global_position_int(v, now_us: int):
    lat, lon = v.origin.to_deg_e7(position_enu(v))
    vn, ve, yaw, _ = motion_ned(v)
    alt = altitude_m(v)
    return M.MAVLink_global_position_int_message(
        _ms(now_us), lat, lon, int(round((v.origin.alt_msl_m + alt) * 1000)), int(round(alt * 1000)),
        int(round(vn * 100)), int(round(ve * 100)), 0, _cdeg(yaw))


def local_position_ned(v, now_us: int):
    """Position around the vehicle's EKF origin (`Vehicle.local_ned`); velocity is the world's (m/s NED)."""
    north, east = v.local_ned(position_enu(v))
    vn, ve, _, _ = motion_ned(v)
    return M.MAVLink_local_position_ned_message(_ms(now_us), north, east, -altitude_m(v), vn, ve, 0.0)


def attitude(v, now_us: int):
    _, _, yaw, rate = motion_ned(v)
    return M.MAVLink_attitude_message(_ms(now_us), 0.0, 0.0, yaw, 0.0, 0.0, rate)


def vfr_hud(v, now_us: int):
    vn, ve, yaw, _ = motion_ned(v)
    speed = math.hypot(vn, ve)
    throttle = 50 if v.in_air else 0
    return M.MAVLink_vfr_hud_message(speed, speed, _cdeg(yaw) // 100, throttle, altitude_m(v), 0.0)


def wind_estimate_ned(v) -> tuple[float, float]:
    """(north, east) m/s: the velocity of the air mass as the vehicle estimates it (`sim.sitl.air`); zero in still
    air (no air model)."""
    if v.air is None:
        return 0.0, 0.0
    east, north = (float(w) for w in v.air.wind_estimate)
    return north, east


def wind(v, now_us: int):
    """ArduPilot's WIND: the direction the wind comes FROM (deg clockwise from north) and its speed."""
    north, east = wind_estimate_ned(v)
    speed = math.hypot(north, east)
    direction = math.degrees(math.atan2(-east, -north)) % 360.0 if speed > 0 else 0.0
    return M.MAVLink_wind_message(direction, speed, 0.0)


def wind_cov(v, now_us: int):
    """PX4's WIND_COV: the wind's velocity (where the air moves TO), NED m/s; what is not modelled is NaN."""
    north, east = wind_estimate_ned(v)
    nan = float("nan")
    return M.MAVLink_wind_cov_message(now_us, north, east, 0.0, nan, nan, nan, 0.0, 0.0)


def sys_status(v, now_us: int):
    return M.MAVLink_sys_status_message(SENSORS, SENSORS, SENSORS, 100, 16000, -1, -1, 0, 0, 0, 0, 0, 0)


def gps_raw_int(v, now_us: int):
    lat, lon = v.origin.to_deg_e7(position_enu(v))
    vn, ve, _, _ = motion_ned(v)
    cog = _cdeg(math.atan2(ve, vn)) if math.hypot(vn, ve) > 0 else 65535
    return M.MAVLink_gps_raw_int_message(
        now_us, M.GPS_FIX_TYPE_3D_FIX, lat, lon, int(round((v.origin.alt_msl_m + altitude_m(v)) * 1000)),
        80, 120, int(round(math.hypot(vn, ve) * 100)), cog, 14)


def extended_sys_state(v, now_us: int):
    landed = M.MAV_LANDED_STATE_IN_AIR if v.in_air else M.MAV_LANDED_STATE_ON_GROUND
    return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, landed)


def system_time(v, now_us: int):
    return M.MAVLink_system_time_message(v.unix_start_us + now_us, _ms(now_us))


def home_position(v, now_us: int):
    lat, lon = v.origin.to_deg_e7(v.home_enu_m)
    north, east = v.local_ned(v.home_enu_m)
    return M.MAVLink_home_position_message(lat, lon, int(round(v.origin.alt_msl_m * 1000)), north, east, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, now_us)


def gps_global_origin(v, now_us: int):
    """The EKF origin: the world's south-west corner, or the vehicle's own (`--per-vehicle-origin`)."""
    if v.ekf_origin_deg is not None:
        lat, lon = (int(round(x * DEG_E7)) for x in v.ekf_origin_deg)
    else:
        lat, lon = v.origin.to_deg_e7((0.0, 0.0))
    return M.MAVLink_gps_global_origin_message(lat, lon, int(round(v.origin.alt_msl_m * 1000)), now_us)


def autopilot_version(v, now_us: int):
    version = (4 << 24) | (5 << 16) | (0 << 8) | 255  # 4.5.0 official (ArduPilot's encoding)
    return M.MAVLink_autopilot_version_message(CAPABILITIES, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                               0, 0, v.sysid)


def adsb_vehicle(v, now_us: int):
    """The enemy's track (same for every vehicle), from `v.enemy` (a Kinematics) and `v.enemy_icao`."""
    pos, speed, course = enemy_track(v)
    lat, lon = v.origin.to_deg_e7(pos)
    yaw = float(frames.heading_enu_to_yaw_ned(course))
    alt = v.origin.alt_msl_m + v.alt_m
    return M.MAVLink_adsb_vehicle_message(
        v.enemy_icao, lat, lon, M.ADSB_ALTITUDE_TYPE_GEOMETRIC, int(round(alt * 1000)), _cdeg(yaw),
        int(round(speed * 100)), 0, b"ENEMY", M.ADSB_EMITTER_TYPE_UAV, 0, ADSB_FLAGS, 0)


def enemy_local_position(v, now_us: int):
    """The enemy's track in float local NED (m), as OBSTACLE_DISTANCE_3D (obstacle_id = the low 16 bits of its
    ICAO address): ADSB_VEHICLE's 1e-7 deg integers are about 1 cm coarse, too coarse for the bridge's parity with
    the in-process env. Only on request (SET_MESSAGE_INTERVAL / REQUEST_MESSAGE)."""
    north, east = v.local_ned(enemy_track(v)[0])
    return M.MAVLink_obstacle_distance_3d_message(
        _ms(now_us), M.MAV_DISTANCE_SENSOR_RADAR, M.MAV_FRAME_LOCAL_NED, v.enemy_icao & 0xFFFF,
        north, east, -(v.alt_m), 0.0, 10_000.0)


def enemy_follow_target(v, now_us: int):
    """The enemy's velocity in float32 (m/s NED) as FOLLOW_TARGET (est_capabilities: position and velocity),
    where ADSB_VEHICLE carries cm/s and centidegrees (0.01 deg of heading is 1.5e-4 m/s across at 1 m/s: coarser
    than the rest of the wire). Only on request. timestamp = the simulated ms of the track, as the float track's."""
    pos, speed, course = enemy_track(v)
    lat, lon = v.origin.to_deg_e7(pos)
    vel_ned = frames.enu_to_ned(frames.velocity_enu(speed, course))
    return M.MAVLink_follow_target_message(
        _ms(now_us), 0b011, lat, lon, float(v.origin.alt_msl_m + v.alt_m), [float(vel_ned[0]), float(vel_ned[1]), 0.0],
        [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], v.enemy_icao)


BUILDERS = {
    M.MAVLINK_MSG_ID_HEARTBEAT: lambda v, now_us: heartbeat(v),
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    M.MAVLINK_MSG_ID_ATTITUDE: attitude,
    M.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    M.MAVLINK_MSG_ID_WIND: wind,
    M.MAVLINK_MSG_ID_WIND_COV: wind_cov,
    M.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    M.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: gps_global_origin,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    M.MAVLINK_MSG_ID_ADSB_VEHICLE: adsb_vehicle,
    M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE_3D: enemy_local_position,
    M.MAVLINK_MSG_ID_FOLLOW_TARGET: enemy_follow_target,
}
# Messages a client may stream with SET_MESSAGE_INTERVAL (the rest only on request).
STREAMABLE = frozenset(BUILDERS) - {M.MAVLINK_MSG_ID_AUTOPILOT_VERSION}
