"""The cone programs' matrices made with numpy alone (optimizer/fixed_geometry/convex.py: _csc)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from optimizer.fixed_geometry.convex import _csc


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(0, 60), st.integers(0, 2**32 - 1))
def test_the_compressed_columns_are_scipys_duplicates_summed_and_zeros_kept(m, n, k, seed):
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(0, m, k), rng.integers(0, n, k)  # duplicates likely
    vals = rng.normal(size=k) * (rng.random(k) > 0.2)  # explicit zeros too
    mine = _csc(rows, cols, vals, (m, n))
    ref = sp.csc_matrix((vals, (rows, cols)), shape=(m, n))
    ref.sum_duplicates()
    assert mine.shape == ref.shape and mine.has_canonical_format
    assert np.array_equal(mine.indptr, ref.indptr) and np.array_equal(mine.indices, ref.indices)
    # the same sums (to rounding where three or more triplets meet: their order may differ,
    # each of the k additions off by at most eps times the sum of magnitudes)
    bound = 2.0 * max(k, 1) * np.finfo(float).eps * max(float(np.abs(vals).sum()), 1.0)
    assert np.allclose(mine.data, ref.data, rtol=0.0, atol=bound)
    back = mine.to_scipy()
    assert np.array_equal(back.data, mine.data) and np.array_equal(back.indices, mine.indices)
    dense = np.zeros((m, n))
    np.add.at(dense, (rows, cols), vals)
    assert np.allclose(mine.to_scipy().toarray(), dense)
