"""What a learned pursuer's goal fields point at (project choice, not in the paper).

The observation's goal fields (goal_dist, goal_bearing; `sim.observe`) point, in the paper, at each pursuer's
rendezvous slot on the encirclement circle. A pursuer sees its teammates only as unlabelled radar tracks inside
its fan, so it cannot tell from its own observation where the team leaves the enemy room. The hand-written
cornering pursuit can, because it plans from every position (`policies.cornering`). With `obs_goal = "corner"`
the goal fields point at the point that pursuit sends this pursuer to instead: the post on the enemy's line for
the guard, the middle of its edge of the enemy's Voronoi cell for a hunter. The policy is still learned from a
random start. Its inputs carry one hint computed from the team's positions, as the guard-post fields already do.

A checkpoint records its choice in its observation spec (`sim.observe.observation_spec`), and `ActorPolicy`
observes the same way wherever it is loaded (`swarm eval`, `swarm fly`, the bridge).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from sim.config import ScenarioConfig
from sim.geometry import Geometry
from sim.observe import GOAL_FIELDS_DEFAULT, observe
from sim.world import World
from policies import cornering

GoalFn = Callable[[World, ScenarioConfig], np.ndarray]

GOALS: dict[str, GoalFn | None] = {GOAL_FIELDS_DEFAULT: None, "corner": cornering.corner_goals}


def goal_function(name: str) -> GoalFn | None:
    """`fn(world, cfg) -> [B, U, 2]` ENU goal points of `name`, None for the paper's slots; ValueError otherwise."""
    try:
        return GOALS[name]
    except KeyError:
        raise ValueError(f"obs_goal {name!r}: must be one of {sorted(GOALS)}") from None


def observe_with_goals(world: World, cfg: ScenarioConfig, goal: str = GOAL_FIELDS_DEFAULT,
                       geom: Geometry | None = None) -> np.ndarray:
    """`sim.observe.observe` with the pursuers' goal fields on `goal`'s points."""
    fn = goal_function(goal)
    return observe(world, cfg, geom, None if fn is None else fn(world, cfg))
