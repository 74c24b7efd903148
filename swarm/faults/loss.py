"""`swarm faults loss`: success rate of the whole stack (SITL + fault proxy + bridge) against link loss.

For each loss rate (`fly_episode`), the same episodes (seed S, episodes 0..N-1, `sim.evaluate.episode_worlds`)
flown by the bridge through a `swarm.faults.proxy.FaultProxy` to a SITL. The link is set up clean and turns lossy
(plus delay and jitter) when the bridge starts flying, so the figure is the policy's tolerance of a lossy link in
flight (a lossy set-up is tested apart). The SITL runs in real time x F and the bridge at one tick per world step
with acceleration + yaw-rate setpoints (velocity + yaw setpoints are integrated over the bridge's wall-clock
period, right only at F = 1). `realtime=False` uses a lockstep SITL with a short step timeout and the bridge
ticking on telemetry instants (the parity set-up: at 0% loss it equals the in-process reference, printed too;
under loss the bridge rarely sees a complete instant). The soak (`swarm faults soak`) is `swarm.faults.soak`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from sim.config import ScenarioConfig


@dataclass
class EpisodeResult:
    loss: float
    episode: int
    outcome: str
    steps: int
    pursuers: int
    lost_pursuers: int
    ticks: int
    missed_ticks: int
    dropped: int
    frames: int
    wall_s: float
    ended: str
    error: str = ""
    step_timeouts: int = 0       # lockstep: steps taken without every setpoint


@dataclass
class LossRow:
    loss: float
    episodes: int
    captured: int
    outcomes: dict = field(default_factory=dict)
    ci95: tuple[float, float] = (0.0, 0.0)
    mean_missed_ticks: float = 0.0
    dropped_share: float = 0.0
    errors: int = 0


def fly_episode(cfg: ScenarioConfig, pursuers, evader, seed: int, k: int, loss: float, speedup: float,
                delay_s: float, jitter_s: float, say=lambda s: None,
                realtime: bool = False, step_timeout_s: float = 0.05, mode: str = "acceleration") -> EpisodeResult:
    """Episode k of seed `seed` flown through a FaultProxy that turns lossy once the bridge flies."""
    from bridge.errors import BridgeError
    from bridge.session import Bridge, BridgeOptions
    from bridge.setpoints import SetpointMode
    from sim.evaluate import episode_worlds
    from swarm.faults.proxy import FaultProxy, LinkFaults
    from sim.sitl.server import Sitl, SitlOptions

    world = episode_worlds(cfg, seed, k, 1)
    n = int(world.present[0, :-1].sum())
    sitl = Sitl(cfg, SitlOptions(n_pursuers=n, tcp_base_port=0, speedup=speedup, episodes=1,
                                 lockstep=not realtime, lockstep_timeout_s=step_timeout_s), evader,
                world_factory=lambda _: world)
    sitl.open()
    thread = sitl.start_thread()
    faults = LinkFaults(loss=loss, delay_s=delay_s, jitter_s=jitter_s)
    start = time.monotonic()
    error, report = "", None
    with FaultProxy([e["tcp"] for e in sitl.endpoints], seed=seed * 1000 + k) as proxy:
        def hear(line: str) -> None:
            say(line)
            if line.startswith("flying"):
                proxy.set_faults(faults)

        bridge = Bridge(cfg, pursuers, BridgeOptions(proxy.urls, mode=SetpointMode(mode), arm=True, sync=not realtime,
                                                     rate_hz=speedup / cfg.dt_s if realtime else None,
                                                     connect_timeout_s=20.0), say=hear)
        try:
            report = bridge.fly(should_stop=lambda: bool(sitl.episodes_done))
        except BridgeError as err:
            error = str(err)
        deadline = time.monotonic() + 5.0
        while not sitl.episodes_done and time.monotonic() < deadline and report is not None:
            time.sleep(0.05)
    sitl.stop()
    thread.join(5)
    c = proxy.counters
    ep = sitl.episode
    outcome = sitl.episodes_done[0][1].name if sitl.episodes_done else ("ERROR" if error else "UNFINISHED")
    ctl = report.control if report is not None else None
    return EpisodeResult(
        loss, k, outcome, int(ep.world.step[0]), n, int(n - ep.world.alive[0, :-1].sum()),
        ctl.ticks if ctl else 0, ctl.missed_ticks if ctl else 0,
        c["to_vehicle_dropped"] + c["from_vehicle_dropped"], c["to_vehicle_frames"] + c["from_vehicle_frames"],
        time.monotonic() - start, ctl.ended if ctl else "", error, sitl.stats().get("lockstep_timeouts", 0))


def summarise(results: list[EpisodeResult]) -> list[LossRow]:
    from sim.evaluate import Rate

    rows = []
    for loss in sorted({r.loss for r in results}):
        rs = [r for r in results if r.loss == loss]
        captured = sum(r.outcome == "CAPTURED" for r in rs)
        outcomes: dict[str, int] = {}
        for r in rs:
            outcomes[r.outcome] = outcomes.get(r.outcome, 0) + 1
        frames = sum(r.frames for r in rs)
        rows.append(LossRow(loss, len(rs), captured, outcomes, Rate.of(captured, len(rs)).ci95,
                            float(np.mean([r.missed_ticks for r in rs])),
                            sum(r.dropped for r in rs) / frames if frames else 0.0, sum(bool(r.error) for r in rs)))
    return rows


def in_process_reference(cfg: ScenarioConfig, pursuers, evader, seed: int, episodes: int) -> LossRow:
    """The same episodes without MAVLink (sim.evaluate)."""
    from sim.evaluate import evaluate

    report = evaluate(cfg, pursuers, evader, episodes, seed, batch_size=episodes)
    d = report.to_dict()
    captured = int(round(d["success"]["rate"] * episodes))
    return LossRow(-1.0, episodes, captured, {"CAPTURED": captured}, tuple(d["success"]["ci95"]))
