"""Environments: a registry of named builders, each a frozen dataclass of its parameters.

``ENVIRONMENTS`` maps a name to its parameter class (filled by :func:`register_environment`), so the
CLI's listing and ``get_environment("pegboard", spacing_bl=0.3)`` need no hand-kept table. Each class
implements ``build(spec, robot, theta0, rng, model) -> Layout``: it adds its geoms (all named) to the
MjSpec and chooses the robot's start pose (randomly where the environment says so, from ``rng``).

Lengths given in body lengths (``_bl``) are multiplied by ``robot.body_length_m``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import ClassVar

import numpy as np

from .._registry import Registry
from .._validate import InputError, check_real, show
from ..robot import Robot, chain_kinematics, mean_frame
from .model import ModelParams, mujoco_module

__all__ = ["ENVIRONMENTS", "register_environment", "get_environment", "Environment", "Obstacle",
           "Layout", "FlatGround", "PegBoard", "hex_lattice", "footprint_clearance"]

#: Environment parameter classes by name (the package's one Registry class).
ENVIRONMENTS = Registry("env")


def register_environment(name: str):
    """Class decorator: register an environment parameter class under ``name`` (sets ``cls.NAME``).

    Parameters
    ----------
    name : str
        Name the environment is registered under (the CLI's ``--env`` value and the ``NAME`` set on
        the class).
    """
    def deco(cls):
        cls.NAME = name
        return ENVIRONMENTS.add(name, cls)
    return deco


def get_environment(name: str, **params) -> "Environment":
    """An environment by registered name, with its parameters (unknown ones raise).

    Parameters
    ----------
    name : str
        A registered environment name (see ``ENVIRONMENTS``).
    **params
        Fields of that environment's parameter class (their units are in the field names, e.g.
        ``spacing_m``); a name that is not a field raises :class:`omegaturn._validate.InputError`.
    """
    cls = ENVIRONMENTS.get(name)
    allowed = {f.name for f in fields(cls)}
    for k in params:
        if k not in allowed:
            raise InputError(f"{k}: not a parameter of environment {show(name)} "
                             f"(allowed: {', '.join(sorted(allowed)) or 'none'})")
    return cls(**params)


@dataclass(frozen=True)
class Obstacle:
    """One obstacle as the top view sees it: a disc of ``radius_m`` at ``(x, y)``, top at ``z_top``.

    Parameters
    ----------
    kind : str
        ``"peg"`` or ``"rock"``.
    name : str
        The obstacle's geom name in the MuJoCo model (used for contact counts).
    x, y : float
        Centre of the disc in the world plane (m).
    radius_m : float
        Radius of the disc seen from above (m).
    z_top_m : float
        Height of the obstacle's top above the ground (m).
    """

    kind: str
    name: str
    x: float
    y: float
    radius_m: float
    z_top_m: float


@dataclass(frozen=True)
class Layout:
    """What a builder made: obstacles (for plots and contact counts) and the robot's start pose.

    ``start_xy`` is the centre of mass (m), ``start_heading`` the averaged main body axis (rad),
    ``start_z`` the height of the module centres (m), ``settle_s`` how long the robot rests before
    the gait starts (rock piles need longer to let the body fall into place).

    Parameters
    ----------
    obstacles : tuple of Obstacle
        Every obstacle the builder placed (empty on flat ground).
    start_xy : tuple of float
        ``(x, y)`` of the robot's centre of mass at the start (m).
    start_heading : float
        Averaged main body axis at the start (rad, CCW from +x).
    start_z : float
        Height of the module centres at the start (m).
    settle_s : float
        Time the robot rests before the gait starts (s).
    failure : str
        Empty, or why the scene is not the one described and a trial in it gives no number (a rock
        pile whose pour failed or did not come to rest): the trial is then ``"unstable"``.
    """

    obstacles: tuple[Obstacle, ...]
    start_xy: tuple[float, float]
    start_heading: float
    start_z: float
    settle_s: float = 0.5
    failure: str = ""

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.obstacles)

    def to_dict(self) -> dict:
        return {"n_obstacles": len(self.obstacles), "start_xy_m": list(self.start_xy),
                "start_heading_deg": math.degrees(self.start_heading), "start_z_m": self.start_z}


class Environment:
    """Base of environment parameter classes (frozen dataclasses)."""

    NAME: ClassVar[str] = ""
    DOC: ClassVar[str] = ""

    def build(self, spec, robot: Robot, theta0: np.ndarray, rng: np.random.Generator,
              model: ModelParams) -> Layout:
        raise NotImplementedError

    def describe(self) -> dict:
        d = {"name": self.NAME}
        d.update(asdict(self))
        return d


def _add_ground(spec, model: ModelParams):
    mujoco = mujoco_module()
    c = model.contact
    spec.worldbody.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                            friction=[c.ground_friction, 0.0, 0.0], condim=3, priority=1,
                            solref=[c.solref_timeconst_s, 1.0], rgba=[0.8, 0.8, 0.75, 1.0])


def _shape_footprint(robot: Robot, theta0):
    """Link angles (N+1,) and centres (N+1, 2) of shape ``theta0`` relative to its COM and mean axis."""
    kin = chain_kinematics(np.asarray(theta0, dtype=float)[None, :], robot)
    com, mang, _, _ = mean_frame(kin, robot)
    a = kin.angle[0] - mang[0]
    c, s = math.cos(-mang[0]), math.sin(-mang[0])
    p = kin.centre[0] - com[0]
    return a, np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], -1)


def footprint_clearance(robot: Robot, theta0, x, y, heading, centres, radii) -> float:
    """Smallest gap (m) between the link rectangles of shape ``theta0`` placed with its COM at
    ``(x, y)`` and mean axis at ``heading``, and discs ``centres`` (P, 2) of ``radii`` (P,);
    negative when a disc overlaps a link.

    Parameters
    ----------
    robot : Robot
        The robot (link lengths and widths).
    theta0 : array_like
        Joint angles of the shape, shape (N,) (rad).
    x, y : float
        Position of the shape's centre of mass (m).
    heading : float
        Mean body axis of the placed shape (rad, CCW from +x).
    centres : array_like
        Disc centres, shape (P, 2) (m).
    radii : array_like
        Disc radii, shape (P,) (m).
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 2)
    if len(centres) == 0:
        return math.inf
    a, p = _shape_footprint(robot, theta0)
    c, s = math.cos(heading), math.sin(heading)
    pw = np.stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]], -1)  # (Lk, 2)
    aw = a + heading
    d = centres[None, :, :] - pw[:, None, :]  # (Lk, P, 2)
    ca, sa = np.cos(aw)[:, None], np.sin(aw)[:, None]
    u = np.abs(ca * d[..., 0] + sa * d[..., 1]) - robot.lengths[:, None] / 2  # each link's own size
    v = np.abs(-sa * d[..., 0] + ca * d[..., 1]) - robot.widths[:, None] / 2
    outside = np.hypot(np.maximum(u, 0), np.maximum(v, 0))
    inside = np.minimum(np.maximum(u, v), 0)
    return float((outside + inside - np.asarray(radii, dtype=float)[None, :]).min())


#: Most pegs a board may hold (a board of 1000 body lengths at 0.05 asked for 1.5e9, 24 GiB).
MAX_LATTICE_POINTS = 1_000_000


def hex_lattice(spacing: float, radius: float) -> np.ndarray:
    """Points (P, 2) of a hexagonal lattice (nearest-neighbour distance ``spacing``) within
    ``radius`` of the origin, one point at the origin.

    Parameters
    ----------
    spacing : float
        Nearest-neighbour distance of the lattice (m, or any unit shared with ``radius``).
    radius : float
        Keep the points within this distance of the origin (same unit as ``spacing``).
    """
    pegs = math.pi * radius ** 2 / (spacing ** 2 * math.sqrt(3) / 2)  # about: one per lattice cell
    if not pegs <= MAX_LATTICE_POINTS:
        from .._validate import InputError
        raise InputError(f"peg board: a radius of {radius / spacing:.3g} spacings holds about {pegs:.3g} pegs, "
                         f"more than {MAX_LATTICE_POINTS:g}; a smaller board or a wider spacing")
    n = int(math.ceil(radius / spacing)) + 2
    i, j = np.meshgrid(np.arange(-2 * n, 2 * n + 1), np.arange(-n, n + 1), indexing="ij")
    pts = np.stack([spacing * (i + 0.5 * j), spacing * (math.sqrt(3) / 2) * j], -1).reshape(-1, 2)
    return pts[np.hypot(pts[:, 0], pts[:, 1]) <= radius + 1e-12]


@register_environment("flat")
@dataclass(frozen=True)
class FlatGround(Environment):
    """Flat hard ground (friction from ``ModelParams.contact.ground_friction``).

    Parameters
    ----------
    random_heading : bool
        Start at a random heading (drawn from the trial's seed) instead of heading 0.
    """

    random_heading: bool = False

    DOC = "flat hard ground"

    def build(self, spec, robot, theta0, rng, model):
        _add_ground(spec, model)
        h = float(rng.uniform(0, 2 * math.pi)) if self.random_heading else 0.0
        return Layout(obstacles=(), start_xy=(0.0, 0.0), start_heading=h,
                      start_z=model.module_height_m / 2)


@register_environment("pegboard")
@dataclass(frozen=True)
class PegBoard(Environment):
    """A hexagonal array of fixed vertical pegs on hard ground (the paper's peg board).

    The robot starts with its centre of mass at a uniformly random point of one lattice cell and a
    uniformly random heading, in the gait's shape at phase 0, at least ``min_clearance_m`` from
    every peg (rejection sampling; an error when no such pose exists).

    Parameters
    ----------
    spacing_bl : float
        Centre-to-centre distance of neighbouring pegs in body lengths (the paper: 0.2 to 0.6), in
        (0, 10].
    peg_diameter_m : float
        Peg diameter (m); 2.5 cm (a 1-inch dowel) is our choice, the paper does not give it. In (0, 1].
    extent_bl : float
        Pegs fill a disc of this radius around the start cell (body lengths), in (0, 20].
    peg_height_m : float
        Peg height (m), in (0, 10].
    min_clearance_m : float
        Smallest gap between the starting body and any peg (m), in [0, 1].
    """

    spacing_bl: float = 0.3
    peg_diameter_m: float = 0.025
    extent_bl: float = 1.5
    peg_height_m: float = 0.15
    min_clearance_m: float = 0.005

    DOC = "hexagonal peg array; random start pose inside it"

    def __post_init__(self):
        object.__setattr__(self, "spacing_bl", check_real("spacing_bl", self.spacing_bl, 0.0, 10.0,
                                                          lo_open=True))
        object.__setattr__(self, "peg_diameter_m",
                           check_real("peg_diameter_m", self.peg_diameter_m, 0.0, 1.0, lo_open=True))
        object.__setattr__(self, "extent_bl", check_real("extent_bl", self.extent_bl, 0.0, 20.0,
                                                         lo_open=True))
        object.__setattr__(self, "peg_height_m",
                           check_real("peg_height_m", self.peg_height_m, 0.0, 10.0, lo_open=True))
        object.__setattr__(self, "min_clearance_m",
                           check_real("min_clearance_m", self.min_clearance_m, 0.0, 1.0))

    def build(self, spec, robot, theta0, rng, model):
        mujoco = mujoco_module()
        _add_ground(spec, model)
        bl = robot.body_length_m
        s = self.spacing_bl * bl
        r = self.peg_diameter_m / 2
        if r >= s / 2:
            raise InputError(f"peg_diameter_m: {self.peg_diameter_m:g} m pegs touch at spacing "
                             f"{s:g} m; must be below the spacing")
        pegs = hex_lattice(s, self.extent_bl * bl)
        a1, a2 = np.array([s, 0.0]), np.array([s / 2, s * math.sqrt(3) / 2])
        for _ in range(2000):
            u, v = rng.uniform(0, 1, 2)
            xy = u * a1 + v * a2
            h = float(rng.uniform(0, 2 * math.pi))
            near = pegs[np.hypot(*(pegs - xy).T) < bl + s]
            if footprint_clearance(robot, theta0, xy[0], xy[1], h, near, np.full(len(near), r)) \
                    >= self.min_clearance_m:
                break
        else:
            raise InputError(f"spacing_bl: no start pose {self.min_clearance_m:g} m clear of the pegs "
                             f"found at spacing {self.spacing_bl:g} BL with {self.peg_diameter_m:g} m pegs")
        c = model.contact
        obstacles = []
        for k, (px, py) in enumerate(pegs):
            name = f"peg_{k:03d}"
            spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                    size=[r, self.peg_height_m / 2, 0.0],
                                    pos=[float(px), float(py), self.peg_height_m / 2],
                                    friction=[c.obstacle_friction, 0.0, 0.0], condim=3, priority=1,
                                    solref=[c.solref_timeconst_s, 1.0], rgba=[0.45, 0.3, 0.2, 1.0])
            obstacles.append(Obstacle("peg", name, float(px), float(py), r, self.peg_height_m))
        return Layout(obstacles=tuple(obstacles), start_xy=(float(xy[0]), float(xy[1])), start_heading=h,
                      start_z=model.module_height_m / 2)
