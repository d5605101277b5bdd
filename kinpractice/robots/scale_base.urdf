<?xml version="1.0"?>
<!-- The kitchen scale's base: 0.16 x 0.16 x 0.02 m, static (mass 0). Link frame at its centre. The pan (scale_pan.urdf) floats 2 mm above it, held by a fixed constraint whose vertical force is the scale's reading.
     Written by kinpractice.robots.generate from the code's constants: do not edit by hand. -->
<robot name="kinpractice_scale_base">
  <link name="scale_base">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.16 0.16 0.02"/></geometry><material name="scale_base_colour"><color rgba="0.2 0.2 0.22 1.0"/></material></visual>
    <collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.16 0.16 0.02"/></geometry></collision>
  </link>
</robot>
