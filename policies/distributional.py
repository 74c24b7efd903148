"""A categorical (C51) twin critic and the projection of its target distribution onto the fixed support
(Bellemare, Dabney & Munos 2017, Algorithm 1; the twin form with clipped double Q as in FastTD3, Seo et al. 2025).

Each critic outputs logits over `n_atoms` atoms z_j spaced evenly on [v_min, v_max]; Q(s, a) = sum_j p_j z_j.
The target of an n-step transition is the distribution of  G + discount * Z(s', a')  (G the n-step reward sum,
discount = gamma^m, 0 after a terminal): each atom moves to G + discount z_j, is clipped to the support, and its
probability is split between the two atoms around it in proportion to closeness (all on one atom when it lands
exactly on it, l == u). The critic is trained by cross-entropy against that projected distribution.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def support(v_min: float, v_max: float, n_atoms: int) -> torch.Tensor:
    """[n_atoms] atom values z_j, evenly spaced from v_min to v_max."""
    if not v_min < v_max or n_atoms < 2:
        raise ValueError(f"support needs v_min < v_max and at least 2 atoms (got {v_min}, {v_max}, {n_atoms})")
    return torch.linspace(v_min, v_max, n_atoms)


def project(next_probs: torch.Tensor, reward: torch.Tensor, discount: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """[B, n_atoms] the distribution of reward + discount * Z projected onto the support z.

    next_probs [B, n_atoms] (rows sum to 1), reward [B], discount [B] (gamma^m, or 0: the target collapses onto
    the reward, clipped to the support)."""
    n_atoms = z.shape[0]
    v_min, v_max = float(z[0]), float(z[-1])
    dz = (v_max - v_min) / (n_atoms - 1)
    tz = (reward[:, None] + discount[:, None] * z[None]).clamp(v_min, v_max)
    b = (tz - v_min) / dz                                    # fractional atom index in [0, n_atoms - 1]
    lower = b.floor().clamp(0, n_atoms - 1)
    upper = b.ceil().clamp(0, n_atoms - 1)
    w_upper = b - lower                                      # 0 when b sits on an atom (l == u): all mass stays
    w_lower = 1.0 - w_upper
    out = torch.zeros_like(next_probs)
    out.scatter_add_(1, lower.long(), next_probs * w_lower)
    out.scatter_add_(1, upper.long(), next_probs * w_upper)
    return out


def expected_value(probs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """[...] Q = sum_j p_j z_j of probabilities [..., n_atoms]."""
    return probs @ z


def _mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class DistributionalTwinCritic(nn.Module):
    """Two independent categorical critics: (obs, action) -> (logits1, logits2), each [B, n_atoms].

    `obs_dim` is whatever the learner feeds it (the pursuer's own observation, or with a centralised critic its
    teammates' too); the support is a buffer, so it travels with the state dict."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: tuple[int, ...], v_min: float, v_max: float,
                 n_atoms: int):
        super().__init__()
        self.q1 = _mlp(obs_dim + action_dim, hidden, n_atoms)
        self.q2 = _mlp(obs_dim + action_dim, hidden, n_atoms)
        self.register_buffer("z", support(v_min, v_max, n_atoms))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action], dim=-1)
        return self.q1(x), self.q2(x)

    def values(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(Q1, Q2) expected values, each [B]."""
        l1, l2 = self(obs, action)
        return expected_value(F.softmax(l1.float(), -1), self.z), expected_value(F.softmax(l2.float(), -1), self.z)


def clipped_double_target(critic_target: DistributionalTwinCritic, next_obs: torch.Tensor, next_action: torch.Tensor,
                          reward: torch.Tensor, discount: torch.Tensor) -> torch.Tensor:
    """[B, n_atoms] projected target: per row the target critic whose expected value is the smaller (TD3's clipped
    double Q applied to whole distributions, as FastTD3 does), shifted by the n-step reward and projected."""
    l1, l2 = critic_target(next_obs, next_action)
    p1, p2 = F.softmax(l1.float(), -1), F.softmax(l2.float(), -1)      # (float32 under a bf16 autocast)
    z = critic_target.z
    lower = (expected_value(p1, z) <= expected_value(p2, z))[:, None]
    return project(torch.where(lower, p1, p2), reward, discount, z)


def cross_entropy(logits: torch.Tensor, target_probs: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of -sum_j target_j log softmax(logits)_j."""
    return -(target_probs * F.log_softmax(logits.float(), -1)).sum(-1).mean()
