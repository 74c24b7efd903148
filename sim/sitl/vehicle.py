"""One simulated autopilot: arming, modes, setpoints, parameters, missions and telemetry of one pursuer.

The vehicle does not move itself: each world step the server asks it for its action (`action`) and hands it
the new state (`kin`). Everything a client sends arrives in `handle`; a message for another system, a bad
setpoint or a refused command changes nothing and is counted in `counters`.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from sim import frames
from sim.config import ScenarioConfig
from sim.sitl import commands, setpoints, telemetry
from sim.sitl.fence import MissionStore
from sim.sitl.geo import Origin
from sim.sitl.link import Link
from sim.sitl.modes import Flavor, FlightMode, mode_from_custom
from sim.sitl.params import PARAM_NAMES, ParamTable, default_params
from sim.sitl.streams import group_messages
from sim.sitl.wire import AUTOPILOT_COMPONENT_ID, mavlink, text_field

M = mavlink
PX4_OFFBOARD_MIN_STREAM_US = 1_000_000   # PX4: setpoints for more than 1 s ...
PX4_OFFBOARD_MAX_GAP_US = 500_000        # ... at more than 2 Hz before OFFBOARD is accepted
RTL_ARRIVED_M = 5.0
POSITION_IDS = (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)                      # project choice: RTL circles once this close to home


@dataclass
class Kinematics:
    """A UAV's state in the world (ENU, SI)."""

    pos_enu_m: tuple[float, float]
    speed_m_s: float
    heading_enu_rad: float
    heading_rate_enu_rad_s: float = 0.0


@dataclass(frozen=True)
class VehicleSetup:
    """What every vehicle of one SITL shares."""

    cfg: ScenarioConfig
    flavor: Flavor
    origin: Origin
    alt_m: float
    unix_start_us: int
    enemy_icao: int
    per_vehicle_origin: bool = False   # each vehicle's EKF origin is its own first start point (real autopilots)


class Vehicle:
    """Autopilot state of pursuer slot `index` (system id `sysid`)."""

    def __init__(self, index: int, sysid: int, setup: VehicleSetup):
        self.index, self.sysid, self.setup = index, sysid, setup
        self.cfg, self.flavor, self.origin = setup.cfg, setup.flavor, setup.origin
        self.alt_m, self.unix_start_us, self.enemy_icao = setup.alt_m, setup.unix_start_us, setup.enemy_icao
        self.links: list[Link] = []
        self.param_names = PARAM_NAMES[setup.flavor]
        self.params = ParamTable(default_params(setup.cfg, sysid, flavor=setup.flavor))
        self.missions = MissionStore()
        self.counters: collections.Counter[str] = collections.Counter()
        self.last_refusal = ""                 # why the last bad setpoint was refused
        self.setpoint_wire: tuple[int, int] | None = None   # (coordinate_frame, type_mask) of the last one taken
        self.silenced = False                  # a test fault: no output, input dropped (a dead radio)
        self.kin = Kinematics((0.0, 0.0), 0.0, 0.0)
        self.enemy = Kinematics((0.0, 0.0), 0.0, 0.0)
        # The EKF origin (lat, lon deg, on the 1e-7 deg grid GPS_GLOBAL_ORIGIN carries): None is the world's own
        # origin (the battlefield's south-west corner); with per_vehicle_origin, this vehicle's first start point.
        self.ekf_origin_deg: tuple[float, float] | None = None
        self.wire_grid_m = frames.wire_grid_m(self.cfg.width_m, self.cfg.height_m)
        self.air = None                         # the SITL's `sim.sitl.air.Air` when it models an imperfect world
        self.reported = None                    # air.Reported: what telemetry shows of it now (None: its state)
        self.reported_enemy = None              # the same of the enemy
        self.position_sent = False              # a position went out since the last step (lockstep with an air
                                                # model waits only for vehicles whose client could answer)
        self.ekf_offset_enu_m = np.zeros(2)     # the EKF origin in the world frame (on the wire grid)
        self.reset(self.kin)

    # -- episode life -----------------------------------------------------------------------------
    def reset(self, kin: Kinematics) -> None:
        """A new episode: disarmed, STABILIZE, on the ground at the spawn point."""
        self.kin = kin
        self.home_enu_m = kin.pos_enu_m
        self.armed = False
        self.mode = FlightMode.STABILIZE
        self.in_air = False
        self.lost = False
        self.crash_requested = False           # forced disarm in flight: the server removes the UAV
        self.setpoint: setpoints.Setpoint | None = None
        self.setpoint_us = -1
        self.setpoint_fresh = False            # a setpoint arrived since the last world step (lockstep)
        self.timed_out = False
        self.sp_stream_start_us = -1           # PX4 OFFBOARD readiness
        for link in self.links:
            link.streams.set_default(M.MAVLINK_MSG_ID_ADSB_VEHICLE, self._adsb_interval_us())

    def fix_ekf_origin(self) -> None:
        """With per_vehicle_origin, set the EKF origin at the current start point, once (as a real autopilot
        does at its first GPS fix; later episodes start elsewhere and keep it)."""
        if self.setup.per_vehicle_origin and self.ekf_origin_deg is None:
            lat_e7, lon_e7 = self.origin.to_deg_e7(self.home_enu_m)
            self.ekf_origin_deg = (lat_e7 / 1e7, lon_e7 / 1e7)
            self.ekf_offset_enu_m = frames.origin_offset_enu(self.ekf_origin_deg, (self.origin.lat_deg,
                                                                                   self.origin.lon_deg),
                                                             self.wire_grid_m)

    def local_ned(self, pos_enu_m) -> tuple[float, float]:
        """(north, east) m of a world ENU position in this vehicle's local frame (around its EKF origin), on the
        wire grid (`sim.frames.wire_grid_m`), so float32 carries it exactly whatever the origin."""
        local = frames.snap_to_grid(pos_enu_m, self.wire_grid_m) - self.ekf_offset_enu_m
        north, east = frames.enu_to_ned(local)
        return float(north), float(east)

    def mark_lost(self, reason: str) -> None:
        if not self.lost:
            self.lost, self.armed, self.in_air = True, False, False
            self.statustext(M.MAV_SEVERITY_CRITICAL, f"{reason}: vehicle lost")

    @property
    def awaited(self) -> bool:
        """Lockstep waits for this vehicle's setpoint: armed, flying, in GUIDED, not timed out."""
        return self.armed and self.in_air and self.mode is FlightMode.GUIDED and not self.lost and not self.timed_out

    def lift_off(self) -> bool:
        """Take off now if armed in GUIDED (NAV_TAKEOFF, or a setpoint as PX4 OFFBOARD does), whether or not the
        episode has started: each vehicle flies on its own. Returns whether it is flying."""
        if not self.in_air and self.armed and self.mode is FlightMode.GUIDED and not self.lost:
            self.in_air = True
        return self.in_air

    @property
    def ready_for_start(self) -> bool:
        return self.armed and self.mode is FlightMode.GUIDED and not self.lost

    # -- control ------------------------------------------------------------------------------------
    def action(self, now_us: int) -> tuple[float, float]:
        """(a_v m/s^2, heading rate rad/s ENU) for the next world step, by mode."""
        cfg, k, dt = self.cfg, self.kin, self.cfg.dt_s
        if self.mode is FlightMode.GUIDED:
            timeout_us = int(self.params.get(self.param_names.setpoint_timeout_s) * 1e6)
            if self.setpoint is not None and not self.timed_out and now_us - self.setpoint_us > timeout_us:
                self.timed_out = True
                self.statustext(M.MAV_SEVERITY_WARNING, "failsafe: GUIDED setpoint timeout, holding")
            if self.setpoint is not None and not self.timed_out:
                wind = self.air.wind_m_s() if self.air is not None and self.air.options.windy else None
                return setpoints.to_action(self.setpoint, k.speed_m_s, k.heading_enu_rad, dt, wind)
        elif self.mode is FlightMode.STABILIZE:
            return 0.0, 0.0
        elif self.mode is FlightMode.RTL:
            dx = self.home_enu_m[0] - k.pos_enu_m[0]
            dy = self.home_enu_m[1] - k.pos_enu_m[1]
            if dx * dx + dy * dy > RTL_ARRIVED_M ** 2:
                return setpoints.goto_action(k.pos_enu_m, k.speed_m_s, k.heading_enu_rad, self.home_enu_m,
                                             cfg.pursuer_speed_max_m_s, dt)
        return setpoints.hold_action(k.speed_m_s, cfg.pursuer_speed_min_m_s, cfg.heading_rate_max_rad_s, dt)

    def set_mode(self, mode: FlightMode, now_us: int) -> str | None:
        """Switch mode; returns the reason when refused."""
        if self.lost:
            return "vehicle lost"
        if mode is FlightMode.GUIDED and self.flavor is Flavor.PX4 and not self._offboard_stream_ok(now_us):
            return "OFFBOARD needs setpoints for > 1 s at > 2 Hz first"
        if mode is not self.mode:
            if mode is FlightMode.GUIDED and self.flavor is Flavor.ARDUPILOT:
                self.setpoint, self.setpoint_us = None, -1   # ArduPilot: hold until the first setpoint
            self.timed_out = False
            self.mode = mode
            self.statustext(M.MAV_SEVERITY_INFO, f"mode {mode.value}")
        return None

    def _offboard_stream_ok(self, now_us: int) -> bool:
        return (self.setpoint_us >= 0 and now_us - self.setpoint_us <= PX4_OFFBOARD_MAX_GAP_US
                and now_us - self.sp_stream_start_us > PX4_OFFBOARD_MIN_STREAM_US)

    # -- messages in --------------------------------------------------------------------------------
    def handle(self, msg, link: Link, now_us: int) -> None:
        if self.silenced:
            self.counters["dropped_silenced"] += 1
            return
        name = msg.get_type()
        handler = _HANDLERS.get(name)
        if handler is Vehicle._on_setpoint and self.air is not None and self.air.setpoint_lost():
            self.setpoint_fresh = True          # lost on the way (`sim.sitl.air`): lockstep does not wait for it;
            return                              # the vehicle keeps flying its last setpoint
        if handler is None:
            self.counters["ignored_" + name.lower()] += 1
            return
        if not self._for_me(msg):
            self.counters["other_target"] += 1
            return
        handler(self, msg, link, now_us)

    def _for_me(self, msg) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.sysid) and component in (0, AUTOPILOT_COMPONENT_ID)

    def _on_setpoint(self, msg, link: Link, now_us: int) -> None:
        try:
            sp = setpoints.decode(msg)
        except setpoints.SetpointError as err:
            self.counters["bad_setpoint"] += 1
            self.last_refusal = str(err)
            return
        if self.flavor is Flavor.ARDUPILOT and self.mode is not FlightMode.GUIDED:
            self.counters["setpoint_ignored_mode"] += 1
            return
        if self.setpoint_us < 0 or now_us - self.setpoint_us > PX4_OFFBOARD_MAX_GAP_US:
            self.sp_stream_start_us = now_us
        self.setpoint, self.setpoint_us, self.setpoint_fresh = sp, now_us, True
        self.lift_off()
        self.setpoint_wire = (int(msg.coordinate_frame), int(msg.type_mask))
        self.counters[f"setpoint_mask_0x{int(msg.type_mask):04X}"] += 1
        if self.timed_out:
            self.timed_out = False
            self.statustext(M.MAV_SEVERITY_INFO, "setpoints resumed")
        self.counters["setpoint"] += 1

    def _on_set_mode(self, msg, link: Link, now_us: int) -> None:
        mode = mode_from_custom(self.flavor, int(msg.custom_mode))
        if not int(msg.base_mode) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or mode is None:
            result = M.MAV_RESULT_UNSUPPORTED
        else:
            result = M.MAV_RESULT_ACCEPTED if self.set_mode(mode, now_us) is None else M.MAV_RESULT_DENIED
        if result != M.MAV_RESULT_ACCEPTED:
            self.counters["refused_command"] += 1
        link.send(M.MAVLink_command_ack_message(M.MAVLINK_MSG_ID_SET_MODE, result, 0, 0,
                                                msg.get_srcSystem(), msg.get_srcComponent()))

    def _on_command(self, msg, link: Link, now_us: int) -> None:
        commands.handle(self, msg, link, now_us)

    def _on_request_data_stream(self, msg, link: Link, now_us: int) -> None:
        ids = group_messages(int(msg.req_stream_id))
        if ids is None:
            self.counters["bad_stream_request"] += 1
            return
        rate = float(msg.req_message_rate) if msg.start_stop else 0.0
        for msg_id in ids:
            link.streams.set_rate_hz(msg_id, rate)

    def _on_param_request_list(self, msg, link: Link, now_us: int) -> None:
        for index, param in enumerate(self.params):
            link.send(self.params.value_message(index, param))

    def _on_param_request_read(self, msg, link: Link, now_us: int) -> None:
        found = self.params.find(text_field(msg.param_id), int(msg.param_index))
        if found is None:
            self.counters["unknown_param"] += 1
            return
        link.send(self.params.value_message(*found))

    def _on_param_set(self, msg, link: Link, now_us: int) -> None:
        name = text_field(msg.param_id)
        result = self.params.set(name, float(msg.param_value))
        if isinstance(result, str):
            self.counters["refused_param_set"] += 1
            found = self.params.find(name)
            if found is None:
                return                     # unknown name: no reply, as ArduPilot
            self.statustext(M.MAV_SEVERITY_WARNING, f"param refused: {result}"[:50])
        else:
            found = result
            if name == "ADSB_RATE":
                for each in self.links:
                    each.streams.set_default(M.MAVLINK_MSG_ID_ADSB_VEHICLE, self._adsb_interval_us())
        for each in self.links:           # every link learns the (new or unchanged) value
            each.send(self.params.value_message(*found))

    def _on_mission_request_list(self, msg, link: Link, now_us: int) -> None:
        reply, ok = self.missions.count_reply(msg, _sender(msg))
        self.counters["mission_count" if ok else "mission_refused"] += 1
        link.send(reply)

    def _on_mission_request(self, msg, link: Link, now_us: int) -> None:
        reply, ok = self.missions.item_reply(msg, _sender(msg), as_int=msg.get_type() == "MISSION_REQUEST_INT")
        if not ok:
            self.counters["mission_refused"] += 1
        link.send(reply)

    def _on_mission_upload(self, msg, link: Link, now_us: int) -> None:
        self.counters["mission_refused"] += 1
        link.send(self.missions.ack(_sender(msg), M.MAV_MISSION_DENIED, int(getattr(msg, "mission_type", 0))))

    def _on_mission_ack(self, msg, link: Link, now_us: int) -> None:
        self.counters["mission_ack"] += 1

    def _on_timesync(self, msg, link: Link, now_us: int) -> None:
        if msg.tc1 == 0:
            link.send(M.MAVLink_timesync_message(now_us * 1000, msg.ts1))

    def _on_heartbeat(self, msg, link: Link, now_us: int) -> None:
        self.counters["gcs_heartbeat"] += 1

    # -- messages out -------------------------------------------------------------------------------
    def _adsb_interval_us(self) -> int:
        rate = self.params.get("ADSB_RATE")
        return int(round(1e6 / rate)) if rate > 0 else -1

    def add_link(self, link: Link, stream_all_hz: float = 0.0) -> None:
        link.streams.set_default(M.MAVLINK_MSG_ID_ADSB_VEHICLE, self._adsb_interval_us())
        if self.air is not None:
            link.streams.min_interval_us = int(round(self.air.options.telemetry_period_s * 1e6))
        if stream_all_hz > 0:
            for msg_id in group_messages(M.MAV_DATA_STREAM_ALL):
                link.streams.set_rate_hz(msg_id, stream_all_hz)
        self.links.append(link)
        link.send(telemetry.heartbeat(self))

    def build(self, msg_id: int, now_us: int):
        return telemetry.BUILDERS[msg_id](self, now_us)

    def send_heartbeat(self) -> None:
        if self.silenced:
            return
        msg = telemetry.heartbeat(self)
        for link in self.links:
            link.send(msg)

    def emit_due(self, now_us: int) -> None:
        """Send every stream due on every link; a message is built once per call and packed per link.
        ADSB_VEHICLE goes first, so a client knows the track preceding a vehicle's own messages is current."""
        if self.silenced:
            return
        built: dict[int, object] = {}
        for link in self.links:
            due = link.streams.due(now_us)
            if not due:
                continue
            if M.MAVLINK_MSG_ID_ADSB_VEHICLE in due:
                due.remove(M.MAVLINK_MSG_ID_ADSB_VEHICLE)
                due.insert(0, M.MAVLINK_MSG_ID_ADSB_VEHICLE)
            for msg_id in due:
                msg = built.get(msg_id)
                if msg is None:
                    msg = built[msg_id] = self.build(msg_id, now_us)
                copies = 1 if self.air is None else self.air.copies()
                for _ in range(copies):
                    link.send(msg)
                if copies and msg_id in POSITION_IDS:
                    self.position_sent = True

    def statustext(self, severity: int, text: str) -> None:
        if self.silenced:
            return
        msg = M.MAVLink_statustext_message(severity, text[:50].encode("ascii", errors="replace"))
        for link in self.links:
            link.send(msg)

    def drop_closed_links(self) -> None:
        self.links = [link for link in self.links if not link.closed]


def _sender(msg) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()


_HANDLERS = {
    "HEARTBEAT": Vehicle._on_heartbeat,
    "SET_POSITION_TARGET_LOCAL_NED": Vehicle._on_setpoint,
    "SET_POSITION_TARGET_GLOBAL_INT": Vehicle._on_setpoint,
    "SET_MODE": Vehicle._on_set_mode,
    "COMMAND_LONG": Vehicle._on_command,
    "COMMAND_INT": Vehicle._on_command,
    "REQUEST_DATA_STREAM": Vehicle._on_request_data_stream,
    "PARAM_REQUEST_LIST": Vehicle._on_param_request_list,
    "PARAM_REQUEST_READ": Vehicle._on_param_request_read,
    "PARAM_SET": Vehicle._on_param_set,
    "MISSION_REQUEST_LIST": Vehicle._on_mission_request_list,
    "MISSION_REQUEST_INT": Vehicle._on_mission_request,
    "MISSION_REQUEST": Vehicle._on_mission_request,
    "MISSION_COUNT": Vehicle._on_mission_upload,
    "MISSION_CLEAR_ALL": Vehicle._on_mission_upload,
    "MISSION_ACK": Vehicle._on_mission_ack,
    "TIMESYNC": Vehicle._on_timesync,
}
HANDLED_MESSAGES = frozenset(_HANDLERS)      # the message names a vehicle handles; it counts and ignores others
