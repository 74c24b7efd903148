"""`swarm demo`: the main job. A lockstep SITL serves the pursuers as MAVLink vehicles with the scripted enemy; the
bridge flies the shipped policy (else the scripted pursuit) through MAVLink; the run is logged (raw MAVLink frames
both ways, setpoints, link events, the world) to MCAP and a Rerun recording, with a picture of the battlefield
and an outcome line at the end."""

from __future__ import annotations

import argparse
import time

from swarm import options
from swarm.common import add_log_args, add_scenario_args, open_run_log, scenario_from_args


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="fly one pursuit episode through MAVLink and show the outcome, a picture, a log and a recording",
        description="Fly one episode of the pursuit game through MAVLink: a lockstep SITL serves each pursuer as "
                    "an ArduPilot vehicle and flies the scripted enemy; the bridge flies the pursuers (the shipped "
                    "policy if there is one, else the scripted pursuit). Writes run.mcap, run.rrd and demo.png into "
                    "the run folder and prints the outcome.")
    p.add_argument("--seed", type=options.seed, default=7, help="episode seed")
    p.add_argument("--pursuers", "--policy", dest="pursuers", default=None, metavar="SPEC",
                   help="scripted | hunting | guard | corner | pretrained | PATH.pt | module:function (default: shipped, else "
                        "scripted)")
    p.add_argument("--evader", default="scripted", metavar="SPEC", help="enemy policy: scripted | PATH.pt | module:function, each optionally with +safety (the safety layer of policies.safety)")
    p.add_argument("--mode", choices=["velocity", "acceleration"], default="velocity", help="setpoint mode")
    p.add_argument("--per-vehicle-origin", action="store_true",
                   help="each vehicle's EKF origin is its own start point, as on a real autopilot; the bridge "
                        "places each from its own origin (the same episode as without it)")
    add_scenario_args(p)
    add_log_args(p)
    p.set_defaults(func=run)


VERDICT = {"CAPTURED": "CAPTURED: the pursuers caught the enemy",
           "BREACHED": "BREACHED: the enemy reached the protected asset",
           "TIMEOUT": "TIMEOUT: no capture within the time limit (PA defended)",
           "EVADER_LOST": "ENEMY LOST: it crashed (PA defended, not captured)"}


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from bridge.session import BridgeOptions
    from bridge.setpoints import SetpointMode
    from policies.loader import default_spec
    from sim.evaluate import episode_worlds
    from sim.render import save_png
    from swarm.commands.fly import checkpoint_of, fly_bridge, load, start_sitl, summary
    from swarm.errors import UserError

    from swarm.common import one_torch_thread

    one_torch_thread()
    cfg = scenario_from_args(args)
    spec = args.pursuers or default_spec("pursuers")
    pursuers, evader = load(spec, cfg, "pursuers"), load(args.evader, cfg, "evader")
    log, folder = open_run_log(args, "demo", cfg, args.seed, f"pursuers={spec} evader={args.evader}",
                               checkpoint=checkpoint_of(spec), default_rrd=True)
    world_factory = lambda k: episode_worlds(cfg, args.seed, k, 1)  # noqa: E731
    wall0 = time.time()
    sitl = start_sitl(cfg, args.seed, evader, lockstep=True, world_factory=world_factory,
                      per_vehicle_origin=args.per_vehicle_origin)
    urls = [e["tcp"] for e in sitl.sitl.endpoints]
    corner = sitl.sitl.options.origin
    battlefield = (corner.lat_deg, corner.lon_deg) if args.per_vehicle_origin else None
    print(f"swarm demo: SITL serving {len(urls)} pursuer(s) as ArduPilot vehicles (lockstep), seed {args.seed}; "
          f"bridge flying pursuers={spec}{_shipped_name(spec)} with {args.mode} setpoints")
    bridge_options = BridgeOptions(urls, mode=SetpointMode(args.mode), arm=True, sync=True,
                                   battlefield_origin_deg=battlefield)
    status = "failed"
    try:
        report = fly_bridge(cfg, pursuers, bridge_options, log, should_stop=lambda: sitl.over,
                            say=lambda line: print(f"  {line}"))
        status = "completed"
    finally:
        sitl.stop()
        if log:
            log.close(status)
    episode = sitl.episode
    if episode is None:
        raise UserError(f"the episode did not end ({report.control.ended}); nothing to show")
    world = episode.world
    outcome = episode.outcome
    t_s = float(world.step[0]) * cfg.dt_s
    n = int(world.present[0, :-1].sum())
    lost = int(n - world.alive[0, :-1].sum())
    picture = folder / "demo.png"
    save_png(picture, world, cfg, trails=np.array(episode.trajectory),
             title=f"{outcome.name.lower()} at t = {t_s:.1f} s ({n} pursuers, {lost} lost; flown through MAVLink)")
    print(f"bridge:  {summary(report)}")
    print(f"outcome: {VERDICT[outcome.name]} after {t_s:.1f} s simulated ({time.time() - wall0:.1f} s wall), "
          f"{lost} pursuer(s) lost; pursuers={spec}, evader={args.evader}, seed {args.seed}")
    print(f"picture: {picture}")
    if log:
        print(f"log:     {log.path}")
        rrd = args.rrd or folder / "run.rrd"
        print(f"rerun:   {rrd}   (view with: swarm view {rrd})")
    return 0


def _shipped_name(spec: str) -> str:
    """' (residual_hunting_three_enemies_pursuer.pt)' for the spec 'pretrained': which shipped file that is."""
    from policies.loader import PRETRAINED
    return f" ({PRETRAINED['pursuers'].name})" if spec == "pretrained" else ""
