"""A `sim.world.World` built from telemetry, so the task's own `sim.observe.observe` and any policy see the swarm
exactly as in training.

Vehicle k (the k-th link) is pursuer slot k % U of team k // U, U = cfg.n_pursuer_slots: up to U vehicles make one
world (B = 1); more make B independent teams chasing the same enemy (they do not see each other). Positions come
from LOCAL_POSITION_NED floats placed by `bridge.placement`, speed from its velocity, heading from the course of
that velocity (ATTITUDE yaw when the UAV barely moves), all converted with `sim.frames`; in a wind the vehicles
report, speed and heading are those of the air velocity, the enemy's too (`Sample.flown`, `sim.air.air_frame`). Encirclement slots are kept between ticks and
reassigned (`sim.encircle.assign_slots`, through `build_world`) only when a team's alive count changes, as
`sim.step` does.
"""

from __future__ import annotations

import numpy as np

from bridge.enemy import EnemyEstimate
from bridge.mission import Field
from bridge.vehicle import Sample
from sim import frames
from sim.air import air_frame
from sim.config import ScenarioConfig
from sim.world import World, build_world


class Snapshot:
    def __init__(self, cfg: ScenarioConfig, n_vehicles: int):
        U = cfg.n_pursuer_slots
        self.cfg = cfg
        self.teams = [list(range(s, min(s + U, n_vehicles))) for s in range(0, n_vehicles, U)]
        self._slot: np.ndarray | None = None
        self._n_slots: np.ndarray | None = None

    def place(self, vehicle_index: int) -> tuple[int, int]:
        """(world row, agent index) of a vehicle."""
        U = self.cfg.n_pursuer_slots
        return vehicle_index // U, vehicle_index % U

    def build(self, samples: list[Sample | None], alive: list[bool], enemy: EnemyEstimate, field: Field,
              step: int) -> World:
        rows = [self._team_world(team, samples, alive, enemy, field, step) for team in self.teams]
        world = rows[0] if len(rows) == 1 else World.concat(rows)
        if self._slot is not None:
            keep = world.pursuer_alive.sum(axis=1) == self._n_slots
            world = world.replace(slot=np.where(keep[:, None], self._slot, world.slot),
                                  n_slots=np.where(keep, self._n_slots, world.n_slots))
        self._slot, self._n_slots = world.slot.copy(), world.n_slots.copy()
        return world

    def _team_world(self, team: list[int], samples, alive, enemy: EnemyEstimate, field: Field, step: int) -> World:
        n = len(team)
        pos_ned = np.zeros((n, 2))
        speed = np.zeros(n)
        heading = np.zeros(n)
        ok = np.zeros(n, bool)
        winds = []
        for j, k in enumerate(team):
            s = samples[k]
            if s is not None:   # over the ground (the course) or in the air mass (`Sample.flown`)
                (speed[j], heading[j]), ok[j] = s.flown(), alive[k]
                pos_ned[j] = s.pos_ned_m
                if s.windy:
                    winds.append(s.wind_enu_m_s)
        enemy_speed, enemy_heading = enemy.speed_m_s, enemy.heading_enu_rad
        if winds:   # the enemy flies in the same air: its track less the team's mean wind estimate
            enemy_speed, enemy_heading = (float(x) for x in air_frame(
                np.float64(enemy_speed), np.float64(enemy_heading), np.mean(np.asarray(winds), axis=0)))
        return build_world(
            self.cfg, frames.ned_to_enu(pos_ned), speed, heading, enemy.pos_enu_m, enemy_speed,
            enemy_heading, field.pa_center_enu_m, field.pa_radius_m, field.nfz_center_enu_m, field.nfz_radius_m,
            pursuer_alive=ok, step=step)
