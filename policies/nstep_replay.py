"""A replay buffer of n-step transitions, filled step by step from many parallel streams.

A stream is one pursuer slot of one world of the batched env (N = worlds x pursuer slots streams, all stepped
together). `add_step` takes one env step of every stream; the buffer keeps the last n steps, and once it holds n
it turns the oldest into a stored transition (s_t, a_t, G, discount, s_boot) with `policies.nstep.nstep_targets`:
G the reward sum cut at the stream's episode end, discount = gamma^m (0 after a terminal), s_boot the observation
after the window's last step (after a truncation: the finished world's final observation). Only steps where the
stream acted (an alive pursuer of a running world) are stored. The ring holds the newest `capacity` transitions.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

from policies.nstep import nstep_targets


class NStepReplay:
    """Ring buffer of n-step transitions (torch float32 rows) and the window that builds them."""

    def __init__(self, capacity: int, obs_dim: int, action_dim: int, n: int, gamma: float):
        self.capacity, self.n, self.gamma = capacity, n, gamma
        self.obs = torch.zeros(capacity, obs_dim)
        self.action = torch.zeros(capacity, action_dim)
        self.ret = torch.zeros(capacity)           # n-step reward sum G
        self.discount = torch.zeros(capacity)      # gamma^m, 0 after a terminal
        self.boot_obs = torch.zeros(capacity, obs_dim)
        self.size = 0
        self.head = 0                              # next row to write
        self.window: deque[dict[str, np.ndarray]] = deque()

    def __len__(self) -> int:
        return self.size

    def add_step(self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, terminated: np.ndarray,
                 truncated: np.ndarray, next_obs: np.ndarray, valid: np.ndarray) -> int:
        """One step of N streams: obs / next_obs [N, obs_dim], action [N, action_dim], reward, terminated,
        truncated, valid [N]. Returns how many transitions were stored."""
        self.window.append({"obs": obs, "action": action, "reward": reward, "terminated": terminated,
                            "truncated": truncated, "next_obs": next_obs, "valid": valid})
        if len(self.window) < self.n:
            return 0
        stored = self._emit_oldest()
        self.window.popleft()
        return stored

    def _emit_oldest(self) -> int:
        steps = list(self.window)
        first = steps[0]
        keep = np.flatnonzero(first["valid"])
        if len(keep) == 0:
            return 0
        stack = lambda key: np.stack([s[key][keep] for s in steps])                      # [n, K]
        ret, discount, index = nstep_targets(stack("reward"), stack("terminated"), stack("truncated"),
                                             self.gamma, self.n)
        next_obs = np.stack([s["next_obs"][keep] for s in steps])                        # [n, K, obs_dim]
        boot = next_obs[index[0], np.arange(len(keep))]
        self._write(first["obs"][keep], first["action"][keep], ret[0], discount[0], boot)
        return len(keep)

    def _write(self, obs, action, ret, discount, boot_obs) -> None:
        k = len(obs)
        rows = (self.head + np.arange(k)) % self.capacity
        idx = torch.from_numpy(rows)
        self.obs[idx] = torch.as_tensor(obs, dtype=torch.float32)
        self.action[idx] = torch.as_tensor(action, dtype=torch.float32)
        self.ret[idx] = torch.as_tensor(ret, dtype=torch.float32)
        self.discount[idx] = torch.as_tensor(discount, dtype=torch.float32)
        self.boot_obs[idx] = torch.as_tensor(boot_obs, dtype=torch.float32)
        self.head = int((self.head + k) % self.capacity)
        self.size = min(self.size + k, self.capacity)

    def sample(self, rng: np.random.Generator, batch_size: int) -> dict[str, torch.Tensor]:
        idx = torch.from_numpy(rng.integers(0, self.size, batch_size))
        return {"obs": self.obs[idx], "action": self.action[idx], "ret": self.ret[idx],
                "discount": self.discount[idx], "boot_obs": self.boot_obs[idx]}
