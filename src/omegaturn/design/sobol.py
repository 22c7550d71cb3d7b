"""A scrambled Sobol sequence in numpy: the optimizer's random starts without importing
``scipy.stats``.

``scipy.stats.qmc.Sobol`` is the reference: for the same seed this module draws the same points
bit for bit (``tests/test_sobol.py`` compares them for dimensions 1 to 12, several sizes and
seeds). It exists because ``from scipy.stats import qmc`` imports the whole of ``scipy.stats``
(its distributions parse their docstrings at import): 0.4 to 0.6 s of CPU in every process that
runs a search (an explorer job, a CLI command, a pool or Dask worker), for 48 points.

The construction, as in scipy (``scipy/stats/_sobol.pyx``): the direction numbers of Joe and Kuo's
``new-joe-kuo-6.21201`` table (criterion D(6); S. Joe and F. Y. Kuo, "Constructing Sobol sequences
with better two-dimensional projections", SIAM J. Sci. Comput. 30 (2008); read from the copy that
scipy ships, ``scipy/stats/_sobol_direction_numbers.npz``), extended by Bratley and Fox's
recurrence (ACM TOMS 14 (1988), Algorithm 659), 30 bits; a left linear matrix scramble and a
digital shift drawn from a generator spawned from the seed's (as scipy 1.17's ``qmc.Sobol`` does
with a ``numpy.random.Generator``; the test compares with the scipy installed); then the points in
Gray-code order, the first the shift itself. The points no longer depend on which scipy is installed.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

__all__ = ["scrambled_sobol"]

BITS = 30


@functools.lru_cache(maxsize=1)
def _direction_numbers():
    """``(poly, vinit)`` of the table, or None where scipy's copy of it is not there."""
    import scipy
    path = Path(scipy.__file__).parent / "stats" / "_sobol_direction_numbers.npz"
    if not path.is_file():
        return None
    with np.load(path) as f:
        return f["poly"].astype(np.uint64), f["vinit"].astype(np.uint64)


def _direction_matrix(dim: int, poly, vinit) -> np.ndarray:
    """(dim, BITS) direction numbers, each column j scaled by 2^(BITS - 1 - j)."""
    v = np.zeros((dim, BITS), dtype=np.uint64)
    v[0] = 1
    for d in range(1, dim):
        p = int(poly[d])
        m = p.bit_length() - 1
        v[d, :m] = vinit[d, :m]
        for j in range(m, BITS):
            new = int(v[d, j - m])
            for k in range(m):
                if (p >> (m - 1 - k)) & 1:
                    new ^= int(v[d, j - k - 1]) << (k + 1)
            v[d, j] = new
    return v << np.arange(BITS - 1, -1, -1, dtype=np.uint64)


def _scrambled(v: np.ndarray, rng: np.random.Generator):
    """The digital shift (dim,) and the direction numbers after the linear matrix scramble: the
    same draws, in the same order, as scipy's ``Sobol._scramble``."""
    dim = v.shape[0]
    shift = rng.integers(0, 2, size=(dim, BITS), dtype=np.uint32).astype(np.uint64) \
        @ (np.uint64(1) << np.arange(BITS, dtype=np.uint64))
    ltm = np.tril(rng.integers(0, 2, size=(dim, BITS, BITS), dtype=np.uint32)).astype(np.int64)
    ltm[:, np.arange(BITS), np.arange(BITS)] = 1
    # bit q of a scrambled number is the parity of (row BITS-1-q of the matrix, its columns read
    # as bits from the highest) AND (the number)
    bits = ((v[:, :, None] >> np.arange(BITS, dtype=np.uint64)) & np.uint64(1)).astype(np.int64)
    out_bits = np.einsum("dqb,djb->djq", ltm[:, ::-1, ::-1], bits) % 2
    return shift, (out_bits.astype(np.uint64) << np.arange(BITS, dtype=np.uint64)).sum(-1, dtype=np.uint64)


def scrambled_sobol(m: int, dim: int, seed: int) -> np.ndarray:
    """The first 2^m points (2^m, dim) in [0, 1)^dim of the scrambled Sobol sequence of ``seed``:
    ``scipy.stats.qmc.Sobol(dim, scramble=True, seed=np.random.default_rng(seed)).random_base2(m)``
    (from scipy itself where its table is not installed).

    Parameters
    ----------
    m : int
        log2 of the number of points, 0 to 30.
    dim : int
        Dimension, >= 1.
    seed : int
        Seed of the scramble.
    """
    table = _direction_numbers()
    if table is None or dim > len(table[0]):  # a scipy without its table (or a huge dimension): its own
        from scipy.stats import qmc
        return qmc.Sobol(dim, scramble=True, seed=np.random.default_rng(seed)).random_base2(m)
    parent = np.random.default_rng(seed)
    bg = parent.bit_generator
    seq = getattr(bg, "seed_seq", None) or bg._seed_seq  # the public name from numpy 1.25
    rng = np.random.Generator(type(bg)(seq.spawn(1)[0]))  # the generator qmc.Sobol spawns for itself
    shift, sv = _scrambled(_direction_matrix(dim, *table), rng)
    n = 2 ** m
    quasi = np.empty((n, dim), dtype=np.uint64)
    quasi[0] = shift
    # Gray-code order: point i + 1 flips the direction number of i's lowest zero bit
    rest = np.arange(n - 1, dtype=np.uint64)
    low0 = np.zeros(n - 1, dtype=np.int64)  # trailing one bits of i
    while (odd := (rest & np.uint64(1)) == 1).any():
        low0 += odd
        rest = np.where(odd, rest >> np.uint64(1), np.uint64(0))
    if n > 1:
        quasi[1:] = shift ^ np.bitwise_xor.accumulate(sv[:, low0].T, axis=0)
    return quasi * (1.0 / 2 ** BITS)
