"""The imperfect world, batched: wind, GPS-like noise, telemetry latency and lost messages over B worlds at once,
for training in it (domain randomisation) and for evaluating a pursuit in it without MAVLink.

It models what the SITL's air model (`sim.sitl.air`) and the bridge do together, step for step (lockstep, one
control tick a world step):
- **What the pursuers see** (`AirState.perceive`): every UAV as telemetry shows it, the enemy's track included.
  Position and ground velocity (air velocity + wind) `latency_s` old (linear between the last two steps), plus
  first-order Gauss-Markov noise. A message lost (probability `loss` per UAV and step) leaves the last one seen.
  The bridge then takes out the vehicles' wind estimate (`wind_aware`, the autopilots' WIND report: the true wind
  low-passed over `wind_estimate_tau_s`): speed and heading are those of the air velocity (`air_frame`), so the
  policy flies in the air mass, where the chase is the still-air game; without it, the ground speed and course.
- **What the pursuers fly** (`AirState.command`): the bridge integrates the action over one step from the seen
  state (`sim.kinematics.integrate`, the pursuers' limits) and adds the wind estimate back (`ground_velocity`): a
  ground-velocity target. A setpoint lost (probability `loss`) leaves the last one. The autopilot tracks it over
  the ground: it flies the air velocity target - wind (`sim.sitl.setpoints.to_action`), which the step then clips
  to the limits.
- **How the air moves them** (`AirState.drift`): after the step every flying UAV, the enemy too, drifts by the
  wind over the step. The step's events are decided before the drift, as in the SITL.
The enemy decides on the true world (the SITL flies it there); only the pursuers' side is imperfect.

Every episode draws its own conditions from `AirRanges` (uniform in each range; the wind's direction uniform on
the circle) and its own noise, from one generator per episode, so an episode flies the same whatever batch it is
in. Frames: ENU, SI units, as `sim.world`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from sim.config import ScenarioConfig
from sim.frames import velocity_enu, wrap_pi
from sim.kinematics import integrate
from sim.step import clip_actions
from sim.world import World, speed_limits

WIND_ESTIMATE_TAU_S = 3.0   # project choice: an autopilot's wind estimate follows the wind with this lag (EKF-like)


def estimate_wind(estimate_enu_m_s, wind_enu_m_s, dt_s: float, tau_s: float = WIND_ESTIMATE_TAU_S):
    """The wind estimate one step on: a first-order low-pass of the wind (what a WIND report carries)."""
    return estimate_enu_m_s + (1.0 - math.exp(-dt_s / tau_s)) * (wind_enu_m_s - estimate_enu_m_s)


# the stream of an episode's air draws: SeedSequence([seed, episode, AIR_STREAM]), apart from its scenario draw
AIR_STREAM = 0xA1


@dataclass(frozen=True)
class AirRanges:
    """Ranges, (low, high), each condition is drawn from per episode; (x, x) fixes it, (0, 0) turns it off."""

    wind_m_s: tuple[float, float] = (0.0, 0.0)          # steady wind speed; direction uniform on the circle
    gust_m_s: tuple[float, float] = (0.0, 0.0)          # standard deviation of the gusts, per axis
    gust_tau_s: float = 5.0                             # correlation time of the gusts
    gps_noise_m: tuple[float, float] = (0.0, 0.0)       # standard deviation of position noise, per axis
    gps_vel_noise_m_s: tuple[float, float] = (0.0, 0.0)  # standard deviation of velocity noise, per axis
    noise_tau_s: float = 2.0                            # correlation time of the GPS noise
    latency_s: tuple[float, float] = (0.0, 0.0)         # telemetry age, at most one step (dt_s)
    loss: tuple[float, float] = (0.0, 0.0)              # probability a telemetry message / a setpoint is lost
    wind_estimate_tau_s: float = WIND_ESTIMATE_TAU_S     # the autopilots' wind estimate lags the wind by this
    wind_aware: bool = True                             # the bridge flies in the air mass (False: over the ground)

    def __post_init__(self) -> None:
        bad = []
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.endswith("tau_s"):
                if not (math.isfinite(value) and value > 0):
                    bad.append(f.name)
                continue
            if f.name == "wind_aware":
                continue
            lo, hi = (float(v) for v in value)
            object.__setattr__(self, f.name, (lo, hi))
            top = 1.0 if f.name == "loss" else math.inf
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi and (hi < top or top == math.inf)):
                bad.append(f.name)
        if bad:
            raise ValueError(f"bad air ranges {', '.join(bad)}: each a (low, high) with 0 <= low <= high "
                             f"(loss below 1), correlation times > 0")

    @classmethod
    def fixed(cls, wind_m_s: float = 0.0, gust_m_s: float = 0.0, gps_noise_m: float = 0.0,
              gps_vel_noise_m_s: float = 0.0, latency_s: float = 0.0, loss: float = 0.0, **other) -> "AirRanges":
        """One condition for every episode (the wind's direction still drawn per episode)."""
        return cls(wind_m_s=(wind_m_s,) * 2, gust_m_s=(gust_m_s,) * 2, gps_noise_m=(gps_noise_m,) * 2,
                   gps_vel_noise_m_s=(gps_vel_noise_m_s,) * 2, latency_s=(latency_s,) * 2, loss=(loss,) * 2, **other)

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name)[1] > 0 for f in fields(self) if isinstance(getattr(self, f.name), tuple))

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict, where: str = "air") -> "AirRanges":
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)}; "
                             f"expected some of {', '.join(sorted(names))}")
        out = {}
        for k, v in data.items():
            if k.endswith("tau_s"):
                out[k] = float(v)
            elif k == "wind_aware":
                if not isinstance(v, bool):
                    raise ValueError(f"{where}.wind_aware: true or false, got {v!r}")
                out[k] = v
            else:
                pair = tuple(v) if isinstance(v, (list, tuple)) else (v, v)
                if len(pair) != 2:
                    raise ValueError(f"{where}.{k}: a number or [low, high], got {v!r}")
                out[k] = pair
        return cls(**out)

    def check(self, cfg: ScenarioConfig) -> None:
        if self.latency_s[1] > cfg.dt_s:
            raise ValueError(f"air latency_s up to {self.latency_s[1]} s: at most one step ({cfg.dt_s} s) is modelled")

    def describe(self) -> str:
        def r(v, unit):
            return f"{v[0]:g}{unit}" if v[0] == v[1] else f"{v[0]:g}-{v[1]:g}{unit}"
        parts = []
        if self.latency_s[1]:
            parts.append(f"latency {r(tuple(1000 * x for x in self.latency_s), ' ms')}")
        if self.gps_noise_m[1] or self.gps_vel_noise_m_s[1]:
            parts.append(f"GPS noise {r(self.gps_noise_m, ' m')} / {r(self.gps_vel_noise_m_s, ' m/s')}")
        if self.wind_m_s[1] or self.gust_m_s[1]:
            parts.append(f"wind {r(self.wind_m_s, ' m/s')} + gusts {r(self.gust_m_s, ' m/s')}")
        if self.loss[1]:
            parts.append(f"loss {r(tuple(100 * x for x in self.loss), '%')}")
        return ", ".join(parts) or "clean"


def episode_generators(seed: int, episodes) -> list[np.random.Generator]:
    """One air generator per episode index (independent of the episode's scenario generator)."""
    return [np.random.default_rng(np.random.SeedSequence([seed, int(i), AIR_STREAM])) for i in episodes]


def air_frame(speed_m_s: np.ndarray, heading_rad: np.ndarray, wind_enu_m_s: np.ndarray) -> tuple[np.ndarray,
                                                                                                 np.ndarray]:
    """(speed, heading) of the air velocity of UAVs whose ground velocity is (speed, heading), ENU, in the wind
    [..., 2] (broadcast); where the air velocity is nil the heading stays."""
    vel = velocity_enu(speed_m_s, heading_rad) - wind_enu_m_s
    speed = np.hypot(vel[..., 0], vel[..., 1])
    return speed, np.where(speed > 1e-9, np.arctan2(vel[..., 1], vel[..., 0]), heading_rad)


def ground_velocity(speed_m_s: np.ndarray, heading_rad: np.ndarray, wind_enu_m_s: np.ndarray) -> np.ndarray:
    """[..., 2] ENU ground velocity of UAVs flying (speed, heading) through the air in the wind [..., 2]."""
    return velocity_enu(speed_m_s, heading_rad) + wind_enu_m_s


def _gauss_markov(value: np.ndarray, std: np.ndarray, tau_s: float, dt_s: float, white: np.ndarray) -> np.ndarray:
    a = math.exp(-dt_s / tau_s)
    return a * value + math.sqrt(1.0 - a * a) * std * white


@dataclass
class AirState:
    """The air of B worlds of A agents (pursuers, then the enemy): per-world conditions, the noises, and what the
    bridge last saw and sent. Arrays are [B, ...]; `rngs` one generator per world."""

    rngs: list
    wind_m_s: np.ndarray        # [B, 2] steady wind, ENU
    gust_std_m_s: np.ndarray    # [B]
    gust_m_s: np.ndarray        # [B, 2] the gust now
    pos_std_m: np.ndarray       # [B]
    vel_std_m_s: np.ndarray     # [B]
    pos_noise_m: np.ndarray     # [B, A, 2]
    vel_noise_m_s: np.ndarray   # [B, A, 2]
    latency_s: np.ndarray       # [B]
    loss: np.ndarray            # [B]
    ranges: AirRanges
    wind_estimate_m_s: np.ndarray | None = None  # [B, 2] the autopilots' wind estimate (the WIND report)
    prev_pos_m: np.ndarray | None = None     # [B, A, 2] true state one step ago (for latency)
    prev_vel_m_s: np.ndarray | None = None
    seen_pos_m: np.ndarray | None = None     # [B, A, 2] what the bridge saw last
    seen_vel_m_s: np.ndarray | None = None
    target_m_s: np.ndarray | None = None     # [B, A, 2] the ground-velocity targets last sent

    @classmethod
    def draw(cls, ranges: AirRanges, rngs: list, n_agents: int) -> "AirState":
        def u(rng, pair):
            return pair[0] if pair[0] == pair[1] else float(rng.uniform(pair[0], pair[1]))
        rows = []
        for rng in rngs:
            speed, direction = u(rng, ranges.wind_m_s), float(rng.uniform(-math.pi, math.pi))
            gust, pos, vel = u(rng, ranges.gust_m_s), u(rng, ranges.gps_noise_m), u(rng, ranges.gps_vel_noise_m_s)
            rows.append((speed * math.cos(direction), speed * math.sin(direction), gust, pos, vel,
                         u(rng, ranges.latency_s), u(rng, ranges.loss),
                         rng.standard_normal(2), rng.standard_normal((n_agents, 2)),
                         rng.standard_normal((n_agents, 2))))
        col = list(zip(*rows)) if rows else [()] * 10
        f = lambda k: np.array(col[k], np.float64)  # noqa: E731
        gust_std, pos_std, vel_std = f(2), f(3), f(4)
        B = len(rngs)
        return cls(rngs=list(rngs), wind_m_s=np.stack([f(0), f(1)], -1).reshape(B, 2), gust_std_m_s=gust_std,
                   gust_m_s=np.asarray(col[7], np.float64).reshape(B, 2) * gust_std[:, None],
                   pos_std_m=pos_std, vel_std_m_s=vel_std,
                   pos_noise_m=np.asarray(col[8], np.float64).reshape(B, n_agents, 2) * pos_std[:, None, None],
                   vel_noise_m_s=np.asarray(col[9], np.float64).reshape(B, n_agents, 2) * vel_std[:, None, None],
                   latency_s=f(5), loss=f(6), ranges=ranges,
                   wind_estimate_m_s=np.stack([f(0), f(1)], -1).reshape(B, 2))   # settled before the start

    def index(self, keep: np.ndarray) -> "AirState":
        """The air of worlds `keep` (as `World.index`)."""
        keep = np.asarray(keep)
        pick = lambda a: None if a is None else a[keep]  # noqa: E731
        return replace(self, rngs=[self.rngs[i] for i in np.arange(len(self.rngs))[keep]],
                       **{f.name: pick(getattr(self, f.name)) for f in fields(self)
                          if f.name not in ("rngs", "ranges")})

    def wind_now(self) -> np.ndarray:
        """[B, 2] ENU wind this step: steady + gust (m/s)."""
        return self.wind_m_s + self.gust_m_s

    # -- what the bridge sees -------------------------------------------------------------------------------------
    def _true(self, world: World) -> tuple[np.ndarray, np.ndarray]:
        return world.pos_m, velocity_enu(world.speed_m_s, world.heading_rad) + self.wind_now()[:, None, :]

    def perceive(self, world: World, cfg: ScenarioConfig) -> World:
        """The world as the bridge's snapshot shows it (see the module docstring): noisy, late, lossy positions;
        speed and heading those of the air velocity (`wind_aware`: the ground velocity less the wind estimate), or
        of the ground velocity. Call once per step, before acting."""
        pos, vel = self._true(world)
        if self.prev_pos_m is not None:
            w = (1.0 - self.latency_s / cfg.dt_s)[:, None, None]
            pos = self.prev_pos_m + w * (pos - self.prev_pos_m)
            vel = self.prev_vel_m_s + w * (vel - self.prev_vel_m_s)
        pos = pos + self.pos_noise_m
        vel = vel + self.vel_noise_m_s
        if self.seen_pos_m is not None:
            lost = self._dice(pos.shape[:2])
            pos = np.where(lost[..., None], self.seen_pos_m, pos)
            vel = np.where(lost[..., None], self.seen_vel_m_s, vel)
        self.seen_pos_m, self.seen_vel_m_s = pos, vel
        wind = self.wind_estimate_m_s[:, None] if self.ranges.wind_aware else np.zeros(2)
        speed, heading = air_frame(np.hypot(vel[..., 0], vel[..., 1]), np.arctan2(vel[..., 1], vel[..., 0]), wind)
        heading = np.where(speed > 1e-9, heading, world.heading_rad)
        return world.replace(pos_m=pos, speed_m_s=speed, heading_rad=heading)

    def _dice(self, shape: tuple[int, int]) -> np.ndarray:
        """[B, A] True where a message is lost this step (one draw per world and agent)."""
        out = np.zeros(shape, bool)
        for b in np.flatnonzero(self.loss > 0):
            out[b] = self.rngs[b].random(shape[1]) < self.loss[b]
        return out

    # -- what the pursuers fly ------------------------------------------------------------------------------------
    def command(self, world: World, seen: World, actions: np.ndarray, cfg: ScenarioConfig,
                rows: slice = slice(None, -1)) -> np.ndarray:
        """Actions [B, A, 2] (a_v m/s^2, heading rate rad/s) decided on `seen`, as the autopilots fly them in the
        wind: agents `rows` (the pursuers) integrate to a ground-velocity target (the bridge), keep the last
        target where a setpoint is lost, and fly target - wind over the air (the autopilot); other rows pass."""
        actions = np.array(actions, dtype=np.float64, copy=True)
        accel, rate = clip_actions(actions[:, rows], cfg)
        v_min, v_max = speed_limits(cfg, world.n_agents)
        _, speed, heading = integrate(np.zeros(seen.pos_m[:, rows].shape), seen.speed_m_s[:, rows],
                                      seen.heading_rad[:, rows], accel, rate, cfg.dt_s, v_min[rows], v_max[rows])
        target = ground_velocity(speed, heading, self.wind_estimate_m_s[:, None] if self.ranges.wind_aware else 0.0)
        if self.target_m_s is not None:
            lost = self._dice(target.shape[:2])
            target = np.where(lost[..., None], self.target_m_s, target)
        self.target_m_s = target
        air = target - self.wind_now()[:, None, :]
        speed_cmd = np.hypot(air[..., 0], air[..., 1])
        own_heading = world.heading_rad[:, rows]
        follow = np.where(speed_cmd > 1e-9, np.arctan2(air[..., 1], air[..., 0]), own_heading)
        actions[:, rows, 0] = (speed_cmd - world.speed_m_s[:, rows]) / cfg.dt_s
        actions[:, rows, 1] = wrap_pi(follow - own_heading) / cfg.dt_s
        return actions

    # -- how the air moves them -----------------------------------------------------------------------------------
    def drift(self, before: World, after: World, cfg: ScenarioConfig) -> World:
        """`after` (the step from `before`) with every flying UAV pushed by the wind over the step; then the gusts
        and noises move on, and the true state is kept for the next report's latency."""
        self.prev_pos_m, self.prev_vel_m_s = self._true(before)
        wind = self.wind_now()
        flying = after.alive & ~after.done[:, None]
        pos = after.pos_m + np.where(flying[..., None], wind[:, None, :] * cfg.dt_s, 0.0)
        self._advance(cfg.dt_s)
        return after.replace(pos_m=pos)

    def _advance(self, dt_s: float) -> None:
        B, A = self.pos_noise_m.shape[:2]
        white = np.zeros((B, 1 + 2 * A, 2))
        for b in range(B):
            if self.gust_std_m_s[b] or self.pos_std_m[b] or self.vel_std_m_s[b]:
                white[b] = self.rngs[b].standard_normal((1 + 2 * A, 2))
        r = self.ranges
        self.wind_estimate_m_s = estimate_wind(self.wind_estimate_m_s, self.wind_now(), dt_s, r.wind_estimate_tau_s)
        self.gust_m_s = _gauss_markov(self.gust_m_s, self.gust_std_m_s[:, None], r.gust_tau_s, dt_s, white[:, 0])
        self.pos_noise_m = _gauss_markov(self.pos_noise_m, self.pos_std_m[:, None, None], r.noise_tau_s, dt_s,
                                         white[:, 1:1 + A])
        self.vel_noise_m_s = _gauss_markov(self.vel_noise_m_s, self.vel_std_m_s[:, None, None], r.noise_tau_s, dt_s,
                                           white[:, 1 + A:])

