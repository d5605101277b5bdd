<?xml version="1.0"?>
<!-- The thrown ball: radius 0.02 m, mass 0.025 kg, friction 0.6, no restitution. The task also sets linear and angular damping to 0 (URDF cannot say it): the flight is drag-free.
     Written by kinpractice.robots.generate from the code's constants: do not edit by hand. -->
<robot name="kinpractice_ball">
  <link name="ball">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="0.025"/><inertia ixx="4.000000000000001e-06" ixy="0.0" ixz="0.0" iyy="4.000000000000001e-06" iyz="0.0" izz="4.000000000000001e-06"/></inertial>
    <contact><lateral_friction value="0.6"/><restitution value="0.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.02"/></geometry><material name="ball_colour"><color rgba="0.9 0.2 0.1 1.0"/></material></visual>
    <collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
</robot>
