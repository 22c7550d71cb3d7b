"""What a trial reads from MuJoCo every control tick: the model indices it probes, and the contact
record (self contacts, obstacle contacts and their normal force).

The contact record is written for speed without changing a number: a pair-kind table instead of
four boolean lookups, and with the elliptic friction cone (the default) each obstacle contact's
normal force read straight from ``efc_force`` at the contact's ``efc_address``, which is what
``mj_contactForce`` copies for that cone (it decodes the pyramid for the pyramidal cone, which
keeps the call); the forces are summed one by one in contact order, as before
(``tests/test_sim_runner.py::test_contact_record_reads_the_normal_force_mj_contact_force_gives``
compares it with the per-contact calls, exactly).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import mujoco_module

__all__ = ["Probes", "record_contacts"]


@dataclass
class Probes:
    """Indices into the model that a trial reads and writes every tick."""

    yaw_act: np.ndarray
    pitch_act: np.ndarray
    yaw_q: np.ndarray
    torque_adr: np.ndarray
    bb_ids: np.ndarray
    mk_ids: np.ndarray
    body_ids: np.ndarray
    is_robot: np.ndarray
    is_obst: np.ndarray
    #: (ngeom, ngeom) int8: 1 for a robot-robot pair, 2 for a robot-obstacle pair (either order)
    pair_kind: np.ndarray | None = None
    #: MuJoCo's elliptic friction cone: a contact's normal force is its first constraint force
    elliptic: bool = True

    @classmethod
    def of(cls, scene) -> "Probes":
        m, names = scene.model, scene.names
        is_robot = np.zeros(m.ngeom, bool)
        is_robot[[m.geom(g).id for g in names.geoms]] = True
        is_obst = np.zeros(m.ngeom, bool)
        if scene.layout.obstacles:
            is_obst[[m.geom(o.name).id for o in scene.layout.obstacles]] = True
        return cls(yaw_act=np.array([m.actuator(f"servo_{j}").id for j in names.yaw_joints]),
                   pitch_act=np.array([m.actuator(f"servo_{j}").id for j in names.pitch_joints]),
                   yaw_q=np.array([m.joint(j).qposadr[0] for j in names.yaw_joints]),
                   torque_adr=np.array([m.sensor(s).adr[0] for s in names.yaw_torque_sensors]),
                   bb_ids=np.array([m.site(s).id for s in names.backbone_sites]),
                   mk_ids=np.array([m.site(s).id for s in names.marker_sites]),
                   body_ids=np.array([m.body(b).id for b in names.modules]),
                   is_robot=is_robot, is_obst=is_obst,
                   pair_kind=(np.outer(is_robot, is_robot).astype(np.int8)
                              + 2 * (np.outer(is_robot, is_obst) | np.outer(is_obst, is_robot)).astype(np.int8)),
                   elliptic=int(m.opt.cone) == int(mujoco_module().mjtCone.mjCONE_ELLIPTIC))


def record_contacts(rec, k, m, d, pr: Probes, force6):
    """Tick ``k``'s self contacts, obstacle contacts and summed obstacle normal force into ``rec``.

    Parameters
    ----------
    rec : dict of ndarray
        The trial's records (``self_contacts``, ``obstacle_contacts``, ``obstacle_force``).
    k : int
        The tick.
    m, d : MjModel, MjData
        The model and its data after the tick's step.
    pr : Probes
        The model indices (:meth:`Probes.of`).
    force6 : ndarray, shape (6,)
        Scratch for ``mj_contactForce`` (pyramidal cone).
    """
    nc = d.ncon
    if not nc:
        rec["self_contacts"][k] = rec["obstacle_contacts"][k] = rec["obstacle_force"][k] = 0.0
        return
    if pr.elliptic:  # compiled: the same counts, and the forces summed in the same order
        con = d.contact
        n_self, n_obst, fsum = _kernels().contact_counts(con.geom, con.efc_address, d.efc_force, pr.pair_kind)
        rec["self_contacts"][k], rec["obstacle_contacts"][k], rec["obstacle_force"][k] = n_self, n_obst, fsum
        return
    kind = pr.pair_kind[d.contact.geom1[:nc], d.contact.geom2[:nc]]
    rec["self_contacts"][k] = np.count_nonzero(kind == 1)
    obst = np.flatnonzero(kind == 2)
    rec["obstacle_contacts"][k] = len(obst)
    fsum = 0.0
    if pr.elliptic:
        adr = d.contact.efc_address[obst]
        for f in np.abs(d.efc_force[adr[adr >= 0]]).tolist():  # one by one, in contact order
            fsum += f
    else:
        mujoco = mujoco_module()
        for ci in obst:
            mujoco.mj_contactForce(m, d, int(ci), force6)
            fsum += abs(force6[0])
    rec["obstacle_force"][k] = fsum


_KERNELS: list = []


def _kernels():
    """The compiled per-tick helpers (numba is imported on first use, not with the module)."""
    if not _KERNELS:
        from . import _tick_kernel
        _KERNELS.append(_tick_kernel)
    return _KERNELS[0]
