"""The paper's quasi-static model (section Experiment): body velocity from force and torque balance,
integration over the gait cycle on SE(2), and turning metrics.

Where each part lives (each module one subject, imported in this order, no circle):

======================  ========================================================================
``settings``            :class:`SolverSettings`, :class:`NotConvergedError`, the smoothing-stage schedule
``residual``            element velocities, wrench, its Jacobian, THE relative residual, the scales
``scaling``             the dimensionless solve (exact power-of-two rescaling of loads and lengths)
``elements``            :class:`BodyElements`, :func:`body_elements` (quadrature points of the links)
``_coulomb_points``     compiled isotropic-Coulomb solve on the element points
``_coulomb_links``      compiled isotropic-Coulomb solve, friction integrated in closed form per link
``_coulomb_links_np``   its numpy twin (one-gait solves before numba is loaded; same answers)
``_kernel_common``      small compiled helpers shared by the kernels (inlined by numba)
``_nonconvex``          globalized Newton iteration for laws without a convex potential
``balance``             :func:`solve_body_velocity`: the backend table keyed by law capability
``se2``                 exponential map and composition of poses
``simulation``          :func:`cycle_twists`, :func:`rotation_per_cycle`, :func:`simulate`,
                        :class:`SimulationResult`
======================  ========================================================================

A time step whose relative residual stays above ``tol`` is reported as not converged (``converged``
False and a message); metrics of an unconverged result are never returned as plain numbers.
"""

from .balance import BodyVelocity, solve_body_velocity
from .elements import BodyElements, body_elements
from .residual import (element_velocities, force_sum, problem_scales, relative_residual, wrench,
                       wrench_jacobian)
from .se2 import compose_steps, net_motion, se2_compose, se2_exp_steps, se2_inverse
from .settings import GRAVITY, NotConvergedError, SolverSettings, stage_schedule
from .simulation import SimulationResult, cycle_twists, rotation_per_cycle, simulate

__all__ = [
    "SolverSettings",
    "NotConvergedError",
    "GRAVITY",
    "stage_schedule",
    "BodyElements",
    "body_elements",
    "BodyVelocity",
    "solve_body_velocity",
    "element_velocities",
    "wrench",
    "wrench_jacobian",
    "relative_residual",
    "force_sum",
    "problem_scales",
    "se2_exp_steps",
    "compose_steps",
    "se2_compose",
    "se2_inverse",
    "net_motion",
    "cycle_twists",
    "rotation_per_cycle",
    "SimulationResult",
    "simulate",
]
