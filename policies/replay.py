"""Preallocated ring buffers: the shared replay buffer R and the per-individual genetic memory (states only)."""

from __future__ import annotations

import numpy as np
import torch


class ReplayBuffer:
    """Transitions (s, a, r, s', done) in float32 numpy arrays; oldest overwritten when full."""

    FIELDS = ("obs", "action", "reward", "next_obs", "done")

    def __init__(self, capacity: int, obs_dim: int, action_dim: int):
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.reward = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.head = 0   # next write index
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray,
            done: np.ndarray) -> None:
        """Append N transitions: obs [N, obs_dim], action [N, action_dim], reward [N], next_obs, done [N]."""
        n = len(reward)
        if n == 0:
            return
        if n > self.capacity:  # keep the newest
            obs, action, reward, next_obs, done = (x[-self.capacity:] for x in (obs, action, reward, next_obs, done))
            n = self.capacity
        idx = (self.head + np.arange(n)) % self.capacity
        self.obs[idx], self.action[idx], self.reward[idx] = obs, action, reward
        self.next_obs[idx], self.done[idx] = next_obs, done
        self.head = int((self.head + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))

    def sample(self, rng: np.random.Generator, batch_size: int) -> dict[str, torch.Tensor]:
        idx = rng.integers(0, self.size, size=batch_size)
        return {name: torch.from_numpy(getattr(self, name)[idx]) for name in self.FIELDS}

    def sample_obs(self, rng: np.random.Generator, batch_size: int) -> torch.Tensor:
        return torch.from_numpy(self.obs[rng.integers(0, self.size, size=batch_size)])

    def state_dict(self) -> dict:
        n = self.size
        order = (self.head - n + np.arange(n)) % self.capacity  # oldest first
        return {"capacity": self.capacity, **{f: torch.from_numpy(getattr(self, f)[order].copy()) for f in self.FIELDS}}

    def load_state_dict(self, state: dict) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"replay capacity {state['capacity']} in the checkpoint, {self.capacity} configured")
        self.head, self.size = 0, 0
        self.add(*(state[f].numpy() for f in self.FIELDS))


class GeneticMemory:
    """Per-individual ring buffers of recent states [K, capacity, obs_dim] (paper sec. 3.5).

    A child copies its parent's memory, so the memory spans generations."""

    def __init__(self, n_individuals: int, capacity: int, obs_dim: int):
        self.states = np.zeros((n_individuals, capacity, obs_dim), np.float32)
        self.head = np.zeros(n_individuals, np.int64)
        self.size = np.zeros(n_individuals, np.int64)

    @property
    def capacity(self) -> int:
        return self.states.shape[1]

    def add(self, k: int, states: np.ndarray) -> None:
        n = min(len(states), self.capacity)
        if n == 0:
            return
        states = states[-n:]
        idx = (self.head[k] + np.arange(n)) % self.capacity
        self.states[k, idx] = states
        self.head[k] = (self.head[k] + n) % self.capacity
        self.size[k] = min(self.size[k] + n, self.capacity)

    def copy_from(self, child: int, parent: int) -> None:
        self.states[child] = self.states[parent]
        self.head[child], self.size[child] = self.head[parent], self.size[parent]

    def permute(self, order: np.ndarray) -> None:
        """New individual k gets old individual order[k]'s memory."""
        self.states, self.head, self.size = self.states[order], self.head[order], self.size[order]

    def sample(self, k: int, rng: np.random.Generator, n: int) -> np.ndarray | None:
        if self.size[k] == 0:
            return None
        return self.states[k, rng.integers(0, self.size[k], size=n)]

    def state_dict(self) -> dict:
        return {"states": torch.from_numpy(self.states.copy()), "head": torch.from_numpy(self.head.copy()),
                "size": torch.from_numpy(self.size.copy())}

    def load_state_dict(self, state: dict) -> None:
        self.states = state["states"].numpy().copy()
        self.head, self.size = state["head"].numpy().copy(), state["size"].numpy().copy()
