"""How the ground carries the robot in MuJoCo: the normal force on each link from its contacts
with the ground plane.

The quasi-static model lets every link carry its own weight, spread evenly along it (a line
contact, or the fraction a gait's ``support`` gives). MuJoCo's modules are boxes on a plane: each
touches it at up to four corners, and a chain of boxes held stiffly by its joints on stiff contacts
is statically indeterminate, so how its weight is shared is MuJoCo's contact solution.
:class:`GroundLoadProbe` reads that sharing at any instant, so the two can be compared (and the
measured sharing given back to the quasi-static model, :mod:`omegaturn.studies.forward_agreement`).
"""

from __future__ import annotations

import numpy as np

from ..robot import Robot
from .model import mujoco_module

__all__ = ["GroundLoadProbe"]


class GroundLoadProbe:
    """Normal force on each link from the ground (N), read from a model's contacts.

    Parameters
    ----------
    model : mujoco.MjModel
        A compiled scene of :mod:`omegaturn.sim` (robot geoms ``module_KK_geom``, a plane ``ground``).
    robot : Robot
        The robot (its ``modules``: modules per link).

    Attributes
    ----------
    weights_n : ndarray, shape (N+1,)
        Each link's weight (N), from the model's body masses.
    """

    def __init__(self, model, robot: Robot):
        self.mujoco = mujoco_module()
        self.m = model
        self.ground = model.geom("ground").id
        self.geom_link = np.full(model.ngeom, -1, dtype=int)
        k = 0
        weights = np.zeros(robot.n_links)
        for link, count in enumerate(robot.modules):
            for _ in range(count):
                g = model.geom(f"module_{k:02d}_geom").id
                self.geom_link[g] = link
                weights[link] += model.body_mass[model.geom_bodyid[g]] * float(-model.opt.gravity[2])
                k += 1
        self.weights_n = weights
        self._f6 = np.zeros(6)

    def __call__(self, data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(force, contacts, use)``: the ground's normal force on each link (N+1,) N, the number
        of ground contacts of each link (N+1,), and each ground contact's friction use, tangential
        force over ``mu`` times normal force (1: on the friction cone, sliding as Coulomb says; under
        1: stuck or creeping), at this instant.

        Parameters
        ----------
        data : mujoco.MjData
            The state (after a step, so that ``data.contact`` is current).
        """
        f = np.zeros(len(self.weights_n))
        n = np.zeros(len(self.weights_n), dtype=int)
        use = []
        for ci in range(data.ncon):
            c = data.contact[ci]
            if c.geom1 == self.ground:
                other = c.geom2
            elif c.geom2 == self.ground:
                other = c.geom1
            else:
                continue
            link = self.geom_link[other]
            if link < 0:
                continue
            self.mujoco.mj_contactForce(self.m, data, ci, self._f6)
            f[link] += self._f6[0]
            n[link] += 1
            if self._f6[0] > 0:
                use.append(float(np.hypot(self._f6[1], self._f6[2])) / (c.friction[0] * self._f6[0]))
        return f, n, np.array(use)
