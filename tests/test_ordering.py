"""stable_argsort: the result of NumPy's stable argsort along the last axis, ties and NaN included."""

from __future__ import annotations

import numpy as np
import pytest

from reqiba_sb3.envs.ordering import stable_argsort


def _expected(x: np.ndarray) -> np.ndarray:
    return np.argsort(x, axis=-1, kind="stable")


@pytest.mark.parametrize("seed", range(5))
def test_rows_without_ties(seed: int) -> None:
    x = np.random.default_rng(seed).uniform(0.0, 3000.0, (100, 125))
    assert np.array_equal(stable_argsort(x), _expected(x))


def test_ties_go_by_index() -> None:
    rng = np.random.default_rng(1)
    x = rng.integers(0, 8, (200, 50)).astype(np.float64)  # many ties in every row
    np.testing.assert_array_equal(stable_argsort(x), _expected(x))
    # hand-checked: equal values keep their index order, -0.0 equals 0.0
    assert stable_argsort(np.array([2.0, 1.0, 2.0, 1.0])).tolist() == [1, 3, 0, 2]
    assert stable_argsort(np.array([0.0, -1.0, -0.0])).tolist() == [1, 0, 2]
    # the unstable sort alone does not give that: some rows differ (this test could fail)
    assert not np.array_equal(np.argsort(x, axis=-1), _expected(x))


def test_one_tie_in_one_row_of_many() -> None:
    x = np.random.default_rng(2).uniform(0.0, 1.0, (100, 125))
    x[37, 90] = x[37, 4]
    np.testing.assert_array_equal(stable_argsort(x), _expected(x))


def test_nan_and_inf() -> None:
    x = np.random.default_rng(3).uniform(-1.0, 1.0, (20, 30))
    x[3, [2, 9, 17]] = np.nan
    x[5, [1, 8]] = np.inf
    x[6, 0] = -np.inf
    np.testing.assert_array_equal(stable_argsort(x), _expected(x))
    assert stable_argsort(np.array([np.nan, 1.0, np.nan, 0.0])).tolist() == [3, 1, 0, 2]


@pytest.mark.parametrize("shape", [(0,), (1,), (3, 1), (4, 0), (2, 3, 7)])
def test_shapes_and_integers(shape: tuple[int, ...]) -> None:
    x = np.random.default_rng(4).integers(0, 5, shape)
    np.testing.assert_array_equal(stable_argsort(x), _expected(x))
    np.testing.assert_array_equal(stable_argsort(-x.astype(float)), _expected(-x.astype(float)))
