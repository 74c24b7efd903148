"""Before flying: every vehicle answers, is an autopilot we know, reports its EKF origin (or its GPS position) so
it can be placed in the battlefield frame, streams what the bridge needs, serves the fence and the PA, and flies
the limits the policy was trained with."""

from __future__ import annotations

import math

from bridge.autopilot import Autopilot, identify
from bridge.errors import BridgeError, SpecMismatch, UnknownAutopilot, VehicleNotAnswering
from bridge.mission import Field, download, field_from_items
from bridge.placement import Source, place_vehicles
from bridge.swarm_link import SwarmLink
from bridge.wire import AUTOPILOT_COMPID, mavlink as M, text_field
from sim import frames
from sim.config import ScenarioConfig
from sim.mavlink.params import LIMIT_PARAMS    # the vehicle's parameter for each scenario limit (the SITL serves them)

STREAMS = (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
           M.MAVLINK_MSG_ID_ADSB_VEHICLE, M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE_3D, M.MAVLINK_MSG_ID_FOLLOW_TARGET)
REQUIRED_STREAMS = (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_ATTITUDE)


def await_heartbeats(link: SwarmLink, timeout_s: float) -> None:
    """Every link shows an autopilot HEARTBEAT (component 1) within timeout_s, each from another system id."""
    link.wait(lambda: all(v.sysid is not None or link.links[v.slot].closed for v in link.vehicles), timeout_s)
    silent = [v for v in link.vehicles if v.sysid is None]
    if silent:
        names = ", ".join(v.url + (f" ({link.links[v.slot].close_reason})" if link.links[v.slot].closed else "")
                          for v in silent)
        raise VehicleNotAnswering(f"no autopilot HEARTBEAT within {timeout_s:g} s from {names}")
    seen: dict[int, str] = {}
    for v in link.vehicles:
        if v.sysid in seen:
            raise BridgeError(f"{seen[v.sysid]} and {v.url} both reach system id {v.sysid}: name each vehicle once")
        seen[v.sysid] = v.url


def identify_all(link: SwarmLink) -> None:
    """Identify every vehicle's autopilot; UnknownAutopilot for the first one that is neither (after the rest are
    identified, so they can still be held)."""
    errors = []
    for v in link.vehicles:
        try:
            v.autopilot = identify(v.heartbeat, f"{v.name} ({v.url})")
        except UnknownAutopilot as err:
            errors.append(err)
    if errors:
        raise errors[0]


def request_streams(link: SwarmLink, period_s: float) -> dict[str, bool]:
    """SET_MESSAGE_INTERVAL for each stream on every vehicle (ArduPilot also gets REQUEST_DATA_STREAM where the
    interval is refused); GLOBAL_POSITION_INT too from a vehicle placed by it (`bridge.placement`). Returns which
    optional streams every vehicle accepted."""
    interval_us = int(round(period_s * 1e6))
    calls = [(v, M.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us)) for v in link.vehicles
             for msg_id in STREAMS + _position_stream(v) + _wind_stream(v)]
    results = link.command_all(calls)
    ok = {(c[0].slot, c[2][0]): r == M.MAV_RESULT_ACCEPTED for c, r in zip(calls, results)}
    rate_hz = max(1, int(round(1.0 / period_s)))
    for v in link.vehicles:
        if all(ok[(v.slot, m)] for m in REQUIRED_STREAMS + _position_stream(v)):
            continue
        if v.autopilot is not Autopilot.ARDUPILOT:
            raise BridgeError(f"{v.name}: refused to stream LOCAL_POSITION_NED / ATTITUDE (SET_MESSAGE_INTERVAL)")
        for stream in (M.MAV_DATA_STREAM_POSITION, M.MAV_DATA_STREAM_EXTRA1, M.MAV_DATA_STREAM_EXTENDED_STATUS):
            link.send(v, M.MAVLink_request_data_stream_message(v.sysid, AUTOPILOT_COMPID, stream, rate_hz, 1))
    return {"landed_state": all(ok[(v.slot, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE)] for v in link.vehicles),
            "enemy_local": all(ok[(v.slot, M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE_3D)] for v in link.vehicles),
            "wind": all(ok[(v.slot, _wind_stream(v)[0])] for v in link.vehicles)}


def _wind_stream(v) -> tuple[int, ...]:
    """The wind estimate each autopilot sends: ArduPilot's WIND, PX4's WIND_COV (optional: without it the bridge
    flies over the ground, `bridge.vehicle.Sample.flown`)."""
    return (M.MAVLINK_MSG_ID_WIND_COV,) if v.autopilot is Autopilot.PX4 else (M.MAVLINK_MSG_ID_WIND,)


def _position_stream(v) -> tuple[int, ...]:
    placed_globally = v.placement is not None and v.placement.source is Source.GLOBAL_POSITION
    return (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,) if placed_globally else ()


def fetch_origins(link: SwarmLink, timeout_s: float = 1.5) -> list[tuple[float, float] | None]:
    """The EKF origin (GPS_GLOBAL_ORIGIN, lat/lon deg) each vehicle reports, in link order; None for a vehicle that
    gives none within timeout_s."""
    for v in link.vehicles:
        link.send(v, M.MAVLink_command_long_message(v.sysid, AUTOPILOT_COMPID, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                                    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0))
    has = lambda v: any(m.get_type() == "GPS_GLOBAL_ORIGIN" for m in v.replies)  # noqa: E731
    link.wait(lambda: all(has(v) for v in link.vehicles), timeout_s)
    origins: list[tuple[float, float] | None] = []
    for v in link.vehicles:
        msg = link.take_reply(v, lambda m: m.get_type() == "GPS_GLOBAL_ORIGIN")
        origins.append(None if msg is None else (msg.latitude / 1e7, msg.longitude / 1e7))
    return origins


def place(link: SwarmLink, cfg: ScenarioConfig, battlefield_deg: tuple[float, float] | None = None,
          timeout_s: float = 1.5) -> tuple[float, float]:
    """Place every vehicle in the battlefield frame (`bridge.placement`): sets each vehicle's and the enemy track's
    placements; returns the battlefield's south-west corner (lat, lon deg)."""
    origins = fetch_origins(link, timeout_s)
    corner, placements = place_vehicles(origins, [v.name for v in link.vehicles],
                                        frames.wire_grid_m(cfg.width_m, cfg.height_m), battlefield_deg)
    for v, placement in zip(link.vehicles, placements):
        v.placement = placement
        link.enemy.placements[v.sysid] = placement
    return corner


def read_params(link: SwarmLink, names: list[str], timeout_s: float = 0.5) -> dict[int, dict[str, float]]:
    """Parameters by vehicle (sysid -> name -> value); names a vehicle does not have are absent."""
    for v in link.vehicles:
        for name in names:
            link.send(v, M.MAVLink_param_request_read_message(v.sysid, AUTOPILOT_COMPID, name.encode(), -1))
    found: dict[int, dict[str, float]] = {v.sysid: {} for v in link.vehicles}

    def collect() -> bool:
        for v in link.vehicles:
            while True:
                msg = link.take_reply(v, lambda m: m.get_type() == "PARAM_VALUE")
                if msg is None:
                    break
                found[v.sysid][text_field(msg.param_id)] = float(msg.param_value)
        return all(len(found[v.sysid]) >= len(names) for v in link.vehicles)

    link.wait(collect, timeout_s)
    return found


def check_limits(params: dict[int, dict[str, float]], cfg: ScenarioConfig) -> list[str]:
    """SpecMismatch when a vehicle flies other limits than the scenario; returns notes on vehicles without them."""
    notes = []
    for sysid, values in params.items():
        if not any(name in values for name in LIMIT_PARAMS):
            notes.append(f"vehicle {sysid} does not report its limits (no SIM_* parameters): make sure it flies "
                         f"the scenario's ({cfg.pursuer_speed_min_m_s}-{cfg.pursuer_speed_max_m_s} m/s, "
                         f"{cfg.accel_max_m_s2} m/s^2, {cfg.heading_rate_max_rad_s:.3f} rad/s)")
            continue
        for name, fld in LIMIT_PARAMS.items():
            want = getattr(cfg, fld)
            if name in values and not math.isclose(values[name], want, rel_tol=1e-5, abs_tol=1e-6):
                raise SpecMismatch(f"vehicle {sysid} flies {name} = {values[name]:g} but the scenario the policy "
                                   f"expects has {fld} = {want:g}: the policy would see observations it was not "
                                   f"trained on (pass the scenario the vehicles fly)")
    return notes


def download_field(link: SwarmLink, origin_deg: tuple[float, float], pa_radius_m: float) -> Field:
    """Fence and rally point from the first vehicle (every vehicle of a swarm serves the same ones)."""
    v = link.vehicles[0]
    fence = download(link, v, M.MAV_MISSION_TYPE_FENCE)
    rally = download(link, v, M.MAV_MISSION_TYPE_RALLY)
    return field_from_items(fence, rally, origin_deg, pa_radius_m, v.name)
