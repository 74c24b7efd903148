"""The control loop: each tick, telemetry -> world snapshot -> policy -> one setpoint per vehicle; and link health.

Ticks are either periodic (absolute deadlines every `period_s`, so jitter does not accumulate; a tick more than a
period late is skipped, counted and reported) or, with `sync`, driven by telemetry: a tick fires when every
vehicle in the swarm has reported the same new instant (a lockstep SITL waits for the setpoints before its next
step). Health each pass: heartbeat loss (> heartbeat_timeout_s), a closed link, FLIGHT_TERMINATION, disarm or
landing in flight mark a vehicle lost; the others re-plan with the remaining count (the snapshot reassigns
slots). A vehicle lost to heartbeat loss alone whose HEARTBEATs come back (armed, flying, not terminated) rejoins:
the team re-plans with it, the bridge asks it for GUIDED / OFFBOARD again until it is back in that mode (PX4 needs
the setpoints the ticks now stream), and the log says so. A stale enemy track is reported and the swarm holds
until it comes back.
"""

from __future__ import annotations

import time
from dataclasses import astuple, dataclass, field, fields
from typing import Callable

import numpy as np

from bridge import setpoints
from bridge.autopilot import Autopilot
from bridge.enemy import EnemyTrack
from bridge.errors import PolicyError
from bridge.flight import hold_all
from bridge.mission import Field
from bridge.setpoints import SetpointMode
from bridge.snapshot import Snapshot
from bridge.swarm_link import SwarmLink
from bridge.vehicle import SILENCE_REASON
from bridge.wire import AUTOPILOT_COMPID, mavlink as M
from sim import frames
from sim.config import ScenarioConfig


REJOIN_MODE_RETRY_S = 0.5   # wall s between GUIDED / OFFBOARD requests to a rejoined vehicle


@dataclass(frozen=True)
class ControlOptions:
    mode: SetpointMode = SetpointMode.VELOCITY
    period_s: float = 0.5
    sync: bool = False
    heartbeat_timeout_s: float = 2.0
    enemy_stale_s: float = 2.0
    sync_wait_s: float = 0.5          # sync: tick anyway when some vehicle is this late
    landed_state: bool = True         # EXTENDED_SYS_STATE is streamed (sync waits for it too)
    enemy_local: bool = False         # the float enemy track is streamed (sync waits for it too)
    duration_s: float | None = None
    record: bool = False              # keep every tick's positions (parity checks)


@dataclass
class TickRecord:
    time_ms: int
    step: int
    pos_enu_m: np.ndarray          # [V, 2] every vehicle's reported position
    enemy_enu_m: np.ndarray        # [2]
    alive: np.ndarray              # [V]


@dataclass
class ControlReport:
    ended: str = ""
    ticks: int = 0
    missed_ticks: int = 0
    holds: int = 0
    latency_s: list[float] = field(default_factory=list)   # last telemetry received -> last setpoint sent
    compute_s: list[float] = field(default_factory=list)   # tick start -> last setpoint sent
    lost: dict[str, str] = field(default_factory=dict)       # every loss seen, rejoined vehicles included
    rejoined: list[str] = field(default_factory=list)         # one entry per rejoin
    records: list[TickRecord] = field(default_factory=list)


class ControlLoop:
    def __init__(self, link: SwarmLink, snapshot: Snapshot, field_: Field, origin_deg: tuple[float, float],
                 policy: Callable, cfg: ScenarioConfig, options: ControlOptions, say: Callable[[str], None],
                 log=None, should_stop: Callable[[], bool] | None = None, clock: Callable[[], float] = time.monotonic):
        self.link, self.snapshot, self.field, self.origin = link, snapshot, field_, origin_deg
        self.policy, self.cfg, self.opt, self.say, self.log = policy, cfg, options, say, log
        self.should_stop = should_stop or (lambda: False)
        self.clock = clock
        self.enemy: EnemyTrack = link.enemy
        self.report = ControlReport()
        self.holding = False
        self._t0_ms: int | None = None
        self._last_tick_ms = -1
        self._pending_ms, self._pending_wall = -1, 0.0
        self._last_late_say = -1e9
        self._setpoint_names: dict[type, tuple] = {}    # a target's class -> the logged names (one tuple each)

    # -- the loop -------------------------------------------------------------------------------------------
    def run(self) -> ControlReport:
        start = self.clock()
        next_tick = start
        while True:
            now = self.clock()
            wait = 0.05 if self.opt.sync else min(max(0.0, next_tick - now), 0.05)
            self.link.pump(wait)
            if self.should_stop():
                self.report.ended = "stopped"
                break
            now = self.clock()
            self._health(now)
            if not any(v.active for v in self.link.vehicles):
                self.report.ended = "every vehicle lost"
                break
            if self.opt.duration_s is not None and now - start >= self.opt.duration_s:
                self.report.ended = "duration reached"
                break
            if self.opt.sync:
                t_ms = self._sync_time(now)
                if t_ms is not None:
                    self._tick(t_ms, now)
            elif now >= next_tick:
                behind = now - next_tick
                if behind >= self.opt.period_s:
                    skipped = int(behind // self.opt.period_s)
                    self.report.missed_ticks += skipped
                    next_tick += skipped * self.opt.period_s
                    if now - self._last_late_say > 2.0:
                        self._last_late_say = now
                        self.say(f"control loop behind by {1000 * behind:.0f} ms: {skipped} tick(s) skipped "
                                 f"({self.report.missed_ticks} in all)")
                next_tick += self.opt.period_s
                t_ms = max((v.link_time_ms for v in self.link.vehicles if v.active), default=0)
                self._tick(t_ms, now)
        return self.report

    def _sync_time(self, now: float) -> int | None:
        active = [v for v in self.link.vehicles if v.active]
        times = [v.sample_time_ms() for v in active]
        known = [t for t in times if t is not None]
        if not known:
            return None
        t_ms = max(known)
        if t_ms <= self._last_tick_ms:
            return None
        ready = all(t == t_ms for t in times)
        if self.opt.landed_state:
            ready &= all(v.landed_time_ms == t_ms for v in active)
        if self.opt.enemy_local:
            ready &= self.enemy.local_time_ms == t_ms
        if ready:
            return t_ms
        if self._pending_ms != t_ms:
            self._pending_ms, self._pending_wall = t_ms, now
        elif now - self._pending_wall > self.opt.sync_wait_s:
            late = [v.name for v, t in zip(active, times) if t != t_ms]
            self.say(f"tick at {t_ms} ms without a complete sample from {', '.join(late) or 'the enemy track'}")
            return t_ms
        return None

    # -- health -------------------------------------------------------------------------------------------------
    def _health(self, now: float) -> None:
        for v in self.link.vehicles:
            link = self.link.links[v.slot]
            if v.lost is not None:
                if not link.closed and v.back_from_silence(now, self.opt.heartbeat_timeout_s):
                    self._rejoin(v, now)
                continue
            if v.sysid is None:
                continue
            if v.lost_to_silence:
                self._ask_guided_again(v, now)
            reason = f"link closed ({link.close_reason})" if link.closed else v.down_reason(now, self.opt.heartbeat_timeout_s)
            if reason is None:
                continue
            v.lost = reason
            v.lost_to_silence = not link.closed and reason.startswith(SILENCE_REASON)
            self.report.lost[v.name] = reason
            left = sum(x.active for x in self.link.vehicles)
            self.say(f"{v.name} lost: {reason}; {left} vehicle(s) re-plan")
            if self.log is not None:
                self.log.log_link_event(v.sysid, "lost", reason, time_s=max(v.link_time_ms, 0) / 1000)
            if not link.closed and v.autopilot is not None:   # it may still hear us: tell it to hold
                p1, p2, p3 = v.autopilot.hold_params()
                link.send(M.MAVLink_command_long_message(v.sysid, AUTOPILOT_COMPID, M.MAV_CMD_DO_SET_MODE, 0,
                                                         p1, p2, p3, 0, 0, 0, 0))

    def _rejoin(self, v, now: float) -> None:
        v.lost = None
        self.report.rejoined.append(v.name)
        n = sum(x.active for x in self.link.vehicles)
        self.say(f"{v.name} rejoined: HEARTBEAT back, mode {v.mode_name()}; {n} vehicle(s) re-plan")
        if self.log is not None:
            self.log.log_link_event(v.sysid, "recovered", "rejoined the team: HEARTBEAT back",
                                    time_s=max(v.link_time_ms, 0) / 1000)
        self._ask_guided_again(v, now)

    def _ask_guided_again(self, v, now: float) -> None:
        """Until a rejoined vehicle is back in GUIDED / OFFBOARD (the bridge told it to hold when it went quiet),
        ask again every half second; PX4 accepts OFFBOARD once the ticks' setpoints have streamed for 1 s."""
        if v.autopilot is None or v.autopilot.in_guided(v.custom_mode):
            v.lost_to_silence = False
            return
        if now - v.rejoin_mode_wall_s >= REJOIN_MODE_RETRY_S:
            v.rejoin_mode_wall_s = now
            p1, p2, p3 = v.autopilot.guided_params()
            self.link.links[v.slot].send(M.MAVLink_command_long_message(
                v.sysid, AUTOPILOT_COMPID, M.MAV_CMD_DO_SET_MODE, 0, p1, p2, p3, 0, 0, 0, 0))

    def _enemy_stale(self, now: float) -> None:
        if not self.holding:
            self.holding = True
            self.report.holds += 1
            age = self.enemy.age_s(now)
            self.say(f"enemy track stale (no ADSB_VEHICLE for {age:.1f} s): every vehicle holds until it is back")
            failed = hold_all(self.link, [v for v in self.link.vehicles if v.active])
            if failed:
                self.say("hold not confirmed by " + ", ".join(failed))
            if self.log is not None:
                for v in self.link.vehicles:
                    if v.active:
                        self.log.log_link_event(v.sysid, "failsafe", "enemy track stale: hold", time_s=v.link_time_ms / 1000)
        for v in self.link.vehicles:        # PX4 needs setpoints streaming to re-enter OFFBOARD
            if v.active and v.autopilot is Autopilot.PX4 and v.sample() is not None:
                self.link.send(v, setpoints.message(setpoints.hold_target(v.sample()), v.sysid, v.link_time_ms))

    def _resume(self) -> None:
        self.holding = False
        active = [v for v in self.link.vehicles if v.active]
        results = self.link.command_all([(v, M.MAV_CMD_DO_SET_MODE, v.autopilot.guided_params()) for v in active])
        self.say("enemy track back: resuming" + ("" if all(r == M.MAV_RESULT_ACCEPTED for r in results)
                                                 else f" (mode results {results})"))

    # -- one tick -------------------------------------------------------------------------------------------
    def _tick(self, t_ms: int, now: float) -> None:
        started = self.clock()
        self._last_tick_ms = t_ms
        fresh = self.enemy.age_s(now) <= self.opt.enemy_stale_s
        estimate = self.enemy.estimate(self.origin, wall_s=now) if fresh else None
        if estimate is None:
            self._enemy_stale(now)
            return
        if self.holding:
            self._resume()
        if self._t0_ms is None:
            self._t0_ms = t_ms
        step = int(round((t_ms - self._t0_ms) / (1000 * self.cfg.dt_s)))
        vehicles = self.link.vehicles
        samples = [v.sample() for v in vehicles]
        alive = [v.active and s is not None for v, s in zip(vehicles, samples)]
        world = self.snapshot.build(samples, alive, estimate, self.field, step)
        actions = self._actions(world)
        targets = {}
        for k, v in enumerate(vehicles):
            if not alive[k]:
                continue
            b, i = self.snapshot.place(k)
            target = setpoints.target_for(self.opt.mode, actions[b, i], samples[k], self.cfg, self.opt.period_s)
            self.link.send(v, setpoints.message(target, v.sysid, t_ms))
            targets[v.sysid] = target
        done = self.clock()
        self.report.ticks += 1
        self.report.latency_s.append(done - max(self.link.last_rx_wall_s, 0.0))
        self.report.compute_s.append(done - started)
        if self.opt.record:
            pos = np.array([frames_pos(s) for s in samples])
            self.report.records.append(TickRecord(t_ms, step, pos, np.array(estimate.pos_enu_m), np.array(alive)))
        if self.log is not None:
            self._log(world, actions, targets, t_ms)

    def _actions(self, world) -> np.ndarray:
        try:
            actions = setpoints.check_actions(self.policy(world.read_only(), self.cfg),
                                              (world.batch_size, world.n_agents, 2))
        except ValueError as err:
            raise PolicyError(f"policy: {err}") from None
        bad = ~np.isfinite(actions).all(axis=2) & world.alive
        bad[:, -1] = False
        if bad.any():
            raise PolicyError(f"policy returned a non-finite action for {int(bad.sum())} pursuer(s): "
                              f"{actions[bad][0].tolist()}")
        return actions

    def _log(self, world, actions, targets, t_ms: int) -> None:
        time_s, log_setpoint = t_ms / 1000, self.log.log_setpoint_values
        for sysid, target in targets.items():
            kind = type(target)
            names = self._setpoint_names.get(kind)
            if names is None:                       # the logged names: the target's fields, then the mask
                names = self._setpoint_names[kind] = (*(f.name for f in fields(target)), "type_mask")
            log_setpoint(sysid, "SET_POSITION_TARGET_LOCAL_NED", names,
                         (*astuple(target), float(setpoints.type_mask(target))), time_s)
        self.log.log_world(world, self.cfg, sim_time_s=float(world.step[0]) * self.cfg.dt_s,
                           actions=actions, observe_in_writer=True)


def frames_pos(sample) -> tuple[float, float]:
    """ENU position of a sample (NaN when there is none)."""
    if sample is None:
        return (float("nan"), float("nan"))
    east, north = frames.ned_to_enu(sample.pos_ned_m)
    return (float(east), float(north))
