<?xml version="1.0"?>
<!-- The elastic throwing spoon: handle 0.2 m, 0.06 kg (a 2 x 1 cm bar); cup plate 0.08 x 0.07 m with 10 mm lips, 0.04 kg, on a revolute (continuous) hinge about the handle's y axis at the handle's end. The hinge is passive in pybullet (disable its velocity motor: VELOCITY_CONTROL, force=0); the spoon's elasticity is a torsional spring-damper applied as joint torque every step by the code (kinpractice.tasks.throwing.spoon): tau = -k (phi - phi_0) - c dphi with k = 0.3 N m/rad, c = 0.0015 N m s/rad, phi_0 = 0 rad (hinge inertia 8.55e-05 kg m^2, sqrt(k/I) = 59.3 rad/s). Root frame = the spoon frame S: origin at the grip point, handle along +x, cup opening towards +z.
     Written by kinpractice.robots.generate from the code's constants: do not edit by hand. -->
<robot name="kinpractice_spoon">
  <link name="handle">
    <inertial><origin xyz="0.1 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="0.06"/><inertia ixx="2.5e-06" ixy="0.0" ixz="0.0" iyy="0.00020050000000000005" iyz="0.0" izz="0.00020200000000000003"/></inertial>
    <contact><lateral_friction value="0.6"/></contact>
    <visual><origin xyz="0.1 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.2 0.02 0.01"/></geometry><material name="handle_colour"><color rgba="0.55 0.35 0.2 1.0"/></material></visual>
    <collision><origin xyz="0.1 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.2 0.02 0.01"/></geometry></collision>
  </link>
  <link name="cup">
    <inertial><origin xyz="0.04 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="0.04"/><inertia ixx="1.6453333333333334e-05" ixy="0.0" ixz="0.0" iyy="2.1453333333333333e-05" iyz="0.0" izz="3.766666666666667e-05"/></inertial>
    <contact><lateral_friction value="0.6"/><restitution value="0.0"/><rolling_friction value="0.0"/></contact>
    <visual><origin xyz="0.04 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.08 0.07 0.006"/></geometry><material name="cup_colour"><color rgba="0.75 0.75 0.8 1.0"/></material></visual>
    <visual><origin xyz="0.002 0.0 0.008" rpy="0.0 0.0 0.0"/><geometry><box size="0.004 0.07 0.01"/></geometry><material name="cup_colour"><color rgba="0.75 0.75 0.8 1.0"/></material></visual>
    <visual><origin xyz="0.078 0.0 0.008" rpy="0.0 0.0 0.0"/><geometry><box size="0.004 0.07 0.01"/></geometry><material name="cup_colour"><color rgba="0.75 0.75 0.8 1.0"/></material></visual>
    <visual><origin xyz="0.04 0.033 0.008" rpy="0.0 0.0 0.0"/><geometry><box size="0.08 0.004 0.01"/></geometry><material name="cup_colour"><color rgba="0.75 0.75 0.8 1.0"/></material></visual>
    <visual><origin xyz="0.04 -0.033 0.008" rpy="0.0 0.0 0.0"/><geometry><box size="0.08 0.004 0.01"/></geometry><material name="cup_colour"><color rgba="0.75 0.75 0.8 1.0"/></material></visual>
    <collision><origin xyz="0.04 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.08 0.07 0.006"/></geometry></collision>
    <collision><origin xyz="0.002 0.0 0.008" rpy="0.0 0.0 0.0"/><geometry><box size="0.004 0.07 0.01"/></geometry></collision>
    <collision><origin xyz="0.078 0.0 0.008" rpy="0.0 0.0 0.0"/><geometry><box size="0.004 0.07 0.01"/></geometry></collision>
    <collision><origin xyz="0.04 0.033 0.008" rpy="0.0 0.0 0.0"/><geometry><box size="0.08 0.004 0.01"/></geometry></collision>
    <collision><origin xyz="0.04 -0.033 0.008" rpy="0.0 0.0 0.0"/><geometry><box size="0.08 0.004 0.01"/></geometry></collision>
  </link>
  <joint name="hinge" type="continuous"><parent link="handle"/><child link="cup"/><origin xyz="0.2 0.0 0.0" rpy="0.0 0.0 0.0"/><axis xyz="0.0 1.0 0.0"/></joint>
</robot>
