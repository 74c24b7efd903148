"""`swarm sitl`: serve one simulated world's pursuers as MAVLink vehicles until Ctrl-C (or --episodes)."""

from __future__ import annotations

import argparse
import math

from swarm import options


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sitl", help="serve each simulated pursuer as a MAVLink vehicle (ArduPilot copter, or PX4)",
        description="Vehicle i has system id i+1, component 1, and listens on TCP 127.0.0.1:5760+10*i "
                    "(with --udp it also streams to UDP 14540+i). Vehicles start disarmed in STABILIZE; the "
                    "enemy starts when every pursuer is armed in GUIDED (or after --enemy-delay). After an "
                    "episode ends the next one starts with the next seed. Protocol: docs/SITL.md.")
    p.add_argument("--scenario", metavar="TOML", type=options.existing_file,
                   help="scenario file (default: the built-in scenario)")
    p.add_argument("--n-pursuers", type=options.scenario_field("n_pursuers_max"), default=3, metavar="N",
                   help="pursuers served, a fixed team of N in every episode: the scenario's n_pursuers_min and "
                        "n_pursuers_max are set to N (default 3, the paper's smallest team, whatever the "
                        "scenario's range)")
    p.add_argument("--nfz", type=options.scenario_field("n_nfz"), metavar="K",
                   help="number of no-fly zones (default: the scenario's n_nfz)")
    p.add_argument("--seed", type=options.seed, default=0, help="seed of episode 0; episode k uses seed+k")
    p.add_argument("--speed-ratio", type=options.scenario_field("speed_ratio"), metavar="R",
                   help="enemy/pursuer max speed (default: the scenario's speed_ratio)")
    p.add_argument("--evader", default="scripted", metavar="SPEC",
                   help="enemy policy: scripted, pretrained, a checkpoint PATH or module:function; with +safety "
                        "appended it flies through the enemy's safety layer (policies.safety)")
    clock = p.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true",
                       help="step the world when every armed GUIDED vehicle has sent a setpoint (with a timeout)")
    clock.add_argument("--speedup", type=options.speedup, default=1.0, metavar="F", help="real time times F")
    p.add_argument("--lockstep-timeout", type=options.positive_seconds, default=1.0, metavar="S",
                   help="wall seconds a silent client may hold a lockstep step")
    p.add_argument("--enemy-delay", type=options.non_negative_seconds, metavar="S",
                   help="simulated seconds after an episode's reset until the enemy starts anyway (default: when "
                        "every pursuer is armed in GUIDED)")
    p.add_argument("--episodes", type=options.non_negative_int, default=0, metavar="N",
                   help="stop after N episodes (default 0: never)")
    p.add_argument("--udp", action="store_true", help="also stream to UDP 127.0.0.1:14540+i (PX4 convention)")
    p.add_argument("--stream-all", nargs="?", type=options.number(0, options.RATE_MAX_HZ), const=4.0, default=0.0,
                   metavar="HZ", help="stream all telemetry to every TCP client from the start, at HZ (4 with no "
                                      "value; default 0: only what clients ask for)")
    p.add_argument("--px4", action="store_true", help="announce as PX4 (OFFBOARD) instead of ArduPilot copter")
    p.add_argument("--base-port", type=options.port_or_zero, default=5760, metavar="P",
                   help="TCP port of vehicle 0; vehicle i uses P+10*i (0: free ports)")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS", type=options.ip_address,
                   help="address to listen on (default 127.0.0.1; anything else exposes the vehicles and needs a "
                        "signing key or --insecure-bind)")
    p.add_argument("--insecure-bind", action="store_true",
                   help="allow --bind on a non-loopback address without a signing key (anyone who reaches it can "
                        "command the vehicles)")
    p.add_argument("--home", metavar="LAT,LON[,ALT]", type=geodetic_home,
                   help="geodetic origin of the world's south-west corner (deg, deg, m AMSL) (default: the "
                        "scenario's layout.home, else -35.363261,149.165230,584)")
    p.add_argument("--per-vehicle-origin", action="store_true",
                   help="each vehicle's EKF origin (GPS_GLOBAL_ORIGIN, LOCAL_POSITION_NED) is its own first start "
                        "point, as on a real autopilot (default: all share the battlefield's south-west corner)")
    from swarm.air_args import add_air_args
    from swarm.common import add_log_args
    from swarm.signing import add_signing_args
    add_air_args(p)
    add_signing_args(p)
    add_log_args(p)
    p.set_defaults(func=run)


def _scenario(args: argparse.Namespace):
    """The scenario with the flags applied and the fixed team of --n-pursuers (default 3):
    n_pursuers_min = n_pursuers_max = N, in the scenario's slots, raised to N if N is more."""
    from sim.config import ConfigError, ScenarioConfig
    from swarm.common import load_scenario
    from swarm.errors import UserError

    cfg = load_scenario(args.scenario) if args.scenario else ScenarioConfig()
    flags = {"n_nfz": ("--nfz", args.nfz), "speed_ratio": ("--speed-ratio", args.speed_ratio),
             "n_pursuers": ("--n-pursuers", args.n_pursuers)}
    changes = {name: value for name, (_, value) in flags.items() if value is not None and name != "n_pursuers"}
    try:
        return (cfg.replace(**changes) if changes else cfg).with_team_size(args.n_pursuers)
    except ConfigError as err:
        named = " ".join(f"{flag} {value}" for flag, value in flags.values() if value is not None)
        raise UserError(f"{named}: {err}") from None


def geodetic_home(text: str) -> tuple[float, ...]:
    """A type: LAT,LON[,ALT] in degrees and metres (sim.sitl.geo.Origin's fields, without importing it here)."""
    try:
        parts = tuple(float(x) for x in text.split(","))
    except ValueError:
        parts = ()
    if (len(parts) not in (2, 3) or not all(math.isfinite(x) for x in parts)
            or not (-90 <= parts[0] <= 90 and -180 <= parts[1] <= 180)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected LAT,LON[,ALT] with LAT in [-90, 90], LON in "
                                         f"[-180, 180] degrees and ALT in metres")
    return parts


def options_from_args(args: argparse.Namespace, cfg=None):
    import sys

    from sim.sitl.geo import Origin
    from sim.sitl.modes import Flavor
    from sim.sitl.server import SitlOptions, is_loopback
    from swarm.cli import UserError
    from swarm.air_args import air_from_args
    from swarm.common import sitl_origin
    from swarm.signing import key_from_args

    last_port = args.base_port + 10 * (args.n_pursuers - 1)
    if args.base_port and last_port > options.PORT_MAX:
        raise UserError(f"--base-port {args.base_port}: vehicle {args.n_pursuers - 1} would listen on {last_port}; "
                        f"must be at most {options.PORT_MAX - 10 * (args.n_pursuers - 1)} for {args.n_pursuers} "
                        f"vehicles (or 0: free ports)")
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
        flavor=Flavor.PX4 if args.px4 else Flavor.ARDUPILOT,
        origin=Origin(*args.home) if args.home else sitl_origin(cfg) if cfg is not None else Origin(),
        signing_key=key,
        insecure_bind=insecure, per_vehicle_origin=args.per_vehicle_origin, air=air_from_args(args))


def run(args: argparse.Namespace) -> int:
    from sim.sitl.server import Sitl, SitlError
    from swarm.cli import UserError
    from swarm.common import load_policy_arg, one_torch_thread, open_run_log

    cfg = _scenario(args)
    sitl_options = options_from_args(args, cfg)
    one_torch_thread()
    evader = load_policy_arg(args.evader, cfg, "evader")
    log = None

    def report(ep) -> None:
        line = f"episode {ep.index} (seed {args.seed + ep.index}): {ep.outcome.name} after {int(ep.world.step[0])} steps"
        print(line, flush=True)
        if log is not None:
            log.log_text(line, name="sitl")

    def log_step(ep, result, sim_time_s: float) -> None:
        log.log_world(ep.world, cfg, sim_time_s=sim_time_s, rewards=result.rewards)

    try:
        sitl = Sitl(cfg, sitl_options, evader, on_episode_end=report)
        endpoints = sitl.open()
    except SitlError as err:
        ports = f"--bind {args.bind} --base-port {args.base_port}" + (" --udp (local UDP 14580+i)" if args.udp else "")
        bind = f"{ports}: " if "cannot bind" in str(err) else ""
        raise UserError(f"{bind}{err}") from None
    # the run log only once every port is bound: a port in use leaves no run folder behind
    try:
        log, folder = open_run_log(args, "sitl", cfg, args.seed, policy=f"evader={args.evader}")
    except BaseException:
        sitl.close()
        raise
    sitl.on_step = None if log is None else log_step
    flavor = "PX4" if args.px4 else "ArduPilot copter"
    clock = "lockstep" if args.lockstep else f"real time x{args.speedup:g}"
    print(f"swarm sitl: {len(endpoints)} vehicles ({flavor}), {clock}, seed {args.seed}; Ctrl-C to stop")
    if sitl_options.signing_key is not None:
        from swarm.signing import fingerprint
        print(f"  MAVLink 2 signing on (key fingerprint {fingerprint(sitl_options.signing_key)}): unsigned, wrongly "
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
