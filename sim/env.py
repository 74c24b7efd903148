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
`goal_reward_per_m` (project choice, not in the paper; 0 by default): every acting pursuer is also paid this much
per metre it closes on its goal point in a step, `w (d_goal(s) - d_goal(s'))`, each distance to the goal of its own
state (the goal fields' point: `pursuer_goals`, else the encirclement slot). This is potential-based shaping with
the potential -w d_goal (Ng, Harada & Russell, ICML 1999): over an episode it sums to w (d_goal at the start -
d_goal at the end), so it credits each step that follows the goal without paying for anything else. It is in the
returned rewards and in `episode_return`. Undiscounted on purpose: the exact form, gamma Phi(s') - Phi(s), would add
w (1 - gamma) d_goal(s') a step, a small pay for staying far from the goal.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from sim.config import ScenarioConfig
from sim.encircle import rendezvous_points
from sim.observe import observe as _observe
from sim.scenario import reset_where, sample_worlds
from sim.step import step
from sim.world import Outcome, World


class BatchedPursuitEnv:
    def __init__(self, cfg: ScenarioConfig, batch_size: int, seed: int | np.random.SeedSequence = 0,
                 auto_reset: bool = True, pursuer_goals: Callable[[World, ScenarioConfig], np.ndarray] | None = None,
                 goal_reward_per_m: float = 0.0):
        if not np.isfinite(goal_reward_per_m):
            raise ValueError(f"goal_reward_per_m must be finite, not {goal_reward_per_m}")
        self.cfg = cfg
        self.pursuer_goals = pursuer_goals
        self.goal_reward_per_m = float(goal_reward_per_m)
        self._goal_dist_m: np.ndarray | None = None     # [B, U] each pursuer's distance to its goal in self.world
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
        obs, self._goal_dist_m = self._observe(self.world)
        return obs

    def observe(self, world: World, geom=None) -> np.ndarray:
        """[B, A, OBS_DIM] observations of `world` (with this env's pursuer goals)."""
        return self._observe(world, geom)[0]

    def _observe(self, world: World, geom=None) -> tuple[np.ndarray, np.ndarray | None]:
        """(observations, [B, U] each pursuer's distance to its goal point (m), None without the goal reward)."""
        goal_m = None if self.pursuer_goals is None else self.pursuer_goals(world, self.cfg)
        obs = _observe(world, self.cfg, geom, goal_m)
        if not self.goal_reward_per_m:
            return obs, None
        if goal_m is None:                               # the goal fields' default: the encirclement slot
            goal_m = rendezvous_points(world, self.cfg)
        to_goal = goal_m - world.pos_m[:, :world.n_pursuer_slots]
        return obs, np.hypot(to_goal[..., 0], to_goal[..., 1])

    def step(self, actions: np.ndarray):
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        before = self.world
        world, result = step(before, actions, self.cfg)
        obs, goal_dist_m = self._observe(world, result.geometry)
        acting = before.alive & (before.outcome == Outcome.RUNNING)[:, None]
        rewards = result.rewards
        if goal_dist_m is not None:
            rewards = rewards.copy()
            U = world.n_pursuer_slots
            rewards[:, :U] += np.where(acting[:, :U], self.goal_reward_per_m * (self._goal_dist_m - goal_dist_m), 0.0)
        self._return += rewards
        done = world.outcome != Outcome.RUNNING
        truncated = world.outcome == Outcome.TIMEOUT
        ended = done & ~truncated
        terminated = (result.lost | ended[:, None]) & before.alive
        info = {"acting": acting, "done": done, "outcome": world.outcome, "lost": result.lost}
        if done.any():
            info["final_obs"] = obs.copy()
            info["final_outcome"] = world.outcome.copy()
            info["episode_return"] = self._return.copy()
            info["episode_steps"] = world.step.copy()
            info["final_world"] = world
            if self.auto_reset:
                world = reset_where(world, done, self.cfg, self.rng)
                fresh, fresh_goal_dist_m = self._observe(world.index(np.flatnonzero(done)))
                obs[done] = fresh
                if goal_dist_m is not None:
                    goal_dist_m[done] = fresh_goal_dist_m
                self._return[done] = 0.0
        self.world = world
        self._goal_dist_m = goal_dist_m
        return obs, rewards, terminated, truncated, info
