"""What real vehicles have and the kinematic world lacks: telemetry latency, GPS-like noise, wind, lost and
duplicated messages, and a telemetry rate below the control rate. Off by default (`AirOptions()`), and then the
SITL sends exactly what it sent before; all of it runs on the simulated clock from one seed.

- latency_s: every telemetry message describes the state latency_s ago (linear between world steps; heading the
  short way round), as if the link delayed it; it carries its send time.
- gps_noise_m / gps_vel_noise_m_s: noise on each vehicle's reported position / velocity and on the enemy's track
  (its ADS-B comes from a GPS too), per axis, first-order Gauss-Markov with correlation time noise_tau_s (GPS
  errors wander rather than jump) and the given standard deviation. Attitude (yaw) stays exact.
- wind_enu_m_s + gust_m_s: every flying UAV drifts with the wind (a steady ENU vector plus gusts, Gauss-Markov
  with gust_tau_s, the same over the battlefield); the reported (ground) velocity includes it, the heading does not.
  Each vehicle reports its wind estimate (WIND, WIND_COV): the wind low-passed as `sim.air.estimate_wind` does,
  settled on the steady wind at the start; (0, 0) in still air.
- loss / duplicate: each streamed telemetry message, on each link, is dropped with probability `loss`, else sent
  twice with probability `duplicate`; each incoming setpoint is dropped with probability `loss`.
- telemetry_period_s: no stream is sent more often than this (the control may tick faster).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim import frames
from sim.air import estimate_wind


@dataclass(frozen=True)
class AirOptions:
    latency_s: float = 0.0
    gps_noise_m: float = 0.0
    gps_vel_noise_m_s: float = 0.0
    noise_tau_s: float = 2.0
    wind_enu_m_s: tuple[float, float] = (0.0, 0.0)
    gust_m_s: float = 0.0
    gust_tau_s: float = 5.0
    loss: float = 0.0
    duplicate: float = 0.0
    telemetry_period_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        bad = [name for name in ("latency_s", "gps_noise_m", "gps_vel_noise_m_s", "gust_m_s", "telemetry_period_s")
               if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0)]
        bad += [name for name in ("noise_tau_s", "gust_tau_s") if not getattr(self, name) > 0]
        bad += [name for name in ("loss", "duplicate") if not 0.0 <= getattr(self, name) < 1.0]
        if len(self.wind_enu_m_s) != 2 or not all(math.isfinite(w) for w in self.wind_enu_m_s):
            bad.append("wind_enu_m_s")
        if bad:
            raise ValueError(f"bad air options {', '.join(bad)}: delays, noises, gusts and periods >= 0 and finite, "
                             f"correlation times > 0, loss and duplicate in [0, 1)")

    @property
    def active(self) -> bool:
        return self != AirOptions(seed=self.seed, noise_tau_s=self.noise_tau_s, gust_tau_s=self.gust_tau_s)

    @property
    def windy(self) -> bool:
        return self.gust_m_s > 0 or any(w != 0 for w in self.wind_enu_m_s)

    def describe(self) -> str:
        parts = []
        if self.latency_s:
            parts.append(f"{1000 * self.latency_s:g} ms latency")
        if self.gps_noise_m or self.gps_vel_noise_m_s:
            parts.append(f"GPS noise {self.gps_noise_m:g} m / {self.gps_vel_noise_m_s:g} m/s")
        if self.windy:
            parts.append(f"wind {math.hypot(*self.wind_enu_m_s):g} m/s + gusts {self.gust_m_s:g} m/s")
        if self.loss:
            parts.append(f"{100 * self.loss:g}% loss")
        if self.duplicate:
            parts.append(f"{100 * self.duplicate:g}% duplicated")
        if self.telemetry_period_s:
            parts.append(f"telemetry every {self.telemetry_period_s:g} s")
        return ", ".join(parts) or "clean"


@dataclass(frozen=True)
class Reported:
    """A UAV as telemetry shows it (ENU, SI): position, ground velocity, heading and heading rate."""

    pos_enu_m: tuple[float, float]
    vel_enu_m_s: tuple[float, float]
    heading_enu_rad: float
    heading_rate_enu_rad_s: float

    @property
    def speed_m_s(self) -> float:
        return math.hypot(*self.vel_enu_m_s)


class _GaussMarkov:
    """First-order Gauss-Markov noise in 2D with stationary standard deviation `std` and correlation time tau."""

    def __init__(self, std: float, tau_s: float, rng: np.random.Generator):
        self.std, self.tau_s, self.rng = std, tau_s, rng
        self.value = rng.normal(0.0, std, 2) if std > 0 else np.zeros(2)

    def advance(self, dt_s: float) -> np.ndarray:
        if self.std > 0:
            a = math.exp(-dt_s / self.tau_s)
            self.value = a * self.value + math.sqrt(1.0 - a * a) * self.rng.normal(0.0, self.std, 2)
        return self.value


class Air:
    """The air model of one SITL: wind, each UAV's noise and recent states, and the message dice. UAVs are keyed
    by world slot (the enemy's is -1)."""

    def __init__(self, options: AirOptions, slots: list[int]):
        self.options = options
        seeds = np.random.SeedSequence(options.seed).spawn(3 + len(slots) + 1)
        self.dice = np.random.default_rng(seeds[0])
        self.gust = _GaussMarkov(options.gust_m_s, options.gust_tau_s, np.random.default_rng(seeds[1]))
        self.wind_estimate = np.asarray(options.wind_enu_m_s, dtype=np.float64)   # [2] ENU m/s, what WIND reports
        keys = list(slots) + [-1]
        self.pos_noise = {k: _GaussMarkov(options.gps_noise_m, options.noise_tau_s, np.random.default_rng(s))
                          for k, s in zip(keys, seeds[2:])}
        vel_rng = np.random.default_rng(seeds[-1])
        self.vel_noise = {k: _GaussMarkov(options.gps_vel_noise_m_s, options.noise_tau_s, vel_rng) for k in keys}
        self.history: dict[int, list[tuple[int, Reported]]] = {k: [] for k in keys}
        self.counters = {"telemetry_dropped": 0, "telemetry_duplicated": 0, "setpoints_dropped": 0}

    # -- the world's side -------------------------------------------------------------------------------------
    def wind_m_s(self) -> np.ndarray:
        """[2] ENU wind now (m/s)."""
        return np.asarray(self.options.wind_enu_m_s, dtype=np.float64) + self.gust.value

    def advance(self, dt_s: float) -> None:
        """Move the wind estimate, the gusts and the noises on by one world step."""
        if self.options.windy:
            self.wind_estimate = estimate_wind(self.wind_estimate, self.wind_m_s(), dt_s)
        self.gust.advance(dt_s)
        for k in self.pos_noise:
            self.pos_noise[k].advance(dt_s)
            self.vel_noise[k].advance(dt_s)

    def record(self, slot: int, t_us: int, pos_enu_m, speed_m_s: float, heading_enu_rad: float,
               heading_rate_enu_rad_s: float, flying: bool) -> None:
        """The true state of a UAV at t_us (what the reports are made of): ground velocity = air + wind."""
        vel = frames.velocity_enu(speed_m_s, heading_enu_rad) if flying else np.zeros(2)
        if flying and self.options.windy:
            vel = vel + self.wind_m_s()
        pos = np.asarray(pos_enu_m, dtype=np.float64)
        if flying or slot == -1:
            pos = pos + self.pos_noise[slot].value
            vel = vel + self.vel_noise[slot].value if flying else vel
        history = self.history[slot]
        history.append((t_us, Reported((float(pos[0]), float(pos[1])), (float(vel[0]), float(vel[1])),
                                       float(heading_enu_rad), float(heading_rate_enu_rad_s))))
        # keep what a report can still reach: the last state at or before latency_s ago, and everything after it
        latency_us = int(round(self.options.latency_s * 1e6))
        while len(history) > 2 and history[1][0] <= t_us - latency_us:
            history.pop(0)

    def reset(self) -> None:
        for history in self.history.values():
            history.clear()

    def report(self, slot: int, now_us: int) -> Reported | None:
        """What telemetry sent at now_us shows of a UAV: its recorded state latency_s earlier (None before any)."""
        history = self.history[slot]
        if not history:
            return None
        t_us = now_us - int(round(self.options.latency_s * 1e6))
        if t_us <= history[0][0]:
            return history[0][1]
        for i in range(len(history) - 1, 0, -1):     # newest first: a few entries (latency / dt + 2)
            (t0, a), (t1, b) = history[i - 1], history[i]
            if t0 <= t_us:
                if t_us >= t1:
                    return b
                w = (t_us - t0) / (t1 - t0)
                lerp = lambda x, y: tuple(float(p + w * (q - p)) for p, q in zip(x, y))  # noqa: E731
                heading = a.heading_enu_rad + w * float(frames.wrap_pi(b.heading_enu_rad - a.heading_enu_rad))
                return Reported(lerp(a.pos_enu_m, b.pos_enu_m), lerp(a.vel_enu_m_s, b.vel_enu_m_s),
                                float(frames.wrap_pi(heading)),
                                a.heading_rate_enu_rad_s + w * (b.heading_rate_enu_rad_s - a.heading_rate_enu_rad_s))
        return history[-1][1]

    # -- the link's side ----------------------------------------------------------------------------------------
    def copies(self) -> int:
        """How many times the next streamed message goes out: 0 (lost), 1 or 2 (duplicated)."""
        opt = self.options
        if opt.loss and self.dice.random() < opt.loss:
            self.counters["telemetry_dropped"] += 1
            return 0
        if opt.duplicate and self.dice.random() < opt.duplicate:
            self.counters["telemetry_duplicated"] += 1
            return 2
        return 1

    def setpoint_lost(self) -> bool:
        if self.options.loss and self.dice.random() < self.options.loss:
            self.counters["setpoints_dropped"] += 1
            return True
        return False
