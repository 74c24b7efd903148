"""One episode of the served world (B = 1): the enemy's policy, the step, and what the vehicles may not do.

The world advances only through `sim.step.step`, with the pursuers' actions from their vehicles and the enemy's
from its policy (the last row of `policy(world, cfg)`), so a UAV flown over MAVLink moves exactly as in training.
Before the episode starts (the enemy and the episode clock wait for every pursuer to be armed in GUIDED, or for
the enemy delay) the game does not step, but a pursuer that has taken off already flies on its own
(`fly_before_start`: eq. 2's kinematics and limits, no events, no step count), as each vehicle of a real swarm
would. A pursuer that is not flying (never armed) stays parked: after each step its position, speed and heading
are put back (it still counts in the world's geometry, as a parked UAV would).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from sim import frames
from sim.config import ScenarioConfig
from sim.kinematics import integrate
from sim.step import StepResult, step
from sim.world import Outcome, World, speed_limits

Policy = Callable[[World, ScenarioConfig], np.ndarray]


class Episode:
    def __init__(self, world: World, cfg: ScenarioConfig, evader: Policy, index: int):
        if world.batch_size != 1:
            raise ValueError(f"the SITL serves one world, got a batch of {world.batch_size}")
        self.world, self.cfg, self.evader, self.index = world, cfg, evader, index
        self.initial = world
        self.started = False
        self.sim_start_us = -1
        self.trajectory: list[np.ndarray] = [world.pos_m[0].copy()]   # [A, 2] per step, ENU

    @property
    def outcome(self) -> Outcome:
        return Outcome(int(self.world.outcome[0]))

    @property
    def pursuer_slots(self) -> list[int]:
        """Present pursuer slots (the served vehicles), in slot order."""
        return [int(i) for i in np.flatnonzero(self.world.present[0, :-1])]

    def remove(self, slot: int) -> None:
        """A UAV leaves the world (forced disarm in flight)."""
        alive = self.world.alive.copy()
        alive[0, slot] = False
        self.world = self.world.replace(alive=alive)

    def fly_before_start(self, pursuer_actions: dict[int, tuple[float, float]]) -> None:
        """Move the pursuers in `pursuer_actions` (slot -> (a_v m/s^2, heading rate rad/s ENU)) one dt with eq. 2,
        clipped as `sim.step` clips; the enemy, the others, the step count and the outcome stay as they are (the
        game's events begin with the episode)."""
        world = self.world
        slots = sorted(pursuer_actions)
        if not slots:
            return
        cfg = self.cfg
        accel = np.clip([pursuer_actions[s][0] for s in slots], -cfg.accel_max_m_s2, cfg.accel_max_m_s2)
        rate = np.clip([pursuer_actions[s][1] for s in slots], -cfg.heading_rate_max_rad_s, cfg.heading_rate_max_rad_s)
        v_min, v_max = speed_limits(cfg, world.n_agents)
        moved_pos, moved_speed, moved_heading = integrate(
            world.pos_m[0, slots], world.speed_m_s[0, slots], world.heading_rad[0, slots], accel, rate, cfg.dt_s,
            v_min[slots], v_max[slots])
        pos, speed, heading = world.pos_m.copy(), world.speed_m_s.copy(), world.heading_rad.copy()
        pos[0, slots], speed[0, slots], heading[0, slots] = moved_pos, moved_speed, moved_heading
        self.previous, self.world = world, world.replace(pos_m=pos, speed_m_s=speed, heading_rad=heading)

    def start(self, sim_us: int) -> None:
        """The enemy and the episode clock start; the trajectory begins at the world as it is now."""
        self.started, self.sim_start_us = True, sim_us
        self.trajectory = [self.world.pos_m[0].copy()]

    def step(self, pursuer_actions: dict[int, tuple[float, float]], flying: set[int]) -> StepResult:
        """One world step. pursuer_actions: slot -> (a_v m/s^2, heading rate rad/s ENU); slots not flying are
        parked. Returns the StepResult; `self.world` is the new world."""
        world = self.world
        actions = np.zeros((1, world.n_agents, 2))
        for slot, action in pursuer_actions.items():
            actions[0, slot] = action
        actions[0, -1] = np.asarray(self.evader(world.read_only(), self.cfg), dtype=np.float64)[0, -1]
        new, result = step(world, actions, self.cfg)
        parked = [s for s in self.pursuer_slots if s not in flying]
        if parked:
            pos, speed, heading = new.pos_m.copy(), new.speed_m_s.copy(), new.heading_rad.copy()
            pos[0, parked], speed[0, parked], heading[0, parked] = (
                world.pos_m[0, parked], world.speed_m_s[0, parked], world.heading_rad[0, parked])
            new = new.replace(pos_m=pos, speed_m_s=speed, heading_rad=heading)
        self.previous, self.world = world, new
        self.trajectory.append(new.pos_m[0].copy())
        return result

    def drift(self, slots: list[int], displacement_m) -> None:
        """Move UAVs `slots` by displacement_m ([2] ENU m; the wind's push over a step, `sim.sitl.air`). The events
        of the step are already decided; the next step sees the new positions."""
        if not slots:
            return
        pos = self.world.pos_m.copy()
        pos[0, slots] += np.asarray(displacement_m, dtype=np.float64)
        self.world = self.world.replace(pos_m=pos)
        if self.started:
            self.trajectory[-1] = pos[0].copy()

    def heading_rate(self, slot: int) -> float:
        """Heading rate applied in the last step (rad/s ENU)."""
        prev = getattr(self, "previous", None)
        if prev is None:
            return 0.0
        return float(frames.wrap_pi(self.world.heading_rad[0, slot] - prev.heading_rad[0, slot])) / self.cfg.dt_s
