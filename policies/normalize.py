"""Running observation normaliser: x -> (x - mean) / sqrt(var + eps), statistics over everything seen so far.

The mean and variance are merged batch by batch with the parallel form of Welford's update (Chan, Golub & LeVeque
1979): for counts n_a, n_b, means m_a, m_b and summed squared deviations M_a, M_b,
    n = n_a + n_b,  d = m_b - m_a,  m = m_a + d n_b / n,  M = M_a + M_b + d^2 n_a n_b / n,
in float64, so millions of float32 observations neither lose precision nor overflow (FastTD3, Seo et al. 2025,
normalises observations the same way).

The normalisation is affine, so it folds exactly into the first linear layer of an actor (`fold_into_actor`):
W' = W / s (column by column), b' = b - W' m. A checkpoint of the folded actor is a plain `policies.networks.Actor`
that `swarm eval` and the bridge fly on raw observations; the statistics are saved beside it as well
(`state_dict`), so a run can be resumed or the folding checked.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from policies.networks import Actor


class RunningNormalizer:
    """Mean and variance per feature of every row passed to `update`; `__call__` normalises."""

    def __init__(self, dim: int, eps: float = 1e-4):
        self.dim, self.eps = dim, eps
        self.count = 0
        self.mean = np.zeros(dim)
        self.m2 = np.zeros(dim)          # summed squared deviations from the mean

    @property
    def var(self) -> np.ndarray:
        """Population variance (ddof 0), 1 before any data (so an empty normaliser is the identity)."""
        return self.m2 / self.count if self.count else np.ones(self.dim)

    @property
    def scale(self) -> np.ndarray:
        """[dim] the divisor sqrt(var + eps); eps keeps constant features (e.g. always-zero slots) finite."""
        return np.sqrt(self.var + self.eps)

    def update(self, rows: np.ndarray) -> None:
        rows = np.asarray(rows, np.float64).reshape(-1, self.dim)
        n_b = rows.shape[0]
        if n_b == 0:
            return
        mean_b = rows.mean(axis=0)
        m2_b = ((rows - mean_b) ** 2).sum(axis=0)
        n = self.count + n_b
        delta = mean_b - self.mean
        self.mean = self.mean + delta * (n_b / n)
        self.m2 = self.m2 + m2_b + delta ** 2 * (self.count * n_b / n)
        self.count = n

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        mean = torch.as_tensor(self.mean, dtype=obs.dtype)
        scale = torch.as_tensor(self.scale, dtype=obs.dtype)
        return (obs - mean) / scale

    def state_dict(self) -> dict:
        return {"count": int(self.count), "mean": torch.from_numpy(self.mean.copy()),
                "m2": torch.from_numpy(self.m2.copy()), "eps": float(self.eps)}

    def load_state_dict(self, state: dict) -> None:
        self.count, self.eps = int(state["count"]), float(state["eps"])
        self.mean, self.m2 = state["mean"].numpy().astype(np.float64), state["m2"].numpy().astype(np.float64)


def fold_into_actor(actor: Actor, norm: RunningNormalizer) -> Actor:
    """A copy of `actor` that takes raw observations: actor(norm(x)) == folded(x), up to float32 rounding."""
    folded = copy.deepcopy(actor)
    first = folded.net[0]
    with torch.no_grad():
        w = first.weight.double() / torch.from_numpy(norm.scale)[None]      # [out, in]
        b = first.bias.double() - w @ torch.from_numpy(norm.mean)
        first.weight.copy_(w.float())
        first.bias.copy_(b.float())
    return folded
