"""Parameters, streams and modes: the tables behind the protocol."""

from sim.config import ScenarioConfig
from sim.sitl.modes import Flavor, FlightMode, custom_mode_of, mode_from_custom, mode_from_do_set_mode
from sim.sitl.params import ParamTable, default_params
from sim.sitl.streams import StreamTable
from sim.sitl.wire import mavlink as M


def test_params_set_and_refuse():
    table = ParamTable(default_params(ScenarioConfig(), 2))
    assert table.get("SYSID_THISMAV") == 2 and table.get("GUID_TIMEOUT") == 3.0
    assert table.set("GUID_TIMEOUT", 1.5)[1].value == 1.5
    assert "read-only" in table.set("SIM_SPD_MAX", 9.0) and table.get("SIM_SPD_MAX") == 2.5
    assert "outside" in table.set("GUID_TIMEOUT", float("nan")) and table.get("GUID_TIMEOUT") == 1.5
    assert "unknown" in table.set("NOPE", 1.0)
    index, param = table.find("ADSB_RATE")
    msg = table.value_message(index, param)
    assert msg.param_count == len(table) and msg.param_index == index


def test_streams_on_grid_and_missed():
    t = StreamTable()
    t.set_rate_hz(33, 10)                      # 100 ms
    assert t.due(0) == [33] and t.due(50_000) == [] and t.due(100_000) == [33]
    assert t.due(450_000) == [33] and t.missed == 2    # 200 and 300 ms passed without a send (400 late)
    t.set_interval(33, -1)
    assert t.due(10_000_000) == [] and t.next_due_us() is None


def test_modes_both_flavours():
    assert custom_mode_of(Flavor.ARDUPILOT, FlightMode.GUIDED) == 4
    assert custom_mode_of(Flavor.PX4, FlightMode.GUIDED) == 6 << 16
    for flavor in Flavor:
        for mode in FlightMode:
            assert mode_from_custom(flavor, custom_mode_of(flavor, mode)) is mode
    assert mode_from_do_set_mode(Flavor.PX4, 1, 6, 0) is FlightMode.GUIDED
    assert mode_from_do_set_mode(Flavor.ARDUPILOT, 0, 4, 0) is None      # no CUSTOM_MODE_ENABLED
    assert mode_from_custom(Flavor.ARDUPILOT, M.COPTER_MODE_FLIP) is None
