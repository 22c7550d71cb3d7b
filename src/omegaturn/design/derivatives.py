"""Derivatives of the design problem, computed when asked for and batched across points.

The objective's gradient of one point (:class:`LaterGradient`: the closed-form implicit-function
gradient of isotropic Coulomb friction, :func:`omegaturn.quasistatic.gradient.cycle_gradients`,
or the implicit one of any law on the body's elements,
:func:`~omegaturn.quasistatic.gradient.implicit_gradients`)
and the constraints' Jacobian (:class:`_ConstraintJacobian`: the joint-limit margin through the
family's angle Jacobian, the clearance by the chain rule through :func:`clearance_gradient`);
:func:`constraint_jacobians` and the batches' ``gradients`` take several points' at once
(one compiled call for the batch, point by point and shape by shape inside, so each point's
numbers are those it has alone), which is what the lockstep screens (:mod:`.lockstep`) use.
"""

from __future__ import annotations

import numpy as np

from ..geometry.feasibility import clearance
from ..robot import Robot
from ._clearance_grad import clearance_and_gradient

__all__ = ["LaterGradient", "clearance_gradient", "constraint_jacobians", "CLEARANCE_FD_STEP"]

#: Step (rad) of the central differences of the clearance in joint space (geometry only).
CLEARANCE_FD_STEP = 1e-7


def clearance_gradient(th, robot: Robot) -> np.ndarray:
    """d clearance / d theta (M, N) of shapes ``th`` (M, N): exact (:mod:`._clearance_grad`), central
    differences (step ``CLEARANCE_FD_STEP``) where the closest pair penetrates.

    Parameters
    ----------
    th : ndarray, shape (M, N)
        Joint angles (rad).
    robot : Robot
        The robot (link lengths and widths).
    """
    _, dc, pen = clearance_and_gradient(th, robot.lengths, robot.widths)
    if pen.any():
        N, h = th.shape[-1], CLEARANCE_FD_STEP
        E = np.eye(N) * h
        t = th[pen]
        cs = clearance(np.concatenate([t[:, None, :] + E, t[:, None, :] - E], 1), robot)
        dc[pen] = (cs[:, :N] - cs[:, N:]) / (2 * h)
    return dc


def _binding_joint(theta, robot: Robot) -> np.ndarray:
    """Index of the joint that sets the joint-limit margin at each instant (..., N) -> (...,):
    the extreme joint for a uniform robot, the one of smallest ``theta_max_i - |theta_i|`` else."""
    if robot.joint_limits is None:
        return np.abs(theta).argmax(-1)
    return (robot.limits - np.abs(theta)).argmin(-1)


class LaterGradient:
    """The rotation's gradient at one solved gait, computed when called: the ``gradients`` of its
    batch's class (:meth:`~omegaturn.quasistatic.gradient.SolvedCycles.gradients`, the exact
    path's; :meth:`~omegaturn.quasistatic.gradient.ImplicitCycles.gradients`, the implicit
    path's), which also takes several gaits' ``item`` s at once.

    Parameters
    ----------
    cycles : SolvedCycles or ImplicitCycles
        The solved batch the gait belongs to.
    k : int
        The gait's index in it.
    theta_jac, dtheta_jac : ndarray, shape (P, T, N)
        Its angles' and rates' derivatives with respect to the P parameters.
    """

    __slots__ = ("item",)

    def __init__(self, cycles, k, theta_jac, dtheta_jac):
        self.item = (cycles, k, theta_jac, dtheta_jac)

    @property
    def kind(self) -> type:
        """The class of the gait's solved batch (whose ``gradients`` computes this one)."""
        return type(self.item[0])

    def __call__(self) -> np.ndarray:
        return self.kind.gradients([self.item])[0]


class _ConstraintJacobian:
    """The Jacobian (2 (W + E), D) of one point's constraints (:meth:`Problem.constraints_and_jacobian`),
    computed when called, at the phases that set them only (the same numbers as the Jacobian's rows
    at every phase: elementwise in the phase)."""

    def __init__(self, problem, x, tau, theta, kj, kc, cc, far):
        self.args = (problem, x, tau, theta, kj, kc, cc, far)

    def __call__(self) -> np.ndarray:
        return constraint_jacobians([self])[0]


def constraint_jacobians(jacobians) -> list:
    """The Jacobians of several points' constraints, their angle Jacobians and clearance
    gradients in one compiled call each (point by point, shape by shape: the same numbers as one
    point at a time) and the rest in array operations over all the points (elementwise, and
    each row's sum over the joints as ``einsum`` takes it for one point: the same numbers).

    Parameters
    ----------
    jacobians : sequence of _ConstraintJacobian
        The callables :meth:`.Problem.constraints_and_jacobians_later` returned, of one problem.

    Returns
    -------
    list of ndarray, each of shape (2 (W + E), D)
    """
    problem, tau, far = jacobians[0].args[0], jacobians[0].args[2], jacobians[0].args[7]
    if any((jc.args[2] is not tau and not np.array_equal(jc.args[2], tau)) or jc.args[7] != far for jc in jacobians):
        return [j for jc in jacobians for j in constraint_jacobians([jc])]  # other extra phases or far
    robot = problem.robot
    theta, kj, kc, cc = (np.stack([jc.args[a] for jc in jacobians]) for a in (3, 4, 5, 6))
    Js = problem.family.jacobian_at_batch([jc.args[1] for jc in jacobians], tau, np.concatenate([kj, kc], 1))
    nj, at = kj.shape[1], np.arange(len(jacobians))[:, None]  # Js: (K, D, 2 nj, N)
    thj = theta[at, kj]  # (K, nj, N): each row's binding joint, its sign and its angle's derivatives
    i = _binding_joint(thj, robot)
    Ji = np.take_along_axis(Js[:, :, :nj], i[:, None, :, None], -1)[..., 0]  # (K, D, nj)
    gj = -np.sign(np.take_along_axis(thj, i[..., None], -1)[..., 0])[..., None] * Ji.transpose(0, 2, 1)
    near = np.ones(cc.shape, dtype=bool) if far is None else cc <= far
    dc = clearance_gradient(theta[at, kc][near], robot)  # (M, N), the near rows of every point in order
    gc = np.zeros(gj.shape)
    gc[near] = np.einsum("mn,mdn->md", dc, Js[:, :, nj:].transpose(0, 2, 1, 3)[near])
    return list(np.concatenate([gj, gc / robot.link_length_m], axis=1))
