"""The optimizer's scrambled Sobol starts (omegaturn.design.sobol) are scipy.stats.qmc's, bit for bit.

The module draws them without importing scipy.stats; these tests hold it to the reference: the
same points (``==``, not a tolerance: the starts decide which optimum a search finds, and the
report's rows were computed with qmc's) for every dimension a gait family has and more, several
sizes (one point, the powers of two around the default 48 starts) and seeds, and the search's own
``sobol_points``.
"""

import numpy as np
import pytest

from omegaturn.design.search import sobol_points
from omegaturn.design.sobol import scrambled_sobol

def reference(m, dim, seed):
    from scipy.stats import qmc  # here, not at collection: 0.4 s of every test worker's start
    return qmc.Sobol(dim, scramble=True, seed=np.random.default_rng(seed)).random_base2(m)


@pytest.mark.parametrize("dim", range(1, 13))
def test_points_equal_scipy_qmc(dim):
    for m in (0, 1, 3, 6, 7):
        for seed in (0, 1, 12345):
            got = scrambled_sobol(m, dim, seed)
            assert got.shape == (2 ** m, dim) and got.dtype == np.float64
            assert np.array_equal(got, reference(m, dim, seed)), (m, dim, seed)


def test_search_starts_equal_scipy_and_differ_by_seed():
    a = sobol_points(48, 6, 3)
    assert np.array_equal(a, reference(6, 6, 3)[:48])
    assert not np.array_equal(a, sobol_points(48, 6, 4))
    assert ((a >= 0) & (a < 1)).all() and len(np.unique(a[:, 0])) == 48  # a Sobol set: distinct


def test_without_scipys_table_the_points_come_from_qmc(monkeypatch):
    import omegaturn.design.sobol as sobol
    monkeypatch.setattr(sobol, "_direction_numbers", lambda: None)  # a scipy that ships no table
    assert np.array_equal(sobol.scrambled_sobol(6, 6, 3), reference(6, 6, 3))
