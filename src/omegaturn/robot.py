"""Geometry of the planar chain: links, body shape from joint angles, self-collision, joint limits.

Conventions (fixed here, tested in ``tests/test_conventions.py``):

* The robot is a chain of ``N + 1`` rigid links (lengths ``robot.lengths``, equal by default) joined
  by ``N`` yaw joints. Link 0 is the head
  link; joint ``i`` (1-based, ``i = 1..N``) joins link ``i - 1`` (nearer the head) and link ``i``.
* Each link has a forward unit vector ``t_i = (cos a_i, sin a_i)`` pointing towards the head and a
  left normal ``n_i = (-sin a_i, cos a_i)``. The link orientation is ``a_i = a_0 + sum_{k<=i}
  theta_k``: a positive joint angle turns link ``i`` counter-clockwise relative to link ``i - 1``
  seen from above (z up).
* The *shape frame* puts the head link's centre at the origin with its forward axis along +x.
* All lengths in metres, angles in radians. Arrays are ``(batch..., time, joint/link/point, xy)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ._validate import InputError, check_int, check_real
from ._clearance import left_normals, min_clearance, rectangle_corners, unit_vectors

__all__ = [
    "Robot",
    "ChainKinematics",
    "chain_kinematics",
    "backbone_points",
    "link_corners",
    "self_collision_clearance",
    "joint_limit_margin",
    "mean_frame",
]

_DEG = np.pi / 180.0
#: The smallest link mass accepted (kg): the solvers rescale loads to order one by a power of two
#: (``quasistatic/scaling.py``), and near the subnormal floats (below 2.2e-308) that factor is not
#: representable (1e-320 kg ended in an OverflowError).
TINY = 1e-306
#: The smallest link length and width accepted (m): areas and squared lengths in body lengths must
#: stay normal floats (a body of 1e-170 m links squared to 0, a ZeroDivisionError in the turn
#: planner; at 1e-162 m the swept area, a subnormal, came out 0.312 instead of 0.275 BL^2).
TINY_LENGTH = 1e-150


@dataclass(frozen=True)
class Robot:
    """A planar limbless robot: ``n_joints`` yaw joints and ``n_joints + 1`` rigid links.

    The one-line default is *uniform*: every link ``link_length_m`` long and ``link_width_m`` wide,
    every joint limited to ``theta_max``. ``Robot()`` is 8 yaw joints and 9 links of 14 cm x 5 cm
    (the preset ``uniform-9x14``, 1.26 m = 18 module lengths of the paper's 7 cm modules; see
    :mod:`omegaturn.robots` for ``paper-16``, the paper's 16-module layout with 7 cm end links).
    Per-link geometry is given by the tuples below; each one left None means "uniform".

    Parameters
    ----------
    n_joints : int
        Number of yaw joints ``N`` (2..200).
    link_length_m : float
        Length of each rigid link (m), in (0, 10]. With ``link_lengths_m`` given it is replaced by
        their mean (the length scale of the robot).
    link_width_m : float
        Width of each link (m), used for self-collision; in (0, link_length_m]. With
        ``link_widths_m`` given it is replaced by their mean.
    theta_max : float
        Joint limit (rad), in (0, pi). With ``joint_limits`` given it is replaced by the smallest
        of them (the conservative scalar; per-joint checks use :attr:`limits`).
    link_masses_kg : tuple of float or None
        Mass of each link, shape (N + 1,) (kg); ``None`` means ``link_mass_kg`` for every link.
        Mass is uniform along each link.
    link_mass_kg : float
        Mass of one link when ``link_masses_kg`` is None (kg); 0.2 kg is our estimate of two
        servo modules. Quasi-static Coulomb motion does not depend on it.
    link_lengths_m : tuple of float or None
        Length of each link, shape (N + 1,) (m), head link first; each in (0, 10].
    link_widths_m : tuple of float or None
        Width of each link, shape (N + 1,) (m); each in (0, that link's length].
    joint_limits : tuple of float or None
        Limit of each yaw joint, shape (N,) (rad), joint 1 (nearest the head) first; each in (0, pi).
    link_modules : tuple of int or None
        Modules per link, shape (N + 1,), each 1 or 2 (None: 2 everywhere). A two-module link has a
        pitch joint in its middle (held at zero by planar gaits, driven by the frequency turn); the
        MuJoCo builder (:func:`omegaturn.sim.model.add_robot`) makes one box per module.
    """

    n_joints: int = 8
    link_length_m: float = 0.14
    link_width_m: float = 0.05
    theta_max: float = np.pi / 2
    link_masses_kg: tuple[float, ...] | None = None
    link_mass_kg: float = 0.2
    link_lengths_m: tuple[float, ...] | None = None
    link_widths_m: tuple[float, ...] | None = None
    joint_limits: tuple[float, ...] | None = None
    link_modules: tuple[int, ...] | None = None
    _masses: tuple[float, ...] = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self):
        object.__setattr__(self, "n_joints", check_int("joints", self.n_joints, 2, 200))
        n_links = self.n_joints + 1

        def per(name, values, count, what):
            values = tuple(values)
            if len(values) != count:
                raise InputError(f"{name}: expected {count} values ({what}), got {len(values)}")
            return values

        if self.link_lengths_m is not None:
            ls = per("link_lengths_m", self.link_lengths_m, n_links, "joints + 1")
            ls = tuple(check_real(f"link_lengths_m[{k}]", v, TINY_LENGTH, 10.0)
                       for k, v in enumerate(ls))
            object.__setattr__(self, "link_lengths_m", ls)
            object.__setattr__(self, "link_length_m", float(np.mean(ls)))
        object.__setattr__(self, "link_length_m",
                           check_real("link_length_m", self.link_length_m, TINY_LENGTH, 10.0))
        lengths = self.lengths
        if self.link_widths_m is not None:
            ws = per("link_widths_m", self.link_widths_m, n_links, "joints + 1")
            ws = tuple(check_real(f"link_widths_m[{k}]", v, TINY_LENGTH, float(lengths[k]))
                       for k, v in enumerate(ws))
            object.__setattr__(self, "link_widths_m", ws)
            object.__setattr__(self, "link_width_m", float(np.mean(ws)))
        else:
            object.__setattr__(self, "link_width_m",
                               check_real("link_width_m", self.link_width_m, TINY_LENGTH,
                                          float(lengths.min())))
        if self.joint_limits is not None:
            js = per("joint_limits_deg", self.joint_limits, self.n_joints, "one per joint")
            js = tuple(check_real(f"joint_limits_deg[{k}]", v, 0.0, np.pi, lo_open=True, hi_open=True,
                                  scale=1 / _DEG, unit="deg") for k, v in enumerate(js))
            object.__setattr__(self, "joint_limits", js)
            object.__setattr__(self, "theta_max", float(min(js)))
        object.__setattr__(self, "theta_max",
                           check_real("theta_max_deg", self.theta_max, 0.0, np.pi, lo_open=True,
                                      hi_open=True, scale=1 / _DEG, unit="deg"))
        if self.link_modules is not None:
            ms = per("link_modules", self.link_modules, n_links, "joints + 1")
            ms = tuple(check_int(f"link_modules[{k}]", v, 1, 2) for k, v in enumerate(ms))
            object.__setattr__(self, "link_modules", ms)
        object.__setattr__(self, "link_mass_kg",
                           check_real("link_mass_kg", self.link_mass_kg, TINY, 1e3))
        if self.link_masses_kg is None:
            masses = (self.link_mass_kg,) * n_links
        else:
            masses = per("link_masses_kg", self.link_masses_kg, n_links, "joints + 1")
            masses = tuple(check_real(f"link_masses_kg[{k}]", m, TINY, 1e3)
                           for k, m in enumerate(masses))
            object.__setattr__(self, "link_masses_kg", masses)
        object.__setattr__(self, "_masses", masses)

    @property
    def n_links(self) -> int:
        return self.n_joints + 1

    def _array(self, name: str, values, count: int) -> np.ndarray:
        """A per-link (or per-joint) array, built once per robot and read-only (the optimizer asks
        for the lengths and widths some 4 000 times per search; a robot is frozen, so they cannot
        go stale, and a caller that needs to change one takes a copy)."""
        a = self.__dict__.get(name)
        if a is None:
            a = np.full(count, float(values)) if np.ndim(values) == 0 else np.array(values, dtype=float)
            a.flags.writeable = False
            self.__dict__[name] = a
        return a

    @property
    def masses(self) -> np.ndarray:
        """Link masses (N + 1,), kg (read-only)."""
        return self._array("_masses_a", self._masses, self.n_links)

    @property
    def lengths(self) -> np.ndarray:
        """Link lengths (N + 1,), m, head link first (read-only)."""
        v = self.link_length_m if self.link_lengths_m is None else self.link_lengths_m
        return self._array("_lengths_a", v, self.n_links)

    @property
    def widths(self) -> np.ndarray:
        """Link widths (N + 1,), m (read-only)."""
        v = self.link_width_m if self.link_widths_m is None else self.link_widths_m
        return self._array("_widths_a", v, self.n_links)

    @property
    def limits(self) -> np.ndarray:
        """Joint limits (N,), rad, joint 1 first (read-only)."""
        v = self.theta_max if self.joint_limits is None else self.joint_limits
        return self._array("_limits_a", v, self.n_joints)

    @property
    def modules(self) -> tuple[int, ...]:
        """Modules per link (N + 1,): 1 or 2; a two-module link has a pitch joint in its middle."""
        return (2,) * self.n_links if self.link_modules is None else self.link_modules

    @property
    def uniform(self) -> bool:
        """True when no per-link length, width or joint limit was given (the one-line robot)."""
        return self.link_lengths_m is None and self.link_widths_m is None and self.joint_limits is None

    @property
    def body_length_m(self) -> float:
        """Total body length (m): the sum of the link lengths; the unit of 'BL'."""
        if self.link_lengths_m is None:
            return self.n_links * self.link_length_m
        return float(sum(self.link_lengths_m))

    @property
    def theta_max_deg(self) -> float:
        return self.theta_max / _DEG

    def to_dict(self) -> dict:
        """The robot keys of a gait file (plain JSON types); ``omegaturn.io`` reads them back."""
        d = {"joints": self.n_joints, "link_length_m": self.link_length_m,
             "link_width_m": self.link_width_m, "theta_max_deg": self.theta_max_deg,
             "link_mass_kg": self.link_mass_kg}
        if self.link_masses_kg is not None:
            d["link_masses_kg"] = list(self.link_masses_kg)
        if self.link_lengths_m is not None:
            d["link_lengths_m"] = list(self.link_lengths_m)
        if self.link_widths_m is not None:
            d["link_widths_m"] = list(self.link_widths_m)
        if self.joint_limits is not None:
            # 12 significant digits: a limit given in whole degrees is written as one
            d["joint_limits_deg"] = [float(f"{v / _DEG:.12g}") for v in self.joint_limits]
        if self.link_modules is not None:
            d["link_modules"] = list(self.link_modules)
        return d

    def with_(self, **changes) -> "Robot":
        """A copy with some fields changed (validated again).

        Changing a uniform value (``link_length_m``, ``link_width_m``, ``theta_max``) drops the
        matching per-link tuple; changing ``n_joints`` drops every per-link tuple not given anew.

        Parameters
        ----------
        **changes
            Field name -> new value (the fields of :class:`Robot`).
        """
        kw = dict(n_joints=self.n_joints, link_length_m=self.link_length_m,
                  link_width_m=self.link_width_m, theta_max=self.theta_max,
                  link_masses_kg=self.link_masses_kg, link_mass_kg=self.link_mass_kg,
                  link_lengths_m=self.link_lengths_m, link_widths_m=self.link_widths_m,
                  joint_limits=self.joint_limits, link_modules=self.link_modules)
        for scalar, tup in (("link_length_m", "link_lengths_m"), ("link_width_m", "link_widths_m"),
                            ("theta_max", "joint_limits")):
            if scalar in changes and tup not in changes:
                kw[tup] = None
        if "n_joints" in changes and changes["n_joints"] != self.n_joints:
            for tup in ("link_lengths_m", "link_widths_m", "joint_limits", "link_modules",
                        "link_masses_kg"):
                if tup not in changes:
                    kw[tup] = None
        kw.update(changes)
        return Robot(**kw)

    @cached_property
    def nonadjacent_pairs(self) -> np.ndarray:
        """Index pairs (P, 2) of links that are not neighbours (``j >= i + 2``)."""
        n = self.n_links
        return np.array([(i, j) for i in range(n) for j in range(i + 2, n)], dtype=int).reshape(-1, 2)


@dataclass(frozen=True)
class ChainKinematics:
    """Link poses (and optionally their rates) in the shape frame.

    Parameters
    ----------
    angle : ndarray, shape (..., T, N+1)
        Link orientations a_i (rad).
    centre : ndarray, shape (..., T, N+1, 2)
        Link centres (m).
    angle_rate, centre_rate : ndarray or None
        Same shapes: derivatives with respect to the gait phase (per rad), or None when no joint
        rates were given.
    """

    angle: np.ndarray
    centre: np.ndarray
    angle_rate: np.ndarray | None = None
    centre_rate: np.ndarray | None = None


def chain_kinematics(theta: np.ndarray, robot: Robot, dtheta: np.ndarray | None = None
                     ) -> ChainKinematics:
    """Link orientations and centres in the shape frame (head link centred at the origin, along +x).

    Parameters
    ----------
    theta : (..., T, N) joint angles (rad), joint 1 nearest the head.
    robot : Robot
    dtheta : (..., T, N) joint rates (rad per unit phase or per second), optional.
    """
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1] != robot.n_joints:
        raise InputError(f"theta: last axis has {theta.shape[-1]} joints, robot has {robot.n_joints}")
    zeros = np.zeros(theta.shape[:-1] + (1,))
    a = np.concatenate([zeros, np.cumsum(theta, axis=-1)], axis=-1)  # (..., T, N+1)
    t = unit_vectors(a)
    # front end of link 0 at +L_0/2; front end of link i+1 = rear end of link i = front_i - L_i t_i.
    if robot.link_lengths_m is None:
        L = robot.link_length_m

        def along(v):  # sum_{k<i} L_k v_k for i = 1..N
            return L * np.cumsum(v[..., :-1, :], axis=-2)
    else:
        L = robot.lengths[:, None]  # (N+1, 1)

        def along(v):
            return np.cumsum(L[:-1] * v[..., :-1, :], axis=-2)
    front0 = np.zeros(theta.shape[:-1] + (1, 2))
    front0[..., 0, 0] = robot.lengths[0] / 2
    fronts = np.concatenate([front0, front0 - along(t)], axis=-2)
    centre = fronts - 0.5 * L * t
    if dtheta is None:
        return ChainKinematics(angle=a, centre=centre)
    dtheta = np.asarray(dtheta, dtype=float)
    if dtheta.shape != theta.shape:
        raise InputError(f"dtheta: shape {dtheta.shape} differs from theta's {theta.shape}")
    da = np.concatenate([zeros, np.cumsum(dtheta, axis=-1)], axis=-1)
    dt = left_normals(a) * da[..., None]
    dfront = np.concatenate([np.zeros_like(front0), -along(dt)], axis=-2)
    dcentre = dfront - 0.5 * L * dt
    return ChainKinematics(angle=a, centre=centre, angle_rate=da, centre_rate=dcentre)


def mean_frame(kin: ChainKinematics, robot: Robot):
    """Centre of mass and mass-weighted mean link orientation of the chain, in the shape frame.

    This *mean frame* is the body frame used by default: its x axis is the **averaged main body
    axis** whose world heading the paper tracks (the mean of the link orientations, weighted by link
    mass).

    Parameters
    ----------
    kin : ChainKinematics
        Link poses (and rates) from :func:`chain_kinematics`.
    robot : Robot
        The robot (its link masses are the weights).

    Returns
    -------
    com : ndarray, shape (..., T, 2)
        Centre of mass (m).
    mean_angle : ndarray, shape (..., T)
        Mass-weighted mean link orientation (rad).
    com_rate, mean_angle_rate : ndarray or None
        Their phase derivatives; None when ``kin`` carries no rates.
    """
    w = robot.masses / robot.masses.sum()
    com = np.einsum("...ld,l->...d", kin.centre, w)
    ang = kin.angle @ w
    if kin.angle_rate is None:
        return com, ang, None, None
    return com, ang, np.einsum("...ld,l->...d", kin.centre_rate, w), kin.angle_rate @ w


def backbone_points(theta: np.ndarray, robot: Robot) -> np.ndarray:
    """Head tip, the N joints and the tail tip in the shape frame, head first.

    Parameters
    ----------
    theta : ndarray, shape (..., T, N)
        Joint angles (rad).
    robot : Robot
        The robot.

    Returns
    -------
    ndarray, shape (..., T, N+2, 2)
        Points (m).

    Examples
    --------
    >>> import numpy as np
    >>> from omegaturn import Robot
    >>> from omegaturn.robot import backbone_points
    >>> robot = Robot(n_joints=2, link_length_m=0.1)
    >>> pts = backbone_points(np.zeros((1, 2)), robot)   # straight body along x
    >>> pts.shape, round(float(pts[0, 0, 0] - pts[0, -1, 0]), 12)   # head to tail: 3 links
    ((1, 4, 2), 0.3)
    """
    kin = chain_kinematics(theta, robot)
    t = unit_vectors(kin.angle)
    L = robot.lengths[:, None]
    fronts = kin.centre + 0.5 * L * t
    tail = kin.centre[..., -1:, :] - 0.5 * L[-1] * t[..., -1:, :]
    return np.concatenate([fronts, tail], axis=-2)


def link_corners(angle: np.ndarray, centre: np.ndarray, robot: Robot) -> np.ndarray:
    """Corners of each link's rectangle (its length x its width), counter-clockwise.

    Parameters
    ----------
    angle : ndarray, shape (..., N+1)
        Link orientations (rad).
    centre : ndarray, shape (..., N+1, 2)
        Link centres (m).
    robot : Robot
        The robot (each link's length and width).

    Returns
    -------
    ndarray, shape (..., N+1, 4, 2)
        Corners (m).
    """
    return rectangle_corners(angle, centre, robot.lengths / 2, robot.widths / 2)


def self_collision_clearance(theta: np.ndarray, robot: Robot, *, per_pair: bool = False,
                             kin: ChainKinematics | None = None) -> np.ndarray:
    """Signed clearance (m) between non-adjacent links, modelled as rectangles of the link size.

    Positive: the smallest gap between any two non-adjacent links; negative: the largest
    penetration depth (separating-axis overlap). Adjacent links share a joint and are never tested.

    Parameters
    ----------
    theta : ndarray, shape (..., T, N)
        Joint angles (rad).
    robot : Robot
        The robot (link length and width).
    per_pair : bool
        If True return (..., T, P) for the pairs in ``robot.nonadjacent_pairs``.
    kin : ChainKinematics, optional
        :func:`chain_kinematics` of ``theta`` when the caller has it already (not recomputed).

    Returns
    -------
    (..., T) minimum clearance over pairs (or (..., T, P)).
    """
    kin = chain_kinematics(theta, robot) if kin is None else kin
    pairs = robot.nonadjacent_pairs
    if len(pairs) == 0:
        out = np.full(np.shape(theta)[:-1] + ((0,) if per_pair else ()), np.inf)
        return out
    # the arithmetic of every pair, less the pairs that cannot hold the minimum (omegaturn._clearance),
    # in units of order one: the squared distances of 1e-250 m links underflowed to a collision
    # (an exact power-of-two rescaling, 1 for body lengths of 2^-10 to 2^10 m, as the solvers')
    L = robot.body_length_m
    if 2.0 ** -10 <= L <= 2.0 ** 10:  # as given (no copies: the optimizer's constraints call this often)
        return min_clearance(kin.angle, kin.centre, robot.lengths, robot.widths, pairs, per_pair=per_pair)
    f = math.ldexp(1.0, -math.frexp(L)[1])
    return min_clearance(kin.angle, kin.centre * f, robot.lengths * f, robot.widths * f, pairs,
                         per_pair=per_pair) / f


def joint_limit_margin(theta: np.ndarray, robot: Robot) -> np.ndarray:
    """``min_i (theta_max_i - |theta_i|)``: negative where a joint exceeds its limit.

    For a uniform robot this is ``theta_max - max_i |theta_i|`` exactly.

    Parameters
    ----------
    theta : ndarray, shape (..., T, N)
        Joint angles (rad).
    robot : Robot
        The robot (its per-joint limits).

    Returns
    -------
    ndarray, shape (..., T)
        Margin (rad).
    """
    theta = np.abs(np.asarray(theta, dtype=float))
    if robot.joint_limits is None:
        return robot.theta_max - np.max(theta, axis=-1)
    return np.min(robot.limits - theta, axis=-1)
