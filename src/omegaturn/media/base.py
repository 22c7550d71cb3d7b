"""Force laws: the ground-reaction force on each body element as a function of its velocity.

A force law is a frozen dataclass registered with :func:`register_medium`. The quasi-static solver
calls :meth:`ForceLaw.forces` with, for every element (quadrature point) of the body,

* ``v`` (..., P, 2): the element's velocity (any consistent unit; laws here are rate independent
  or linear, so the phase-rate works as well as m/s),
* ``t`` (..., P, 2): the unit forward tangent of the link the element belongs to,
* ``w`` (..., P): the element's normal load (N), i.e. its share of ``m g`` times ground support,

and gets back the force (..., P, 2) and, when asked, its Jacobian dF/dv (..., P, 2, 2).

The contract (``tests/test_media_contract.py`` checks every registered law): the force is
proportional to the load ``w`` (a force per unit load times ``w``); point symmetric,
``F(-v, -t) = -F(v, t)`` (reversing the motion and the element's orientation); odd in ``v``
alone, ``F(-v, t) = -F(v, t)``, unless the law declares ``odd_in_velocity = False`` (a skin whose
forward and backward friction differ); resistive (``F . v < 0``); a function of the velocity
relative to the element, ``F(R v, R t) = R F(v, t)`` for every rotation ``R`` (the implicit-function
gradient of :mod:`omegaturn.quasistatic.gradient` differentiates through the tangent by it); and
a pure function of its arguments. :meth:`ForceLaw.force_scale` is its typical magnitude per unit load at unit speed,
which the solver uses to work in units where the forces are of order one (any scale of the loads
or of the law's coefficients gives the same motion).

Laws whose force is minus the gradient of a convex dissipation potential (``convex = True``) are
solved by minimizing the total dissipation, which provably converges; the others by a damped
Newton iteration on the force and torque balance, whose convergence is checked and reported.
``smooth`` is the velocity scale (same unit as ``v``) below which a direction-only law is rounded
off, ``|v| -> sqrt(|v|^2 + smooth^2)``; the solver drives it towards zero.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .._registry import Registry

__all__ = ["ForceLaw", "register_medium", "MEDIA", "get_medium", "left_normal"]

#: The force laws by name (the package's one :class:`~omegaturn._registry.Registry` class).
MEDIA = Registry("medium")


def register_medium(name: str):
    """Class decorator adding a force law to the registry under ``name`` (sets ``cls.NAME``).

    Parameters
    ----------
    name : str
        The law's name in ``--medium NAME`` specs.

    Returns
    -------
    callable
        The decorator; it returns the class.
    """

    def deco(cls):
        cls.NAME = name
        return MEDIA.add(name, cls)

    return deco


def get_medium(name: str) -> type["ForceLaw"]:
    """The force-law class registered as ``name``.

    Parameters
    ----------
    name : str
        A registered name (``coulomb``, ``anisotropic``, ``viscous``, ``granular``, ...).

    Returns
    -------
    type
        The :class:`ForceLaw` subclass (unknown name: one-line InputError listing the names).
    """
    return MEDIA.get(name)


def left_normal(t: np.ndarray) -> np.ndarray:
    """Rotate unit vectors by +90 deg (the left normal of a tangent).

    Parameters
    ----------
    t : ndarray, shape (..., 2)
        Unit tangents.

    Returns
    -------
    ndarray, shape (..., 2)
        ``(-t_y, t_x)``.
    """
    return np.stack([-t[..., 1], t[..., 0]], axis=-1)


class ForceLaw:
    """Base class of force laws (see the module docstring for the contract)."""

    NAME: ClassVar[str] = ""
    convex: ClassVar[bool] = False
    #: True when the force depends on the direction of ``v`` only (Coulomb, RFT): the solver then
    #: rounds the law off at speeds below ``smooth`` and shrinks ``smooth`` towards zero.
    direction_only: ClassVar[bool] = True
    #: True when ``F(-v, t) = -F(v, t)`` (front/back symmetric elements).
    odd_in_velocity: ClassVar[bool] = True
    #: A closed form the solver has a compiled kernel for ("" for none); "isotropic-coulomb" means
    #: ``F = -c w v / |v|`` for some c > 0 (the compiled Coulomb kernels, which ignore c).
    closed_form: ClassVar[str] = ""

    def forces(self, v, t, w, *, smooth: float, jacobian: bool = False):
        raise NotImplementedError

    def dissipation(self, v, t, w, *, smooth: float):
        """Dissipation potential (..., P) whose v-gradient is minus the force (convex laws only).

        Parameters
        ----------
        v : ndarray, shape (..., P, 2)
            Element velocities.
        t : ndarray, shape (..., P, 2)
            Unit forward tangents of the elements' links.
        w : ndarray, shape (..., P)
            Normal loads (N).
        smooth : float or ndarray
            Rounding speed (same unit as ``v``), see the module docstring.
        """
        raise NotImplementedError(f"{type(self).__name__} has no convex dissipation potential")

    def force_scale(self) -> float:
        """Typical force magnitude per unit load at unit speed (> 0): the mean of ``|F|`` over eight
        directions of a unit velocity along a tangent ``(1, 0)``. Laws override it with a closed
        form; the solver only needs its order of magnitude. A frozen dataclass (every registered
        law) keeps the number: the solver asks for it at every solve."""
        frozen = getattr(getattr(type(self), "__dataclass_params__", None), "frozen", False)
        memo = self.__dict__ if frozen and hasattr(self, "__dict__") else {}
        if "_force_scale_memo" in memo:
            return memo["_force_scale_memo"]
        a = np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False)
        v = np.stack([np.cos(a), np.sin(a)], -1)
        t = np.broadcast_to(np.array([1.0, 0.0]), v.shape)
        F = np.asarray(self.forces(v, t, np.ones(8), smooth=0.0), dtype=float)
        memo["_force_scale_memo"] = s = float(np.mean(np.hypot(F[..., 0], F[..., 1])))
        return s

    def describe(self) -> dict:
        d = {"medium": self.NAME}
        d.update({k: getattr(self, k) for k in self.__dataclass_fields__})
        return d
