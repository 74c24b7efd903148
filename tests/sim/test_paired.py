"""The paired comparison of two pursuits on the same episodes (`sim.evaluate.paired_capture`)."""

import math

import numpy as np
import pytest

from sim.evaluate import paired_capture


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
