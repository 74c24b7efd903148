"""`swarm faults sensors`: the same held-out episodes flown through the real bridge clean and under each imperfect
world of `sim.sitl.air` (latency, GPS noise, wind, lost or duplicated messages, slow telemetry), side by side.

Each episode k of seed S (`sim.evaluate.episode_worlds`) is served by a lockstep SITL with the condition's air model
(seeded by S and k, so every policy meets the same noise, gusts and losses; the wind blows toward a direction drawn
per episode) and flown by the bridge ticking on telemetry instants with velocity + yaw setpoints, as `swarm demo`
flies: the clean row is then the in-process flight to float32 rounding, and a loaded machine slows the run down
instead of making the bridge miss ticks. Where an instant's telemetry is lost the bridge ticks on the samples it
has after SYNC_WAIT_S (wall); the lockstep SITL does not wait for a setpoint the air model lost, nor for one from
a vehicle whose position it did not send since the last step (lost, or not due under slow telemetry): that vehicle
flies on with its last setpoint, as on a real lossy link. Each
condition's capture rate is compared with the clean one on the same episodes (an exact McNemar test on the
discordant pairs) and given as a share of it.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from sim.config import ScenarioConfig

# The conditions (sim.sitl.air.AirOptions fields; "wind_m_s" is a speed whose direction is drawn per episode).
CONDITIONS: dict[str, dict] = {
    "clean": {},
    "latency": {"latency_s": 0.2},
    "noise": {"gps_noise_m": 1.0, "gps_vel_noise_m_s": 0.3},
    "wind": {"wind_m_s": 2.0, "gust_m_s": 0.5},
    "loss": {"loss": 0.1},
    "duplicate": {"duplicate": 0.1},
    "slow": {"telemetry_period_s": 1.0},
    "all": {"latency_s": 0.2, "gps_noise_m": 1.0, "gps_vel_noise_m_s": 0.3, "wind_m_s": 2.0, "gust_m_s": 0.5,
            "loss": 0.1},
    # The paper's pursuers fly 1-2.5 m/s, so 2 m/s of wind is 80% of their top speed (on a 15 m/s UAV that is a
    # 12 m/s wind). A breeze of 20% of it, alone and with the rest of "all":
    "breeze": {"wind_m_s": 0.5, "gust_m_s": 0.15},
    "all-breeze": {"latency_s": 0.2, "gps_noise_m": 1.0, "gps_vel_noise_m_s": 0.3, "wind_m_s": 0.5,
                   "gust_m_s": 0.15, "loss": 0.1},
}
TARGET_SHARE = 0.9     # the combined condition keeps at least this share of the clean capture rate


def air_options(condition: str, seed: int, k: int):
    """The AirOptions of a condition for episode k of seed `seed`."""
    from sim.sitl.air import AirOptions

    spec = dict(CONDITIONS[condition])
    air_seed = int(np.random.SeedSequence([seed, k, 7]).generate_state(1)[0])
    wind = spec.pop("wind_m_s", 0.0)
    if wind:
        angle = np.random.default_rng([seed, k, 11]).uniform(-math.pi, math.pi)
        spec["wind_enu_m_s"] = (wind * math.cos(angle), wind * math.sin(angle))
    return AirOptions(seed=air_seed, **spec)


@dataclass
class SensorEpisode:
    condition: str
    episode: int
    outcome: str
    steps: int
    pursuers: int
    lost_pursuers: int
    ticks: int
    missed_ticks: int
    wall_s: float
    ended: str
    error: str = ""
    air: dict = field(default_factory=dict)     # the air model's counters (messages dropped, duplicated)


SYNC_WAIT_S = 0.02      # wall s the bridge waits for an instant's missing telemetry before ticking without it
STEP_TIMEOUT_S = 0.25   # wall s the lockstep SITL waits for a setpoint (it does not wait for one the air lost)


def fly_episode(cfg: ScenarioConfig, pursuers, evader, seed: int, k: int, condition: str,
                say=lambda s: None) -> SensorEpisode:
    from bridge.errors import BridgeError
    from bridge.session import Bridge, BridgeOptions
    from bridge.setpoints import SetpointMode
    from sim.evaluate import episode_worlds
    from sim.sitl.server import Sitl, SitlOptions

    world = episode_worlds(cfg, seed, k, 1)
    n = int(world.present[0, :-1].sum())
    air = air_options(condition, seed, k)
    sitl = Sitl(cfg, SitlOptions(n_pursuers=n, tcp_base_port=0, lockstep=True, speedup=50.0,
                                 lockstep_timeout_s=STEP_TIMEOUT_S, episodes=1, air=air), evader,
                world_factory=lambda _: world)
    sitl.open()
    thread = sitl.start_thread()
    start = time.monotonic()
    error, report = "", None
    bridge = Bridge(cfg, pursuers, BridgeOptions([e["tcp"] for e in sitl.endpoints], mode=SetpointMode.VELOCITY,
                                                 arm=True, sync=True, connect_timeout_s=20.0,
                                                 sync_wait_s=SYNC_WAIT_S if air.loss or air.telemetry_period_s
                                                 else BridgeOptions.sync_wait_s),
                    say=say)
    try:
        report = bridge.fly(should_stop=lambda: bool(sitl.episodes_done))
    except BridgeError as err:
        error = str(err)
    sitl.stop()
    thread.join(5)
    ep = sitl.episode
    ctl = report.control if report is not None else None
    if sitl.episodes_done:
        outcome = sitl.episodes_done[0][1].name
    elif error:
        outcome = "ERROR"
    elif ctl is not None and ctl.ended == "every vehicle lost":
        outcome = "PURSUERS_LOST"      # the game goes on without pursuers; the bridge has nothing left to fly
    else:
        outcome = "UNFINISHED"
    return SensorEpisode(condition, k, outcome, int(ep.world.step[0]), n, int(n - ep.world.alive[0, :-1].sum()),
                         ctl.ticks if ctl else 0, ctl.missed_ticks if ctl else 0, time.monotonic() - start,
                         ctl.ended if ctl else "", error, dict(sitl.air.counters) if sitl.air else {})


def mcnemar_p(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pair counts b and c."""
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


@dataclass
class SensorRow:
    condition: str
    description: str
    episodes: int
    captured: int
    ci95: tuple[float, float]
    share_of_clean: float | None     # capture rate / clean capture rate
    clean_only: int                  # episodes captured clean but not under the condition
    condition_only: int              # and the other way round
    p_value: float                   # exact McNemar against clean
    outcomes: dict
    mean_missed_ticks: float
    lost_pursuers: int
    errors: int


def summarise(results: list[SensorEpisode], seed: int) -> list[SensorRow]:
    from sim.evaluate import Rate

    clean = {r.episode: r.outcome == "CAPTURED" for r in results if r.condition == "clean"}
    clean_rate = (sum(clean.values()) / len(clean)) if clean else None
    rows = []
    for condition in dict.fromkeys(r.condition for r in results):
        rs = [r for r in results if r.condition == condition]
        captured = sum(r.outcome == "CAPTURED" for r in rs)
        paired = [(clean[r.episode], r.outcome == "CAPTURED") for r in rs if r.episode in clean]
        b = sum(c and not x for c, x in paired)
        c_ = sum(x and not c for c, x in paired)
        outcomes: dict[str, int] = {}
        for r in rs:
            outcomes[r.outcome] = outcomes.get(r.outcome, 0) + 1
        share = (captured / len(rs)) / clean_rate if clean_rate else None
        rows.append(SensorRow(condition, air_options(condition, seed, 0).describe()
                              if condition != "clean" else "clean",
                              len(rs), captured, Rate.of(captured, len(rs)).ci95, share, b, c_, mcnemar_p(b, c_),
                              outcomes, float(np.mean([r.missed_ticks for r in rs])),
                              sum(r.lost_pursuers for r in rs), sum(bool(r.error) for r in rs)))
    return rows


def table(rows: list[SensorRow], reference: tuple[int, int] | None = None) -> str:
    lines = ["| condition | what | episodes | captured | capture [95% CI] | share of clean | lost only clean / "
             "only here | McNemar p | outcomes | pursuers lost | missed ticks / ep. | errors |",
             "|---|---|---:|---:|---|---:|---:|---:|---|---:|---:|---:|"]
    if reference is not None:
        captured, n = reference
        lines.append(f"| in-process | no MAVLink | {n} | {captured} | {captured / n:.0%} | | | | | | | |")
    for r in rows:
        share = "" if r.share_of_clean is None or r.condition == "clean" else f"{r.share_of_clean:.0%}"
        p = "" if r.condition == "clean" else f"{r.p_value:.2g}"
        pair = "" if r.condition == "clean" else f"{r.clean_only} / {r.condition_only}"
        outcomes = ", ".join(f"{k} {v}" for k, v in sorted(r.outcomes.items()))
        lines.append(f"| {r.condition} | {r.description} | {r.episodes} | {r.captured} | {r.captured / r.episodes:.0%} "
                     f"[{r.ci95[0]:.0%}, {r.ci95[1]:.0%}] | {share} | {pair} | {p} | {outcomes} | "
                     f"{r.lost_pursuers} | {r.mean_missed_ticks:.1f} | {r.errors} |")
    return "\n".join(lines)


def as_json(rows: list[SensorRow], results: list[SensorEpisode]) -> dict:
    return {"rows": [asdict(r) for r in rows], "episodes": [asdict(r) for r in results]}
