"""Squared maximum mean discrepancy with a Gaussian kernel (paper eq. 6-7), batched over a leading axis."""

from __future__ import annotations

import torch


def gaussian_kernel(x: torch.Tensor, y: torch.Tensor, sigma: float) -> torch.Tensor:
    """k(x, y) = exp(-||x - y||^2 / (2 sigma^2)): x [..., n, d], y [..., m, d] -> [..., n, m]."""
    sq = (x.unsqueeze(-2) - y.unsqueeze(-3)).pow(2).sum(-1)
    return torch.exp(-sq / (2.0 * sigma ** 2))


def mmd2(x: torch.Tensor, y: torch.Tensor, sigma: float) -> torch.Tensor:
    """Biased MMD^2 estimate of eq. 6: mean k(x, x') - 2 mean k(x, y) + mean k(y, y'). x [..., n, d], y [..., m, d]."""
    kxx = gaussian_kernel(x, x, sigma).mean((-2, -1))
    kxy = gaussian_kernel(x, y, sigma).mean((-2, -1))
    kyy = gaussian_kernel(y, y, sigma).mean((-2, -1))
    return kxx - 2.0 * kxy + kyy
