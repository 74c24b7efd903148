"""logs: every run in MCAP, live or replayed in Rerun (floor 1: imports only sim.world and sim.config from the project).

    from logs import RunLog, run_metadata, RerunSink
    sink = RerunSink.create("demo", rrd_path="runs/demo/run.rrd", cfg=cfg)      # optional: --rrd / --rerun
    with RunLog.open("runs/demo/run.mcap", run_metadata("demo", cfg, seed=7, policy="scripted"),
                     cfg=cfg, rerun_sink=sink) as log:
        log.log_world(world, cfg, obs=obs, actions=actions, rewards=rewards)   # each step, world row 0
    sink.close()

Modules: `runlog` (the per-run API), `writer` (threaded MCAP writer), `reader` (`open_run`, survives cut-short
files), `schemas` (topics and JSON Schemas, docs/LOG_SCHEMA.md), `foxglove_msgs`, `frame` (one world as arrays,
events), `metadata`, `rerun_sink`, `replay`, `rerun_tools`, `plots`, `bench`.
"""

_EXPORTS = {"RunLog": "logs.runlog", "run_metadata": "logs.metadata", "RerunSink": "logs.rerun_sink",
            "open_run": "logs.reader", "LogError": "logs.errors", "write_plots": "logs.plots"}


def __getattr__(name):
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'logs' has no attribute {name!r}")
