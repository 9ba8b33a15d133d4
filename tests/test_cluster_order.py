"""The fluid's renumbering at a list rebuild (solver._sort_fluid): clusters.cluster_order sorts
by column, then by y, from the last order by insertion, and must give exactly the permutation of
np.lexsort((y, col)) (stable for equal keys), or say it did not (too many moves, a non-finite y),
so that the engine's bits do not depend on which of the two sorted."""

import numpy as np
import pytest

from mudflow_cli.engine.clusters import cluster_order, permute


def keys(n, rng, jitter):
    """Columns and heights of a sorted layer, each particle then moved by up to `jitter` dp."""
    col = np.repeat(np.arange(n // 10), 10)
    y = np.tile(np.arange(10.0), n // 10)
    y = y + jitter * rng.uniform(-1.0, 1.0, y.size)
    col = col + (rng.uniform(size=col.size) < 0.05 * jitter) * rng.integers(-1, 2, col.size)
    return col.astype(np.int64), y


@pytest.mark.parametrize("jitter", [0.0, 0.3, 1.5])
def test_cluster_order_is_lexsort_on_a_moved_layer(jitter):
    rng = np.random.default_rng(7)
    col, y = keys(2000, rng, jitter)
    perm, ok = cluster_order(col, y, 16 * col.size)
    assert ok
    np.testing.assert_array_equal(perm, np.lexsort((y, col)))


def test_cluster_order_keeps_the_order_of_equal_keys():
    col = np.array([1, 0, 1, 0, 1, 0], np.int64)
    y = np.array([2.0, 5.0, 2.0, -0.0, 0.0, 5.0])      # ties, and -0 == +0
    perm, ok = cluster_order(col, y, 100)
    assert ok
    np.testing.assert_array_equal(perm, np.lexsort((y, col)))


def test_cluster_order_gives_up_where_insertion_would_be_slow_or_wrong():
    rng = np.random.default_rng(3)
    col = rng.integers(0, 50, 3000).astype(np.int64)
    y = rng.uniform(size=3000)
    assert not cluster_order(col, y, 3 * col.size)[1]          # shuffled: ~n^2/4 moves
    perm, ok = cluster_order(col, y, col.size ** 2)
    assert ok
    np.testing.assert_array_equal(perm, np.lexsort((y, col)))
    y[17] = np.nan
    assert not cluster_order(col, y, col.size ** 2)[1]


@pytest.mark.parametrize("dtype", [np.float64, np.int64, np.int8])
def test_permute_is_fancy_indexing_of_the_head(dtype):
    rng = np.random.default_rng(5)
    a = rng.integers(-100, 100, 50).astype(dtype)
    perm = rng.permutation(40)
    expected = a.copy()
    expected[:40] = a[:40][perm]
    permute(a, perm)
    np.testing.assert_array_equal(a, expected)
