"""Per-episode memory for a policy that is handed worlds only (`sim.policy`): it recognises each episode by its
constants and keeps a few numbers per episode from one step to the next.

Why: a policy is called with a read-only batch of worlds whose rows move as episodes end (`sim.evaluate` drops
finished rows) or restart in place (`sim.env` resets them), so the row index names no episode. What does not change
during an episode does: the PA, the NFZs and which slots are present. Their bytes hash (vectorised, no loop over
worlds) to a key per row; identical worlds in one batch get a key each by their order in it.

What is recalled for a row at step s:
- the values stored for that key at step s - 1 (the episode goes on),
- the values that step s - 1 handed on, when step s is asked again (a second call on the same world gives the
  same answer),
- else the defaults (step 0, a new episode, or a world never seen), and `fresh` says so.
So a policy that uses it is a deterministic function of its episode's history, whatever the batch and the calls
around it. Entries not touched for `keep_calls` calls are dropped.
"""

from __future__ import annotations

import numpy as np

_PRIME = np.uint64(0x100000001B3)
_MIX = np.uint64(0x9E3779B97F4A7C15)


def episode_keys(world) -> np.ndarray:
    """[B] uint64 key of each world's episode (its PA, NFZs and present slots); equal worlds in one batch get
    distinct keys by their order in it."""
    B = world.batch_size
    cols = np.concatenate([
        np.ascontiguousarray(world.pa_center_m, dtype=np.float64).reshape(B, -1).view(np.uint64),
        np.ascontiguousarray(world.pa_radius_m, dtype=np.float64).reshape(B, -1).view(np.uint64),
        np.ascontiguousarray(world.nfz_center_m, dtype=np.float64).reshape(B, -1).view(np.uint64),
        np.ascontiguousarray(world.nfz_radius_m, dtype=np.float64).reshape(B, -1).view(np.uint64),
        np.asarray(world.present, dtype=np.uint64).reshape(B, -1),
    ], axis=1)
    key = np.full(B, 0xCBF29CE484222325, dtype=np.uint64)
    with np.errstate(over="ignore"):
        for c in range(cols.shape[1]):                        # a loop over ~25 columns, never over worlds
            key = (key ^ cols[:, c]) * _PRIME
        # duplicates: the k-th copy of a key in the batch gets k mixed in
        order = np.argsort(key, kind="stable")
        sorted_key = key[order]
        start = np.r_[0, np.flatnonzero(sorted_key[1:] != sorted_key[:-1]) + 1]
        rank_sorted = np.arange(B) - np.repeat(start, np.diff(np.r_[start, B]))
        rank = np.empty(B, np.uint64)
        rank[order] = rank_sorted.astype(np.uint64)
        key = (key ^ (rank * _MIX)) * _PRIME
    return key


def unit_hash(key: np.ndarray) -> np.ndarray:
    """[B] a number in [0, 1) from each key (deterministic per episode; a policy's per-episode draw)."""
    with np.errstate(over="ignore"):
        mixed = (key ^ (key >> np.uint64(31))) * _MIX
        mixed ^= mixed >> np.uint64(29)
    return (mixed >> np.uint64(11)).astype(np.float64) / float(2 ** 53)


class EpisodeMemory:
    """len(defaults) float64 numbers per episode, recalled by `recall` and stored by `store` (see the module)."""

    def __init__(self, defaults: np.ndarray, keep_calls: int = 8):
        self.defaults = np.asarray(defaults, dtype=np.float64).reshape(-1)
        self.keep_calls = keep_calls
        F = len(self.defaults)
        self._keys = np.zeros(0, np.uint64)           # sorted
        self._step = np.zeros(0, np.int64)
        self._given = np.zeros((0, F))                 # what the stored step started from
        self._handed = np.zeros((0, F))                # what it hands on to the next step
        self._touched = np.zeros(0, np.int64)
        self._calls = 0

    def recall(self, world) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(keys [B], values [B, F], fresh [B]): each world's values from its episode's previous step."""
        keys = episode_keys(world)
        step = np.asarray(world.step, dtype=np.int64)
        values = np.broadcast_to(self.defaults, (len(keys), len(self.defaults))).copy()
        fresh = np.ones(len(keys), bool)
        if len(self._keys):
            at = np.minimum(np.searchsorted(self._keys, keys), len(self._keys) - 1)
            found = (self._keys[at] == keys) & (step > 0)
            goes_on = found & (self._step[at] == step - 1)
            again = found & (self._step[at] == step)
            values[goes_on] = self._handed[at[goes_on]]
            values[again] = self._given[at[again]]
            fresh = ~(goes_on | again)
        return keys, values, fresh

    def store(self, keys: np.ndarray, step: np.ndarray, given: np.ndarray, handed: np.ndarray) -> None:
        """Remember, per key, the values a step started from (`given`) and those it hands on (`handed`)."""
        self._calls += 1
        keep = ~np.isin(self._keys, keys) & (self._touched > self._calls - self.keep_calls)
        all_keys = np.concatenate([self._keys[keep], keys])
        order = np.argsort(all_keys, kind="stable")
        self._keys = all_keys[order]
        self._step = np.concatenate([self._step[keep], np.asarray(step, np.int64)])[order]
        self._given = np.concatenate([self._given[keep], np.asarray(given, np.float64)])[order]
        self._handed = np.concatenate([self._handed[keep], np.asarray(handed, np.float64)])[order]
        self._touched = np.concatenate([self._touched[keep], np.full(len(keys), self._calls)])[order]
