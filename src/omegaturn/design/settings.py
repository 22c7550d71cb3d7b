"""Budgets and tolerances of the turning-angle optimizers (:mod:`omegaturn.design`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .._validate import InputError, check_choice, check_int, check_real, show

__all__ = ["OptimizeSettings"]


@dataclass(frozen=True)
class OptimizeSettings:
    """Budgets and tolerances of the optimizers (angles in radians).

    Parameters
    ----------
    n_starts : int
        Random starts drawn (a seeded, scrambled Sobol set) and simulated in one batched call.
        48, every one screened: over 10 seeds of each of the 23 hard-ground conditions of the
        studies no seed ends more than 0.48 deg below the best value found; 32 missed the k_o = 0,
        theta_max = 90 deg optimum by 10 deg for one seed in ten (``docs/concepts/optimizer.md``).
    n_local : int
        Full local runs (direct method): from the ends of the best screening runs that ended at
        different optima (values more than 0.01 deg apart), or, without screening, from the best
        starts.
    n_screen : int
        Screening runs: the best starts (by value) each get ``screen_iter`` SLSQP iterations, and
        the best ``n_local`` of their ends are refined; 0 (or <= ``n_local``) skips screening, and
        so does a medium without exact gradients (granular RFT: 12 simulations per gradient) unless
        ``screen_fd`` is set.
    screen_fd : bool
        Screen with central finite differences where the medium has no exact gradient (2 to 3 times
        the time of an unscreened granular search; the granular study's budget sets it:
        :func:`omegaturn.studies.tasks.optimizer_budget`).
    screen_iter : int
        SLSQP iterations of a screening run.
    max_iter : int
        SLSQP iterations per local run.
    ftol : float
        SLSQP stopping tolerance on the objective (rad).
    fd_step : float
        Central finite-difference step of the gradients (rad, or 1 for gamma).
    phase_samples : int
        Constraint phases during the search: the margins are evaluated on a phase grid 4 times
        denser (plus the exchange method's added phases).
    constraint_windows : int
        Constraint functions per margin: the minimum over each of this many windows of that grid
        (at most ``phase_samples``). 32 windows of 16 phases find the same optima as 128 of 4 and
        make SLSQP's subproblem 4 times smaller.
    verify_samples : int
        Phases of the final feasibility check (then refined, see :func:`.feasibility.gait_margins`).
    min_joint_margin : float
        Required joint-limit margin (rad), >= 0.
    min_clearance_m : float
        Required self-collision clearance (m), >= 0.
    gamma_max : float
        Bound on |gamma| of f1.
    height_grid : int
        Grid points per axis of the height functions used by the height method.
    height_rounds : int
        Maximum rounds f1 -> f2 -> f3 of the height method.
    height_starts : int
        Best starts the height method is run from.
    tol_deg : float
        The height method stops when a round improves the rotation by less than this (deg).
    linearization : {"axes", "harmonic"}
        Linearization of the Coulomb connection for the height functions (:mod:`.connection`).
    workers : int
        Processes for the local runs (1 = serial).
    prediction_grid : int
        Grid of the three height functions whose predictions (surface integrals) are reported with
        the result of :func:`~omegaturn.design.optimize_two_wave`; 0 (the default) skips them.
        Opt-in: three 64 x 64 predictions cost about 0.75 s per gait and nothing in the studies
        reads them (``omegaturn optimize --predictions`` asks for them).
    gradient : {"auto", "exact", "fd"}
        Gradients of the local runs: "auto" the exact implicit-function gradient where the medium
        has it (isotropic Coulomb, :mod:`omegaturn.quasistatic.gradient`) and central finite
        differences otherwise (granular RFT); "exact" requires it; "fd" always differences.
    """

    n_starts: int = 48
    n_local: int = 4
    n_screen: int = 48
    screen_fd: bool = False
    screen_iter: int = 20
    max_iter: int = 80
    ftol: float = 1e-6
    fd_step: float = 1e-4
    phase_samples: int = 64
    constraint_windows: int = 32
    verify_samples: int = 2048
    min_joint_margin: float = 0.0
    min_clearance_m: float = 0.0
    gamma_max: float = 3.0
    height_grid: int = 48
    height_rounds: int = 10
    height_starts: int = 2
    tol_deg: float = 0.01
    linearization: str = "harmonic"
    workers: int = 1
    prediction_grid: int = 0
    gradient: str = "auto"

    def __post_init__(self):
        ints = {"n_starts": (1, 100000), "n_local": (1, 10000), "n_screen": (0, 10000), "screen_iter": (1, 10000), "max_iter": (1, 100000),
                "phase_samples": (8, 100000), "constraint_windows": (1, 100000), "verify_samples": (8, 10 ** 6), "height_grid": (8, 1024),
                "height_rounds": (1, 1000), "height_starts": (1, 1000), "workers": (1, 1024),
                "prediction_grid": (0, 1024)}
        for k, (lo, hi) in ints.items():
            object.__setattr__(self, k, check_int(k, getattr(self, k), lo, hi))
        if 0 < self.prediction_grid < 8:
            raise InputError("prediction_grid: 0 (off) or at least 8")
        object.__setattr__(self, "ftol", check_real("ftol", self.ftol, 0.0, 1.0, lo_open=True))
        object.__setattr__(self, "fd_step", check_real("fd_step", self.fd_step, 0.0, 0.1, lo_open=True))
        object.__setattr__(self, "min_joint_margin",
                           check_real("min_joint_margin_deg", self.min_joint_margin, 0.0, np.pi,
                                      scale=180 / np.pi, unit="deg"))
        object.__setattr__(self, "min_clearance_m",
                           check_real("min_clearance_m", self.min_clearance_m, 0.0, 1.0))
        object.__setattr__(self, "gamma_max", check_real("gamma_max", self.gamma_max, 0.0, 10.0))
        object.__setattr__(self, "tol_deg", check_real("tol_deg", self.tol_deg, 0.0, 90.0, lo_open=True))
        check_choice("linearization", self.linearization, ("axes", "harmonic"))
        check_choice("gradient", self.gradient, ("auto", "exact", "implicit", "fd"))
        if not isinstance(self.screen_fd, (bool, np.bool_)):
            raise InputError(f"screen_fd: expected true or false, got {show(self.screen_fd)}")
        object.__setattr__(self, "screen_fd", bool(self.screen_fd))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["min_joint_margin_deg"] = float(np.degrees(d.pop("min_joint_margin")))
        return d
