"""A vehicle's parameters: a small, real set served with PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET.

The world's limits (speeds, acceleration, turn rate, time step) come from the scenario and are read-only: they
are the limits the policy was trained with. A PARAM_SET on a read-only name, or a value outside a parameter's
range, is refused: the vehicle answers with the unchanged PARAM_VALUE, as ArduPilot does.
Integer parameters travel as the float of their value (ArduPilot's encoding) with an INT param_type.

Names: what each autopilot calls a thing the SITL models lives here once (`ParamNames`, by flavour); the SIM_*
limits are the project's own names under both, from the MAVLink contract's table (`sim.mavlink.params`, which
the bridge reads too). The fence as ArduPilot describes it (FENCE_ENABLE / FENCE_TYPE / FENCE_ACTION /
FENCE_RADIUS) or PX4 (GF_ACTION / GF_MAX_HOR_DIST), and PX4's own limit names (MPC_XY_VEL_MAX, MPC_ACC_HOR_MAX,
MPC_YAWRAUTO_MAX), are read-only reports of the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.config import ScenarioConfig
from sim.mavlink.params import LIMIT_PARAM_DOCS, LIMIT_PARAMS, PA_RADIUS_PARAM
from sim.sitl.modes import Flavor
from sim.sitl.wire import mavlink


@dataclass
class Param:
    name: str            # at most 16 characters
    value: float
    is_int: bool
    writable: bool
    lo: float
    hi: float
    doc: str

    @property
    def param_type(self) -> int:
        return mavlink.MAV_PARAM_TYPE_INT32 if self.is_int else mavlink.MAV_PARAM_TYPE_REAL32


GUID_TIMEOUT_DEFAULT_S = 3.0   # ArduPilot's GUID_TIMEOUT default (also used for PX4's COM_OF_LOSS_T, whose own is 1 s)
ADSB_RATE_DEFAULT_HZ = 2.0     # project choice

# ArduPilot AC_Fence: FENCE_TYPE bits (1 max altitude, 2 circle around home, 4 polygon: the inclusion/exclusion
# zones, where the NFZ exclusion circles live); FENCE_ACTION 0 = report only (the autopilot takes no recovery
# action: a UAV that crosses is lost in the world, and the SITL reports it); Copter has no "terminate" action.
ARDUPILOT_FENCE_TYPE_POLYGON = 4
ARDUPILOT_FENCE_ACTION_REPORT_ONLY = 0
# PX4 geofence: GF_ACTION 4 = flight termination, which is what a crossing does here (FLIGHT_TERMINATION).
PX4_GF_ACTION_TERMINATE = 4


@dataclass(frozen=True)
class ParamNames:
    """The names of what the SITL models that differ between autopilots."""

    sysid: str                 # this vehicle's MAVLink system id
    setpoint_timeout_s: str    # s without an external setpoint before the vehicle holds


PARAM_NAMES = {
    Flavor.ARDUPILOT: ParamNames(sysid="SYSID_THISMAV", setpoint_timeout_s="GUID_TIMEOUT"),
    Flavor.PX4: ParamNames(sysid="MAV_SYS_ID", setpoint_timeout_s="COM_OF_LOSS_T"),
}


def default_params(cfg: ScenarioConfig, sysid: int, n_fence: int = 0, n_rally: int = 0,
                   pa_radius_m: float = 0.0, flavor: Flavor = Flavor.ARDUPILOT) -> list[Param]:
    """The parameter list of one vehicle, in PARAM_VALUE index order."""
    names = PARAM_NAMES[flavor]
    return [
        Param(names.sysid, sysid, True, False, 1, 255, "this vehicle's MAVLink system id"),
        Param(names.setpoint_timeout_s, GUID_TIMEOUT_DEFAULT_S, False, True, 0.1, 60.0,
              "s without a GUIDED (OFFBOARD) setpoint before the vehicle holds"),
        Param("ADSB_RATE", ADSB_RATE_DEFAULT_HZ, False, True, 0.0, 50.0,
              "Hz of ADSB_VEHICLE reports of the enemy on every link (0: only when requested)"),
    ] + [
        Param(name, getattr(cfg, fld), False, False, 0.0, 1e9, LIMIT_PARAM_DOCS[name])
        for name, fld in LIMIT_PARAMS.items()
    ] + [
        Param("FENCE_TOTAL", n_fence, True, False, 0, 1e9, "fence items (NFZ exclusion circles)"),
        Param("RALLY_TOTAL", n_rally, True, False, 0, 1e9, "rally points (the protected asset)"),
        Param(PA_RADIUS_PARAM, pa_radius_m, False, False, 0.0, 1e9, "m radius of the protected asset (rally point 0)"),
    ] + (_ardupilot_params() if flavor is Flavor.ARDUPILOT else _px4_params(cfg))


def _ardupilot_params() -> list[Param]:
    return [
        Param("FENCE_ENABLE", 1, True, False, 0, 1, "the world always enforces its NFZs and battlefield edge"),
        Param("FENCE_TYPE", ARDUPILOT_FENCE_TYPE_POLYGON, True, False, 0, 15,
              "bit 4: inclusion/exclusion zones (the NFZ circles of the fence items); no circle fence"),
        Param("FENCE_ACTION", ARDUPILOT_FENCE_ACTION_REPORT_ONLY, True, False, 0, 7,
              "report only: a UAV that crosses a fence is lost in the world"),
        Param("FENCE_RADIUS", 0.0, False, False, 0.0, 1e9,
              "m from home to the nearest battlefield edge (a circle fence inside the battlefield; not enabled)"),
    ]


def _px4_params(cfg: ScenarioConfig) -> list[Param]:
    return [
        Param("GF_ACTION", PX4_GF_ACTION_TERMINATE, True, False, 0, 5,
              "flight termination: a UAV that crosses an NFZ or the battlefield edge is lost"),
        Param("GF_MAX_HOR_DIST", 0.0, False, False, 0.0, 1e9,
              "m from home before a geofence action; 0: disabled (the battlefield is a rectangle, not a radius)"),
        Param("MPC_XY_VEL_MAX", cfg.pursuer_speed_max_m_s, False, False, 0.0, 1e9, "m/s maximum horizontal speed"),
        Param("MPC_ACC_HOR_MAX", cfg.accel_max_m_s2, False, False, 0.0, 1e9, "m/s^2 maximum horizontal acceleration"),
        Param("MPC_YAWRAUTO_MAX", math.degrees(cfg.heading_rate_max_rad_s), False, False, 0.0, 1e9,
              "deg/s maximum yaw rate (PX4's unit; SIM_YAWRATE_MAX is the same in rad/s)"),
    ]


def episode_values(flavor: Flavor, cfg: ScenarioConfig, home_enu_m: tuple[float, float], n_fence: int,
                   n_rally: int, pa_radius_m: float) -> dict[str, float]:
    """The read-only values that change with each episode's world (home is the vehicle's spawn point, ENU m from
    the battlefield's south-west corner)."""
    values = {"FENCE_TOTAL": n_fence, "RALLY_TOTAL": n_rally, PA_RADIUS_PARAM: pa_radius_m}
    if flavor is Flavor.ARDUPILOT:
        x_m, y_m = home_enu_m
        values["FENCE_RADIUS"] = max(0.0, min(x_m, cfg.width_m - x_m, y_m, cfg.height_m - y_m))
    return values


class ParamTable:
    """Parameters by name and index."""

    def __init__(self, params: list[Param]):
        self._params = list(params)
        self._by_name = {p.name: p for p in self._params}
        if len(self._by_name) != len(self._params) or any(len(p.name) > 16 for p in self._params):
            raise ValueError("parameter names must be unique and at most 16 characters")

    def __len__(self) -> int:
        return len(self._params)

    def __iter__(self):
        return iter(self._params)

    def get(self, name: str) -> float:
        return self._by_name[name].value

    def find(self, name: str | None = None, index: int = -1) -> tuple[int, Param] | None:
        """(index, param) by name, or by index when index >= 0; None if there is none."""
        if index >= 0:
            return (index, self._params[index]) if index < len(self._params) else None
        param = self._by_name.get(name or "")
        return None if param is None else (self._params.index(param), param)

    def set(self, name: str, value: float) -> tuple[int, Param] | str:
        """Set a writable parameter; returns (index, param), or a reason string when refused."""
        found = self.find(name)
        if found is None:
            return f"unknown parameter {name!r}"
        _, param = found
        if not param.writable:
            return f"{name} is read-only"
        if not math.isfinite(value) or not param.lo <= value <= param.hi:
            return f"{name} = {value!r} outside [{param.lo}, {param.hi}]"
        param.value = float(round(value)) if param.is_int else float(value)
        return found

    def update(self, name: str, value: float) -> None:
        """Change a value from the simulator side (read-only ones included), e.g. per episode."""
        self._by_name[name].value = float(value)

    def value_message(self, index: int, param: Param) -> mavlink.MAVLink_param_value_message:
        return mavlink.MAVLink_param_value_message(
            param.name.encode("ascii"), float(param.value), param.param_type, len(self._params), index)
