"""The logging-cost figure of `swarm bench log`: a lockstep SITL + bridge episode flown with and without logging in
the same run (real sockets, a real MCAP file), the same episode each time."""

from swarm.bench.log import fly_once, run_flight_log_cost


def test_flight_log_cost_flies_the_same_episode_with_and_without_logging():
    result = run_flight_log_cost(rounds=1, n_pursuers=3, time_limit_s=6.0, rrd=False)
    off, on = result["conditions"]["off"], result["conditions"]["mcap"]
    assert result["same_episode"] and off["ticks"] == on["ticks"] and 8 <= off["ticks"][0] <= 12
    assert off["messages_per_run"] == 0 and on["messages_per_run"] > 20 * on["ticks"][0] and on["dropped"] == 0
    assert off["median_wall_s"] > 0 and on["cost"] == on["median_wall_s"] / off["median_wall_s"] - 1
    assert result["meets_target"] == (result["cost"] <= 0.10)
    assert on["median_writer_cpu_s"] > 0 and off["median_writer_cpu_s"] == 0
    assert on["cost_paired"] == on["walls_s"][0] / off["walls_s"][0] - 1     # one round: the same ratio


def test_the_logged_flight_is_a_complete_run_log(tmp_path):
    from logs.reader import open_run
    from sim.config import ScenarioConfig

    run = fly_once(ScenarioConfig(time_limit_s=4.0), 7, 2, tmp_path / "run.mcap")
    log = open_run(tmp_path / "run.mcap")
    assert not log.cut_short and log.message_counts["/world/state"] == run["ticks"]
    assert log.message_counts["/mavlink/1/from_vehicle"] > 5 * run["ticks"]
    assert log.message_counts["/control/setpoints"] == 2 * run["ticks"] and "swarm.bridge" in log.records


def test_a_flight_with_a_recording_has_both_complete_when_the_log_closes(tmp_path, rr_env):
    """The Rerun picture is drawn by the log's writer process: the .rrd is complete once RunLog.close returns."""
    from logs.reader import open_run
    from logs.rerun_tools import verify_rrd
    from sim.config import ScenarioConfig

    run = fly_once(ScenarioConfig(time_limit_s=4.0), 7, 2, tmp_path / "run.mcap", tmp_path / "run.rrd")
    assert run["writer_cpu_s"] > 0 and run["dropped"] == 0
    assert open_run(tmp_path / "run.mcap").message_counts["/world/state"] == run["ticks"]
    ok, text = verify_rrd(tmp_path / "run.rrd", rr_env)
    assert ok, text
