"""Dimensionless solves: quasi-static motion does not depend on the scale of the loads or lengths.

Every force law here is linear in the element load (``media/base.py``) and the balance
``sum F = 0, sum p x F = 0`` is homogeneous in the forces, so multiplying every load by a factor
leaves the body velocity unchanged; multiplying every length (positions and shape velocities) by a
factor multiplies the translational part of the body velocity by it and leaves the rotation rate.
The solvers therefore work in units where the total weight times the law's force per unit load
(:meth:`omegaturn.media.ForceLaw.force_scale`) and the body length are of order one; physical scale
enters only at the edges (issue 10: with ``link_mass_kg = 1e-300`` the residual and the total force
both underflowed and a wrong rotation was reported as converged).

The factors are powers of two, so the rescaling is exact in floating point, and they are 1 for
loads within ``2^-32 .. 2^32`` and lengths within ``2^-10 .. 2^10`` m: a problem of ordinary scale is solved bit for bit as before
(``tests/test_golden.py``), and any other as its order-one twin, up to the rounding of the inputs
themselves (``tests/test_scale_free.py``).
"""

from __future__ import annotations

import math
import sys

import numpy as np

__all__ = ["power_of_two_inverse", "scale_loads", "length_factor", "law_force_scale"]


#: Scales inside [1 / RANGE, RANGE] are left alone: far from under- and overflow, and solved bit for
#: bit as before (the 3x3 solves' diagonal guards are not homogeneous in the length, so even an
#: exact rescaling of the lengths moves the last digit).
RANGE = 2.0 ** 32
#: Lengths are left alone only inside [1 / LENGTH_RANGE, LENGTH_RANGE] m: the solvers' guards (a
#: floor on the 3x3 solves' diagonals, in squared lengths) are not homogeneous in the length, and
#: with every link 1e-7 to 1e-10 m long (left alone by RANGE) no time step converged.
LENGTH_RANGE = 2.0 ** 10


def power_of_two_inverse(x: float, limit: float = RANGE) -> float:
    """The power of two ``2^-e`` with ``x = m 2^e``, ``m`` in [0.5, 1).

    Parameters
    ----------
    x : float
        A scale (its sign is ignored).
    limit : float
        Scales inside ``[1 / limit, limit]`` are left alone.

    Returns
    -------
    float
        ``2^-e``; 1 when ``x`` lies in ``[1 / limit, limit]`` or is 0, inf or nan.

    Examples
    --------
    >>> from omegaturn.quasistatic.scaling import power_of_two_inverse
    >>> power_of_two_inverse(3e12) == 2.0 ** -42, power_of_two_inverse(5.0)
    (True, 1.0)
    """
    x = float(abs(x))
    if not (math.isfinite(x) and x > 0) or 1.0 / limit <= x <= limit:
        return 1.0
    if x < sys.float_info.min:  # subnormal: 2^-e would overflow (the inputs' checks stop at 1e-306)
        from .._validate import InputError
        raise InputError(f"a load or length scale of {x:.3g} is below {sys.float_info.min:.3g}: the solvers "
                         f"cannot rescale it to order one (masses and media above 1e-306, lengths above 1e-150 m)")
    return math.ldexp(1.0, -math.frexp(x)[1])


def law_force_scale(law) -> float:
    """The law's force per unit load at unit speed (its ``force_scale()``), 1 when unusable.

    Parameters
    ----------
    law : ForceLaw
        The medium.

    Returns
    -------
    float
        The scale (> 0).
    """
    try:
        s = float(law.force_scale())
    except (NotImplementedError, AttributeError):
        return 1.0
    return s if math.isfinite(s) and s > 0 else 1.0


def scale_loads(w, law=None):
    """Loads times powers of two making the largest total load times the law's force scale O(1).

    Two exact multiplications (by :meth:`~omegaturn.media.ForceLaw.force_scale`'s and the total
    load's power-of-two inverses), as the product of the two factors alone could overflow.

    Parameters
    ----------
    w : array_like, shape (..., P)
        Loads of the P elements (N).
    law : ForceLaw, optional
        The medium (None: loads only).

    Returns
    -------
    ndarray, shape (..., P)
        The scaled loads.
    """
    w = np.asarray(w, dtype=float)
    total = float(np.max(w.sum(-1))) if w.size else 0.0
    w = w * power_of_two_inverse(total)
    if law is not None:
        w = w * power_of_two_inverse(law_force_scale(law))
    return w


def length_factor(length) -> float:
    """Power-of-two factor making ``length`` of order one (1 inside ``[1 / LENGTH_RANGE,
    LENGTH_RANGE]`` m: every robot from a millimetre to a kilometre is solved as given).

    Parameters
    ----------
    length : float
        The body length (m).

    Returns
    -------
    float
        A power of two.
    """
    return power_of_two_inverse(length, LENGTH_RANGE)
