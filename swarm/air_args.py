"""Command-line options for the SITL's imperfect world (`sim.sitl.air`): latency, GPS noise, wind, lost and
duplicated messages, a slow telemetry rate. Light: building the parser imports no numpy."""

from __future__ import annotations

import argparse
import math

from swarm import options


def wind_vector(text: str) -> tuple[float, float]:
    """A type: EAST,NORTH in m/s (ENU: the direction the wind blows toward)."""
    try:
        parts = tuple(float(x) for x in text.split(","))
    except ValueError:
        parts = ()
    if len(parts) != 2 or not all(math.isfinite(x) and abs(x) <= 100 for x in parts):
        raise argparse.ArgumentTypeError(f"{text!r}: expected EAST,NORTH in m/s (ENU, each within +-100)")
    return parts


def add_air_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("imperfect world (sim.sitl.air; all off by default)")
    g.add_argument("--latency", type=options.number(0, 10), default=0.0, metavar="S",
                   help="telemetry shows the state S simulated seconds ago")
    g.add_argument("--gps-noise", type=options.number(0, 100), default=0.0, metavar="M",
                   help="GPS-like position noise on every reported position (std per axis, m)")
    g.add_argument("--gps-vel-noise", type=options.number(0, 20), default=0.0, metavar="M_S",
                   help="GPS-like velocity noise (std per axis, m/s)")
    g.add_argument("--noise-tau", type=options.number(0, 1e4, lo_open=True), default=2.0, metavar="S",
                   help="correlation time of the GPS noise (first-order Gauss-Markov)")
    g.add_argument("--wind", type=wind_vector, default=(0.0, 0.0), metavar="E,N",
                   help="steady wind every flying UAV drifts with (m/s ENU, toward)")
    g.add_argument("--gusts", type=options.number(0, 50), default=0.0, metavar="M_S",
                   help="gusts on top of the wind (std per axis, m/s)")
    g.add_argument("--gust-tau", type=options.number(0, 1e4, lo_open=True), default=5.0, metavar="S",
                   help="correlation time of the gusts")
    g.add_argument("--telemetry-loss", type=options.number(0, 0.99), default=0.0, metavar="P",
                   help="probability that each streamed telemetry message, and each setpoint, is lost")
    g.add_argument("--duplicate", type=options.number(0, 0.99), default=0.0, metavar="P",
                   help="probability that a streamed telemetry message arrives twice")
    g.add_argument("--telemetry-period", type=options.number(0, 60), default=0.0, metavar="S",
                   help="no telemetry stream faster than one message per S simulated seconds")
    g.add_argument("--air-seed", type=options.seed, default=0, help="seed of the noise, gusts and losses")


def air_from_args(args: argparse.Namespace):
    from sim.sitl.air import AirOptions

    return AirOptions(latency_s=args.latency, gps_noise_m=args.gps_noise, gps_vel_noise_m_s=args.gps_vel_noise,
                      noise_tau_s=args.noise_tau, wind_enu_m_s=tuple(args.wind), gust_m_s=args.gusts,
                      gust_tau_s=args.gust_tau, loss=args.telemetry_loss, duplicate=args.duplicate,
                      telemetry_period_s=args.telemetry_period, seed=args.air_seed)
