"""The paired comparison of two pursuits on the same episodes (`sim.evaluate.paired_capture`, and
`paired_capture_over_seeds` for pursuits flown by several runs)."""

import math

import numpy as np
import pytest

from sim.evaluate import paired_capture, paired_capture_over_seeds


def test_counts_and_the_exact_mcnemar_p_by_hand():
    # 8 episodes only A captured, 5 only B, 480 both, 7 neither
    a = np.array([1] * 8 + [0] * 5 + [1] * 480 + [0] * 7, bool)
    b = np.array([0] * 8 + [1] * 5 + [1] * 480 + [0] * 7, bool)
    out = paired_capture(a, b)
    assert (out["only_a"], out["only_b"], out["both"], out["neither"], out["episodes"]) == (8, 5, 480, 7, 500)
    # two-sided binomial(13, 1/2) tail at 5: 2 * (1 + 13 + 78 + 286 + 715 + 1287) / 2^13
    assert out["mcnemar_p"] == pytest.approx(2 * 2380 / 8192)
    assert paired_capture(b, a)["mcnemar_p"] == out["mcnemar_p"]


def test_a_one_sided_split_is_significant_and_no_split_is_not():
    a = np.array([1] * 12 + [1] * 10, bool)
    b = np.array([0] * 12 + [1] * 10, bool)
    assert paired_capture(a, b)["mcnemar_p"] == pytest.approx(2 / 2 ** 12)
    assert paired_capture(a, a)["mcnemar_p"] == 1.0
    assert math.isclose(paired_capture(a, ~a)["mcnemar_p"], 2 * (1 / 2 ** 22), rel_tol=1e-12)  # 22 only A, 0 only B


def test_outcomes_of_different_episodes_are_refused():
    with pytest.raises(ValueError, match="same episodes"):
        paired_capture(np.ones(3, bool), np.ones(4, bool))


def test_over_seeds_is_mcnemar_with_one_run_each():
    rng = np.random.default_rng(0)
    a, b = rng.random(300) < 0.3, rng.random(300) < 0.2
    one = paired_capture(a, b)
    out = paired_capture_over_seeds(a[None], b[None])
    assert (out["ahead_a"], out["ahead_b"]) == (one["only_a"], one["only_b"])
    assert out["p"] == pytest.approx(one["mcnemar_p"], rel=1e-12)     # a convolution, not the binomial sum


def test_over_seeds_is_exact_and_stratified_by_episode_by_hand():
    # 4 episodes; a flown by two runs, b (a deterministic baseline) once
    a = np.array([[1, 1, 0, 1],
                  [1, 0, 0, 0]], bool)
    b = np.array([[0, 1, 0, 0]], bool)
    out = paired_capture_over_seeds(a, b)
    assert (out["ahead_a"], out["ahead_b"], out["runs_a"], out["runs_b"]) == (2, 1, 2, 1)   # episodes 0, 3 / 1
    # under the null, of c captures among 3 runs a's 2 runs get k (hypergeometric): episodes 0 and 1 (c = 2)
    # [0, 2/3, 1/3], episode 3 (c = 1) [1/3, 2/3], episode 2 none; their convolution is
    # [0, 0, 4, 12, 9, 2] / 27, a has 4 captures, so p = 2 x P(X >= 4) = 2 x 11 / 27
    assert out["p"] == pytest.approx(22 / 27)
    # a's two runs capture on 20 episodes where b does not: p = 2 x (1/3)^20
    strong = paired_capture_over_seeds(np.ones((2, 20), bool), np.zeros((1, 20), bool))
    assert strong["p"] == pytest.approx(2 / 3 ** 20)
    # an episode every run captured says nothing
    assert paired_capture_over_seeds(np.ones((2, 5), bool), np.ones((1, 5), bool))["p"] == 1.0
    with pytest.raises(ValueError, match="same episodes"):
        paired_capture_over_seeds(a, b[:, :3])
