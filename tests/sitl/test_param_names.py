"""Each autopilot's own parameter names, read back over real MAVLink (PARAM_REQUEST_LIST / PARAM_REQUEST_READ):
ArduPilot's FENCE_* from the served battlefield, PX4's MAV_SYS_ID, COM_OF_LOSS_T, GF_* and MPC_* under --px4."""

import math
import time

import pytest

from sim.sitl.modes import Flavor
from sim.sitl.wire import mavlink as M
from tests.sitl.client import Client


def _all_params(c: Client, sysid: int, n: int) -> dict[str, object]:
    c.send(M.MAVLink_param_request_list_message(sysid, 1))
    values = [c.recv("PARAM_VALUE") for _ in range(n)]
    assert sorted(v.param_index for v in values) == list(range(n)) and {v.param_count for v in values} == {n}
    return {v.param_id: v for v in values}


def _read(c: Client, sysid: int, name: str):
    c.send(M.MAVLink_param_request_read_message(sysid, 1, name.encode(), -1))
    return c.recv("PARAM_VALUE", lambda m: m.param_id == name)


def _no_answer(c: Client, sysid: int, name: str) -> bool:
    c.send(M.MAVLink_param_request_read_message(sysid, 1, name.encode(), -1))
    try:
        c.recv("PARAM_VALUE", lambda m: m.param_id == name, timeout_s=0.5)
    except TimeoutError:
        return True
    return False


def test_ardupilot_fence_params_describe_the_served_battlefield(serve, cfg):
    sitl = serve(n_pursuers=3, speedup=10)
    c = Client(sitl.endpoints[2]["tcp"])
    params = _all_params(c, 3, len(sitl.vehicles[2].params))
    assert params["FENCE_ENABLE"].param_value == 1 and params["FENCE_ENABLE"].param_type == M.MAV_PARAM_TYPE_INT32
    assert params["FENCE_TYPE"].param_value == 4          # zones (the NFZ exclusion circles), no circle fence
    assert params["FENCE_ACTION"].param_value == 0        # report only: the world removes a UAV that crosses
    assert params["FENCE_TOTAL"].param_value == int(sitl.world().nfz_present[0].sum())
    x_m, y_m = sitl.world().pos_m[0, 2]                    # vehicle 3's home, ENU from the south-west corner
    edge_m = min(x_m, cfg.width_m - x_m, y_m, cfg.height_m - y_m)
    assert _read(c, 3, "FENCE_RADIUS").param_value == pytest.approx(edge_m, abs=1e-3)
    assert _read(c, 3, "SYSID_THISMAV").param_value == 3
    c.send(M.MAVLink_param_set_message(3, 1, b"FENCE_ACTION", 4, M.MAV_PARAM_TYPE_INT32))   # read-only
    assert c.recv("PARAM_VALUE", lambda m: m.param_id == "FENCE_ACTION").param_value == 0
    assert _no_answer(c, 3, "GF_ACTION") and _no_answer(c, 3, "MAV_SYS_ID")


def test_px4_names_under_px4(serve, cfg):
    sitl = serve(n_pursuers=2, speedup=10, flavor=Flavor.PX4)
    c = Client(sitl.endpoints[1]["tcp"])
    params = _all_params(c, 2, len(sitl.vehicles[1].params))
    assert params["MAV_SYS_ID"].param_value == 2
    assert params["COM_OF_LOSS_T"].param_value == 3.0
    assert params["GF_ACTION"].param_value == 4           # flight termination, as a crossing ends here
    assert params["GF_MAX_HOR_DIST"].param_value == 0.0   # disabled: the battlefield is no radius from home
    assert params["MPC_XY_VEL_MAX"].param_value == pytest.approx(cfg.pursuer_speed_max_m_s)
    assert params["MPC_ACC_HOR_MAX"].param_value == pytest.approx(cfg.accel_max_m_s2)
    assert params["MPC_YAWRAUTO_MAX"].param_value == pytest.approx(math.degrees(cfg.heading_rate_max_rad_s), rel=1e-6)
    assert params["SIM_SPD_MAX"].param_value == pytest.approx(cfg.pursuer_speed_max_m_s)   # the bridge reads these
    assert not {"SYSID_THISMAV", "GUID_TIMEOUT", "FENCE_ENABLE", "FENCE_RADIUS"} & set(params)
    assert _no_answer(c, 2, "GUID_TIMEOUT")


def test_px4_com_of_loss_t_is_the_offboard_timeout(serve):
    sitl = serve(speedup=1, flavor=Flavor.PX4, enemy_delay_s=0.0)
    c = Client(sitl.endpoints[0]["tcp"])
    c.send(M.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 0.5, M.MAV_PARAM_TYPE_REAL32))
    assert c.recv("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T").param_value == 0.5
    c.arm()
    for _ in range(60):                                   # 50 Hz for 1.2 s: OFFBOARD may start
        c.velocity_yaw(1, 1.0, 0.0, 0.0)
        time.sleep(0.02)
    assert c.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0) == M.MAV_RESULT_ACCEPTED
    sent = time.monotonic()
    c.recv("STATUSTEXT", lambda m: "timeout" in m.text, timeout_s=5)
    assert time.monotonic() - sent < 2.0                  # 0.5 s, far under the 3 s default
    assert sitl.vehicles[0].timed_out
