"""Events of one step, decided on the positions after the move. What each one does:

- out of bounds: a UAV outside [0, W] x [0, H] is lost (a geofence breach; it also earns r_bound).
- NFZ collision: a UAV within `danger_dist_m` of an NFZ edge (or inside it) is lost.
- UAV collision: two pursuers within `danger_dist_m` of each other are both lost. (A pursuer that close to the
  enemy has captured it: capture is checked first and ends the episode.)
- Lost pursuers are removed (alive = False) and the episode goes on; the slots are reassigned among the rest.
- capture: an alive pursuer within `capture_radius_m` of the alive enemy ends the episode, CAPTURED (success).
- breach: the enemy inside the PA circle ends it, BREACHED (failure).
- enemy lost (NFZ or out of bounds): ends it, EVADER_LOST (not captured, PA defended).
- time limit: after `max_steps` steps the episode ends, TIMEOUT (not captured, PA defended).
Precedence when several happen in one step: CAPTURED > BREACHED > EVADER_LOST > TIMEOUT.
A pursuer lost in the same step as it comes within capture range does not capture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import ScenarioConfig
from sim.geometry import Geometry
from sim.world import Outcome, World


@dataclass(frozen=True)
class Events:
    out_of_bounds: np.ndarray   # [B, A] bool, left the battlefield this step
    nfz_collision: np.ndarray   # [B, A] bool
    uav_collision: np.ndarray   # [B, A] bool, pursuer-pursuer
    lost: np.ndarray            # [B, A] bool, any of the three (newly lost this step)
    captured: np.ndarray        # [B] bool
    breached: np.ndarray        # [B] bool
    timeout: np.ndarray         # [B] bool
    outcome: np.ndarray         # [B] int8 Outcome after this step


def detect(world: World, geom: Geometry, cfg: ScenarioConfig, active: np.ndarray) -> Events:
    """Events in `world` (positions already moved); `active` [B] marks worlds that stepped this time."""
    alive = world.alive & active[:, None]
    x, y = world.pos_m[..., 0], world.pos_m[..., 1]
    out = alive & ((x < 0) | (x > cfg.width_m) | (y < 0) | (y > cfg.height_m))
    nfz = alive & (geom.nfz_edge_dist_m.min(axis=2, initial=np.inf) <= cfg.danger_dist_m)
    U = world.n_pursuer_slots
    pair = geom.agent_dist_m[:, :U, :U] <= cfg.danger_dist_m
    uav = np.zeros_like(alive)
    uav[:, :U] = alive[:, :U] & pair.any(axis=2)
    lost = out | nfz | uav

    still = alive & ~lost
    capture_dist = geom.agent_dist_m[:, :U, -1]                                    # [B, U] pursuer -> enemy
    captured = active & still[:, -1] & (still[:, :U] & (capture_dist <= cfg.capture_radius_m)).any(axis=1)
    to_pa = world.pos_m[:, -1] - world.pa_center_m
    breached = active & still[:, -1] & (np.hypot(to_pa[:, 0], to_pa[:, 1]) <= world.pa_radius_m)
    evader_lost = active & lost[:, -1]
    timeout = active & (world.step >= cfg.max_steps)

    outcome = world.outcome.copy()
    outcome = np.where(timeout, Outcome.TIMEOUT, outcome)
    outcome = np.where(evader_lost, Outcome.EVADER_LOST, outcome)
    outcome = np.where(breached, Outcome.BREACHED, outcome)
    outcome = np.where(captured, Outcome.CAPTURED, outcome).astype(np.int8)
    return Events(out, nfz, uav, lost, captured, breached, timeout & (outcome == Outcome.TIMEOUT), outcome)
