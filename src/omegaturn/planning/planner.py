"""A lattice planner over motion primitives: forward cycles and turns by angle, with obstacle clearance.

Search: A* (Hart, Nilsson & Raphael 1968) on a state lattice in the sense of Pivtoraiko & Kelly
(2005, "Generating near minimal spanning control sets for constrained motion planning in discrete
state spaces"): poses are composed exactly from the primitives' quasi-static displacements and a
pose's lattice cell (position rounded to ``resolution_m``, heading to ``heading_bin``, by default
the smallest turn of the primitive set, at most 45 deg) is its closed-set key, as in hybrid A* (Dolgov et al. 2008). ``weight > 1`` gives
weighted A* (the first, inflated iteration of Likhachev, Gordon & Thrun's ARA*, 2003): a path at
most ``weight`` times the cheapest. The cost is time in gait cycles; the heuristic is the distance
to the goal over the largest displacement per cycle of any primitive (admissible).

Primitives compose exactly because every one of them starts and ends in the same shape (the
forward gait at phase 0; :mod:`.primitives`): a turn primitive is ``[turn by angle, forward x 1]``
run after a forward cycle, a forward primitive ``forward x c``. The quasi-static
motion of a segment depends only on its joint trajectory, so a primitive displaces the body by the
same SE(2) step wherever it is run, and the plan's predicted end pose equals the simulation of
the whole concatenated schedule (tested). Clearance: the body's links over each primitive keep at
least half their width plus ``margin_m`` from every peg, at every instant: each link is a line
segment at sub-steps of the simulated motion close enough that none of its points moves more than
the primitive's ``sweep_step_m`` between two, and half that step is required on top
(:func:`.primitives.swept_links`; 32 samples per cycle missed pegs that a link's end passed over).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from .._validate import InputError, check_real
from ..robot import Robot
from ..schedule import Schedule
from .primitives import Primitive, build_primitives, default_forward_gait

__all__ = ["Primitive", "build_primitives", "PlanResult", "PlanNotFoundError", "plan_path", "Scene",
           "default_forward_gait", "plan_schedule"]


class PlanNotFoundError(Exception):
    """No primitive sequence reaches the goal (the message says why)."""


@dataclass(frozen=True)
class Scene:
    """Circular obstacles (pegs): centres (P, 2) m and radii (P,) m.

    Parameters
    ----------
    centres : ndarray, shape (P, 2)
        Peg centres (m).
    radii : ndarray, shape (P,)
        Peg radii (m).
    """

    centres: np.ndarray
    radii: np.ndarray

    @classmethod
    def pegboard(cls, robot: Robot, spacing_bl: float, *, extent_bl: float = 6.0, peg_diameter_m: float = 0.025):
        """The hexagonal peg board of :class:`omegaturn.sim.PegBoard` (same lattice, same pegs).

        Parameters
        ----------
        robot : Robot
            The robot (its body length scales the board).
        spacing_bl : float
            Peg spacing, centre to centre (body lengths).
        extent_bl : float
            Radius of the board around the origin (body lengths).
        peg_diameter_m : float
            Peg diameter (m).
        """
        from ..sim.environments import hex_lattice
        spacing_bl = check_real("spacing_bl", spacing_bl, 0.0, 10.0, lo_open=True)
        s = spacing_bl * robot.body_length_m
        if check_real("peg_diameter_m", peg_diameter_m, 0.0, 10.0, lo_open=True) >= s:  # as sim.PegBoard
            raise InputError(f"peg_diameter_m: {peg_diameter_m:g} m pegs touch at spacing {s:g} m "
                             f"({spacing_bl:g} BL); must be below the spacing")
        c = hex_lattice(s, extent_bl * robot.body_length_m)
        return cls(np.asarray(c, dtype=float), np.full(len(c), peg_diameter_m / 2))

    @classmethod
    def flat(cls):
        return cls(np.zeros((0, 2)), np.zeros(0))

    def mirrored(self) -> "Scene":
        c = self.centres.copy()
        c[:, 1] *= -1
        return Scene(c, self.radii.copy())


def _seg_dist(p, a, b):
    """Distances (P, S) from points p (P, 2) to segments a-b (S, 2)."""
    ab = b - a
    ap = p[:, None, :] - a[None]
    t = np.clip(np.sum(ap * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0, 1)
    d = ap - t[..., None] * ab
    return np.sqrt(np.sum(d * d, -1))


def _world_links(pose, links):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    R = np.array([[c, -s], [s, c]])
    return links @ R.T + np.asarray(pose[:2])


def _compose(p, d):
    c, s = math.cos(p[2]), math.sin(p[2])
    return (p[0] + c * d[0] - s * d[1], p[1] + s * d[0] + c * d[1], p[2] + d[2])


def _clear(pose, prim, scene, tree, need):
    """True when every link of ``prim`` run from ``pose`` keeps ``need`` from every peg surface.
    The few pegs near the primitive are moved into its frame (not its thousand link segments)."""
    if len(scene.radii) == 0:
        return True
    near = tree.query_ball_point(pose[:2], prim.reach_m + float(scene.radii.max()) + need + prim.pad_max)
    if not near:
        return True
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rel = scene.centres[near] - np.array(pose[:2])
    local = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], -1)
    from ._clearance_kernel import links_clear
    return bool(links_clear(np.ascontiguousarray(local[:, 0]), np.ascontiguousarray(local[:, 1]),
                            scene.radii[near], prim.ends[0], prim.ends[1], prim.pads, float(need)))


@dataclass(frozen=True)
class PlanResult:
    """A plan: the primitives in order, the mean-frame poses after each (m, m, rad; the start
    first), its cost in cycles, the search's expansions and time.

    Parameters
    ----------
    primitives : tuple of Primitive
    poses : ndarray, shape (M+1, 3)
        Mean-frame pose (x, y, heading) at the start and after each primitive (m, m, rad).
    cycles : float
        Cost (cycles).
    expansions : int
        Lattice poses expanded.
    time_s : float
        Search time (s).
    goal : tuple
        (x, y, heading) of the goal (m, m, rad; heading None: any).
    min_clearance_m : float
        Smallest gap between a link's side and a peg's surface along the plan (m; inf without pegs),
        at least: the segments' distance less each link's half width and half the sweep step.
    """

    primitives: tuple
    poses: np.ndarray
    cycles: float
    expansions: int
    time_s: float
    goal: tuple
    min_clearance_m: float

    def schedule(self) -> Schedule:
        return plan_schedule(self.primitives)

    def to_dict(self, robot: Robot) -> dict:
        L = robot.body_length_m
        return {"primitives": [p.name for p in self.primitives], "cycles": self.cycles,
                "poses": [{"x_bl": float(x / L), "y_bl": float(y / L), "heading_deg": math.degrees(h)}
                          for x, y, h in self.poses],
                "expansions": self.expansions, "time_s": self.time_s,
                "min_peg_gap_m": self.min_clearance_m,
                "search": "A* on a state lattice of motion primitives (Pivtoraiko & Kelly 2005; hybrid-A* "
                          "closed set, Dolgov et al. 2008; weighted as in ARA*, Likhachev et al. 2003)"}


def plan_schedule(primitives) -> Schedule:
    """The concatenated schedule of a primitive sequence (adjacent segments meet in the same shape).

    Parameters
    ----------
    primitives : sequence of Primitive
    """
    segs = []
    for p in primitives:
        segs.extend(p.segments)
    return Schedule(tuple(segs))


def plan_path(start, goal, primitives, scene: Scene, robot: Robot, *, goal_tol_m: float | None = None,
              heading_tol: float | None = None, resolution_m: float | None = None, margin_m: float = 0.0,
              weight: float = 1.0, max_expansions: int = 200000, workspace_pad_m: float | None = None,
              heading_bin: float | None = None, from_rest: bool = True, check_start: bool = True) -> PlanResult:
    """A* from ``start`` to ``goal`` over ``primitives`` among the pegs of ``scene``.

    Parameters
    ----------
    start, goal : (x, y, heading) in m, m, rad: poses of the mean frame; ``goal[2]`` None means any heading.
    primitives, scene, robot : sequence of Primitive (e.g. :func:`build_primitives`), Scene, Robot
    goal_tol_m, heading_tol : goal position tolerance (m; default a quarter body length) and, with a
        goal heading, heading tolerance (rad; default 22.5 deg).
    resolution_m, margin_m : lattice cell (default a tenth of a body length); clearance required
        beyond half the link width (m).
    weight, max_expansions : heuristic inflation (1: optimal in the lattice); search budget (poses expanded).
    workspace_pad_m : poses stay inside the box around start and goal grown by this (default two
        body lengths), so that an unreachable goal is proven so in finite time.
    heading_bin : heading cell of the closed set (rad; default the smallest turn of the set, 2..45 deg).
    from_rest : the robot starts at rest in the forward shape (the first primitive runs in its full
        form, ``Primitive.start``); False when it already runs the forward gait (re-planning).
    check_start : refuse a start whose body overlaps a peg (False: re-planning from a measured pose).

    Raises
    ------
    InputError : the start pose overlaps a peg.
    PlanNotFoundError : the reachable lattice holds no pose at the goal (the message says how much
        was searched and how close it came).
    """
    import time

    from scipy.spatial import cKDTree
    t0, L = time.perf_counter(), robot.body_length_m
    goal_tol_m, heading_tol, res, weight, pad = _search_settings(L, goal_tol_m, heading_tol, resolution_m,
                                                                 weight, workspace_pad_m)
    need = margin_m  # on top of each segment's own pad (half its link's width and half the sweep step)
    tree = cKDTree(scene.centres) if len(scene.radii) else None
    prims = list(primitives)
    first = [p.start for p in prims] if from_rest else prims
    vmax = max(math.hypot(p.delta[0], p.delta[1]) / p.cycles for p in prims + first)
    start = (float(start[0]), float(start[1]), float(start[2]))
    gx, gy, gh = goal[0], goal[1], (None if goal[2] is None else float(goal[2]))
    if check_start:
        _check_start(start, prims[0], robot, scene, tree, need)
    dbin, box = _heading_bin(prims, heading_bin), _box(start, gx, gy, pad)
    nbin = max(1, round(2 * math.pi / dbin))

    def key(p):
        return (round(p[0] / res), round(p[1] / res), round(p[2] / dbin) % nbin)

    def h(p):
        return weight * max(0.0, math.hypot(p[0] - gx, p[1] - gy) - goal_tol_m) / vmax

    # a key's parent is recorded when it is closed: the chain of poses is the one the search composed
    heap, came, best_g = [(h(start), 0.0, 0, start, None, None)], {}, {key(start): 0.0}
    n, count, closest = 0, 1, math.inf
    while heap:
        f, g, _, p, pk, pi = heapq.heappop(heap)
        k = key(p)
        if k in came:
            continue
        came[k] = (pk, pi, p)
        n += 1
        closest = min(closest, math.hypot(p[0] - gx, p[1] - gy))
        if _at_goal(p, gx, gy, gh, goal_tol_m, heading_tol):
            return _reconstruct(came, k, start, prims, first, scene, cycles=g, expansions=n,
                                time_s=time.perf_counter() - t0, goal=(gx, gy, gh))
        if n >= max_expansions:
            break
        for i, prim in enumerate(first if pk is None else prims):
            q = _compose(p, prim.delta)
            kq = key(q)
            gq = g + prim.cycles
            if (kq in came or gq >= best_g.get(kq, math.inf)
                    or not (box[0] <= q[0] <= box[1] and box[2] <= q[1] <= box[3])
                    or (tree is not None and not _clear(p, prim, scene, tree, need))):
                continue
            best_g[kq] = gq
            heapq.heappush(heap, (gq + h(q), gq, count, q, k, i))
            count += 1
    raise _not_found(n, max_expansions, pad / L, closest / L, goal_tol_m / L)


def _at_goal(p, gx, gy, gh, tol, htol):
    if math.hypot(p[0] - gx, p[1] - gy) > tol:
        return False
    return gh is None or abs(math.remainder(p[2] - gh, 2 * math.pi)) <= htol


def _box(start, gx, gy, pad):
    return (min(start[0], gx) - pad, max(start[0], gx) + pad, min(start[1], gy) - pad, max(start[1], gy) + pad)


def _heading_bin(prims, heading_bin):
    if heading_bin is not None:
        return check_real("heading_bin", heading_bin, 1e-3, math.pi)
    turns = [abs(p.delta[2]) for p in prims if abs(p.delta[2]) > math.radians(1)]
    return min(math.radians(45), max(math.radians(2), min(turns, default=math.pi / 4)))


def _check_start(start, prim, robot, scene, tree, need):
    """The start shape's own footprint must be clear (every primitive's first sample is it)."""
    shape0 = Primitive("start", (), (0.0, 0.0, 0.0), 0.0, prim.links[: robot.n_links], pads=prim.pads[: robot.n_links])
    if not _clear(start, shape0, scene, tree, need):
        raise InputError("start: the body overlaps a peg at the start pose; move the start")


def _search_settings(L, goal_tol_m, heading_tol, resolution_m, weight, pad):
    """Defaults and checks of :func:`plan_path`'s tolerances (body length ``L``, m)."""
    return (0.25 * L if goal_tol_m is None else check_real("goal_tol_m", goal_tol_m, 0.0, 1e3, lo_open=True),
            math.radians(22.5) if heading_tol is None else check_real("heading_tol", heading_tol, 0.0, math.pi,
                                                                     lo_open=True),
            0.1 * L if resolution_m is None else check_real("resolution_m", resolution_m, 0.0, 10.0, lo_open=True),
            check_real("weight", weight, 1.0, 100.0),
            2 * L if pad is None else check_real("workspace_pad_m", pad, 0.0, 1e4))


def _reconstruct(came, k, start, prims, first, scene, **kw) -> PlanResult:
    """The plan ending at lattice key ``k``: the chain of (primitive, pose) recorded at closing
    (the first primitive from ``first``, the form run from the start)."""
    chain = []
    while came[k][0] is not None:
        parent, prim, pose = came[k]
        chain.append((prim, pose))
        k = parent
    chain.reverse()
    poses = np.array([start] + [c[1] for c in chain])
    used = [(first if j == 0 else prims)[i] for j, (i, _) in enumerate(chain)]
    return PlanResult(primitives=tuple(used), poses=poses, min_clearance_m=_plan_clearance(poses, used, scene), **kw)


def _not_found(n, max_expansions, pad_bl, closest_bl, tol_bl) -> PlanNotFoundError:
    if n >= max_expansions:
        why = "the search budget ran out"
    elif n == 1:
        why = "no primitive's swept body clears the pegs from the start pose"
    else:
        why = f"every reachable lattice pose within {pad_bl:g} body lengths of start and goal was searched"
    return PlanNotFoundError(f"goal unreachable: {why} ({n} poses expanded); the closest pose came "
                             f"{closest_bl:.2f} body lengths from the goal (tolerance {tol_bl:.2f})")


def _plan_clearance(poses, prims, scene):
    if len(scene.radii) == 0 or not prims:
        return math.inf
    from scipy.spatial import cKDTree
    tree, out = cKDTree(scene.centres), math.inf
    for pose, p in zip(poses[:-1], prims):
        near = tree.query_ball_point(pose[:2], p.reach_m + float(scene.radii.max()) + 1.0)
        if not near:
            continue
        w = _world_links(pose, p.links)
        d = _seg_dist(scene.centres[near], w[:, 0], w[:, 1]) - scene.radii[near][:, None] - p.pads
        out = min(out, float(d.min()))
    return out
