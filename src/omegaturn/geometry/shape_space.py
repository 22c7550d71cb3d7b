"""The two-wave shape space and its three 2-D sub-shape spaces (Background, "Geometric Mechanics").

The shape variable of the two-wave template (eq. 1) is ``m = [A_f, tau_f, A_o, tau_o]``:

    theta_i(m) = A_f sin(tau_f + 2 pi k_f i / N) + A_o sin(tau_o + 2 pi k_o i / N).

A two-wave gait is a closed path through this 4-D space made of three *simple functions* (eq. 4):

    f1: tau_f -> A_f = a_f (gamma + sin(tau_f + phi_f))
    f2: tau_o -> A_o = A_o (1 + sin(tau_o + phi_o))
    f3: tau_o -> tau_f = tau_o + psi

with the gait phase ``tau = tau_o`` (as in :class:`omegaturn.gaits.TwoWave`). Given two of the simple
functions, the joint angles depend on two coordinates only (eq. 3); the three sub-shape spaces of
Fig. 2 are

===============  ==========================  ===============  ===============================
name             coordinates (x1, x2)        given            the gait's path, x2 = b(x1)
===============  ==========================  ===============  ===============================
``tau_f,A_f``    (tau_f in S1, A_f in R)     f2, f3           b = f1(x1)          (block f1)
``tau_o,A_o``    (tau_o in S1, A_o in R)     f1, f3           b = f2(x1)          (block f2)
``tau_f,tau_o``  (tau_f in S1, tau_o in S1)  f1, f2           b = x1 - psi        (block f3)
===============  ==========================  ===============  ===============================

In every sub-space the gait's path is a graph over ``x1``, traversed once in the direction of
increasing ``x1`` per cycle (``x1 = tau + psi`` or ``x1 = tau``). Angles in radians throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import InputError, show
from ..gaits import Geometric, TwoWave
from ..gaits.two_wave import forward_amplitude, omega_amplitude, two_wave_shape_angles, wave_phases

__all__ = ["SPACES", "SubShapeSpace", "get_space", "as_two_wave", "shape_angles", "shape_jacobian",
           "simple_functions", "sub_space_shape", "sub_space_angles", "gait_path", "path_graph",
           "space_grid",
           "BLOCKS"]

#: Names of the three sub-shape spaces of Fig. 2, in the paper's order (a), (b), (c).
SPACES = ("tau_f,A_f", "tau_o,A_o", "tau_f,tau_o")

#: Parameters of each simple function (eq. 4) and the sub-shape space on which it is optimized.
BLOCKS = {
    "f1": (("a_f", "gamma", "phi_f"), "tau_f,A_f"),
    "f2": (("A_o", "phi_o"), "tau_o,A_o"),
    "f3": (("psi",), "tau_f,tau_o"),
}

_LABELS = {"tau_f": r"$\tau_f$", "tau_o": r"$\tau_o$", "A_f": r"$A_f$", "A_o": r"$A_o$"}


@dataclass(frozen=True)
class SubShapeSpace:
    """One of the three 2-D sub-shape spaces (see the module docstring).

    Parameters
    ----------
    name : str
        ``"tau_f,A_f"``, ``"tau_o,A_o"`` or ``"tau_f,tau_o"``.
    """

    name: str

    def __post_init__(self):
        if self.name not in SPACES:
            raise InputError(f"space: {show(self.name)} is not one of {', '.join(SPACES)}")

    @property
    def coords(self) -> tuple[str, str]:
        """Names of the coordinates (x1, x2)."""
        return tuple(self.name.split(","))

    @property
    def periodic(self) -> tuple[bool, bool]:
        """Whether each coordinate is a phase (periodic with period 2 pi)."""
        return tuple(c.startswith("tau") for c in self.coords)

    @property
    def block(self) -> str:
        """The simple function optimized on this space: ``"f1"``, ``"f2"`` or ``"f3"``."""
        return {"tau_f,A_f": "f1", "tau_o,A_o": "f2", "tau_f,tau_o": "f3"}[self.name]

    @property
    def winding(self) -> int:
        """How many times the gait's path winds around x2 per cycle (1 on the torus, else 0)."""
        return 1 if self.periodic[1] else 0

    @property
    def labels(self) -> tuple[str, str]:
        """Axis labels (matplotlib math text)."""
        return tuple(_LABELS[c] for c in self.coords)


def get_space(space) -> SubShapeSpace:
    """A :class:`SubShapeSpace` from itself or its name (``"tau_o,A_o"``; spaces around commas ok).

    Parameters
    ----------
    space : SubShapeSpace or str
        The sub-shape space or its name.

    Returns
    -------
    SubShapeSpace
        The space.
    """
    if isinstance(space, SubShapeSpace):
        return space
    if not isinstance(space, str):
        raise InputError(f"space: expected one of {', '.join(SPACES)}, got {space!r}")
    return SubShapeSpace(",".join(s.strip() for s in space.split(",")))


def as_two_wave(gait) -> TwoWave:
    """The :class:`TwoWave` form of a two-wave or geometric gait (other templates are refused).

    Parameters
    ----------
    gait : Gait
        A two-wave or geometric gait.

    Returns
    -------
    TwoWave
        The gait as a two-wave gait.
    """
    if isinstance(gait, TwoWave):
        return gait
    if isinstance(gait, Geometric):
        return gait.as_two_wave()
    raise InputError(f"gait: the sub-shape spaces need a two-wave gait (template 'two-wave' or "
                     f"'geometric'), got {getattr(gait, 'NAME', type(gait).__name__)!r}")


def shape_angles(m, gait) -> np.ndarray:
    """Joint angles of eq. (1) at shape variables ``m`` (..., 4) = [A_f, tau_f, A_o, tau_o]: (..., N).

    Only ``gait``'s ``n_joints``, ``k_f`` and ``k_o`` are used.

    Parameters
    ----------
    m : array_like, shape (..., 4)
        Shape variables ``[A_f, tau_f, A_o, tau_o]`` (rad).
    gait : TwoWave or Geometric
        The gait.

    Returns
    -------
    ndarray, shape (..., N)
        Joint angles (rad).
    """
    gait = as_two_wave(gait)
    m = np.asarray(m, dtype=float)
    return two_wave_shape_angles(m[..., 0], m[..., 1], m[..., 2], m[..., 3], n_joints=gait.n_joints,
                                 k_f=gait.k_f, k_o=gait.k_o)


def shape_jacobian(m, gait) -> np.ndarray:
    """d theta / d m of eq. (1): (..., N, 4), columns in the order [A_f, tau_f, A_o, tau_o].

    Parameters
    ----------
    m : array_like, shape (..., 4)
        Shape variables ``[A_f, tau_f, A_o, tau_o]`` (rad).
    gait : TwoWave or Geometric
        The gait.

    Returns
    -------
    ndarray, shape (..., N, 4)
        The Jacobian (rad/rad).
    """
    gait = as_two_wave(gait)
    m = np.asarray(m, dtype=float)
    pf, po = wave_phases(m[..., 1], m[..., 3], n_joints=gait.n_joints, k_f=gait.k_f, k_o=gait.k_o)
    return np.stack([np.sin(pf), m[..., 0:1] * np.cos(pf), np.sin(po), m[..., 2:3] * np.cos(po)], -1)


def simple_functions(gait):
    """The simple functions of eq. (4) of ``gait`` as callables.

    Returns ``(f1, df1, f2, df2, psi)``: ``f1(tau_f)`` = A_f and its derivative, ``f2(tau_o)`` =
    A_o and its derivative (vectorized, rad), and the phase lag ``psi`` of f3 (rad).

    Parameters
    ----------
    gait : TwoWave or Geometric
        The gait.
    """
    g = as_two_wave(gait)

    def f1(tf):
        return forward_amplitude(tf, a_f=g.a_f, gamma=g.gamma, phi_f=g.phi_f)

    def df1(tf):
        return forward_amplitude(tf, a_f=g.a_f, gamma=g.gamma, phi_f=g.phi_f, derivative=True)[1]

    def f2(to):
        return omega_amplitude(to, A_o=g.A_o, phi_o=g.phi_o)

    def df2(to):
        return omega_amplitude(to, A_o=g.A_o, phi_o=g.phi_o, derivative=True)[1]

    return f1, df1, f2, df2, g.psi


def sub_space_shape(space, gait, x1, x2):
    """Shape variables on a sub-shape space, given ``gait``'s other two simple functions (eq. 3).

    Parameters
    ----------
    space : SubShapeSpace or str
    gait : TwoWave
        Supplies N, k_f, k_o and the two simple functions not varied on this space.
    x1, x2 : array_like, broadcastable
        Coordinates (rad).

    Returns
    -------
    m : (..., 4)
        [A_f, tau_f, A_o, tau_o].
    dm_dx : (..., 4, 2)
        Derivative of m with respect to (x1, x2).
    """
    space = get_space(space)
    f1, df1, f2, df2, psi = simple_functions(gait)
    x1, x2 = np.broadcast_arrays(np.asarray(x1, dtype=float), np.asarray(x2, dtype=float))
    one, zero = np.ones_like(x1), np.zeros_like(x1)
    if space.name == "tau_f,A_f":
        to = x1 - psi
        m = np.stack([x2, x1, f2(to), to], -1)
        d1 = np.stack([zero, one, df2(to), one], -1)
        d2 = np.stack([one, zero, zero, zero], -1)
    elif space.name == "tau_o,A_o":
        tf = x1 + psi
        m = np.stack([f1(tf), tf, x2, x1], -1)
        d1 = np.stack([df1(tf), one, zero, one], -1)
        d2 = np.stack([zero, zero, one, zero], -1)
    else:  # tau_f,tau_o
        m = np.stack([f1(x1), x1, f2(x2), x2], -1)
        d1 = np.stack([df1(x1), one, zero, zero], -1)
        d2 = np.stack([zero, zero, df2(x2), one], -1)
    return m, np.stack([d1, d2], -1)


def sub_space_angles(space, gait, x1, x2):
    """Joint angles and their derivatives on a sub-shape space (eq. 3).

    Returns ``theta`` (..., N) (rad) and ``dtheta_dx`` (..., N, 2): the change of every joint angle
    per unit change of x1 (column 0) and of x2 (column 1).

    Parameters
    ----------
    space : SubShapeSpace or str
        The sub-shape space or its name.
    gait : TwoWave or Geometric
        The gait.
    x1, x2 : array_like
        Coordinates on the space (rad); they broadcast.
    """
    m, dm = sub_space_shape(space, gait, x1, x2)
    J = shape_jacobian(m, gait)
    return shape_angles(m, gait), J @ dm


def gait_path(space, gait, tau):
    """The gait's path through a sub-shape space, at gait phases ``tau``.

    Returns ``x`` (tau.shape + (2,)) and its phase derivative ``dx_dtau`` (same shape). Along the path
    the sub-space joint angles equal ``gait.angles(tau)`` (tested).

    Parameters
    ----------
    space : SubShapeSpace or str
        The sub-shape space or its name.
    gait : TwoWave or Geometric
        The gait.
    tau : array_like
        Gait phases (rad).
    """
    space = get_space(space)
    f1, df1, f2, df2, psi = simple_functions(gait)
    tau = np.asarray(tau, dtype=float)
    one = np.ones_like(tau)
    if space.name == "tau_f,A_f":
        x = np.stack([tau + psi, f1(tau + psi)], -1)
        dx = np.stack([one, df1(tau + psi)], -1)
    elif space.name == "tau_o,A_o":
        x = np.stack([tau, f2(tau)], -1)
        dx = np.stack([one, df2(tau)], -1)
    else:
        x = np.stack([tau + psi, tau], -1)
        dx = np.stack([one, one], -1)
    return x, dx


def path_graph(space, gait, x1):
    """The gait's path as a graph ``x2 = b(x1)`` over ``x1`` (rad), see the module docstring.

    On the torus ``b(x1) = x1 - psi`` is returned unwrapped (it grows by 2 pi per cycle).

    Parameters
    ----------
    space : SubShapeSpace or str
        The sub-shape space or its name.
    gait : TwoWave or Geometric
        The gait.
    x1 : array_like
        First coordinates (rad).

    Returns
    -------
    ndarray
        ``b(x1)`` (rad), the shape of ``x1``.
    """
    space = get_space(space)
    f1, _, f2, _, psi = simple_functions(gait)
    x1 = np.asarray(x1, dtype=float)
    if space.name == "tau_f,A_f":
        return f1(x1)
    if space.name == "tau_o,A_o":
        return f2(x1)
    return x1 - psi


def space_grid(space, robot, gait, n: int, *, amplitude_range: float | None = None):
    """Grid coordinates of a sub-shape space: ``(x1 (n,), x2 (n,))`` (rad).

    Phase axes are uniform on [0, 2 pi) without the repeated end point (periodic). Amplitude axes
    are uniform on [-a, a] with ``a = amplitude_range``, by default the larger of ``theta_max`` and
    1.1 times the largest amplitude on ``gait``'s path, so the path and the reference line A = 0
    both lie inside.

    Parameters
    ----------
    space : SubShapeSpace or str
        The sub-shape space or its name.
    robot : Robot
        The robot (its ``theta_max``).
    gait : TwoWave or Geometric
        The gait.
    n : int
        Grid points per axis.
    amplitude_range : float, optional
        Half-width ``a`` of amplitude axes (rad).
    """
    from .._validate import check_int, check_real
    space = get_space(space)
    n = check_int("grid", n, 8, 4096)
    axes = []
    for c, per in zip(space.coords, space.periodic):
        if per:
            axes.append(2 * np.pi * np.arange(n) / n)
            continue
        if amplitude_range is None:
            b = path_graph(space, gait, 2 * np.pi * np.arange(256) / 256)
            a = max(robot.theta_max, 1.1 * float(np.max(np.abs(b))))
        else:
            a = check_real("amplitude_range", amplitude_range, 0.0, 4 * np.pi, lo_open=True)
        axes.append(np.linspace(-a, a, n))
    return axes[0], axes[1]
