"""column_sums: NumPy's pairwise summation of each column, the same bits as np.sum along a contiguous axis."""

from __future__ import annotations

import numpy as np
import pytest

from reqiba_sb3.envs.pairwise import column_sums


@pytest.mark.parametrize("k", [*range(1, 41), 63, 64, 65, 127, 128, 129, 136, 255, 256, 257, 300])
def test_the_same_bits_as_numpys_sum(k: int) -> None:
    rng = np.random.default_rng(k)
    # terms over 15 orders of magnitude, a third of them zero: the order of the additions shows in the last bits
    terms = rng.standard_normal((k, 2000)) * 10.0 ** rng.integers(-12, 3, (k, 2000))
    terms[rng.random((k, 2000)) < 0.3] = 0.0
    expected = np.ascontiguousarray(terms.T).sum(axis=1)
    assert column_sums(terms).tobytes() == expected.tobytes()


def test_another_order_of_the_additions_would_differ() -> None:
    # the test above can fail: summing the same terms one after the other gives other bits
    rng = np.random.default_rng(0)
    terms = rng.standard_normal((30, 2000)) * 10.0 ** rng.integers(-12, 3, (30, 2000))
    sequential = np.zeros(2000)
    for row in terms:
        sequential += row
    assert sequential.tobytes() != column_sums(terms).tobytes()


def test_hand_computed_and_empty() -> None:
    assert column_sums(np.array([[1.0, 2.0], [3.0, 4.0]])).tolist() == [4.0, 6.0]
    assert column_sums(np.zeros((0, 3))).tolist() == [0.0, 0.0, 0.0]
    assert column_sums(np.ones((9, 0))).shape == (0,)
    with pytest.raises(ValueError, match=r"shape \(K, M\)"):
        column_sums(np.ones(3))
