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

_any = np.logical_or.reduce  # ndarray.any without its Python wrapper (hot path)
# Outcome codes as plain numpy scalars: an IntEnum costs a conversion on every array operation
_TIMEOUT, _BREACHED, _CAPTURED, _EVADER_LOST = (np.int8(o) for o in (Outcome.TIMEOUT, Outcome.BREACHED,
                                                                      Outcome.CAPTURED, Outcome.EVADER_LOST))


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
    pos = world.pos_m
    out = alive & _any((pos < 0.0) | (pos > (cfg.width_m, cfg.height_m)), 2)
    close = geom.dist_m <= cfg.danger_dist_m           # [B, A, A+K]: NFZ edges and UAV pairs in one comparison
    nfz = alive & _any(close[:, :, geom.n_agents:], 2)
    U = world.n_pursuer_slots
    uav = np.zeros(alive.shape, dtype=bool)
    uav[:, :U] = alive[:, :U] & _any(close[:, :U, :U], 2)
    lost = out | nfz | uav

    still = alive & ~lost
    near = still[:, :U] & (geom.agent_dist_m[:, :U, -1] <= cfg.capture_radius_m)          # [B, U]
    evader_flying = still[:, -1]
    captured = evader_flying & _any(near, 1)
    to_pa = pos[:, -1] - world.pa_center_m
    breached = evader_flying & (to_pa[:, 0] ** 2 + to_pa[:, 1] ** 2 <= world.pa_radius_m ** 2)
    evader_lost = lost[:, -1]
    timeout = active & (world.step >= cfg.max_steps)

    outcome = np.where(timeout, _TIMEOUT, world.outcome)
    outcome[evader_lost] = _EVADER_LOST
    outcome[breached] = _BREACHED
    outcome[captured] = _CAPTURED
    return Events(out, nfz, uav, lost, captured, breached, timeout & (outcome == _TIMEOUT), outcome)
