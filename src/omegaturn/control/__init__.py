"""Compliant control of wave amplitudes (the paper's eq. 6), as a plain object a real robot can run.

Eq. (6) of the paper (section "Compliant Omega Turn", after Travers et al. 2018) gives the wave
amplitudes ``A = [A_f, A_o]`` of the two-wave template spring-mass-damper dynamics driven by the
sensed joint torques::

    M A'' + B A' + K (A - A_0) = J tau_ext,      J = [sin(tau_f + 2 pi k_f i / N);
                                                      sin(tau_o + 2 pi k_o i / N)]   (2 x N)

with M = I, B = 8 I, K = 8 I and A_0 = [45, 45] deg. Our choices where the paper is silent
(all of them fields of :class:`AdmittanceSettings`):

* **Nominal amplitudes.** Eq. (6) is written for constant nominal amplitudes, but two waves of
  constant amplitude and equal temporal frequency do not turn (their superposition is a standing
  ellipse in shape space; the quasi-static model gives exactly 0 deg/cycle for A_f = A_o = 45 deg).
  The paper's turning comes from the amplitude functions of eq. (4), ``A_f(tau) = a_f (gamma +
  sin(tau_f + phi_f))`` and ``A_o(tau) = A_o (1 + sin(tau_o + phi_o))``, so we read its
  A_0 = [45, 45] deg as the nominal amplitude *parameters* ``[a_f, A_o]`` of the gait (our optimized
  omega turn, ``examples/omega_turn.json``, has [38, 45] deg; ``nominal_amplitudes_deg`` overrides
  them). We integrate eq. (6) for the deviation ``delta`` of the amplitudes from their nominal
  values, ``M delta'' + B delta' + K delta = J tau_ext``, which is eq. (6) for constant nominal
  amplitudes and keeps the gait's own amplitude functions otherwise: with ``tau_ext = 0`` the
  deviation stays exactly zero and the commands are exactly the open-loop gait.
* **J.** ``jacobian="sines"`` (default): the paper's J, the two waves' sine terms at each joint; the
  deviation adds to the wave amplitudes of eq. (1), ``A(t) = A_nominal(tau) + delta``.
  ``jacobian="parameters"``: J = d theta / d [a_f, A_o], the sine terms times the amplitude profiles
  of eq. (4), and the deviation adds to the amplitude parameters, ``A(t) = (a + delta) g(tau)``.
  Single-wave gaits (serpenoid, offset turn) have one amplitude and a 1 x N J (both modes agree).
* **Units.** SI: ``A`` in rad, time in s, and ``tau_ext`` in units of ``torque_unit_nm`` (N m), so
  M, B, K are per (unit torque) in s^2/rad, s/rad and 1/rad. The static yield is
  ``delta = J tau_ext / (K torque_unit_nm)``. The default 4 N m (a yield of 1.8 deg per N m of
  J tau_ext; a joint at the 1.5 N m stall torque moves its amplitude by up to 2.7 deg) was chosen
  from a short calibration in peg boards (docs/concepts/controller.md): with 1 N m (reading torques
  in N m directly) the omega wave collapses (A_o drops by up to 38 deg at 0.2 BL) and the robot
  turns less than open loop; 2, 4 and 8 N m differ little from each other.
* **External torque.** A position servo always applies torque: to drag the body over the ground
  and to hold it against obstacles. The torque the environment applies on joint i in the
  direction of positive joint angle is minus the servo's torque, less what the gait needs anyway:
  ``tau_ext = -(tau_servo - tau_expected(phase))``. ``torque_reference="baseline"`` (default)
  takes ``tau_expected`` from a table recorded while running the same gait open loop on open,
  flat ground (what a real robot can calibrate in one cycle on an open floor; the simulator does it
  automatically); ``"raw"`` uses ``tau_expected = 0``. The sign makes the body yield: a peg pushing
  joint i clockwise lowers ``J_i . delta`` and so the joint's angle.
* **Noise.** ``tau_ext`` passes a first-order low-pass filter (time constant ``filter_s``) and a
  soft deadband (``sign(x) max(|x| - deadband_nm, 0)``), so that contact chatter and the
  cycle-to-cycle spread of the friction torques do not move the amplitudes.
* **Limits.** ``|delta| <= max_deviation_deg`` and each command is clipped to its joint's
  limit (``theta_max``: one value, or one per joint, as :attr:`omegaturn.robot.Robot.limits`).
* **Integration.** At each control tick the amplitude dynamics advance over the elapsed time with
  the exact zero-order-hold discretization of eq. (6) (matrix exponential), using the newest
  torque reading: unconditionally stable for any positive gains and control rate.
"""

from .admittance import (PAPER_GAINS, AdmittanceController, AdmittanceSettings, AmplitudeDynamics,
                         WaveBasis, nominal_gait, wave_basis)
from .open_loop import open_loop_ticks

__all__ = ["AdmittanceSettings", "AmplitudeDynamics", "WaveBasis", "wave_basis",
           "nominal_gait", "AdmittanceController", "PAPER_GAINS", "open_loop_ticks"]
