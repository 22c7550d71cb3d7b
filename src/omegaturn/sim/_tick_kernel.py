"""Compiled (numba) bookkeeping of one control tick of a trial: the stability verdict, the records
and the contact record, three calls instead of some thirty numpy calls of about a microsecond each
(the Python time of an open-loop peg-board tick went from 93 to 48 us, measured around
``_simulate_ticks`` against MuJoCo's own step timer, 2026-12-24).

Nothing here computes physics: copies, counts, comparisons and one sum taken in the order the
numpy version took it, so every record is the same bit for bit
(``tests/test_sim_runner.py::test_compiled_tick_records_equal_the_numpy_ones``).
"""

from __future__ import annotations

import math

from .._compiled import njit

__all__ = ["state_ok", "record_tick"]


@njit
def state_ok(warn, qpos, qvel, xpos, ids, ref, lim):  # pragma: no cover - compiled
    """:meth:`omegaturn.sim.stability.StabilityMonitor.check`'s verdict without its message: no
    MuJoCo warning, every number of the state finite, no module out of bounds."""
    for i in range(warn.shape[0]):
        if warn[i] != 0:
            return False
    for i in range(qpos.shape[0]):
        if not math.isfinite(qpos[i]):
            return False
    for i in range(qvel.shape[0]):
        if not math.isfinite(qvel[i]):
            return False
    for i in range(ids.shape[0]):
        for c in range(3):
            if abs(xpos[ids[i], c] - ref[c]) > lim[c]:
                return False
    return True


@njit
def record_tick(k, site_xpos, bb_ids, mk_ids, qpos, yaw_q, cmd, tau, tau_ext, amps, dev, r_bb, r_mk, r_theta,
                r_qpos, r_cmd, r_torque, r_ext, r_amp, r_nom):  # pragma: no cover - compiled
    """Row ``k`` of the trial's records: backbone and marker sites, yaw angles, the state, the
    command, the measured and external torques, the amplitudes and the nominal ones
    (``amps - dev``)."""
    for i in range(bb_ids.shape[0]):
        for c in range(3):
            r_bb[k, i, c] = site_xpos[bb_ids[i], c]
    for i in range(mk_ids.shape[0]):
        for c in range(3):
            r_mk[k, i, c] = site_xpos[mk_ids[i], c]
    for j in range(yaw_q.shape[0]):
        r_theta[k, j] = qpos[yaw_q[j]]
    for j in range(qpos.shape[0]):
        r_qpos[k, j] = qpos[j]
    for j in range(cmd.shape[0]):
        r_cmd[k, j] = cmd[j]
        r_torque[k, j] = tau[j]
        r_ext[k, j] = tau_ext[j]
    for j in range(amps.shape[0]):
        r_amp[k, j] = amps[j]
        r_nom[k, j] = amps[j] - dev[j]


@njit
def contact_counts(geom, efc_address, efc_force, pair_kind):  # pragma: no cover - compiled
    """(self contacts, obstacle contacts, summed |normal force| of the obstacle contacts) of the
    tick's contacts (``geom`` (ncon, 2), ``efc_address`` (ncon,)); the elliptic cone's normal
    force is a contact's first constraint force. Summed in contact order."""
    n_self = 0
    n_obst = 0
    fsum = 0.0
    for i in range(geom.shape[0]):
        kind = pair_kind[geom[i, 0], geom[i, 1]]
        if kind == 1:
            n_self += 1
        elif kind == 2:
            n_obst += 1
            a = efc_address[i]
            if a >= 0:
                fsum += abs(efc_force[a])
    return n_self, n_obst, fsum
