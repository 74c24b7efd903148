"""`swarm faults parity`: a policy flown in-process and through MAVLink (lockstep SITL, real sockets, the bridge) on
the same episodes, and how far the two trajectories drift apart.

The bridge sees the world through the wire: positions on the wire grid (`sim.frames.wire_grid_m`, 0.12 mm at
500 m), velocities and yaw in float32, so its first observation already differs from the in-process one by about
1e-5 m; its velocity + yaw setpoints come back as float32 too. A smooth policy keeps that difference at the wire's
size for a whole episode (tests/bridge/test_parity.py: < 1 mm). A policy with discrete choices (which pursuer
takes which encirclement slot, which side of an NFZ to pass) amplifies it: once a choice falls the other way the
two flights are different flights, with possibly another outcome. This run says when that happens.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import ScenarioConfig

THRESHOLDS_M = (1e-3, 1.0)


@dataclass
class ParityEpisode:
    episode: int
    pursuers: int
    outcome_in_process: str
    outcome_mavlink: str
    steps_in_process: int
    steps_mavlink: int
    first_tick_error_m: float          # largest position difference at the first tick (the wire alone)
    max_error_m: float                 # over the whole flight (both still running)
    first_step_over_m: dict            # threshold (m) -> first step the difference passes it (None: never)

    @property
    def same_outcome(self) -> bool:
        return self.outcome_in_process == self.outcome_mavlink and self.steps_in_process == self.steps_mavlink


def in_process(world, cfg: ScenarioConfig, pursuers, evader):
    """[steps + 1, A, 2] positions and the outcome of the episode flown by `sim.step` alone."""
    from sim.policy import combine
    from sim.step import step
    from sim.world import Outcome

    pos = [world.pos_m[0].copy()]
    while not world.done[0]:
        world, _ = step(world, combine(world.read_only(), cfg, pursuers, evader), cfg)
        pos.append(world.pos_m[0].copy())
    return np.array(pos), Outcome(int(world.outcome[0])).name


def through_mavlink(world, cfg: ScenarioConfig, pursuers, evader):
    """The bridge's tick records and (outcome, steps) of the same episode flown through a lockstep SITL."""
    from bridge.session import Bridge, BridgeOptions
    from bridge.setpoints import SetpointMode
    from sim.sitl.server import Sitl, SitlOptions

    n = int(world.present[0, :-1].sum())
    sitl = Sitl(cfg, SitlOptions(n_pursuers=n, tcp_base_port=0, lockstep=True, speedup=50.0, episodes=1), evader,
                world_factory=lambda _: world)
    sitl.open()
    thread = sitl.start_thread()
    try:
        bridge = Bridge(cfg, pursuers, BridgeOptions([e["tcp"] for e in sitl.endpoints], mode=SetpointMode.VELOCITY,
                                                     arm=True, sync=True, record=True), say=lambda s: None)
        report = bridge.fly(should_stop=lambda: bool(sitl.episodes_done)).control
    finally:
        sitl.stop()
        thread.join(5)
    (_, outcome, steps), = sitl.episodes_done
    return report.records, outcome.name, steps


def compare(cfg: ScenarioConfig, pursuers, evader, seed: int, k: int) -> ParityEpisode:
    from sim.evaluate import episode_worlds

    world = episode_worlds(cfg, seed, k, 1)
    slots = np.flatnonzero(world.present[0, :-1])
    ref_pos, ref_outcome = in_process(world, cfg, pursuers, evader)
    records, outcome, steps = through_mavlink(world, cfg, pursuers, evader)
    errors = []
    for r in records:
        if r.step >= len(ref_pos):
            break
        live = r.alive
        own = np.abs(r.pos_enu_m[live] - ref_pos[r.step, slots][live]).max(initial=0.0)
        errors.append(max(own, float(np.abs(r.enemy_enu_m - ref_pos[r.step, -1]).max())))
    errors = np.array(errors) if errors else np.zeros(1)
    first_over = {}
    for t in THRESHOLDS_M:
        over = np.flatnonzero(errors > t)
        first_over[t] = int(records[over[0]].step) if len(over) else None
    return ParityEpisode(k, len(slots), ref_outcome, outcome, len(ref_pos) - 1, steps, float(errors[0]),
                         float(errors.max()), first_over)


def table(rows: list[ParityEpisode]) -> str:
    lines = ["| episode | pursuers | in-process | through MAVLink | first tick (m) | largest (m) | "
             "first step > 1 mm | first step > 1 m |", "|---:|---:|---|---|---:|---:|---:|---:|"]
    for r in rows:
        a, b = r.first_step_over_m[THRESHOLDS_M[0]], r.first_step_over_m[THRESHOLDS_M[1]]
        lines.append(f"| {r.episode} | {r.pursuers} | {r.outcome_in_process} @ {r.steps_in_process} | "
                     f"{r.outcome_mavlink} @ {r.steps_mavlink} | {r.first_tick_error_m:.1e} | {r.max_error_m:.2g} | "
                     f"{'-' if a is None else a} | {'-' if b is None else b} |")
    same = sum(r.same_outcome for r in rows)
    lines.append(f"\nsame outcome and step count: {same} of {len(rows)}; within 1 mm for the whole episode: "
                 f"{sum(r.first_step_over_m[THRESHOLDS_M[0]] is None for r in rows)} of {len(rows)}")
    return "\n".join(lines)
