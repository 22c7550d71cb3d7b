"""Gait templates: the common interface, parameter specs and the registry.

A gait maps the gait phase ``tau`` in [0, 2 pi) (one cycle) to joint angles. Time enters only as
``tau = 2 pi omega t``; quasi-static motion is rate independent, so the library works in phase.

Every template is a frozen dataclass registered with :func:`register`; its ``PARAMS`` tuple lists
each parameter's attribute name (SI: radians or plain numbers), its gait-file key (degrees carry
``_deg`` in the key), the allowed range in file units, a default and a one-line doc. The CLI's
``omegaturn gaits`` and the gait-file reader both read this registry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from .._registry import Registry
from .._validate import InputError, check_int, check_real

__all__ = ["Param", "Gait", "register", "TEMPLATES", "get_template", "phase_grid"]

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class Param:
    """One template parameter.

    Parameters
    ----------
    name : str
        The dataclass attribute (radians for angles).
    key : str
        The gait-file key (degrees for angles, ``_deg`` in the key).
    lo, hi : float
        The allowed range, in *file* units (degrees for angles).
    default : float or None
        Value when the file leaves the key out (file units); None: the key is required.
    doc : str
        One line for ``omegaturn gaits``.
    angle : bool
        An angle (degrees in files, radians inside).
    integer : bool
        An integer count.
    """

    name: str
    key: str
    lo: float
    hi: float
    default: float | None
    doc: str
    angle: bool = False
    integer: bool = False

    @property
    def unit(self) -> str:
        return "deg" if self.angle else ("count" if self.integer else "1")

    def validate(self, value) -> float:
        """Validate a value given in SI units; the message speaks file units.

        Parameters
        ----------
        value : float
            The value in SI units (radians for angles).
        """
        if self.integer:
            return check_int(self.key, value, int(self.lo), int(self.hi))
        scale = 1 / _DEG if self.angle else 1.0
        lo, hi = self.si_range
        return check_real(self.key, value, lo, hi, scale=scale, unit="deg" if self.angle else "")

    @property
    def si_range(self) -> tuple[float, float]:
        """The allowed closed range in SI units (radians for angles), as :meth:`validate` checks it."""
        return (self.lo * _DEG, self.hi * _DEG) if self.angle else (self.lo, self.hi)

    def to_file(self, value):
        return int(value) if self.integer else (float(value) / _DEG if self.angle else float(value))

    def from_file(self, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{self.key}: expected a number, got {value!r}")
        return value * _DEG if self.angle else value


JOINTS = Param("n_joints", "joints", 2, 200, 8, "number of yaw joints N", integer=True)

#: The gait templates by name (:class:`omegaturn._registry.Registry`; ``omegaturn gaits`` lists it).
TEMPLATES = Registry("template")


def register(name: str):
    """Class decorator adding a gait template to :data:`TEMPLATES` under ``name`` (sets ``NAME``).

    Parameters
    ----------
    name : str
        The template's name in gait files (``"template"``) and in ``omegaturn gaits``.

    Returns
    -------
    callable
        The decorator; it returns the class unchanged.
    """

    def deco(cls):
        TEMPLATES.add(name, cls)
        cls.NAME = name
        return cls

    return deco


def get_template(name: str) -> type["Gait"]:
    """The template class registered as ``name``.

    Parameters
    ----------
    name : str
        A registered template name (``omegaturn gaits`` lists them).

    Returns
    -------
    type
        The :class:`Gait` subclass.

    Raises
    ------
    InputError
        One line listing the registered names, for an unknown name.
    """
    return TEMPLATES.get(name)


def phase_grid(n_steps: int, *, midpoints: bool = False) -> np.ndarray:
    """``n_steps`` phases covering one cycle [0, 2 pi): left ends, or interval midpoints.

    Parameters
    ----------
    n_steps : int
        Number of equal phase intervals (>= 2).
    midpoints : bool
        Return the intervals' midpoints instead of their left ends.

    Returns
    -------
    ndarray, shape (n_steps,)
        Phases (rad).

    Examples
    --------
    >>> from omegaturn.gaits import phase_grid
    >>> phase_grid(4)
    array([0.        , 1.57079633, 3.14159265, 4.71238898])
    """
    n_steps = check_int("n_steps", n_steps, 2)
    h = 2 * np.pi / n_steps
    return h * (np.arange(n_steps) + (0.5 if midpoints else 0.0))


class Gait:
    """Base class of gait templates (frozen dataclasses with a ``PARAMS`` tuple).

    Subclasses implement :meth:`angles` and :meth:`rates` as vectorized functions of the phase.
    """

    NAME: ClassVar[str] = ""
    PARAMS: ClassVar[tuple[Param, ...]] = ()
    DOC: ClassVar[str] = ""
    #: A valid, feasible example in gait-file form (used by docs and the contract tests).
    EXAMPLE: ClassVar[dict] = {}

    def __post_init__(self):
        for p in (JOINTS,) + self.PARAMS:
            object.__setattr__(self, p.name, p.validate(getattr(self, p.name)))

    # -- the gait ---------------------------------------------------------------------------
    def angles(self, tau) -> np.ndarray:
        """Joint angles (rad), shape ``tau.shape + (N,)``.

        Parameters
        ----------
        tau : array_like
            Gait phases (rad), any shape.
        """
        raise NotImplementedError

    def rates(self, tau) -> np.ndarray:
        """Derivative of the joint angles with respect to the phase (rad/rad), like :meth:`angles`.

        Parameters
        ----------
        tau : array_like
            Gait phases (rad), any shape.
        """
        raise NotImplementedError

    def angles_and_rates(self, tau) -> tuple[np.ndarray, np.ndarray]:
        """Both at once (templates that compute them together override this).

        Parameters
        ----------
        tau : array_like
            Gait phases (rad), any shape.
        """
        return self.angles(tau), self.rates(tau)

    def support(self, tau) -> np.ndarray | None:
        """Fraction of each link's weight carried by the ground, ``tau.shape + (N+1,)``.

        None (the default) means the whole body lies on the ground, as for every planar gait.

        Parameters
        ----------
        tau : array_like
            Gait phases (rad), any shape.
        """
        return None

    # -- parameters ---------------------------------------------------------------------------
    @property
    def joint_index(self) -> np.ndarray:
        """Joint indices i = 1..N of eq. (1) (joint 1 nearest the head)."""
        return np.arange(1, self.n_joints + 1, dtype=float)

    def params(self) -> dict:
        """Parameters in SI units (radians), keyed by attribute name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def replace(self, **changes) -> "Gait":
        kw = self.params()
        kw.update(changes)
        return type(self)(**kw)

    def to_file_dict(self) -> dict:
        """The gait-file form: template name and parameters in file units (degrees)."""
        d = {"template": self.NAME, "joints": int(self.n_joints)}
        for p in self.PARAMS:
            d[p.key] = p.to_file(getattr(self, p.name))
        return d

    @classmethod
    def from_file_params(cls, d: dict) -> "Gait":
        """Build from a mapping of file keys (degrees) that has exactly this template's keys.

        Parameters
        ----------
        d : dict
            File key -> value (angles in degrees).
        """
        kw = {}
        for p in (JOINTS,) + cls.PARAMS:
            if p.key in d:
                kw[p.name] = p.from_file(d[p.key])
            elif p.default is not None:
                kw[p.name] = p.from_file(p.default)
            else:
                raise InputError(f"{p.key}: missing (template {cls.NAME!r} needs it; {p.doc})")
        return cls(**kw)

    @classmethod
    def example(cls) -> "Gait":
        """The template's documented example instance."""
        return cls.from_file_params(cls.EXAMPLE)

    @classmethod
    def file_keys(cls) -> tuple[str, ...]:
        return (JOINTS.key,) + tuple(p.key for p in cls.PARAMS)
