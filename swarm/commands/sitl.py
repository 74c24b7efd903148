"""`swarm sitl`: serve one simulated world's pursuers as MAVLink vehicles until Ctrl-C (or --episodes)."""

from __future__ import annotations

import argparse
import ipaddress


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sitl", help="serve each simulated pursuer as a MAVLink vehicle (ArduPilot copter, or PX4)",
        description="Vehicle i has system id i+1, component 1, and listens on TCP 127.0.0.1:5760+10*i "
                    "(with --udp it also streams to UDP 14540+i). Vehicles start disarmed in STABILIZE; the "
                    "enemy starts when every pursuer is armed in GUIDED (or after --enemy-delay). After an "
                    "episode ends the next one starts with the next seed. Protocol: docs/SITL.md.")
    p.add_argument("--scenario", metavar="TOML", help="scenario file (default: the built-in scenario)")
    p.add_argument("--n-pursuers", type=int, default=3, metavar="N", help="pursuers served (default 3)")
    p.add_argument("--nfz", type=int, metavar="K", help="number of no-fly zones (scenario n_nfz)")
    p.add_argument("--seed", type=int, default=0, help="seed of episode 0; episode k uses seed+k (default 0)")
    p.add_argument("--speed-ratio", type=float, metavar="R", help="enemy/pursuer max speed (scenario speed_ratio)")
    p.add_argument("--evader", default="scripted", metavar="SPEC",
                   help="enemy policy: scripted, pretrained, a checkpoint PATH or module:function (default scripted); "
                        "with +safety appended it flies through the enemy's safety layer (policies.safety)")
    clock = p.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true",
                       help="step the world when every armed GUIDED vehicle has sent a setpoint (with a timeout)")
    clock.add_argument("--speedup", type=float, default=1.0, metavar="F", help="real time times F (default 1)")
    p.add_argument("--lockstep-timeout", type=float, default=1.0, metavar="S",
                   help="wall seconds a silent client may hold a lockstep step (default 1)")
    p.add_argument("--enemy-delay", type=float, metavar="S",
                   help="simulated seconds after an episode's reset until the enemy starts anyway")
    p.add_argument("--episodes", type=int, default=0, metavar="N", help="stop after N episodes (default: never)")
    p.add_argument("--udp", action="store_true", help="also stream to UDP 127.0.0.1:14540+i (PX4 convention)")
    p.add_argument("--stream-all", nargs="?", type=float, const=4.0, default=0.0, metavar="HZ",
                   help="stream all telemetry to every TCP client from the start (default rate 4 Hz)")
    p.add_argument("--px4", action="store_true", help="announce as PX4 (OFFBOARD) instead of ArduPilot copter")
    p.add_argument("--base-port", type=int, default=5760, metavar="P",
                   help="TCP port of vehicle 0; vehicle i uses P+10*i (0: free ports)")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS",
                   help="address to listen on (default 127.0.0.1; anything else exposes the vehicles and needs a "
                        "signing key or --insecure-bind)")
    p.add_argument("--insecure-bind", action="store_true",
                   help="allow --bind on a non-loopback address without a signing key (anyone who reaches it can "
                        "command the vehicles)")
    p.add_argument("--home", default="-35.363261,149.165230,584", metavar="LAT,LON[,ALT]",
                   help="geodetic origin of the world's south-west corner (deg, deg, m AMSL)")
    from swarm.common import add_log_args
    from swarm.signing import add_signing_args
    add_signing_args(p)
    add_log_args(p)
    p.set_defaults(func=run)


def _scenario(args: argparse.Namespace):
    from sim.config import ScenarioConfig
    from swarm.common import load_scenario

    cfg = load_scenario(args.scenario) if args.scenario else ScenarioConfig()
    changes = {}
    if args.nfz is not None:
        changes["n_nfz"] = args.nfz
    if args.speed_ratio is not None:
        changes["speed_ratio"] = args.speed_ratio
    if args.n_pursuers > cfg.n_pursuers_max:
        changes["n_pursuers_max"] = args.n_pursuers
    return cfg.replace(**changes) if changes else cfg


def _origin(text: str):
    from sim.sitl.geo import Origin
    from swarm.cli import UserError

    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) not in (2, 3) or not (-90 <= parts[0] <= 90 and -180 <= parts[1] <= 180):
        raise UserError(f"--home {text!r}: expected LAT,LON[,ALT] in degrees (and metres)")
    return Origin(*parts)


def options_from_args(args: argparse.Namespace):
    import sys

    from sim.sitl.modes import Flavor
    from sim.sitl.server import SitlOptions, is_loopback
    from swarm.cli import UserError
    from swarm.signing import key_from_args

    try:
        ipaddress.ip_address(args.bind)
    except ValueError:
        raise UserError(f"--bind {args.bind!r} is not an IP address") from None
    if args.speedup <= 0 or args.lockstep_timeout <= 0:
        raise UserError("--speedup and --lockstep-timeout must be > 0")
    key = key_from_args(args)
    insecure = getattr(args, "insecure_bind", False)
    if not is_loopback(args.bind) and key is None:
        if not insecure:
            raise UserError(f"--bind {args.bind} without a signing key lets anyone on that network command the "
                            f"vehicles: add --signing-key FILE (swarm key new FILE), or --insecure-bind to accept it")
        print(f"swarm sitl: WARNING: listening on {args.bind} without signing: anyone who can reach it can arm "
              f"and fly the vehicles", file=sys.stderr, flush=True)
    return SitlOptions(
        n_pursuers=args.n_pursuers, seed=args.seed, host=args.bind, tcp_base_port=args.base_port, udp=args.udp,
        lockstep=args.lockstep, speedup=args.speedup, lockstep_timeout_s=args.lockstep_timeout,
        enemy_delay_s=args.enemy_delay, episodes=args.episodes, stream_all_hz=args.stream_all,
        flavor=Flavor.PX4 if args.px4 else Flavor.ARDUPILOT, origin=_origin(args.home), signing_key=key,
        insecure_bind=insecure)


def run(args: argparse.Namespace) -> int:
    from sim.sitl.server import Sitl, SitlError
    from swarm.cli import UserError
    from swarm.common import load_policy_arg

    cfg = _scenario(args)
    options = options_from_args(args)
    evader = load_policy_arg(args.evader, cfg, "evader")

    from swarm.common import open_run_log

    log, folder = open_run_log(args, "sitl", cfg, args.seed, policy=f"evader={args.evader}")

    def report(ep) -> None:
        line = f"episode {ep.index} (seed {args.seed + ep.index}): {ep.outcome.name} after {int(ep.world.step[0])} steps"
        print(line, flush=True)
        if log is not None:
            log.log_text(line, name="sitl")

    def log_step(ep, result, sim_time_s: float) -> None:
        log.log_world(ep.world, cfg, sim_time_s=sim_time_s, rewards=result.rewards)

    sitl = Sitl(cfg, options, evader, on_episode_end=report, on_step=None if log is None else log_step)
    try:
        endpoints = sitl.open()
    except SitlError as err:
        if log is not None:
            log.close(f"failed: {err}")
        raise UserError(str(err)) from None
    flavor = "PX4" if args.px4 else "ArduPilot copter"
    clock = "lockstep" if args.lockstep else f"real time x{args.speedup:g}"
    print(f"swarm sitl: {len(endpoints)} vehicles ({flavor}), {clock}, seed {args.seed}; Ctrl-C to stop")
    if options.signing_key is not None:
        from swarm.signing import fingerprint
        print(f"  MAVLink 2 signing on (key fingerprint {fingerprint(options.signing_key)}): unsigned, wrongly "
              f"signed and replayed frames are refused")
    for ep in endpoints:
        extra = f"  streams to {ep['udp']}" if "udp" in ep else ""
        print(f"  vehicle sysid {ep['sysid']}: {ep['tcp']}{extra}")
    print(flush=True)
    status = "completed"
    try:
        sitl.serve()
    except KeyboardInterrupt:
        sitl.stop()
        status = "interrupted"
        print("swarm sitl: stopped")
    finally:
        if log is not None:
            log.close(status)
    stats = sitl.stats()
    bad = {k: v for k, v in stats.items() if k in ("bad_frame", "unknown_message", "bad_setpoint", "other_target",
                                                    "refused_command", "unsigned", "bad_signature", "replayed")
           and v}
    print(f"swarm sitl: {stats.get('steps', 0)} world steps, {len(sitl.episodes_done)} episodes"
          + (f"; refused or bad input: {bad}" if bad else ""))
    if log is not None:
        print(f"swarm sitl: log {folder / 'run.mcap'}")
    return 0
