<?xml version="1.0"?>
<!-- The kitchen scale's pan: radius 0.038 m, height 0.008 m, mass 0.3 kg (inertia as pybullet derives it for the cylinder). Link frame at its centre.
     Written by kinpractice.robots.generate from the code's constants: do not edit by hand. -->
<robot name="kinpractice_scale_pan">
  <link name="scale_pan">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="0.3"/><inertia ixx="0.00010989999999999999" ixy="0.0" ixz="0.0" iyy="0.00010989999999999999" iyz="0.0" izz="0.00021659999999999998"/></inertial>
    <contact><lateral_friction value="0.9"/><restitution value="0.0"/></contact>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.038" length="0.008"/></geometry><material name="scale_pan_colour"><color rgba="0.8 0.8 0.82 1.0"/></material></visual>
    <collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.038" length="0.008"/></geometry></collision>
  </link>
</robot>
