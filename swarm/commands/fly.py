"""`swarm fly`: fly a policy through MAVLink with the bridge, on real autopilots (`--connect`, one per vehicle)
or on a SITL it starts itself (`--sitl N`)."""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import dataclass

from swarm import options
from swarm.common import add_log_args, add_scenario_args, open_run_log, scenario_from_args, with_team_size_arg


ALT_MAX_M = 10_000.0     # project choice: a takeoff altitude no multicopter reaches is a typo


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "fly", help="fly a policy through MAVLink (ArduPilot / PX4 vehicles, or a SITL it starts)",
        description="Connect to each vehicle (a pymavlink connection string per --connect: tcp:HOST:PORT, "
                    "udpin:HOST:PORT, udpout:HOST:PORT, /dev/ttyACM0,57600), download the fence (NFZs) and the "
                    "rally point (PA), follow the enemy from ADSB_VEHICLE, and send one setpoint per vehicle per "
                    "tick. The i-th --connect is pursuer slot i. Vehicles are armed only with --arm. Ctrl-C or any "
                    "fatal error puts every vehicle in hold (LOITER) before exiting.")
    p.add_argument("--policy", default=None, metavar="SPEC",
                   help="scripted | hunting | guard | corner | pretrained | PATH.pt | module:function (default: shipped, else "
                        "scripted)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--connect", action="append", metavar="URL", type=options.mavlink_url,
                       help="one vehicle's connection string")
    where.add_argument("--sitl", type=options.positive_int, metavar="N",
                       help="start a SITL with a fixed team of N pursuers (the scenario's n_pursuers_min = "
                            "n_pursuers_max = N, at most its n_pursuers_max) and fly it")
    p.add_argument("--mode", choices=["velocity", "acceleration"], default="velocity",
                   help="setpoints: velocity + yaw (LOCAL_NED) or acceleration + yaw rate (BODY_NED)")
    p.add_argument("--arm", action="store_true", help="arm the named vehicles (never without this flag)")
    p.add_argument("--rate", type=options.rate_hz, metavar="HZ", help="control rate (default one tick per world step)")
    p.add_argument("--lockstep", action="store_true",
                   help="the vehicles are a lockstep SITL: tick on each telemetry instant (with --sitl: start it so)")
    p.add_argument("--duration", type=options.positive_seconds, metavar="S",
                   help="stop (and hold) after S seconds of flight (default: until the episode ends)")
    p.add_argument("--connect-timeout", type=options.positive_seconds, default=10.0, metavar="S",
                   help="seconds to wait for each vehicle's HEARTBEAT")
    p.add_argument("--battlefield-origin", type=options.lat_lon, metavar="LAT,LON",
                   help="the battlefield's south-west corner (deg, deg), where the vehicles do not share one EKF "
                        "origin (each is then placed from its own; default: their shared origin)")
    p.add_argument("--alt", type=options.number(0, ALT_MAX_M, lo_open=True), default=30.0, metavar="M",
                   help="takeoff altitude above home (ArduPilot)")
    g = p.add_argument_group("with --sitl")
    g.add_argument("--seed", type=options.seed, default=0, help="SITL episode seed")
    g.add_argument("--evader", default="scripted", metavar="SPEC", help="enemy policy flown by the SITL (a SPEC as for swarm eval, +safety included)")
    g.add_argument("--px4", action="store_true", help="the SITL announces PX4 (OFFBOARD) instead of ArduPilot")
    add_scenario_args(p)
    add_log_args(p)
    from swarm.signing import add_signing_args
    add_signing_args(p)
    p.set_defaults(func=run)


@dataclass
class SitlRun:
    """A SITL serving one episode in a thread, and what it reports."""

    sitl: object
    thread: threading.Thread
    episode: object = None

    @property
    def over(self) -> bool:
        return bool(self.sitl.episodes_done)

    def stop(self) -> None:
        self.sitl.stop()
        self.thread.join(5)


def start_sitl(cfg, seed: int, evader, lockstep: bool, px4: bool = False, world_factory=None,
               signing_key: bytes | None = None, per_vehicle_origin: bool = False) -> SitlRun:
    """One episode on a SITL of its own (free ports) in a thread. It serves the fixed team of `cfg`
    (`ScenarioConfig.with_team_size`), or with `world_factory` the pursuers present in episode 0's world."""
    from sim.sitl.modes import Flavor
    from sim.sitl.server import Sitl, SitlError, SitlOptions
    from swarm.common import sitl_origin
    from swarm.errors import UserError

    if world_factory is None and cfg.fixed_team_size is None:
        raise ValueError(f"start_sitl: a scenario with a fixed team size (n_pursuers_min = n_pursuers_max, "
                         f"cfg.with_team_size) or a world_factory; got {cfg.n_pursuers_min}..{cfg.n_pursuers_max}")
    team = {} if cfg.fixed_team_size is None else {"n_pursuers": cfg.fixed_team_size}
    options = SitlOptions(**team, seed=seed, tcp_base_port=0, lockstep=lockstep, speedup=50.0
                          if lockstep else 1.0, episodes=1, flavor=Flavor.PX4 if px4 else Flavor.ARDUPILOT,
                          signing_key=signing_key, origin=sitl_origin(cfg), per_vehicle_origin=per_vehicle_origin)
    run = SitlRun(None, None)

    def ended(episode) -> None:
        run.episode = episode

    try:
        sitl = Sitl(cfg, options, evader, world_factory=world_factory, on_episode_end=ended)
        sitl.open()
    except SitlError as err:
        raise UserError(str(err)) from None
    run.sitl, run.thread = sitl, sitl.start_thread()
    return run


def load(spec: str, cfg, side: str):
    """The policy SPEC names; a bad checkpoint (missing, truncated, tampered, contents that do not fit an actor, an
    incompatible spec) is a one-line user error (`swarm.common.load_policy_arg`)."""
    from swarm.common import load_policy_arg

    return load_policy_arg(spec, cfg, side)


def checkpoint_of(spec: str) -> str:
    """The file a pursuers SPEC names (`pretrained` is the shipped checkpoint), for the run's sha256."""
    from policies.loader import PRETRAINED

    return str(PRETRAINED["pursuers"]) if spec == "pretrained" else spec


def fly_bridge(cfg, policy, options, log, should_stop=None, say=print):
    """Bridge.fly with BridgeError shown as a user-facing error (no traceback)."""
    from bridge.errors import BridgeError
    from bridge.session import Bridge
    from swarm.errors import UserError

    try:
        return Bridge(cfg, policy, options, log=log, say=say).fly(should_stop)
    except BridgeError as err:
        raise UserError(str(err)) from None


def summary(report) -> str:
    import numpy as np

    c = report.control
    lat = np.array(c.latency_s) * 1e3
    figures = f"p50 {np.percentile(lat, 50):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms" if len(lat) else "n/a"
    lost = "; ".join(f"{k}: {v}" for k, v in c.lost.items()) or "none"
    return (f"{c.ticks} ticks ({c.missed_ticks} missed), telemetry-to-setpoint latency {figures}; "
            f"vehicles lost: {lost}")


def run(args: argparse.Namespace) -> int:
    from bridge.session import BridgeOptions
    from bridge.setpoints import SetpointMode
    from policies.loader import default_spec

    from swarm.common import one_torch_thread
    from swarm.errors import UserError

    one_torch_thread()
    cfg = scenario_from_args(args)
    if args.sitl is not None:        # the SITL's team is the scenario's: a fixed team of --sitl N
        if args.n_pursuers is not None and args.n_pursuers != args.sitl:
            raise UserError(f"--n-pursuers {args.n_pursuers} and --sitl {args.sitl}: two team sizes (--sitl N "
                            f"serves a team of N; leave --n-pursuers out)")
        cfg = with_team_size_arg(cfg, "--sitl", args.sitl)
    spec = args.policy or default_spec("pursuers")
    from swarm.signing import key_from_args
    key = key_from_args(args)
    if key is not None:
        from swarm.signing import fingerprint
        print(f"swarm fly: MAVLink 2 signing on (key fingerprint {fingerprint(key)})")
    policy = load(spec, cfg, "pursuers")
    sitl = None
    if args.sitl is not None:
        sitl = start_sitl(cfg, args.seed, load(args.evader, cfg, "evader"), args.lockstep, args.px4,
                          signing_key=key)
        urls = [e["tcp"] for e in sitl.sitl.endpoints]
        print(f"swarm fly: SITL with {args.sitl} vehicle(s) ({'PX4' if args.px4 else 'ArduPilot'}, "
              f"{'lockstep' if args.lockstep else 'real time'}, seed {args.seed})")
    else:
        options.check_url_ports_free("--connect", args.connect)   # before the run log: a port in use is a typo
        urls = args.connect
    try:
        log, folder = open_run_log(args, "fly", cfg, args.seed if sitl else None, f"pursuers={spec}",
                                   checkpoint=checkpoint_of(spec))
    except BaseException:
        if sitl is not None:
            sitl.stop()
        raise
    bridge_options = BridgeOptions(urls, mode=SetpointMode(args.mode), arm=args.arm, sync=args.lockstep,
                                   signing_key=key, rate_hz=args.rate, connect_timeout_s=args.connect_timeout,
                                   alt_m=args.alt, duration_s=args.duration,
                                   battlefield_origin_deg=args.battlefield_origin)
    status = "failed"
    try:
        report = fly_bridge(cfg, policy, bridge_options, log, should_stop=(lambda: sitl.over) if sitl else None)
        status = "completed"
    finally:
        if sitl is not None:
            sitl.stop()
        if log is not None:
            log.close(status)
    print(f"swarm fly: {report.control.ended}; {summary(report)}")
    if sitl is not None and sitl.sitl.episodes_done:
        _, outcome, steps = sitl.sitl.episodes_done[0]
        print(f"outcome: {outcome.name} after {steps * cfg.dt_s:.1f} s simulated")
    if log is not None:
        print(f"log:     {log.path}")
    if report.control.ended == "every vehicle lost":
        print("swarm fly: error: every vehicle was lost; they were sent a hold where still reachable", file=sys.stderr)
        return 1
    return 0
