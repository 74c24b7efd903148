"""PettingZoo `ParallelEnv` of the pursuit game: a thin adapter over the batched world with B = 1.

Agents: `pursuer_0` .. `pursuer_{n-1}` (n drawn per episode in [n_pursuers_min, n_pursuers_max]) and `evader_0`.
`possible_agents` lists every pursuer slot. A pursuer that is lost is terminated and leaves `agents`; when the
episode ends (capture, breach, the enemy lost) every agent is terminated, and the time limit truncates them.

- Observation: `Box(-inf, inf, (OBS_DIM,), float32)` (26 values, version 4), the task's observation (`sim.observe`).
- Action: `Box([-accel_max, -heading_rate_max], [accel_max, heading_rate_max], float32)`: linear acceleration m/s^2
  and heading rate rad/s (ENU, positive counter-clockwise). Out-of-range actions are clipped; NaN raises.
- `infos[agent]` holds `outcome` (an `sim.world.Outcome` name) once the episode is over.
- `render_mode="rgb_array"`: `render()` returns an `[H, W, 3]` uint8 picture of the battlefield.
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from sim.config import ScenarioConfig
from sim.observe import OBS_DIM, observe
from sim.scenario import sample_worlds
from sim.step import step
from sim.world import Outcome, World, agent_names


class PursuitParallelEnv(ParallelEnv):
    metadata = {"name": "swarm_pursuit_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, cfg: ScenarioConfig | None = None, render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.cfg = cfg or ScenarioConfig()
        self.render_mode = render_mode
        self.possible_agents = agent_names(self.cfg.n_pursuer_slots)
        self._index = {name: i for i, name in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self.world: World | None = None
        self._rng = np.random.default_rng()
        self._zero_actions = np.zeros((1, len(self.possible_agents), 2))
        self._obs_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
        limit = np.array([self.cfg.accel_max_m_s2, self.cfg.heading_rate_max_rad_s], np.float32)
        self._act_space = spaces.Box(-limit, limit, dtype=np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.world = sample_worlds(self.cfg, self._rng, 1)
        present = self.world.present[0]
        self.agents = [name for name, p in zip(self.possible_agents, present) if p]
        obs = observe(self.world, self.cfg)[0]
        return ({a: obs[self._index[a]] for a in self.agents}, {a: {} for a in self.agents})

    def step(self, actions: dict[str, np.ndarray]):
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        self.world, result = step(self.world, self._action_batch(actions), self.cfg)
        obs = observe(self.world, self.cfg, result.geometry)[0]
        outcome = int(self.world.outcome[0])
        # plain Python values, one conversion per array (not one numpy scalar per agent)
        agents, index = self.agents, self._index
        rows = [index[agent] for agent in agents]
        obs_rows = list(obs)
        reward = result.rewards[0].tolist()
        observations = {agent: obs_rows[i] for agent, i in zip(agents, rows)}
        rewards = {agent: reward[i] for agent, i in zip(agents, rows)}
        if outcome == Outcome.RUNNING:
            lost = result.lost[0].tolist()
            terms = {agent: lost[i] for agent, i in zip(agents, rows)}
            truncs = dict.fromkeys(agents, False)
            infos = {agent: {} for agent in agents}
            self.agents = [agent for agent, i in zip(agents, rows) if not lost[i]]
        else:  # every agent leaves: truncated at the time limit (unless lost in this step), else terminated
            truncated = outcome == Outcome.TIMEOUT
            if truncated:
                lost = result.lost[0].tolist()
                terms = {agent: lost[i] for agent, i in zip(agents, rows)}
            else:
                terms = dict.fromkeys(agents, True)
            truncs = dict.fromkeys(agents, truncated)
            name = Outcome(outcome).name
            infos = {agent: {"outcome": name} for agent in agents}
            self.agents = []
        return observations, rewards, terms, truncs, infos

    def _action_batch(self, actions: dict[str, np.ndarray]) -> np.ndarray:
        """[1, A, 2] float64 actions of the agents named in `actions`, zeros for the rest."""
        if not actions:
            return self._zero_actions.copy()
        if list(actions) == self.possible_agents:  # every agent, in order: no scatter
            return np.asarray(list(actions.values()), dtype=np.float64).reshape(self._zero_actions.shape)
        try:
            rows = [self._index[agent] for agent in actions]
        except KeyError as err:
            raise KeyError(f"unknown agent {err.args[0]!r}; agents are {self.agents}") from None
        batch = self._zero_actions.copy()
        batch[0, rows] = np.asarray(list(actions.values()), dtype=np.float64).reshape(len(rows), 2)
        return batch

    def render(self):
        if self.render_mode is None:
            return None
        from sim.render import render_rgb  # matplotlib is only needed for pictures
        return render_rgb(self.world, self.cfg)

    def close(self):
        pass

    def state(self) -> np.ndarray:
        return observe(self.world, self.cfg)[0].reshape(-1)
