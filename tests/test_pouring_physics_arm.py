"""The pouring physics on the Talos arm: the wrist F/T sensor feels bottle + liquid.

The bottle is welded to the gripper's flange (``Arm.attach_tool``), the arm
tilts it about its mouth through an IK path, and the structured-exploration paper's estimate of the
liquid that left the bottle (static wrist force before and after) is checked
against the simulator's bookkeeping, as is the scale.
"""

import numpy as np
import pytest

from kinpractice.primitives.quaternion import quaternion_from_matrix
from kinpractice.sim import Arm, PhysicsSettings, World, WristFTSensor
from kinpractice.tasks.pouring.bottle import bottle_com_in_bottle_frame_m, create_bottle
from kinpractice.tasks.pouring.glass import GlassShape, Scale, create_glass
from kinpractice.tasks.pouring.liquid import BottleShape
from kinpractice.tasks.pouring.scene import PouringPhysics, add_floor_and_table, liquid_left_from_forces_l


def rotation_about_x(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@pytest.fixture(scope="module")
def arm_pour():
    shape, glass_shape, volume_l = BottleShape(), GlassShape(), 0.5
    world = World(settings=PhysicsSettings(timestep_s=1 / 240, solver_iterations=10), ground=False)
    try:
        cid = world.client_id
        arm = Arm(world, base_position_m=(0.0, 0.0, 1.0))
        flange = arm.flange_matrix()
        tool_rot = flange[:3, :3].T  # bottle frame = world axes at home: the bottle stands upright
        com_to_mouth = np.array([0.0, 0.0, shape.mouth_z_m - bottle_com_in_bottle_frame_m(shape)[2]])
        mouth = flange[:3, 3] + com_to_mouth
        # Table low enough that the glass rim (table + 0.156 m) is below the bottle bottom at home.
        floor, table = add_floor_and_table(cid, (0.6, 0.2), (0.35, 0.5), 0.70)
        scale = Scale(cid, (mouth[0], mouth[1] - 0.06, 0.70))
        glass = create_glass(cid, glass_shape, scale.pan_top_xyz_m)
        bottle = create_bottle(cid, shape, round(volume_l / 0.002) * 0.002)
        arm.attach_tool(bottle, (0.0, 0.0, 0.0), quaternion_from_matrix(tool_rot))
        physics = PouringPhysics(cid, bottle, shape, volume_l, glass, glass_shape, scale,
                                 (floor, table, scale.base, scale.pan))
        world.add_pre_step(physics.pre_step)
        world.add_post_step(physics.post_step)
        ft = WristFTSensor(arm)
        arm.hold()
        world.step(240)
        scale.tare()
        force_before = ft.measure(60).force_n
        # Tilt about the mouth towards -y to 105 deg, hold, come back upright.
        degs = np.concatenate([np.linspace(0, 105, 160), np.full(20, 105.0), np.linspace(105, 0, 80)])
        positions, quats = [], []
        for d in degs:
            rb = rotation_about_x(np.radians(d))
            positions.append(mouth - rb @ com_to_mouth)
            quats.append(quaternion_from_matrix(rb @ tool_rot.T))
        q, ok, _, _ = arm.ik_path(np.array(positions), np.array(quats), q_init=arm.joint_positions())
        assert ok.all()
        max_tilt = [0.0]
        arm.track(np.linspace(0.0, 6.5, len(degs)), q, settle_s=1.5,
                  on_step=lambda t: max_tilt.__setitem__(0, max(max_tilt[0], physics.tilt_rad())))
        force_after = ft.measure(60).force_n
        yield {"physics": physics, "scale": scale, "before": force_before, "after": force_after,
               "max_tilt": max_tilt[0], "bottle_mass": world.client.getDynamicsInfo(bottle, -1)[0]}
    finally:
        world.close()


def test_arm_pours_and_conserves(arm_pour):
    ph = arm_pour["physics"]
    truth = ph.ground_truth()
    assert np.degrees(arm_pour["max_tilt"]) > 100.0  # the arm really tilted the bottle
    assert truth.left_bottle > 50  # > 100 ml left the bottle
    assert truth.bottle + truth.flight + truth.glass + truth.spilled == truth.initial
    # The body the wrist carries weighs the empty bottle plus exactly what is left in it.
    left_kg = truth.bottle * truth.unit_volume_l
    assert arm_pour["bottle_mass"] == pytest.approx(ph.bottle_shape.empty_mass_kg + left_kg, abs=1e-12)


def test_wrist_ft_and_scale_against_ground_truth(arm_pour):
    ph = arm_pour["physics"]
    truth = ph.ground_truth().litres()
    left = liquid_left_from_forces_l(arm_pour["before"], arm_pour["after"])
    # Requirements: F/T estimate within 10 g, scale within 5 g (water: 1 kg per litre).
    assert left == pytest.approx(truth["initial_l"] - truth["bottle_l"], abs=0.010)
    assert arm_pour["scale"].read_kg() == pytest.approx(truth["glass_l"], abs=0.005)
