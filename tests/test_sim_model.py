"""The MuJoCo robot model: structure, names, MJCF round trip, masses, start pose and sign conventions."""

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from omegaturn._validate import InputError  # noqa: E402
from omegaturn.gaits import TwoWave  # noqa: E402
from omegaturn.robot import Robot, chain_kinematics, mean_frame  # noqa: E402
from omegaturn.sim import FlatGround, ModelParams, ServoParams, SimSettings, build_scene  # noqa: E402
from omegaturn.sim.measure import (chain_heading, link_poses, marker_heading,  # noqa: E402
                                   rotation_per_cycle, stuck_cycles)

D = math.pi / 180


def omega(n=8):
    return TwoWave(n_joints=n, k_f=1.5, k_o=1.0, a_f=38 * D, gamma=0.14, phi_f=154 * D, A_o=45 * D,
                   phi_o=-149 * D, psi=135 * D)


@pytest.mark.parametrize("n", [6, 7, 8])
def test_structure_and_names(n):
    robot = Robot(n_joints=n)
    sc = build_scene(omega(n), robot)
    m, names = sc.model, sc.names
    # 2 modules per link: 2 (N + 1) bodies besides the world body.
    assert m.nbody == 2 * (n + 1) + 1
    # N yaw + (N + 1) pitch hinges + the free root joint.
    assert m.njnt == n + (n + 1) + 1
    assert m.nu == 2 * n + 1
    # Every element is named in the compiled model: tests/test_sim_names.py.
    for nm in names.modules:
        m.body(nm)
    for nm in names.yaw_joints + names.pitch_joints:
        assert m.joint(nm).type == mujoco.mjtJoint.mjJNT_HINGE
    for nm in names.yaw_torque_sensors + names.yaw_angle_sensors:
        m.sensor(nm)
    assert len(names.marker_sites) == 8  # the paper's 8 markers
    # Yaw axes are +z (positive = CCW from above), pitch axes the module's +y.
    np.testing.assert_allclose(m.jnt_axis[m.joint("yaw_1").id], [0, 0, 1])
    np.testing.assert_allclose(m.jnt_axis[m.joint("pitch_0").id], [0, 1, 0])


def test_total_mass_and_module_size():
    robot = Robot(link_masses_kg=tuple(0.1 + 0.02 * i for i in range(9)))
    sc = build_scene(omega(), robot)
    m = sc.model
    # Masses come from the Robot, split between the two modules of each link (exact up to float).
    assert m.body_subtreemass[m.body("module_00").id] == pytest.approx(robot.masses.sum(), rel=1e-12)
    assert m.body_mass[m.body("module_02").id] == pytest.approx(robot.masses[1] / 2, rel=1e-12)
    half = m.geom_size[m.geom("module_00_geom").id]
    np.testing.assert_allclose(2 * half[:2], [robot.link_length_m / 2, robot.link_width_m])  # 7 cm x 5 cm


def test_mjcf_round_trip():
    sc = build_scene(omega(), Robot())
    xml = sc.to_xml()
    m2 = mujoco.MjModel.from_xml_string(xml)
    m = sc.model
    assert (m2.nbody, m2.njnt, m2.nu, m2.nsensor, m2.nsite) == (m.nbody, m.njnt, m.nu, m.nsensor, m.nsite)
    # to_xml prints about 6 significant digits, so values survive to a relative 1e-5.
    np.testing.assert_allclose(m2.body_mass, m.body_mass, rtol=1e-5)
    np.testing.assert_allclose(m2.jnt_range, m.jnt_range, rtol=1e-5)  # radians survive the round trip
    np.testing.assert_allclose(m2.key_qpos, m.key_qpos, atol=1e-5)


def test_start_pose_matches_chain_kinematics():
    """The keyframe puts the body in the gait's phase-0 shape, COM and mean axis where asked."""
    g, robot = omega(), Robot()
    sc = build_scene(g, robot, FlatGround())
    d, m, names = sc.data, sc.model, sc.names
    bb = np.array([d.site_xpos[m.site(s).id] for s in names.backbone_sites])[None]
    ang, centre = link_poses(bb)
    kin = chain_kinematics(g.angles(np.array([0.0])), robot)
    com_s, mean_s, _, _ = mean_frame(kin, robot)
    # Relative link angles equal the commanded joint angles (float accuracy).
    np.testing.assert_allclose(np.diff(ang[0]), g.angles(np.array(0.0)), atol=1e-9)
    w = robot.masses / robot.masses.sum()
    np.testing.assert_allclose(centre[0].T @ w, sc.layout.start_xy, atol=1e-9)
    assert chain_heading(bb, robot.masses)[0] == pytest.approx(sc.layout.start_heading, abs=1e-9)
    # The modules rest on the ground: centres at half the module height.
    np.testing.assert_allclose(bb[0, :, 2], ModelParams().module_height_m / 2, atol=1e-9)


def test_positive_yaw_command_turns_rear_link_ccw():
    """Sign convention: a positive angle at joint 1 turns link 1 CCW relative to link 0 (robot.py)."""
    robot = Robot(n_joints=6)
    from omegaturn.gaits import Serpenoid
    g = Serpenoid(n_joints=6, k=1.0, A=0.0)
    sc = build_scene(g, robot, sim=SimSettings(timestep_s=0.005))  # 300 steps = 1.5 s below
    m, d = sc.model, sc.data
    d.ctrl[m.actuator("servo_yaw_1").id] = 0.3
    mujoco.mj_step(m, d, 300)  # 1.5 s: the servo settles
    q = d.qpos[m.joint("yaw_1").qposadr[0]]
    assert q == pytest.approx(0.3, abs=0.02)  # within 0.02 rad: servo error under the friction load
    p = np.array([d.site_xpos[m.site(f"backbone_{j}").id] for j in range(3)])
    a0 = math.atan2(*(p[0] - p[1])[1::-1])
    a1 = math.atan2(*(p[1] - p[2])[1::-1])
    # The projected angle equals the joint angle up to the tiny tilt of the modules on their soft
    # contacts (second order in ~1e-3 rad), hence 1e-4.
    assert (a1 - a0) == pytest.approx(q, abs=1e-4)
    # The torque sensor reads the servo's torque, signed like the joint (it pushes towards +0.3).
    sp = ServoParams()
    mujoco.mj_forward(m, d)  # sensors at the current state
    expected = sp.kp_nm_per_rad * (0.3 - q) - sp.kv_nm_s_per_rad * d.qvel[m.joint("yaw_1").dofadr[0]]
    # The servo law kp (q_cmd - q) - kv dq (below the torque limit); 1e-9: float accuracy.
    assert d.sensordata[m.sensor("torque_yaw_1").adr[0]] == pytest.approx(expected, abs=1e-9)


def test_servo_params_validation():
    with pytest.raises(InputError, match="torque_limit_nm"):
        ServoParams(torque_limit_nm=0)
    with pytest.raises(InputError, match="n_markers"):
        ModelParams(n_markers=1)


def test_pitch_servo_option_is_applied():
    """ModelParams(pitch_servo=) gives the pitch joints their own servo; yaw joints keep ``servo``."""
    from omegaturn.actuators import servo_class
    xl = servo_class("xl430")
    sc = build_scene(omega(), Robot(), model=ModelParams(pitch_servo="xl430"))
    m, d, names = sc.model, sc.data, sc.names
    sp = ServoParams()
    for jn in names.pitch_joints:
        a = m.actuator(f"servo_{jn}")
        # MuJoCo's position actuator: force = kp ctrl - kp q - kv dq (exact copies of the floats).
        assert a.gainprm[0] == xl.kp_nm_per_rad and a.biasprm[1] == -xl.kp_nm_per_rad
        assert a.biasprm[2] == -xl.kv_nm_s_per_rad
        np.testing.assert_array_equal(a.forcerange, [-xl.stall_torque_nm, xl.stall_torque_nm])
    for jn in names.yaw_joints:
        a = m.actuator(f"servo_{jn}")
        assert a.gainprm[0] == sp.kp_nm_per_rad and a.biasprm[2] == -sp.kv_nm_s_per_rad
    # In the physics: bend pitch_3 and read its torque sensor, the pitch servo's law (1e-9: floats).
    d.qpos[m.joint("pitch_3").qposadr[0]] = 0.05
    mujoco.mj_forward(m, d)
    dq = d.qvel[m.joint("pitch_3").dofadr[0]]
    assert d.sensordata[m.sensor("torque_pitch_3").adr[0]] == pytest.approx(
        -xl.kp_nm_per_rad * 0.05 - xl.kv_nm_s_per_rad * dq, abs=1e-9)
    # Default: the pitch joints get the yaw joints' servo.
    m0 = build_scene(omega(), Robot()).model
    assert m0.actuator("servo_pitch_3").gainprm[0] == sp.kp_nm_per_rad
    assert ModelParams().pitch_servo_params == sp and ModelParams().pitch_servo is None
    with pytest.raises(InputError, match="pitch_servo"):
        ModelParams(pitch_servo=3.0)
    with pytest.raises(InputError):
        ModelParams(pitch_servo="no-such-servo")


# --- measurement (plain numpy) -------------------------------------------------------------------

def test_chain_heading_equals_mean_link_orientation_under_rotation():
    """The heading of backbone points is the mass-weighted mean link angle, for any rigid rotation,
    also across the +-pi cut (unwrapping)."""
    robot = Robot(link_masses_kg=tuple(np.linspace(0.1, 0.3, 9)))
    rng = np.random.default_rng(3)
    theta = rng.uniform(-1.2, 1.2, (5, 8))
    kin = chain_kinematics(theta, robot)
    _, mean_s, _, _ = mean_frame(kin, robot)
    from omegaturn.robot import backbone_points
    bb = backbone_points(theta, robot)
    for rot in (0.0, 3.0, -3.1, 10.0):
        c, s = math.cos(rot), math.sin(rot)
        pts = bb @ np.array([[c, s], [-s, c]])
        pts3 = np.concatenate([pts, np.zeros(pts.shape[:-1] + (1,))], -1)
        h = chain_heading(pts3, robot.masses)
        # equal modulo 2 pi (the first sample fixes the branch)
        diff = (h - (mean_s + rot) + math.pi) % (2 * math.pi) - math.pi
        np.testing.assert_allclose(diff, 0, atol=1e-12)


def test_rotation_per_cycle_and_stuck():
    t = np.linspace(0, 30, 301)
    heading = np.where(t < 10, 0.1 * t, 1.0)  # turns 1 rad in cycle 1, nothing after
    per = rotation_per_cycle(t, heading, 10.0, 3)
    np.testing.assert_allclose(per, [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_array_equal(stuck_cycles(per, math.radians(5)), [False, True, True])


def test_marker_heading_straight_line():
    """Markers on a straight body at angle a give heading a, unwrapped through +-pi."""
    a = np.linspace(3.0, 3.3, 7)  # crosses pi
    s = np.linspace(0, -1, 8)  # head first
    pts = np.stack([np.cos(a)[:, None] * s[None, :], np.sin(a)[:, None] * s[None, :],
                    np.zeros((7, 8))], -1)
    np.testing.assert_allclose(marker_heading(pts), a, atol=1e-12)
