"""Why does the omega turn's spread on our rock pile differ from the paper's? (issue 15, by hand)

Runs seeded trials of the compliant omega turn (the study's gait, ``omegaturn.studies.compliance``)
on variants of the rock pile and prints one line per variant: mean +- sample std of the turning
angle per cycle over the trials, stuck / wrong-way / unstable counts, the spread of single cycles,
how often a link hangs tilted by more than 30 deg, (free rocks) how far the rocks moved, the mean
number of robot-rock contacts per control tick and the mean absolute pitch-joint angle; then
(what makes the mean low) the share of ticks with a yaw servo at its torque limit, the wedged ticks
(``sim.measure.wedged_ticks``), the yaw tracking error, the rocks' summed normal force over the
robot's weight, where the body axis is relative to the pile's surface (ray casts: touching,
lifted, over bare ground, the slope of the plane fitted under it) and the COM's travel per cycle.
``--correlate`` adds, per row, the rank correlation over trials (and over cycles) of the turning
with each of these. Parallel and cached through the package's job runner.

    PYTHONPATH=src .venv/bin/python benchmarks/rockpile_investigation.py --trials 12 [VARIANT ...]

With no VARIANT every one runs (``--list`` names them). ``grid-*`` variants rebuild the rock pile
as it was before issue 15 (fixed flattened hulls on a jittered hexagonal grid, partly buried in
the ground; :class:`GridRockPile`, a copy of the old builder) so its numbers can be reproduced.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from omegaturn._jobs import Cache, run_jobs  # noqa: E402
from omegaturn.sim import FlatGround, RockPile, trial_seeds  # noqa: E402
from omegaturn.sim.environments import Environment, Layout, Obstacle, _add_ground, hex_lattice  # noqa: E402
from omegaturn.sim.model import ContactParams, ModelParams, ServoParams, mujoco_module  # noqa: E402
from omegaturn.sim.rockpile import pour_model, pour_pile  # noqa: E402


@dataclass(frozen=True)
class GridRockPile(Environment):
    """The rock pile before issue 15 (commit 21af326): fixed convex hulls, horizontal semi-axes
    0.7-1 of the radius and ``flatness`` times that vertically, on a jittered hexagonal grid of
    ``packing`` x the mean diameter, centres buried 0-``burial`` x the vertical semi-axis."""

    rock_diameter_bl: float = 0.3
    size_spread: float = 0.3
    packing: float = 0.9
    flatness: float = 0.6
    burial: float = 0.5
    extent_bl: float = 1.2
    settle_s: float = 1.5
    pile_seed: int | None = None

    NAME = "rockpile-grid"

    def build(self, spec, robot, theta0, rng, model):
        mujoco = mujoco_module()
        _add_ground(spec, model)
        bl = robot.body_length_m
        D = self.rock_diameter_bl * bl
        prng = rng if self.pile_seed is None else np.random.default_rng(self.pile_seed)
        centres = hex_lattice(self.packing * D, self.extent_bl * bl)
        centres = centres + prng.uniform(-0.25, 0.25, centres.shape) * self.packing * D
        c = model.contact
        obstacles = []
        for k, (px, py) in enumerate(centres):
            rad = 0.5 * D * (1 + self.size_spread * prng.uniform(-1, 1))
            axes = rad * prng.uniform(0.7, 1.0, 3) * np.array([1.0, 1.0, self.flatness])
            dirs = prng.normal(size=(24, 3))
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            verts = dirs * axes * prng.uniform(0.85, 1.0, (24, 1))
            zc = -self.burial * axes[2] * prng.uniform(0, 1)
            name = f"rock_{k:03d}"
            spec.add_mesh(name=f"{name}_mesh").uservert = verts.ravel().tolist()
            spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_mesh",
                                    pos=[float(px), float(py), float(zc)],
                                    friction=[c.obstacle_friction, 0.0, 0.0], condim=3, priority=1,
                                    solref=[c.solref_timeconst_s, 1.0])
            obstacles.append(Obstacle("rock", name, float(px), float(py),
                                      float(np.hypot(verts[:, 0], verts[:, 1]).max()), float(zc + verts[:, 2].max())))
        h = float(rng.uniform(0, 2 * math.pi))
        xy = rng.uniform(-0.25, 0.25, 2) * D
        tops = [o.z_top_m for o in obstacles if math.hypot(o.x - xy[0], o.y - xy[1]) < 0.6 * bl + o.radius_m]
        z = max(tops, default=0.0) + model.module_height_m / 2 + 0.01
        return Layout(obstacles=tuple(obstacles), start_xy=(float(xy[0]), float(xy[1])), start_heading=h,
                      start_z=z, settle_s=self.settle_s)


@dataclass(frozen=True)
class JitteredStart(Environment):
    """``base`` (with a fixed pile) and one start pose, perturbed per trial by up to
    +-``jitter_m`` along x and y and +-``jitter_rad`` in heading: does a tiny change of the start
    change the outcome?"""

    base: Environment = RockPile(pile_seed=1)
    jitter_m: float = 0.01
    jitter_rad: float = math.radians(2.0)

    NAME = "jittered-start"

    def build(self, spec, robot, theta0, rng, model):
        lay = self.base.build(spec, robot, theta0, np.random.default_rng(12345), model)
        xy = np.array(lay.start_xy) + rng.uniform(-1, 1, 2) * self.jitter_m
        return replace(lay, start_xy=(float(xy[0]), float(xy[1])),
                       start_heading=lay.start_heading + float(rng.uniform(-1, 1)) * self.jitter_rad,
                       start_z=lay.start_z + 0.01)


@dataclass(frozen=True)
class SoftPitch(Environment):
    """``base`` with the robot's pitch servos changed after the robot is built (yaw servos keep
    the model's servo): position gain ``kp_nm_per_rad`` (0: passive), velocity gain
    ``kv_nm_s_per_rad`` and torque limit ``torque_limit_nm`` (None: the model's), plus viscous
    ``damping_nm_s_per_rad`` in each pitch joint. Does a pitch axis that yields under the body's
    weight let the body drape over the rocks?"""

    base: Environment = RockPile()
    kp_nm_per_rad: float = 15.0
    kv_nm_s_per_rad: float | None = None
    torque_limit_nm: float | None = None
    damping_nm_s_per_rad: float = 0.0

    NAME = "soft-pitch"

    def build(self, spec, robot, theta0, rng, model):
        s = model.servo
        kv = s.kv_nm_s_per_rad if self.kv_nm_s_per_rad is None else self.kv_nm_s_per_rad
        lim = s.torque_limit_nm if self.torque_limit_nm is None else self.torque_limit_nm
        for a in spec.actuators:
            if a.name.startswith("servo_pitch_"):
                a.gainprm[0] = self.kp_nm_per_rad  # MuJoCo's position actuator: gain kp, bias -kp q - kv dq
                a.biasprm[1], a.biasprm[2] = -self.kp_nm_per_rad, -kv
                a.forcerange = [-lim, lim]
                spec.joint(a.name[len("servo_"):]).damping[0] = self.damping_nm_s_per_rad
        return self.base.build(spec, robot, theta0, rng, model)


@dataclass(frozen=True)
class ContactTweak(Environment):
    """``base`` with the robot-rock contact changed: ``rock_margin_m`` > 0 makes rocks collide within
    that distance (MuJoCo's geom margin; the robot then rests on the rocks' Minkowski sum with a ball
    of that radius, which rounds every rock edge and corner, the same configuration space as rounding
    the modules by it; robot-ground contacts unchanged), ``rock_timeconst_s`` softens the robot-rock
    contact (the rocks' ``solref``, which wins by geom priority), ``multiccd=False`` turns off MuJoCo's
    multi-point convex collision (on by default in MuJoCo 4: a box face on a rock face gets several
    contact points; off: one), ``capsules`` makes each 7 x 5 x 5 cm module a capsule of radius 2.5 cm and the same
    length (rounded, same width and height and mass)."""

    base: Environment = RockPile()
    rock_margin_m: float = 0.0
    rock_timeconst_s: float | None = None
    multiccd: bool = True
    capsules: bool = False

    NAME = "contact-tweak"

    def build(self, spec, robot, theta0, rng, model):
        mujoco = mujoco_module()
        if not self.multiccd:
            spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)
        if self.capsules:
            for g in spec.worldbody.find_all(mujoco.mjtObj.mjOBJ_GEOM):
                if g.name.startswith("module_"):
                    half, r = float(g.size[0]), float(min(g.size[1], g.size[2]))
                    g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
                    g.size = [r, max(half - r, 1e-4), 0.0]
                    g.quat = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]  # axis along x
        lay = self.base.build(spec, robot, theta0, rng, model)
        for g in spec.worldbody.find_all(mujoco.mjtObj.mjOBJ_GEOM):
            if g.name.startswith("rock_"):
                g.margin = self.rock_margin_m
                if self.rock_timeconst_s is not None:
                    g.solref = [self.rock_timeconst_s, 1.0]
        return lay


@dataclass(frozen=True)
class PostBed(Environment):
    """No rocks: the robot lies on a hexagonal bed of fixed vertical posts (capsules of radius
    ``radius_m``, tops ``height_m`` above the ground, +-``jitter_m`` uniform) ``spacing_bl`` apart,
    over a disc of radius ``extent_bl``. The body rests on a few smooth, level, round tops, as on
    the pile's peaks, but with no rock faces, edges or valleys: does point support alone cost
    turning?"""

    spacing_bl: float = 0.3
    radius_m: float = 0.03
    height_m: float = 0.2
    jitter_m: float = 0.0
    extent_bl: float = 1.1
    settle_s: float = 1.5

    NAME = "post-bed"

    def build(self, spec, robot, theta0, rng, model):
        mujoco = mujoco_module()
        _add_ground(spec, model)
        bl = robot.body_length_m
        c = model.contact
        obstacles = []
        for k, (x, y) in enumerate(hex_lattice(self.spacing_bl * bl, self.extent_bl * bl)):
            top = self.height_m + float(rng.uniform(-1, 1)) * self.jitter_m
            half = 0.5 * (top - self.radius_m)
            name = f"post_{k:03d}"
            spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[self.radius_m, half, 0.0],
                                    pos=[float(x), float(y), half], friction=[c.obstacle_friction, 0.0, 0.0],
                                    condim=3, priority=1, solref=[c.solref_timeconst_s, 1.0])
            obstacles.append(Obstacle("rock", name, float(x), float(y), self.radius_m, top))
        h = float(rng.uniform(0, 2 * math.pi))
        xy = rng.uniform(-0.25, 0.25, 2) * self.spacing_bl * bl
        z = max(o.z_top_m for o in obstacles) + model.module_height_m / 2 + 0.01
        return Layout(obstacles=tuple(obstacles), start_xy=(float(xy[0]), float(xy[1])), start_heading=h,
                      start_z=z, settle_s=self.settle_s)


@dataclass(frozen=True)
class Incline(Environment):
    """Hard ground tilted by ``angle_deg`` about the x axis (no obstacles), the robot dropped on it at a
    random heading: how much does a slope of the size of the pile's local slopes (its surface fitted
    under the body, see ``surface_slope_deg``) cost the omega turn?"""

    angle_deg: float = 10.0
    settle_s: float = 1.5

    NAME = "incline"

    def build(self, spec, robot, theta0, rng, model):
        mujoco = mujoco_module()
        c = model.contact
        a = math.radians(self.angle_deg)
        spec.worldbody.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                                quat=[math.cos(a / 2), math.sin(a / 2), 0.0, 0.0],
                                friction=[c.ground_friction, 0.0, 0.0], condim=3, priority=1,
                                solref=[c.solref_timeconst_s, 1.0])
        z = 0.5 * robot.body_length_m * math.tan(a) + model.module_height_m / 2 + 0.01
        return Layout(obstacles=(), start_xy=(0.0, 0.0), start_heading=float(rng.uniform(0, 2 * math.pi)),
                      start_z=z, settle_s=self.settle_s)


def _pile_heights(pile, xy):
    """Height (m) of the pile's surface (fixed rocks and the ground) under each point of ``xy``
    (P, 2), by vertical ray casts in a model of the rocks alone."""
    mujoco = mujoco_module()
    m, d, _ = pour_model(RockPile(), pile.verts, pile.pos, pile.quat, np.ones(len(pile.verts), bool))
    mujoco.mj_forward(m, d)
    top = float(pile.pos[:, 2].max()) + 1.0
    gid = np.zeros(1, np.int32)
    down = np.array([0.0, 0.0, -1.0])
    out = np.empty(len(xy))
    for k, (x, y) in enumerate(np.asarray(xy, float)):
        dist = mujoco.mj_ray(m, d, np.array([x, y, top]), down, None, 1, -1, gid)
        out[k] = top - dist if dist >= 0 else 0.0
    return out


@dataclass(frozen=True)
class FlatStart(Environment):
    """``base`` (a RockPile) with the start moved to where the pile is flattest: of the candidate
    centres on a 5 cm grid within ``search_bl`` of the pile's centre, the one whose surface heights
    (a 4 cm grid over a disc of radius ``disc_bl``) have the smallest standard deviation; random
    heading. Does a start on peaks cost turning?"""

    base: Environment = RockPile()
    search_bl: float = 0.3
    disc_bl: float = 0.3

    NAME = "flat-start"

    def build(self, spec, robot, theta0, rng, model):
        bl = robot.body_length_m
        probe = copy.deepcopy(rng)
        seed = int(probe.integers(2 ** 63)) if self.base.pile_seed is None else self.base.pile_seed
        heading = float(probe.uniform(0, 2 * math.pi))
        pile = pour_pile(self.base, bl, seed)
        g = np.arange(-self.search_bl * bl, self.search_bl * bl + 1e-9, 0.05)
        cands = np.array([(x, y) for x in g for y in g if math.hypot(x, y) <= self.search_bl * bl])
        h = np.arange(-self.disc_bl * bl, self.disc_bl * bl + 1e-9, 0.04)
        disc = np.array([(x, y) for x in h for y in h if math.hypot(x, y) <= self.disc_bl * bl])
        z = _pile_heights(pile, (cands[:, None, :] + disc[None]).reshape(-1, 2)).reshape(len(cands), len(disc))
        roughness = z.std(axis=1)
        x, y = cands[int(np.argmin(roughness))]
        start = replace(self.base, start=(float(x), float(y), heading))
        return start.build(spec, robot, theta0, rng, model)


@dataclass(frozen=True)
class FilledPile(Environment):
    """``base`` (a RockPile) with its voids filled up to a level: a horizontal plane (the ground's
    friction and contact) at the ``quantile`` of the pile's surface heights within ``disc_bl`` of
    the centre (ray casts on a 4 cm grid), as soil or fines between the rocks of an outdoor pile
    would. Rock tops above the level stay; the gaps between them are floored. Not counted as rock
    (its normal force is not in the rock columns)."""

    base: Environment = RockPile()
    quantile: float = 0.5
    disc_bl: float = 0.6

    NAME = "filled-pile"

    def build(self, spec, robot, theta0, rng, model):
        mujoco = mujoco_module()
        bl = robot.body_length_m
        seed = int(copy.deepcopy(rng).integers(2 ** 63)) if self.base.pile_seed is None else self.base.pile_seed
        pile = pour_pile(self.base, bl, seed)
        h = np.arange(-self.disc_bl * bl, self.disc_bl * bl + 1e-9, 0.04)
        disc = np.array([(x, y) for x in h for y in h if math.hypot(x, y) <= self.disc_bl * bl])
        level = float(np.quantile(_pile_heights(pile, disc), self.quantile))
        lay = self.base.build(spec, robot, theta0, rng, model)
        c = model.contact
        spec.worldbody.add_geom(name="fill", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                                pos=[0.0, 0.0, level], friction=[c.ground_friction, 0.0, 0.0], condim=3,
                                priority=1, solref=[c.solref_timeconst_s, 1.0])
        return lay


def _trial_pile(env, seed, bl):
    """The SettledPile a trial of ``env`` with ``seed`` stands on (None: not a poured pile)."""
    if isinstance(env, JitteredStart):
        return _trial_pile(env.base, 12345, bl)
    if isinstance(env, (SoftPitch, ContactTweak, FlatStart, FilledPile)):
        return _trial_pile(env.base, seed, bl)
    if not isinstance(env, RockPile):
        return None
    ps = int(np.random.default_rng(seed).integers(2 ** 63)) if env.pile_seed is None else env.pile_seed
    return pour_pile(env, bl, ps)


def _surface_metrics(res, pile, height_m):
    """Where the body is relative to the pile's surface, on every 10th control tick: the fraction
    of backbone points (head, joints, tail, link midpoints) whose clearance (height of the axis
    minus half a module minus the surface under it) is under 1 cm ("touching"), over 3 cm
    ("lifted": more than half a module above the rock below) and over bare ground."""
    bb = res.backbone[::10]
    pts = np.concatenate([bb, 0.5 * (bb[:, 1:] + bb[:, :-1])], axis=1)
    surf = _pile_heights(pile, pts[..., :2].reshape(-1, 2)).reshape(pts.shape[:2])
    gap = pts[..., 2] - height_m / 2 - surf
    A = np.stack([pts[..., 0], pts[..., 1], np.ones(pts.shape[:2])], axis=-1)  # plane z = a x + b y + c
    coef = np.array([np.linalg.lstsq(A[k], surf[k], rcond=None)[0] for k in range(len(A))])
    return {"touch_fraction": float((gap < 0.01).mean()), "lifted_fraction": float((gap > 0.03).mean()),
            "over_ground_fraction": float((surf < 0.005).mean()),
            "surface_slope_deg": float(np.degrees(np.arctan(np.hypot(coef[:, 0], coef[:, 1]))).mean())}


def trial_job(job):
    """One trial's numbers (module level: the job runner pickles it by name)."""
    from omegaturn.control import AdmittanceSettings
    from omegaturn.sim import OPEN_LOOP, SimSettings, run_trial
    from omegaturn.studies.compliance import study_gaits
    env, gname, mode, seed, cycles, model = job
    g, r = study_gaits()[gname]
    ctl = AdmittanceSettings(compliant=True) if mode == "compliant" else OPEN_LOOP
    res = run_trial(g, r, env, control=ctl, seed=seed, sim=SimSettings(cycles=cycles), model=model)
    m = res.metrics()
    d = res.backbone[:, :-1] - res.backbone[:, 1:]
    tilt = np.degrees(np.arctan2(np.abs(d[..., 2]), np.hypot(d[..., 0], d[..., 1])))
    out = {k: m[k] for k in ("rotation_deg_per_cycle", "per_cycle_deg", "status", "rotation_markers_deg_per_cycle",
                             "obstacle_contact_fraction", "torque_saturation_fraction", "wedging_fraction",
                             "tracking_rms_deg", "displacement_bl_per_cycle")}
    out["low_fraction"] = float((res.backbone[..., 2] < 0.1).mean())  # axis points within 10 cm of the ground
    out["weight_on_rocks"] = float(np.mean(res.obstacle_force) / (float(np.sum(r.masses)) * 9.81))
    cyc = np.floor(res.t / res.settings.period_s).astype(int)  # cycle of each tick (ticks past the last: none)
    sat = (np.abs(res.torque) >= 0.99 * model.servo.torque_limit_nm).any(axis=1)
    out["cycle_force_ratio"] = [float(np.mean(res.obstacle_force[cyc == k]) / (float(np.sum(r.masses)) * 9.81))
                                for k in range(cycles)]
    out["cycle_saturated"] = [float(np.mean(sat[cyc == k])) for k in range(cycles)]
    pile = _trial_pile(env, seed, r.body_length_m)
    if pile is not None and res.status != "unstable":
        out.update(_surface_metrics(res, pile, model.module_height_m))
    out["tilted_fraction"] = float((tilt > 30).mean())
    out["rock_contacts"] = float(np.mean(res.obstacle_contacts))
    nq_robot = 7 + r.n_joints + (r.n_joints + 1)  # root, yaw joints, one pitch joint per link
    # qpos after the root: pitch_0, yaw_1, pitch_1, ..., yaw_N, pitch_N (body-tree order, 2 modules a link)
    out["pitch_abs_deg"] = float(np.degrees(np.abs(res.qpos[:, 7:nq_robot:2])).mean())
    rocks = res.qpos[:, nq_robot:].reshape(len(res.qpos), -1, 7)
    out["rock_moved_m"] = float(np.linalg.norm(rocks[-1, :, :3] - rocks[0, :, :3], axis=1).max()) \
        if rocks.shape[1] else 0.0
    return out


def _mean_variants(M):
    """The variants of the third round (what makes the mean low): contact geometry, the start, a bed
    of posts, filled voids, inclines, stronger servos; name -> as :func:`variants`."""
    mech = {"poured-margin1": ("poured pile, rock edges rounded by 1 cm (robot-rock margin)",
                               ContactTweak(rock_margin_m=0.01)),
            "poured-margin2.5": ("poured pile, rock edges rounded by 2.5 cm (robot-rock margin)",
                                 ContactTweak(rock_margin_m=0.025)),
            "poured-soft": ("poured pile, robot-rock contact 3x softer (solref 0.06 s)",
                            ContactTweak(rock_timeconst_s=0.06)),
            "poured-singleccd": ("poured pile, one contact point per convex pair (multiccd off)",
                                 ContactTweak(multiccd=False)),
            "poured-capsules": ("poured pile, capsule modules (radius 2.5 cm)", ContactTweak(capsules=True)),
            "flat-capsules": ("hard ground, capsule modules (radius 2.5 cm)",
                              ContactTweak(base=FlatGround(random_heading=True), capsules=True)),
            "posts-0.05": ("no rocks: level posts 0.05 BL apart, round tops (r 3 cm) 20 cm high",
                           PostBed(spacing_bl=0.05)),
            "posts-0.1": ("no rocks: level posts 0.1 BL apart, round tops", PostBed(spacing_bl=0.1)),
            "posts-0.15": ("no rocks: level posts 0.15 BL apart, round tops", PostBed(spacing_bl=0.15)),
            "posts-0.125": ("no rocks: level posts 0.125 BL apart, round tops", PostBed(spacing_bl=0.125)),
            "posts-0.15-r5": ("no rocks: level posts 0.15 BL apart, tops of radius 5 cm (gaps 9 cm)",
                              PostBed(spacing_bl=0.15, radius_m=0.05)),
            "incline-5": ("hard ground tilted 5 deg", Incline(angle_deg=5.0)),
            "incline-10": ("hard ground tilted 10 deg", Incline(angle_deg=10.0)),
            "incline-15": ("hard ground tilted 15 deg", Incline(angle_deg=15.0)),
            "posts-0.1-rough2": ("no rocks: posts 0.1 BL apart, tops 20 +- 2 cm", PostBed(spacing_bl=0.1, jitter_m=0.02)),
            "posts-0.1-rough5": ("no rocks: posts 0.1 BL apart, tops 20 +- 5 cm", PostBed(spacing_bl=0.1, jitter_m=0.05)),
            "posts-0.05-rough5": ("no rocks: posts 0.05 BL apart, tops 20 +- 5 cm",
                                  PostBed(spacing_bl=0.05, jitter_m=0.05)),
            "posts-0.15-rough": ("no rocks: posts 0.15 BL apart, tops 20 +- 5 cm",
                                 PostBed(spacing_bl=0.15, jitter_m=0.05)),
            "poured-filled50": ("poured pile, voids filled (soil) to the median surface height",
                                FilledPile(quantile=0.5)),
            "poured-filled25": ("poured pile, voids filled to the lower quartile of the surface",
                                FilledPile(quantile=0.25)),
            "poured-filled75": ("poured pile, voids filled to the upper quartile of the surface",
                                FilledPile(quantile=0.75)),
            "poured-settle5": ("poured pile, robot rests 5 s before the gait", RockPile(settle_s=5.0)),
            "poured-flatstart": ("poured pile, start where the surface is flattest", FlatStart()),
            }
    out = {k: (doc, env, "omega", "compliant", 3, M) for k, (doc, env) in mech.items()}
    for k, doc, env, servo in (
            ("poured-strong", "poured pile, every servo 3x stronger (4.5 N m, kp 15)", RockPile(),
             ServoParams(torque_limit_nm=4.5, servo_class="custom")),
            ("poured-strong15", "poured pile, every servo 10x stronger (15 N m, kp 15)", RockPile(),
             ServoParams(torque_limit_nm=15.0, servo_class="custom")),
            ("poured-stiff-strong", "poured pile, every servo kp 45, 4.5 N m", RockPile(),
             ServoParams(kp_nm_per_rad=45.0, torque_limit_nm=4.5, servo_class="custom")),
            ("posts-0.1-rough5-strong15", "no rocks: posts 0.1 BL apart, tops 20 +- 5 cm, every servo 15 N m",
             PostBed(spacing_bl=0.1, jitter_m=0.05), ServoParams(torque_limit_nm=15.0, servo_class="custom")),
            ("flat-strong15", "hard ground, every servo 15 N m", FlatGround(random_heading=True),
             ServoParams(torque_limit_nm=15.0, servo_class="custom"))):
        out[k] = (doc, env, "omega", "compliant", 3, ModelParams(servo=servo))
    return out


def variants():
    """name -> (what it tests, environment, gait, mode, cycles, model)."""
    M = ModelParams()
    v = {"flat": ("hard ground, random heading", FlatGround(random_heading=True)),
         "grid-default": ("previous pile (grid, flatness 0.6, burial 0.5)", GridRockPile()),
         "grid-round": ("previous pile, round rocks (flatness 1)", GridRockPile(flatness=1.0)),
         "grid-burial0": ("previous pile, no burial", GridRockPile(burial=0.0)),
         "grid-burial0.9": ("previous pile, burial 0.9", GridRockPile(burial=0.9)),
         "grid-dense": ("previous pile, packing 0.6 (denser)", GridRockPile(packing=0.6)),
         "grid-sparse": ("previous pile, packing 1.2 (sparser)", GridRockPile(packing=1.2)),
         "grid-onepile": ("previous pile, one pile (seed 1), random start", GridRockPile(pile_seed=1)),
         "grid-jitter": ("previous pile, one pile and start, start +-1 cm / +-2 deg",
                         JitteredStart(base=GridRockPile(pile_seed=1))),
         "poured": ("poured pile (new default)", RockPile()),
         "poured-free": ("poured pile, rocks free bodies", RockPile(free_rocks=True)),
         "poured-thin": ("poured pile, 0.5 layer on the bed", RockPile(layers=0.5)),
         "poured-thick": ("poured pile, 3 layers", RockPile(layers=3.0)),
         "poured-onesize": ("poured pile, one size (spread 0)", RockPile(size_spread=0.0)),
         "poured-graded": ("poured pile, spread 0.6", RockPile(size_spread=0.6)),
         "poured-flat": ("poured pile, flat rocks (flatness 0.35)", RockPile(flatness=0.35)),
         "poured-round": ("poured pile, round rocks (flatness 0.9, elongation 0.9)",
                          RockPile(flatness=0.9, elongation=0.9)),
         "poured-small": ("poured pile, rocks 0.15 BL", RockPile(rock_diameter_bl=0.15)),
         "poured-big": ("poured pile, rocks 0.6 BL", RockPile(rock_diameter_bl=0.6)),
         "poured-onepile": ("poured pile, one pile (seed 1), random start", RockPile(pile_seed=1)),
         "poured-jitter": ("poured pile, one pile and start, start +-1 cm / +-2 deg", JitteredStart()),
         }
    out = {k: (doc, env, "omega", "compliant", 3, M) for k, (doc, env) in v.items()}
    out["poured-6cycles"] = ("poured pile, 6 cycles per trial", RockPile(), "omega", "compliant", 6, M)
    out["poured-openloop"] = ("poured pile, open-loop omega turn", RockPile(), "omega", "open-loop", 3, M)
    out["poured-grip"] = ("poured pile, robot-rock friction 0.6", RockPile(), "omega", "compliant", 3,
                          ModelParams(contact=ContactParams(obstacle_friction=0.6)))
    out["poured-pitch-kp5"] = ("poured pile, pitch servos kp 5 N m/rad (1/3)", SoftPitch(kp_nm_per_rad=5.0),
                               "omega", "compliant", 3, M)
    out["poured-pitch-kp1.5"] = ("poured pile, pitch servos kp 1.5 N m/rad (1/10)",
                                 SoftPitch(kp_nm_per_rad=1.5), "omega", "compliant", 3, M)
    out["poured-pitch-passive"] = ("poured pile, pitch joints passive (kp 0, damping 0.25 N m s/rad)",
                                   SoftPitch(kp_nm_per_rad=0.0, damping_nm_s_per_rad=0.25), "omega",
                                   "compliant", 3, M)
    out["poured-pitch-stiff"] = ("poured pile, pitch servos 3x stiffer and stronger (kp 45, 4.5 N m)",
                                 SoftPitch(kp_nm_per_rad=45.0, torque_limit_nm=4.5), "omega", "compliant", 3, M)
    out["poured-pitch-xl430"] = ("poured pile, pitch servos XL430 (kp 5.5, ModelParams(pitch_servo=))", RockPile(),
                                 "omega", "compliant", 3, ModelParams(pitch_servo="xl430"))
    out["poured-ax12"] = ("poured pile, every servo AX-12A (kp 9.5)", RockPile(), "omega", "compliant", 3,
                          ModelParams(servo="ax12"))
    out["poured-xl430"] = ("poured pile, every servo XL430 (kp 5.5)", RockPile(), "omega", "compliant", 3,
                           ModelParams(servo="xl430"))
    out.update(_mean_variants(M))
    out["flat-pitch-passive"] = ("hard ground, pitch joints passive", SoftPitch(base=FlatGround(random_heading=True),
                                 kp_nm_per_rad=0.0, damping_nm_s_per_rad=0.25), "omega", "compliant", 3, M)
    return out


#: The extra columns (mechanisms of the mean, issue 15 third round): key, format, header.
EXTRA = (("torque_saturation_fraction", "{:.3f}", "yaw servos at torque limit"),
         ("wedging_fraction", "{:.3f}", "wedged ticks"),
         ("tracking_rms_deg", "{:.1f}", "tracking rms (deg)"),
         ("weight_on_rocks", "{:.2f}", "rock normal force / weight"),
         ("touch_fraction", "{:.2f}", "axis touching (< 1 cm)"),
         ("lifted_fraction", "{:.2f}", "axis lifted (> 3 cm)"),
         ("over_ground_fraction", "{:.2f}", "axis over bare ground"),
         ("low_fraction", "{:.2f}", "axis < 10 cm above ground"),
         ("surface_slope_deg", "{:.1f}", "surface slope under the body (deg)"),
         ("displacement_bl_per_cycle", "{:.3f}", "COM BL/cycle"))


def _mean(res, key, fmt):
    v = [r[key] for r in res if r.get(key) is not None]
    return fmt.format(np.mean(v)) if v else "-"


def _line(name, doc, res, wall):
    ok = [r for r in res if r["status"] != "unstable"]
    if not ok:
        return f"| {name} | {doc} | every trial unstable | | | 0/0/{len(res)} |" + " |" * (6 + len(EXTRA)) + f" {wall:.0f} |"
    rot = np.array([r["rotation_deg_per_cycle"] for r in ok])
    cyc = np.concatenate([r["per_cycle_deg"] for r in ok])
    mk = np.array([r["rotation_markers_deg_per_cycle"] for r in ok])
    st = [r["status"] for r in res]
    moved = max(r["rock_moved_m"] for r in res)
    extra = " | ".join(_mean(ok, k, f) for k, f, _ in EXTRA)
    return (f"| {name} | {doc} | {rot.mean():+.1f} +- {rot.std(ddof=1):.1f} | {cyc.std(ddof=1):.1f} | "
            f"{mk.std(ddof=1):.1f} | {st.count('stuck')}/{st.count('wrong_way')}/{st.count('unstable')} | "
            f"{np.mean([r['tilted_fraction'] for r in res]):.3f} | {moved * 1000:.1f} | "
            f"{np.mean([r['rock_contacts'] for r in res]):.1f} | {np.mean([r['pitch_abs_deg'] for r in res]):.1f} | "
            f"{extra} | {wall:.0f} |")


def _correlate(res):
    """Spearman rank correlation, over the usable trials, of the turning per cycle with each
    per-trial number; and each number's mean over stuck trials against the others."""
    from scipy.stats import spearmanr
    ok = [r for r in res if r["status"] != "unstable"]
    rot = np.array([r["rotation_deg_per_cycle"] for r in ok])
    stuck = np.array([r["status"] == "stuck" for r in ok])
    parts = []
    for key in ("rock_contacts", "tilted_fraction") + tuple(k for k, _, _ in EXTRA):
        v = np.array([np.nan if r.get(key) is None else r[key] for r in ok], float)
        if np.isnan(v).any() or np.ptp(v) == 0:
            continue
        rho = spearmanr(rot, v).statistic
        st = f"{v[stuck].mean():.3g}/{v[~stuck].mean():.3g}" if stuck.any() and (~stuck).any() else "-"
        parts.append(f"{key} rho {rho:+.2f} (stuck/other {st})")
    cy = np.concatenate([r["per_cycle_deg"] for r in ok])
    for key in ("cycle_force_ratio", "cycle_saturated"):
        if all(r.get(key) for r in ok):
            v = np.concatenate([r[key] for r in ok])
            if np.ptp(v) > 0:
                parts.append(f"per cycle ({len(cy)}): {key} rho {spearmanr(cy, v).statistic:+.2f}")
    return "  correlation with deg/cycle: " + "; ".join(parts)


def _per_trial(res):
    """The usable trials' turning angles and a bootstrap 90 % interval of their sample std."""
    x = np.array([r["rotation_deg_per_cycle"] for r in res if r["status"] != "unstable"])
    if len(x) < 3:
        return f"  trials: {np.round(x, 1).tolist()}"
    boot = np.random.default_rng(0).choice(x, (2000, len(x)))
    lo, hi = np.percentile(boot.std(axis=1, ddof=1), [5, 95])
    return f"  trials: {np.round(x, 1).tolist()}; std 90 % bootstrap interval [{lo:.1f}, {hi:.1f}]"


def three_trial_spread(path):
    """For each terrain row of a compliance study: the median sample std of its trials taken three
    at a time (every subset), and the fraction of subsets at or under the paper's 6.4 deg."""
    import itertools
    import json
    for t in json.loads(Path(path).read_text())["terrain"]:
        x = np.array(t["per_trial_deg"])
        if len(x) < 3:
            continue
        s3 = np.array([np.std(x[list(c)], ddof=1) for c in itertools.combinations(range(len(x)), 3)])
        print(f"{t['gait']:<10} {t['environment']:<12} {t['mode']:<10} {t['rotation_deg_per_cycle']:+7.1f} +- "
              f"{t['rotation_deg_per_cycle_std']:5.1f} (n={len(x)}); 3-trial std: median {np.median(s3):.1f}, "
              f"fraction <= 6.4 deg: {np.mean(s3 <= 6.4):.3f}")
    return 0


def main(argv=None):
    vs = variants()
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", help="variants (default: all)")
    p.add_argument("--trials", type=int, default=12)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--cache", default=None, help="job cache folder (default: none)")
    p.add_argument("--list", action="store_true")
    p.add_argument("--per-trial", action="store_true", help="after each row: the trials' deg/cycle and a "
                   "bootstrap 90 %% interval of their std (2000 resamples of the trials, seed 0)")
    p.add_argument("--correlate", action="store_true", help="after each row: the Spearman correlation over "
                   "trials of the turning with each per-trial number, and their means in stuck and other trials")
    p.add_argument("--study", metavar="JSON", help="instead: the 3-trial spread of each terrain row of a "
                   "compliance_study.json (the paper's sample size)")
    a = p.parse_args(argv)
    if a.study:
        return three_trial_spread(a.study)
    if a.list:
        for k, v in vs.items():
            print(f"{k}: {v[0]}")
        return 0
    seeds = trial_seeds(a.seed, a.trials)
    cache = Cache(a.cache) if a.cache else None
    print("| variant | what | deg/cycle (mean +- std over trials) | std of single cycles | std (markers) | "
          "stuck/wrong way/unstable | links tilted > 30 deg | rock moved (mm) | robot-rock contacts | "
          "abs pitch angle (deg) | " + " | ".join(h for _, _, h in EXTRA) + " | wall (s) |")
    print("|" + " --- |" * (11 + len(EXTRA)))
    for name in a.names or list(vs):
        doc, env, gait, mode, cycles, model = vs[name]
        t0 = time.perf_counter()
        res = run_jobs(trial_job, [(env, gait, mode, s, cycles, model) for s in seeds], workers=a.workers,
                       cache=cache, kind="rockpile-investigation")
        print(_line(name, doc, res, time.perf_counter() - t0), flush=True)
        if a.per_trial:
            print(_per_trial(res), flush=True)
        if a.correlate:
            print(_correlate(res), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
