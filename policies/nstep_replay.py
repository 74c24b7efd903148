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
        # one row of storage per transition, [obs | action | G | discount | boot_obs], so a sample is one gather;
        # the fields are column views of it
        cols = np.cumsum([0, obs_dim, action_dim, 1, 1, obs_dim])
        self._rows = torch.zeros(capacity, int(cols[-1]))
        self._cols = {name: (int(a), int(b)) for name, a, b in
                      zip(("obs", "action", "ret", "discount", "boot_obs"), cols[:-1], cols[1:])}
        self.obs = self._rows[:, cols[0]:cols[1]]
        self.action = self._rows[:, cols[1]:cols[2]]
        self.ret = self._rows[:, cols[2]]               # n-step reward sum G
        self.discount = self._rows[:, cols[3]]          # gamma^m, 0 after a terminal
        self.boot_obs = self._rows[:, cols[4]:cols[5]]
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
        # the bootstrap row of each kept stream: the observation after step index[0] of the window
        boot = np.empty((len(keep),) + first["next_obs"].shape[1:], first["next_obs"].dtype)
        for m in np.unique(index[0]):
            sel = np.flatnonzero(index[0] == m)
            boot[sel] = steps[m]["next_obs"][keep[sel]]
        self._write(first["obs"][keep], first["action"][keep], ret[0], discount[0], boot)
        return len(keep)

    def _write(self, obs, action, ret, discount, boot_obs) -> None:
        k = len(obs)
        block = np.empty((k, self._rows.shape[1]), np.float32)
        for name, value in (("obs", obs), ("action", action), ("ret", ret), ("discount", discount),
                            ("boot_obs", boot_obs)):
            a, b = self._cols[name]
            block[:, a:b] = np.asarray(value).reshape(k, b - a)
        if k > self.capacity:                      # only the newest `capacity` rows survive
            block = block[-self.capacity:]
            self.head = (self.head + k - self.capacity) % self.capacity
            k = self.capacity
        first = min(k, self.capacity - self.head)   # up to the ring's end, then from its start
        self._rows[self.head:self.head + first] = torch.from_numpy(block[:first])
        self._rows[:k - first] = torch.from_numpy(block[first:])
        self.head = int((self.head + k) % self.capacity)
        self.size = min(self.size + k, self.capacity)

    def sample(self, rng: np.random.Generator, batch_size: int) -> dict[str, torch.Tensor]:
        rows = self._rows[torch.from_numpy(rng.integers(0, self.size, batch_size))]
        out = {name: rows[:, a:b] for name, (a, b) in self._cols.items()}
        out["ret"], out["discount"] = out["ret"][:, 0], out["discount"][:, 0]
        return out
