"""MMD^2 (eq. 6-7) against a direct computation."""

import math

import torch

from policies.mmd import mmd2


def direct(x, y, sigma):
    k = lambda a, b: math.exp(-sum((ai - bi) ** 2 for ai, bi in zip(a, b)) / (2 * sigma ** 2))
    n, m = len(x), len(y)
    return (sum(k(a, b) for a in x for b in x) / n ** 2 - 2 * sum(k(a, b) for a in x for b in y) / (n * m)
            + sum(k(a, b) for a in y for b in y) / m ** 2)


def test_matches_direct_sum():
    g = torch.Generator().manual_seed(1)
    x, y = torch.randn(5, 2, generator=g, dtype=torch.float64), torch.randn(7, 2, generator=g, dtype=torch.float64)
    assert abs(float(mmd2(x, y, 0.7)) - direct(x.tolist(), y.tolist(), 0.7)) < 1e-12


def test_zero_for_identical_and_positive_otherwise_batched():
    g = torch.Generator().manual_seed(2)
    x = torch.randn(3, 6, 2, generator=g, dtype=torch.float64)
    assert torch.allclose(mmd2(x, x, 0.5), torch.zeros(3, dtype=torch.float64), atol=1e-14)
    assert (mmd2(x, x + 0.3, 0.5) > 0).all()
    assert torch.allclose(mmd2(x, x + 0.3, 0.5)[1], mmd2(x[1], x[1] + 0.3, 0.5))
