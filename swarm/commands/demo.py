"""`swarm demo`: the main job. One pursuit episode with the shipped (or scripted) policies, logged to MCAP and a
Rerun recording, with a picture of the battlefield and an outcome line at the end."""

from __future__ import annotations

import argparse
import time

import numpy as np

from swarm.common import add_log_args, add_scenario_args, open_run_log, scenario_from_args


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="fly one pursuit episode and show the outcome, a picture, a log and a recording",
        description="Fly one episode of the pursuit game: the pursuers (the shipped policy if there is one, "
                    "else the scripted pursuit) against the scripted enemy. Writes run.mcap, run.rrd and demo.png "
                    "into the run folder and prints the outcome.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--seed", type=int, default=7, help="episode seed")
    p.add_argument("--pursuers", "--policy", dest="pursuers", default=None, metavar="SPEC",
                   help="scripted | pretrained | PATH.pt | module:function (default: shipped, else scripted)")
    p.add_argument("--evader", default="scripted", metavar="SPEC", help="enemy policy")
    add_scenario_args(p)
    add_log_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from policies.loader import PolicySpecError, default_spec, load_policy
    from sim.evaluate import episode_worlds
    from sim.observe import observe
    from sim.policy import combine
    from sim.render import save_png
    from sim.step import step
    from sim.world import Outcome
    from swarm.cli import UserError

    cfg = scenario_from_args(args)
    spec = args.pursuers or default_spec("pursuers")
    try:
        pursuers = load_policy(spec, cfg, "pursuers")
        evader = load_policy(args.evader, cfg, "evader")
    except (PolicySpecError, ValueError) as err:
        raise UserError(str(err)) from None
    log, folder = open_run_log(args, "demo", cfg, args.seed, f"pursuers={spec} evader={args.evader}",
                               checkpoint=spec, default_rrd=True)
    world = episode_worlds(cfg, args.seed, 0, 1, args.n_pursuers)
    trail = [world.pos_m[0].copy()]
    wall0 = time.time()
    try:
        while not world.done[0]:
            view = world.read_only()
            actions = combine(view, cfg, pursuers, evader)
            obs = observe(world, cfg)
            world, res = step(world, actions, cfg)
            trail.append(world.pos_m[0].copy())
            if log:
                log.log_world(world, cfg, sim_time_s=float(world.step[0] * cfg.dt_s), obs=obs, actions=actions,
                              rewards=res.rewards)
    finally:
        if log:
            log.close()
    outcome = Outcome(int(world.outcome[0]))
    t_s = world.step[0] * cfg.dt_s
    lost = int(world.present[0, :-1].sum() - world.alive[0, :-1].sum())
    title = f"{outcome.name.lower()} at t = {t_s:.1f} s ({int(world.present[0, :-1].sum())} pursuers, {lost} lost)"
    picture = folder / "demo.png"
    save_png(picture, world, cfg, trails=np.array(trail), title=title)
    verdict = {Outcome.CAPTURED: "CAPTURED: the pursuers caught the enemy",
               Outcome.BREACHED: "BREACHED: the enemy reached the protected asset",
               Outcome.TIMEOUT: "TIMEOUT: no capture within the time limit (PA defended)",
               Outcome.EVADER_LOST: "ENEMY LOST: it crashed (PA defended, not captured)"}[outcome]
    print(f"outcome: {verdict} after {t_s:.1f} s simulated ({time.time() - wall0:.1f} s wall), "
          f"{lost} pursuer(s) lost; pursuers={spec}, evader={args.evader}, seed {args.seed}")
    print(f"picture: {picture}")
    if log:
        print(f"log:     {log.path}")
        rrd = args.rrd or folder / "run.rrd"
        print(f"rerun:   {rrd}   (view with: swarm view {rrd})")
    return 0
