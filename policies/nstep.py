"""n-step return targets from batched per-step arrays (Sutton & Barto 2018, sec. 7.1; used by FastTD3, Seo et al.
2025, and Rainbow, Hessel et al. 2018).

For step t of stream i (one pursuer slot of one world), with m = the steps the window runs before it is cut:

    G_t = sum_{k<m} gamma^k r_{t+k}  +  gamma^m (1 - terminal) Q(s_{t+m})

- m = n unless the episode ends inside the window (at step t+k with k < n: m = k+1) or the arrays end first
  (m = T - t: a shorter target, still unbiased for the policy that flew it).
- A terminal (capture, breach, the pursuer lost) stops both the sum and the bootstrap: the discount is 0.
- A truncation (time limit) stops the sum but bootstraps from the last state, the observation *after* step t+m-1
  (the env's `final_obs`), because the episode's future was cut by the clock, not by the task.

`nstep_targets` returns the reward sum, the bootstrap discount and the index of the step whose next state
bootstraps, so the learner can store (s_t, a_t, G, discount, s_{t+m}) and evaluate Q(s_{t+m}) later with its target
networks. `nstep_returns` applies them to given bootstrap values (the tests' hand-checked form).
"""

from __future__ import annotations

import numpy as np


def nstep_targets(rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray, gamma: float,
                  n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(reward sum [T, N], bootstrap discount [T, N], bootstrap step index [T, N]) of every step's n-step target.

    rewards [T, N]: r_t of each stream; terminated / truncated [T, N] bool: the episode ended at step t (a
    truncation that is also terminal counts as terminal). The bootstrap of row t is the state after step
    index[t, i] (its next observation), weighted by discount[t, i] = gamma^m (0 after a terminal)."""
    if n < 1:
        raise ValueError(f"n = {n}: must be at least 1")
    rewards = np.asarray(rewards, np.float64)
    terminated, truncated = np.asarray(terminated, bool), np.asarray(truncated, bool)
    T, N = rewards.shape
    ret = np.zeros((T, N))
    discount = np.ones((T, N))       # gamma^k so far; becomes gamma^m (or 0) once the window closes
    index = np.zeros((T, N), np.int64)
    open_ = np.ones((T, N), bool)    # windows still summing
    rows = np.arange(T)
    for k in range(n):               # n is small (1-10): a loop over the window, vectorised over T x N
        j = rows + k
        inside = j < T
        jc = np.minimum(j, T - 1)
        live = open_ & inside[:, None]
        ret += np.where(live, discount * rewards[jc], 0.0)
        discount = np.where(live, discount * gamma, discount)
        index = np.where(live, jc[:, None], index)
        term, ended = terminated[jc], terminated[jc] | truncated[jc]
        discount = np.where(live & term, 0.0, discount)
        open_ = live & ~ended
    return ret, discount, index


def nstep_returns(rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray, next_values: np.ndarray,
                  gamma: float, n: int) -> np.ndarray:
    """[T, N] targets G_t, given next_values[t, i] = Q of the state after step t (after a truncation: of the
    final state the episode reached, not of the reset world)."""
    ret, discount, index = nstep_targets(rewards, terminated, truncated, gamma, n)
    return ret + discount * np.take_along_axis(np.asarray(next_values, np.float64), index, axis=0)
