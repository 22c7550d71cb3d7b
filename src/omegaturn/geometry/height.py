"""Height functions on the sub-shape spaces and the surface integral that predicts a gait's rotation
(Background, "Geometric Mechanics"; Fig. 2, top row).

With the connection written ``xi = A(x) xdot`` (:mod:`.connection`), ``A = [A_1, A_2]`` (columns for
x1 and x2, rows (v_x, v_y, omega)), the height functions on a grid are

    H_omega = d A_2,omega / d x1 - d A_1,omega / d x2                   (curl, rotation row)
    H_xy    = d A_2,xy / d x1 - d A_1,xy / d x2 + [A_1, A_2]_xy          (translation rows)

where the se(2) Lie bracket of two body velocities is ``[a, b] = (omega_a J v_b - omega_b J v_a, 0)``
with ``J (v_x, v_y) = (-v_y, v_x)``: for a small loop enclosing area ``S`` (counter-clockwise in the
(x1, x2) plane) the net motion is ``S * H + O(S^1.5)`` (second-order Magnus expansion of
``g' = g xi``). Derivatives are centred finite differences of fourth order on the grid, periodic
along phase axes (second order at the two rows next to each end of an amplitude axis).

Because the rotation part of SE(2) is abelian, the rotation row is exact for any loop, not just
small ones: for the linear viscous connection the rotation per cycle *equals* the line integral
``oint A_omega . dx``, and by Stokes' theorem a surface integral of ``H_omega`` plus line integrals
along reference lines. Every gait path here is a graph ``x2 = b(x1)`` traversed once towards
increasing ``x1`` (see :func:`.shape_space.path_graph`), and

    rotation = R - int_0^{2 pi} dx1 int_0^{b(x1)} H_omega(x1, s) ds,

    R = int_0^{2 pi} A_1,omega(x1, 0) dx1 + w int_0^{2 pi} A_2,omega(0, x2) dx2,

with ``w = 1`` on the torus {tau_f, tau_o} (the path winds once around x2) and ``w = 0`` on the
cylinders. The double integral is over the region between the path and the reference line x2 = 0
(the dashed line of Fig. 2a,b: A = 0); on the torus it is the lower-right region minus the
upper-left one, as in Fig. 2c. The reference term ``R`` is the rotation of the reference loop
itself (for example the pure omega wave when A_f = 0): it is not zero in general, and we keep it.
The reference lines run along a coordinate axis, where the "axes" linearization of a
Coulomb connection is exact.

Column integrals use cubic splines of ``H_omega`` along x2 (periodic splines on the torus) and the
periodic trapezoid rule along x1, so the prediction converges fast with the grid.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .._validate import InputError
from ..media import Coulomb, ForceLaw
from ..quasistatic import SolverSettings
from ..robot import Robot
from .connection import LocalConnection, body_velocity, local_connection
from .shape_space import SPACES, as_two_wave, get_space, path_graph, space_grid

__all__ = ["HeightFunction", "PathPrediction", "height_function", "predict_rotation",
           "finite_difference", "lie_bracket"]


def finite_difference(f, h: float, axis: int, periodic: bool) -> np.ndarray:
    """Derivative along ``axis`` of samples ``f`` spaced ``h``: fourth-order centred differences.

    Periodic axes wrap around; on a non-periodic axis the two nodes next to each end use
    second-order centred differences and the end nodes second-order one-sided ones.

    Parameters
    ----------
    f : array_like
        Samples on a uniform grid.
    h : float
        Grid spacing.
    axis : int
        The axis differentiated.
    periodic : bool
        Whether the axis wraps around.

    Returns
    -------
    ndarray
        The derivative, ``f``'s shape.
    """
    f = np.moveaxis(np.asarray(f, dtype=float), axis, 0)
    n = f.shape[0]
    if periodic:
        d = (-np.roll(f, -2, 0) + 8 * np.roll(f, -1, 0) - 8 * np.roll(f, 1, 0) + np.roll(f, 2, 0)) / (12 * h)
        return np.moveaxis(d, 0, axis)
    if n < 5:
        raise InputError(f"grid: at least 5 points are needed along an amplitude axis, got {n}")
    d = np.empty_like(f)
    d[2:-2] = (-f[4:] + 8 * f[3:-1] - 8 * f[1:-3] + f[:-4]) / (12 * h)
    d[1] = (f[2] - f[0]) / (2 * h)
    d[-2] = (f[-1] - f[-3]) / (2 * h)
    d[0] = (-3 * f[0] + 4 * f[1] - f[2]) / (2 * h)
    d[-1] = (3 * f[-1] - 4 * f[-2] + f[-3]) / (2 * h)
    return np.moveaxis(d, 0, axis)


def lie_bracket(a, b) -> np.ndarray:
    """se(2) bracket of body velocities (v_x, v_y, omega): ``(w_a J v_b - w_b J v_a, 0)``.

    Parameters
    ----------
    a, b : array_like, shape (..., 3)
        Body velocities; they broadcast.

    Returns
    -------
    ndarray, shape (..., 3)
        ``[a, b]``.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = np.zeros(np.broadcast(a, b).shape)
    out[..., 0] = -a[..., 2] * b[..., 1] + b[..., 2] * a[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - b[..., 2] * a[..., 0]
    return out


def _uniform_step(x, name):
    d = np.diff(x)
    if len(x) < 2 or not np.allclose(d, d[0], rtol=1e-9, atol=1e-12) or d[0] <= 0:
        raise InputError(f"{name}: grid coordinates must be increasing and uniformly spaced")
    return float(d[0])


@dataclass(frozen=True)
class PathPrediction:
    """Rotation per cycle of a gait predicted by the surface integral on one sub-shape space.

    Angles in radians; the ``*_deg`` properties give degrees.

    Parameters
    ----------
    space : str
        Name of the sub-shape space.
    predicted : float
        ``reference + surface``.
    surface : float
        ``- int dx1 int_0^b H_omega``: the signed integral over the region between the gait path
        and the reference line (what Fig. 2 shades), counted with the sign it adds to the rotation.
    reference : float
        Line integral of the connection along the reference line(s).
    integrated : float or None
        The quasi-static simulator's rotation of the same gait, when computed.
    converged : bool
        False when a force balance the prediction needs did not converge (then the numbers are NaN).
    message : str
        One line on convergence.
    """

    space: str
    predicted: float
    surface: float
    reference: float
    integrated: float | None = None
    converged: bool = True
    message: str = "converged"

    @property
    def predicted_deg(self) -> float:
        return float(np.degrees(self.predicted))

    @property
    def integrated_deg(self) -> float | None:
        return None if self.integrated is None else float(np.degrees(self.integrated))

    def to_dict(self) -> dict:
        ok = self.converged
        return {"space": self.space,
                "predicted_deg": float(np.degrees(self.predicted)) if ok else None,
                "surface_integral_deg": float(np.degrees(self.surface)) if ok else None,
                "reference_deg": float(np.degrees(self.reference)) if ok else None,
                "integrated_deg": self.integrated_deg,
                "converged": bool(ok), "message": self.message}


@dataclass(frozen=True)
class HeightFunction:
    """Height functions on a grid of one sub-shape space.

    Parameters
    ----------
    space : SubShapeSpace
        The sub-shape space.
    gait : TwoWave
        The gait whose other two simple functions define the space (and whose path is drawn).
    robot : Robot
        The robot.
    connection : LocalConnection
        The linearized local connection on the grid.
    height : (G1, G2, 3)
        Rows (x, y, omega): translational height functions with the Lie-bracket term, and the
        rotational height function ``H_omega`` (rad per rad^2; m per rad^2 for the translations).
        NaN where a force balance the finite differences need did not converge.
    curl : (G1, G2, 3)
        The plain curl (the rotational row equals ``height[..., 2]``).
    reference_xi : tuple of arrays
        Exact body velocity along the reference lines: ``(G1, 3)`` at x2 = 0 moving along x1, and on
        the torus also ``(G2, 3)`` at x1 = 0 moving along x2.
    reference_converged : bool
        Whether the reference-line balances converged.
    medium : dict
        Description of the force law.
    """

    space: object
    gait: object
    robot: Robot
    connection: LocalConnection
    height: np.ndarray
    curl: np.ndarray
    reference_xi: tuple = ()
    reference_converged: bool = True
    medium: dict = field(default_factory=dict)

    @property
    def x1(self) -> np.ndarray:
        return self.connection.x1

    @property
    def x2(self) -> np.ndarray:
        return self.connection.x2

    @property
    def rotation(self) -> np.ndarray:
        """(G1, G2) rotational height function H_omega (rad / rad^2)."""
        return self.height[..., 2]

    @property
    def converged(self) -> bool:
        return bool(self.connection.converged.all()) and bool(self.reference_converged)

    @property
    def message(self) -> str:
        n = int((~self.connection.converged).sum())
        if n == 0:
            return "converged" if self.reference_converged else \
                "force balance did not converge on a reference line"
        return (f"force balance did not converge at {n} of {self.connection.converged.size} grid "
                f"nodes (max relative residual {float(np.nanmax(self.connection.residual)):.2e})")

    # -- the surface integral ------------------------------------------------------------------
    @cached_property
    def _primitive(self):
        """Antiderivative along x2 of H_omega per column (a PPoly over axis 1) and its knots."""
        # here, not at import: about 0.2 s of CPU in every process that imports the design package
        from scipy.interpolate import CubicSpline

        H = self.rotation
        x2 = self.x2
        if self.space.periodic[1]:
            h2 = _uniform_step(x2, "x2")
            if not np.isclose(h2 * len(x2), 2 * np.pi):
                raise InputError("x2: a phase axis must cover one period [x0, x0 + 2 pi)")
            xs = np.append(x2, x2[0] + 2 * np.pi)
            F = CubicSpline(xs, np.concatenate([H, H[:, :1]], 1), axis=1,
                            bc_type="periodic").antiderivative()
        else:
            xs = x2
            F = CubicSpline(x2, H, axis=1).antiderivative()
        return F, xs

    def _column_integrals(self, b: np.ndarray, clip: bool = False) -> np.ndarray:
        """g_j = int_0^{b_j} H_omega(x1_j, s) ds for each grid column j, (G1,)."""
        F, xs = self._primitive
        cols = np.arange(len(self.x1))

        def at(v):  # F evaluated column by column: F_j(v_j)
            i = np.clip(np.searchsorted(xs, v, side="right") - 1, 0, len(xs) - 2)
            d = v - xs[i]
            c = F.c[:, i, cols]  # (k+1, G1), highest power first
            out = np.zeros_like(d)
            for ck in c:
                out = out * d + ck
            return out

        if self.space.periodic[1]:
            period = xs[-1] - xs[0]
            full = at(np.full_like(b, xs[-1]))

            def prim(v):  # int_{xs[0]}^{v}, using periodicity beyond one period
                n = np.floor((v - xs[0]) / period)
                return n * full + at(v - period * n)
            return prim(b) - prim(np.zeros_like(b))
        lo, hi = xs[0], xs[-1]
        if clip:
            b = np.clip(b, lo, hi)
        if np.any(b < lo - 1e-12) or np.any(b > hi + 1e-12) or not (lo <= 0 <= hi):
            raise InputError(f"gait path: amplitudes [{np.degrees(b.min()):.1f}, {np.degrees(b.max()):.1f}] deg "
                             f"leave the grid's range [{np.degrees(lo):.1f}, {np.degrees(hi):.1f}] deg "
                             f"(set amplitude_range)")
        return at(np.clip(b, lo, hi)) - at(np.zeros_like(b))

    @cached_property
    def _reference(self) -> float:
        """Rotation along the reference line(s), from the exact (not linearized) body velocity."""
        h1 = _uniform_step(self.x1, "x1")
        if not np.isclose(h1 * len(self.x1), 2 * np.pi):
            raise InputError("x1: the phase axis must cover one period [x0, x0 + 2 pi)")
        r = float(self.reference_xi[0][:, 2].sum() * h1)
        if self.space.periodic[1]:
            r += float(self.reference_xi[1][:, 2].sum() * _uniform_step(self.x2, "x2"))
        return r

    def _outer_integral(self, g: np.ndarray, gait) -> float:
        """int_0^{2 pi} g(x1) dx1 from the column integrals g_j at the grid nodes.

        On the cylinders g is periodic and the trapezoid rule is spectrally accurate. On the torus
        g(x1) = int_0^{x1 - psi} H ds grows by the column's full integral C(x1) per period: split
        g = C(x1) (x1 - psi) / (2 pi) + P(x1) with P periodic, sum P by the trapezoid rule and
        integrate the first part exactly against the trigonometric interpolant of C.
        """
        h1 = _uniform_step(self.x1, "x1")
        if not self.space.periodic[1]:
            return float(g.sum() * h1)
        if abs(self.x1[0]) > 1e-12 or abs(self.x2[0]) > 1e-12:
            raise InputError("grid: on the torus both phase axes must start at 0")
        G = len(self.x1)
        C = self._column_integrals(np.full(G, 2 * np.pi))  # full period per column
        psi = as_two_wave(gait).psi
        P = g - C * (self.x1 - psi) / (2 * np.pi)
        c = np.fft.rfft(C / (2 * np.pi)) / G  # trigonometric coefficients of C / (2 pi)
        k = np.arange(1, len(c))
        if G % 2 == 0:
            c[-1] = 0.0  # the Nyquist term is a cosine on the nodes: no odd part
        linear = c[0].real * (2 * np.pi ** 2 - 2 * np.pi * psi) + float(np.sum(4 * np.pi * c[1:].imag / k))
        return float(P.sum() * h1 + linear)

    def predict(self, gait=None, *, clip: bool = False) -> PathPrediction:
        """Predicted rotation per cycle of ``gait`` (default: the map's own gait) on this space.

        ``gait`` must share the two simple functions this space holds fixed (the map is valid for
        every choice of the remaining one); that is not checked. A path that leaves the grid's
        amplitude range raises InputError, unless ``clip`` (then it is clipped to the range: a
        continuous stand-in for optimizers that also constrain the path to the range).

        Parameters
        ----------
        gait : Gait or None, the gait to predict (None: the map's own gait)
        clip : bool, clip the path to the grid's amplitude range instead of raising
        """
        gait = self.gait if gait is None else as_two_wave(gait)
        b = path_graph(self.space, gait, self.x1)
        name = self.space.name
        if not self.converged:
            return PathPrediction(name, np.nan, np.nan, np.nan, converged=False, message=self.message)
        s = -self._outer_integral(self._column_integrals(b, clip), gait)
        r = self._reference
        return PathPrediction(name, r + s, s, r)

    def region_weights(self, gait=None) -> np.ndarray:
        """(G1, G2) sign (+1, -1, 0) with which each grid node's H_omega enters the prediction.

        On the cylinders: -1 between the reference line and a path above it, +1 below it. On the
        torus the path is wrapped into the square [0, 2 pi)^2: -1 under its lower-right part and +1
        over its upper-left part (Fig. 2c).

        Parameters
        ----------
        gait : Gait or None, the gait whose path is used (None: the map's own gait)
        """
        gait = self.gait if gait is None else as_two_wave(gait)
        b = path_graph(self.space, gait, self.x1)[:, None]
        x2 = self.x2[None, :]
        if self.space.periodic[1]:
            # The branch of the (continuous) path with b(x1 = 0) in (-2 pi, 0]: below it where
            # b >= 0 (lower right), above b + 2 pi where b < 0 (upper left); any branch gives the
            # same integral because H_omega integrates to zero over the torus.
            b0 = float(path_graph(self.space, gait, 0.0))
            b = b - 2 * np.pi * np.ceil(b0 / (2 * np.pi) - 1e-12)
            return np.where(b >= 0, np.where((x2 >= 0) & (x2 < b), -1, 0),
                            np.where(x2 > b + 2 * np.pi, 1, 0))
        return np.where((x2 > 0) & (x2 < b), -1, np.where((x2 < 0) & (x2 > b), 1, 0))

    # -- saving ---------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Summary (JSON types): space, grid, gait, the prediction for the map's gait."""
        return {"space": self.space.name, "grid": [int(len(self.x1)), int(len(self.x2))],
                "x1_range_deg": [float(np.degrees(self.x1[0])), float(np.degrees(self.x1[-1]))],
                "x2_range_deg": [float(np.degrees(self.x2[0])), float(np.degrees(self.x2[-1]))],
                "linearization": self.connection.linearization, "medium": self.medium,
                "gait": self.gait.to_file_dict(), "converged": self.converged, "message": self.message,
                "prediction": self.predict().to_dict()}

    def save_npz(self, path) -> Path:
        """Arrays (grid, connection, height functions) plus the JSON summary.

        Parameters
        ----------
        path : str or pathlib.Path, the output file (``.npz``)
        """
        from .._fsio import atomic_path
        path = Path(path)
        with atomic_path(path, name="npz") as tmp, open(tmp, "wb") as f:  # a file: numpy adds no .npz
            np.savez_compressed(f, x1=self.x1, x2=self.x2, connection=self.connection.A,
                                height=self.height, curl=self.curl, converged=self.connection.converged,
                                summary=json.dumps(self.to_dict()))
        return path


def height_function(space, gait, robot: Robot, *, grid: int = 64, x1=None, x2=None,
                    amplitude_range: float | None = None, medium: ForceLaw | None = None,
                    solver: SolverSettings = SolverSettings(), linearization: str = "harmonic",
                    n_directions: int = 8) -> HeightFunction:
    """Height functions of a sub-shape space on a grid, given ``gait``'s other simple functions.

    Parameters
    ----------
    space : SubShapeSpace or str
        ``"tau_f,A_f"``, ``"tau_o,A_o"`` or ``"tau_f,tau_o"``.
    gait : TwoWave
    robot : Robot
    grid : int
        Points per axis when ``x1``/``x2`` are not given (:func:`.shape_space.space_grid`).
    x1, x2 : arrays, optional
        Uniform grid coordinates (rad). A phase axis covering one period (without its end point) is
        periodic; a shorter window gives a local patch whose height functions are valid but which
        cannot :meth:`~HeightFunction.predict` a whole gait.
    amplitude_range : float, optional
        Half-width (rad) of an amplitude axis.
    medium, solver, linearization, n_directions
        As :func:`.connection.local_connection`.
    """
    space = get_space(space)
    gait = as_two_wave(gait)
    if robot.n_joints != gait.n_joints:
        raise InputError(f"joints: gait has {gait.n_joints} joints but the robot has {robot.n_joints}")
    if x1 is None or x2 is None:
        g1, g2 = space_grid(space, robot, gait, grid, amplitude_range=amplitude_range)
        x1 = g1 if x1 is None else x1
        x2 = g2 if x2 is None else x2
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    h1, h2 = _uniform_step(x1, "x1"), _uniform_step(x2, "x2")
    conn = local_connection(space, gait, robot, x1=x1, x2=x2, medium=medium, solver=solver,
                            linearization=linearization, n_directions=n_directions)
    A = np.where(conn.converged[..., None, None], conn.A, np.nan)
    # A phase axis is differenced periodically when its grid covers one period; a shorter phase
    # window (a local patch) is treated like an amplitude axis (predictions need full periods).
    p1, p2 = (per and np.isclose(h * len(x), 2 * np.pi)
              for per, h, x in zip(space.periodic, (h1, h2), (x1, x2)))
    curl = finite_difference(A[..., 1], h1, 0, p1) - finite_difference(A[..., 0], h2, 1, p2)
    height = curl + lie_bracket(A[..., 0], A[..., 1])
    law = Coulomb() if medium is None else medium
    # Reference lines: x2 = 0 moving along x1, and on the torus x1 = 0 moving along x2.
    lines = [(np.stack([x1, np.zeros_like(x1)], -1), np.array([1.0, 0.0]))]
    if space.periodic[1]:
        lines.append((np.stack([np.zeros_like(x2), x2], -1), np.array([0.0, 1.0])))
    ref, ref_ok = [], True
    for x, u in lines:
        bv = body_velocity(space, gait, robot, x, np.broadcast_to(u, x.shape), medium=law, solver=solver)
        ref.append(bv.xi)
        ref_ok &= bool(bv.converged.all())
    return HeightFunction(space=space, gait=gait, robot=robot, connection=conn, height=height,
                          curl=curl, reference_xi=tuple(ref), reference_converged=ref_ok,
                          medium=law.describe())


def predict_rotation(gait, robot: Robot, *, spaces=SPACES, grid: int = 64,
                     medium: ForceLaw | None = None, solver: SolverSettings = SolverSettings(),
                     linearization: str = "harmonic", integrated: bool = True) -> dict:
    """Predicted (surface integral) and integrated (simulator) rotation per cycle of a two-wave gait.

    Parameters
    ----------
    gait : TwoWave or Geometric
        The gait.
    robot : Robot
        The robot.
    spaces : sequence of str
        Sub-shape spaces (default all three).
    grid : int
        Grid points per axis of each height function.
    medium : ForceLaw, optional
        The ground (default Coulomb friction).
    solver : SolverSettings
        Solver settings.
    linearization : {"harmonic", "axes"}
        Linearization of the connection (see :mod:`omegaturn.geometry.connection`).
    integrated : bool
        Also simulate the gait's rotation per cycle.

    Returns
    -------
    dict
        ``{space name: PathPrediction}``; with ``integrated`` each carries the simulator's
        rotation per cycle (None if that solve did not converge).
    """
    from ..quasistatic import rotation_per_cycle
    gait = as_two_wave(gait)
    rot = None
    if integrated:
        r, ok = rotation_per_cycle([gait], robot, Coulomb() if medium is None else medium, solver)
        rot = float(r[0]) if bool(ok[0]) else None
    out = {}
    for s in spaces:
        hf = height_function(s, gait, robot, grid=grid, medium=medium, solver=solver,
                             linearization=linearization)
        p = hf.predict()
        out[get_space(s).name] = PathPrediction(p.space, p.predicted, p.surface, p.reference, rot,
                                                p.converged, p.message)
    return out
