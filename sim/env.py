"""The batched environment for training and evaluation: B worlds, arrays in and out, auto-reset.

    env = BatchedPursuitEnv(cfg, batch_size=1024, seed=0)
    obs = env.reset()                                   # [B, A, OBS_DIM] float32
    obs, rewards, terminated, truncated, info = env.step(actions)   # actions [B, A, 2], physical units

- `terminated[b, a]`: agent a's episode ended this step (it was lost, or the episode ended by capture, breach or
  the enemy's loss). `truncated[b]`: the time limit ended world b.
- `info["acting"]` [B, A]: agents that were alive and acted this step (only their transitions are real).
- Worlds that finished are reset at once: `info["done"]` [B] marks them, `info["final_obs"]` [B, A, OBS_DIM] holds the
  observation of the finished world (for bootstrapping), `info["final_outcome"]` [B] its Outcome,
  `info["episode_return"]` [B, A] and `info["episode_steps"]` [B] its totals; the returned `obs` rows are the new
  worlds'.

Observations are `sim.observe.observe`'s: `OBS_DIM` values per UAV (version `OBS_VERSION`, 4: the paper's 16, then
10 project-choice extras, documented in `sim.observe`'s docstring); agents not alive observe zeros.
`pursuer_goals(world, cfg) -> [B, U, 2]` (ENU, m), if given, is where the pursuers' goal fields point
(`sim.observe.observe`'s `goal_m`; `policies.goals` names the choices).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from sim.config import ScenarioConfig
from sim.observe import observe as _observe
from sim.scenario import reset_where, sample_worlds
from sim.step import step
from sim.world import Outcome, World


class BatchedPursuitEnv:
    def __init__(self, cfg: ScenarioConfig, batch_size: int, seed: int | np.random.SeedSequence = 0,
                 auto_reset: bool = True, pursuer_goals: Callable[[World, ScenarioConfig], np.ndarray] | None = None):
        self.cfg = cfg
        self.pursuer_goals = pursuer_goals
        self.batch_size = batch_size
        self.auto_reset = auto_reset
        self._seed = seed
        self.rng = np.random.default_rng(seed)
        self.world: World | None = None
        self._return = np.zeros((batch_size, cfg.n_pursuer_slots + 1))

    @property
    def n_agents(self) -> int:
        return self.cfg.n_pursuer_slots + 1

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.world = sample_worlds(self.cfg, self.rng, self.batch_size)
        self._return[:] = 0.0
        return self.observe(self.world)

    def observe(self, world: World, geom=None) -> np.ndarray:
        """[B, A, OBS_DIM] observations of `world` (with this env's pursuer goals)."""
        goal_m = None if self.pursuer_goals is None else self.pursuer_goals(world, self.cfg)
        return _observe(world, self.cfg, geom, goal_m)

    def step(self, actions: np.ndarray):
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        before = self.world
        world, result = step(before, actions, self.cfg)
        obs = self.observe(world, result.geometry)
        self._return += result.rewards
        done = world.outcome != Outcome.RUNNING
        truncated = world.outcome == Outcome.TIMEOUT
        ended = done & ~truncated
        terminated = (result.lost | ended[:, None]) & before.alive
        info = {"acting": before.alive & (before.outcome == Outcome.RUNNING)[:, None], "done": done,
                "outcome": world.outcome, "lost": result.lost}
        if done.any():
            info["final_obs"] = obs.copy()
            info["final_outcome"] = world.outcome.copy()
            info["episode_return"] = self._return.copy()
            info["episode_steps"] = world.step.copy()
            info["final_world"] = world
            if self.auto_reset:
                world = reset_where(world, done, self.cfg, self.rng)
                fresh = self.observe(world.index(np.flatnonzero(done)))
                obs[done] = fresh
                self._return[done] = 0.0
        self.world = world
        return obs, result.rewards, terminated, truncated, info
