"""The rock pile: rocks poured onto a bed of rock under gravity, settled, then fixed (issue 15).

An outdoor pile of rocks about 0.3 body lengths across (the paper's field test) is built the way
such a pile forms: each trial's rocks (random convex hulls) are dropped as free bodies over a disc,
onto the *bed* (the pile's interior: a layer of half-buried rocks, so that the ground never shows
through), and simulated under gravity with rock-on-rock friction until every rock is at rest
(:func:`pour_pile`, a MuJoCo model of the rocks alone). The settled rocks then become fixed geoms
of the trial's scene (or free bodies, ``free_rocks=True``, to test that they would not move). The
robot is dropped on the pile near its centre at a random heading and settles for ``settle_s``.

Assumptions (none taken from the paper's numbers; docs/concepts/mujoco.md, "Rock pile"):

* Size: a rock's *diameter* is ``sqrt(a b)`` of its two longest axes (its width seen from above
  when it lies on its broad face, what "diameter ~0.3 BL" in a photograph measures); diameters are
  uniform in ``rock_diameter_bl * (1 +- size_spread)`` (a max/min ratio of 1.9 at 0.3: a graded
  pile, neither sieved to one size nor a full gravel-to-boulder mix).
* Shape: crushed or weathered rock, neither rods nor plates: ``b / a`` uniform in
  ``[elongation, 1]``, ``c / b`` uniform in ``flatness * [0.8, 1.2]`` (capped at 1); faces from the
  hull of 20 points on that ellipsoid, pushed in by up to 15 %.
* Rocks do not move under the robot: a 0.38 m rock of granite (2650 kg/m^3) weighs ~30 kg, the
  robot 1.8 kg; its servos push with ~10 N at most.
* Rock-on-rock friction 0.7 while pouring (rock friction angles of 30-40 deg); the robot-rock
  friction is ``ModelParams.contact.obstacle_friction``.
* The robot starts on the top of the pile, where it is level on average (a field test of turning,
  not of climbing its flank).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from .._validate import InputError, check_int, check_real, show
from .environments import Environment, Layout, Obstacle, _add_ground, hex_lattice, register_environment
from .model import mujoco_module

__all__ = ["RockPile", "SettledPile", "pour_pile", "pour_model", "prepare_piles"]

#: Pouring: physics step (s), longest pour (s), rest thresholds (m/s, rad/s).
POUR_DT_S, POUR_MAX_S = 0.005, 8.0
REST_SPEED, REST_SPIN = 0.01, 0.1
#: Most rocks (bed and poured) a pile may have. The default pile has 202 and pours in about 1.5 s;
#: the pour's cost grows faster than the count (390 rocks of 5 layers took 83 s), 0.01 BL rocks
#: over the default disc would be about 100,000 (MuJoCo could not allocate them), and of default
#: piles over wider discs 717 rocks (2.2 BL) came to rest within POUR_MAX_S, 1128 (2.8 BL) not.
MAX_ROCKS = 800
#: Bed rocks' grid spacing in mean diameters (they may intersect: only the surface they form counts).
BED_SPACING = 0.8
_HULL_POINTS = 20


@dataclass(frozen=True)
class SettledPile:
    """A poured pile (what :func:`pour_pile` returns).

    Parameters
    ----------
    verts : tuple of (V, 3) arrays
        Each rock's hull points in its own frame (m).
    pos, quat : (R, 3) and (R, 4) arrays
        Each rock's settled position (m) and orientation (unit quaternion, w-x-y-z).
    bed : (R,) bool array
        The rocks of the bed (fixed, half buried); the others were poured.
    pour_s : float
        Simulated duration of the pour (s).
    max_speed, max_spin : float
        The largest rock speed (m/s) and spin (rad/s) when the pour stopped.
    failure : str
        Empty for a pile that came to rest; otherwise why it cannot be trusted (one line): the
        pour's physics failed (a MuJoCo warning, a non-finite state) or a rock still moved after
        ``POUR_MAX_S`` of pouring. A trial on such a pile is ``"unstable"`` and gives no number.
    """

    verts: tuple
    pos: np.ndarray
    quat: np.ndarray
    bed: np.ndarray
    pour_s: float
    max_speed: float
    max_spin: float
    failure: str = ""

    def world_vertices(self, k: int) -> np.ndarray:
        """Rock ``k``'s hull vertices in the world frame (V, 3).

        Parameters
        ----------
        k : int
            Index of the rock.
        """
        w, x, y, z = self.quat[k]
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        return np.asarray(self.verts[k]) @ R.T + self.pos[k]


def _rock_vertices(rng, diameter, env):
    """Hull points (V, 3) of one rock of ``diameter`` = sqrt(a b) (m), in its principal frame."""
    b_a = rng.uniform(env.elongation, 1.0)
    c_b = min(1.0, env.flatness * rng.uniform(0.8, 1.2))
    a = diameter / math.sqrt(b_a)
    axes = 0.5 * np.array([a, a * b_a, a * b_a * c_b])
    dirs = rng.normal(size=(_HULL_POINTS, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return dirs * axes * rng.uniform(0.85, 1.0, (_HULL_POINTS, 1))


def _random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _drop_positions(rng, radii, extent, z0):
    """Start centres (R, 3) of the poured rocks: uniform over the disc, stacked upwards from ``z0``
    with no two bounding spheres overlapping (random sequential addition in a widening slab)."""
    out = np.zeros((len(radii), 3))
    for k, r in enumerate(radii):
        for attempt in range(10000):
            rho, phi = extent * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
            top = z0 + 2 * radii.max() * (1 + attempt // 50)
            p = np.array([rho * math.cos(phi), rho * math.sin(phi), rng.uniform(z0, top)])
            if k == 0 or (np.linalg.norm(out[:k] - p, axis=1) >= radii[:k] + r).all():
                break
        out[k] = p
    return out


def rock_counts(rock_diameter_bl: float, extent_bl: float, layers: float) -> tuple[int, int]:
    """(bed, poured) rock counts of a pile: the bed's about that of a hexagonal grid of spacing
    ``BED_SPACING`` diameters over the disc of radius extent + one diameter (the lattice may differ
    by a few rocks), the poured ones enough to cover the disc ``layers`` times. Dimensionless."""
    bed = math.pi * (extent_bl + rock_diameter_bl) ** 2 / (math.sqrt(3) / 2 * (BED_SPACING * rock_diameter_bl) ** 2)
    return int(round(bed)), int(round(layers * (extent_bl / (rock_diameter_bl / 2)) ** 2))


def _pile_design(env, rng, D, extent):
    """Bed rocks (fixed, half buried on a jittered hexagonal grid of spacing BED_SPACING D) and poured rocks
    (enough to cover the disc ``layers`` times): vertices, poses, bed flags."""
    bed_xy = hex_lattice(BED_SPACING * D, extent + D)
    bed_xy = bed_xy + rng.uniform(-0.2, 0.2, bed_xy.shape) * BED_SPACING * D
    n_pour = rock_counts(D, extent, env.layers)[1]
    sizes = D * (1 + env.size_spread * rng.uniform(-1, 1, len(bed_xy) + n_pour))
    verts = [_rock_vertices(rng, s, env) for s in sizes]
    quat = np.zeros((len(verts), 4))
    for k in range(len(bed_xy)):  # the bed lies on its broad face, at a random yaw
        yaw = rng.uniform(0, 2 * math.pi)
        quat[k] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    for k in range(len(bed_xy), len(verts)):
        quat[k] = _random_quat(rng)
    radii = np.array([np.linalg.norm(v, axis=1).max() for v in verts[len(bed_xy):]])
    bed_top = max(v[:, 2].max() for v in verts[:len(bed_xy)])
    pos = np.zeros((len(verts), 3))
    pos[:len(bed_xy), :2] = bed_xy
    if n_pour:  # none poured (layers 0, or rocks wider than the disc): the bed is the pile
        pos[len(bed_xy):] = _drop_positions(rng, radii, extent, bed_top + radii.max())
    bed = np.arange(len(verts)) < len(bed_xy)
    return verts, pos, quat, bed


def pour_pile(env: "RockPile", body_length_m: float, seed: int) -> SettledPile:
    """Pour the pile of ``env`` (deterministic: the same arguments give the same pile, bit for
    bit, on one machine and MuJoCo build; cached per process).

    Parameters
    ----------
    env : RockPile
        The pile's parameters (``free_rocks``, ``pile_seed`` and ``settle_s`` do not change it).
    body_length_m : float
        The robot's body length (m): the unit of ``rock_diameter_bl`` and ``extent_bl``.
    seed : int
        Seeds the rocks' sizes, shapes and drop positions.

    Returns
    -------
    SettledPile
    """
    key = _pile_key(env, body_length_m, seed)
    pile = _PREPARED.get(key)
    return pile if pile is not None else _pour_cached(*key)


def _pile_key(env, body_length_m, seed):
    shape = replace(env, free_rocks=False, pile_seed=None, settle_s=0.0)  # what the pile depends on
    return shape, float(body_length_m), int(seed)


#: Piles poured ahead by :func:`prepare_piles`, by :func:`_pile_key` (at most :data:`PREPARED_MAX`,
#: the newest; the default pile, 202 rocks, pickles to 116 kB).
_PREPARED: dict = {}
PREPARED_MAX = 256


def _pour_job(key):
    return _pour_cached(*key)


def prepare_piles(requests, *, workers: int) -> int:
    """Pour the piles of ``requests`` (``(env, body_length_m, seed)`` triples) in parallel, here,
    so that the trial processes forked afterwards inherit them instead of each pouring the seeds it
    meets (a pile takes about 0.85 s to pour; a rock-pile study runs every seed with five gaits, and
    the pool hands a seed's trials to whichever worker is free: a study of 6 seeds on 2 workers
    poured 11 piles before, 6 now). The piles are the same, bit for bit: the pour is deterministic.
    Returns how many piles were poured.

    Parameters
    ----------
    requests : iterable of (RockPile, float, int)
        The pile, the robot's body length (m) and the seed of each trial.
    workers : int
        Processes for the pours.
    """
    from .._jobs import run_jobs
    keys = list(dict.fromkeys(_pile_key(*r) for r in requests))
    keys = [k for k in keys if k not in _PREPARED]
    for k, pile in zip(keys, run_jobs(_pour_job, keys, workers=workers)):
        _PREPARED[k] = pile
    while len(_PREPARED) > PREPARED_MAX:  # a long-lived process (the explore server) keeps the newest
        del _PREPARED[next(iter(_PREPARED))]
    return len(keys)


def pour_model(env: "RockPile", verts, pos, quat, bed):
    """The pour's MuJoCo model: ground, bed rocks fixed, the others free bodies.

    Parameters
    ----------
    env : RockPile
        Supplies ``rock_friction`` (every contact of the pour) and ``rock_density_kg_m3``.
    verts, pos, quat, bed
        As in :class:`SettledPile`: hull points, poses and the bed flags of the rocks.

    Returns
    -------
    (MjModel, MjData, (P,) int array)
        The model, its data at the given poses and the body ids of the poured rocks.
    """
    mujoco = mujoco_module()
    spec = mujoco.MjSpec()
    spec.option.timestep = POUR_DT_S
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL  # the pour only needs a resting pile
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                            friction=[env.rock_friction, 0.0, 0.0])
    for k, v in enumerate(verts):
        spec.add_mesh(name=f"m{k}").uservert = np.asarray(v).ravel().tolist()
        kw = dict(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"m{k}", friction=[env.rock_friction, 0.0, 0.0])
        if bed[k]:
            spec.worldbody.add_geom(pos=pos[k].tolist(), quat=quat[k].tolist(), **kw)
        else:
            body = spec.worldbody.add_body(name=f"r{k}", pos=pos[k].tolist(), quat=quat[k].tolist())
            body.add_freejoint()
            body.add_geom(density=env.rock_density_kg_m3, **kw)
    m = spec.compile()
    return m, mujoco.MjData(m), np.array([m.body(f"r{k}").id for k in np.flatnonzero(~np.asarray(bed))], dtype=int)


@lru_cache(maxsize=64)  # a study reuses each seed's pile for every gait
def _pour_cached(env, body_length_m, seed):
    from .stability import captured_mujoco_warnings
    mujoco = mujoco_module()
    rng = np.random.default_rng(seed)
    D = env.rock_diameter_bl * body_length_m
    verts, pos, quat, bed = _pile_design(env, rng, D, env.extent_bl * body_length_m)
    m, d, ids = pour_model(env, verts, pos, quat, bed)
    chunk = int(round(0.1 / POUR_DT_S))
    t, speed, spin, failure = 0.0, 0.0, 0.0, ""
    with captured_mujoco_warnings() as texts:
        while len(ids):  # nothing poured: nothing to settle
            mujoco.mj_step(m, d, chunk)
            t += chunk * POUR_DT_S
            failure = _pour_failure(d, t, texts)
            if failure:
                break
            v = d.qvel.reshape(-1, 6)
            speed, spin = float(np.abs(v[:, :3]).max()), float(np.abs(v[:, 3:]).max())
            if t > 1.0 and speed < REST_SPEED and spin < REST_SPIN:
                break
            if t >= POUR_MAX_S:
                failure = (f"a rock still moved after {t:.1f} s of pouring ({speed:.3g} m/s, {spin:.3g} rad/s; "
                           f"at rest is under {REST_SPEED:g} m/s and {REST_SPIN:g} rad/s)")
                break
    pos, quat = pos.copy(), quat.copy()
    if failure:
        failure = f"the rock pile of seed {seed} cannot be trusted: {failure}"
    else:
        pos[~bed], quat[~bed] = d.xpos[ids], d.xquat[ids]
    return SettledPile(verts=tuple(verts), pos=pos, quat=quat, bed=bed, pour_s=t, max_speed=speed,
                       max_spin=spin, failure=failure)


def _pour_failure(d, t: float, texts) -> str:
    """Why the pour's state cannot be trusted (a MuJoCo warning, NaN or inf), or ""."""
    from .stability import mujoco_warnings
    if d.warning.number.any():
        return (f"MuJoCo warning {', '.join(mujoco_warnings(d))} by t = {t:.1f} s of pouring"
                + (f" ({texts[0]})" if texts else ""))
    if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
        return f"non-finite state (NaN or inf) by t = {t:.1f} s of pouring"
    return ""


@register_environment("rockpile")
@dataclass(frozen=True)
class RockPile(Environment):
    """A pile of rocks ~0.3 BL across, poured under gravity onto a bed of rock; the robot on top.

    See the module docstring for the construction and every assumption.

    Parameters
    ----------
    rock_diameter_bl : float
        Mean rock diameter in body lengths (the paper: about 0.3), in (0, 5].
    size_spread : float
        Diameters are uniform in mean * (1 +- size_spread), in [0, 0.9].
    elongation : float
        Smallest ratio b / a of a rock's two longest axes, in (0, 1].
    flatness : float
        Mean ratio c / b of a rock's shortest to middle axis, in (0, 1].
    layers : float
        Poured rock, in layers of mean-diameter discs covering the pile's disc, in [0, 5].
    extent_bl : float
        Radius of the disc the rocks are poured over (body lengths), in (0.5, 20].
    rock_friction : float
        Rock-on-rock Coulomb coefficient while pouring, in [0, 2].
    rock_density_kg_m3 : float
        Rock density (pouring; free rocks), in (0, 20000].
    free_rocks : bool
        Keep the poured rocks free bodies during the trial (default: fixed where they settled).
    pile_seed : int or None
        Pour one pile from this seed for every trial (only the robot's start varies); None: each
        trial pours its own pile from its seed. In [0, 2**63).
    settle_s : float
        Rest of the robot on the pile before the gait starts (s), in [0, 60].
    start : tuple of float or None
        ``(x, y, heading)`` of the robot's start (m, m, rad; the pile's centre is the origin), dropped
        from just above the highest rock within 0.6 BL of it (the planner's start, ``omegaturn plan
        --env rockpile``); None: a random heading and a point within a quarter rock diameter of the
        centre, drawn from the trial's seed.
    """

    rock_diameter_bl: float = 0.3
    size_spread: float = 0.3
    elongation: float = 0.6
    flatness: float = 0.6
    layers: float = 1.5
    extent_bl: float = 1.1
    rock_friction: float = 0.7
    rock_density_kg_m3: float = 2650.0
    free_rocks: bool = False
    pile_seed: int | None = None
    settle_s: float = 1.5
    start: tuple | None = None

    DOC = "rocks (~0.3 BL) poured onto a bed of rock under gravity; robot dropped on top"

    def __post_init__(self):
        def real(name, lo, hi, **kw):
            object.__setattr__(self, name, check_real(name, getattr(self, name), lo, hi, **kw))
        real("rock_diameter_bl", 0.0, 5.0, lo_open=True)
        real("size_spread", 0.0, 0.9)
        real("elongation", 0.0, 1.0, lo_open=True)
        real("flatness", 0.0, 1.0, lo_open=True)
        real("layers", 0.0, 5.0)
        real("extent_bl", 0.5, 20.0, lo_open=True)
        real("rock_friction", 0.0, 2.0)
        real("rock_density_kg_m3", 0.0, 20000.0, lo_open=True)
        real("settle_s", 0.0, 60.0)
        n_bed, n_pour = rock_counts(self.rock_diameter_bl, self.extent_bl, self.layers)
        if n_bed + n_pour > MAX_ROCKS:
            raise InputError(f"rock pile: rock_diameter_bl {self.rock_diameter_bl:g} over extent_bl {self.extent_bl:g} "
                             f"with layers {self.layers:g} makes about {n_bed + n_pour} rocks, more than {MAX_ROCKS} "
                             f"(the default pile: 202); larger rocks, a smaller extent_bl or fewer layers")
        if not isinstance(self.free_rocks, bool):
            raise InputError(f"free_rocks: expected true or false, got {show(self.free_rocks)}")
        if self.pile_seed is not None:
            object.__setattr__(self, "pile_seed", check_int("pile_seed", self.pile_seed, 0, 2 ** 63 - 1))
        if self.start is not None:
            if not isinstance(self.start, (tuple, list)) or len(self.start) != 3:
                raise InputError(f"start: expected (x, y, heading) in m, m, rad, got {show(self.start)}")
            object.__setattr__(self, "start", tuple(check_real(f"start[{i}]", v, -1e3, 1e3)
                                                    for i, v in enumerate(self.start)))

    def pile_request(self, body_length_m: float, seed: int) -> tuple:
        """What :func:`pour_pile` is asked for in the trial of seed ``seed`` (:meth:`build` draws
        the pile's seed first from the trial's generator): ``(env, body_length_m, pile_seed)``,
        for :func:`prepare_piles`.

        Parameters
        ----------
        body_length_m : float
            The robot's body length (m).
        seed : int
            The trial's seed.
        """
        pile_seed = int(np.random.default_rng(seed).integers(2 ** 63)) if self.pile_seed is None else self.pile_seed
        return self, float(body_length_m), pile_seed

    def build(self, spec, robot, theta0, rng, model):
        pile_seed = int(rng.integers(2 ** 63)) if self.pile_seed is None else self.pile_seed
        pile = pour_pile(self, robot.body_length_m, pile_seed)
        _add_ground(spec, model)
        obstacles = _add_rocks(spec, pile, self, model)
        bl = robot.body_length_m
        D = self.rock_diameter_bl * bl
        if self.start is None:
            h = float(rng.uniform(0, 2 * math.pi))
            xy = rng.uniform(-0.25, 0.25, 2) * D
        else:
            xy, h = np.array(self.start[:2]), float(self.start[2])
        z = _highest_under(pile, xy, 0.6 * bl) + model.module_height_m / 2 + 0.01
        return Layout(obstacles=tuple(obstacles), start_xy=(float(xy[0]), float(xy[1])), start_heading=h,
                      start_z=z, settle_s=self.settle_s, failure=pile.failure)


def _add_rocks(spec, pile: SettledPile, env: RockPile, model) -> list[Obstacle]:
    mujoco = mujoco_module()
    c = model.contact
    friction = c.obstacle_friction
    if env.free_rocks:
        # Rock on rock at ``rock_friction``; the robot's modules (added before the pile) take
        # precedence in their own contacts, with the robot-rock coefficient on rocks and ground.
        friction = env.rock_friction
        for g in spec.worldbody.find_all(mujoco.mjtObj.mjOBJ_GEOM):
            if g.name.startswith("module_"):
                g.priority, g.friction = 2, [c.obstacle_friction, 0.0, 0.0]
    out = []
    for k, v in enumerate(pile.verts):
        name = f"rock_{k:03d}"
        spec.add_mesh(name=f"{name}_mesh").uservert = np.asarray(v).ravel().tolist()
        kw = dict(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_mesh",
                  friction=[friction, 0.0, 0.0], condim=3, priority=1,
                  solref=[c.solref_timeconst_s, 1.0], rgba=[0.5, 0.48, 0.45, 1.0])
        if env.free_rocks and not pile.bed[k]:
            body = spec.worldbody.add_body(name=f"{name}_body", pos=pile.pos[k].tolist(),
                                           quat=pile.quat[k].tolist())
            body.add_freejoint()
            body.add_geom(density=env.rock_density_kg_m3, **kw)
        else:
            spec.worldbody.add_geom(pos=pile.pos[k].tolist(), quat=pile.quat[k].tolist(), **kw)
        w = pile.world_vertices(k)
        c_xy = pile.pos[k, :2]
        out.append(Obstacle("rock", name, float(c_xy[0]), float(c_xy[1]),
                            float(np.hypot(*(w[:, :2] - c_xy).T).max()), float(w[:, 2].max())))
    return out


def _highest_under(pile: SettledPile, xy, reach) -> float:
    """Highest rock point within ``reach`` (m) of ``xy`` (the robot is dropped from just above it)."""
    top = 0.0
    for k in range(len(pile.verts)):
        w = pile.world_vertices(k)
        near = np.hypot(w[:, 0] - xy[0], w[:, 1] - xy[1]) < reach
        if near.any():
            top = max(top, float(w[near, 2].max()))
    return top
